from setuptools import find_packages, setup

package_name = 'airgait_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # The node parameter specifications (airgait_common.param_spec).
    package_data={package_name: ['params/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AIRGAIT developers',
    maintainer_email='airgait@example.org',
    description='Simulated AIRGAIT leg: 2-link dynamics, McKibben muscle physics, regulators '
    'and potentiometers, the offline lockstep harness and the sim_plant node.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'sim_plant = airgait_sim.nodes.sim_plant:main',
        ],
    },
)
