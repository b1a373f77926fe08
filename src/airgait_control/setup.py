from setuptools import find_packages, setup

package_name = 'airgait_control'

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
    description='Couple-control model (ROS-free) and the gait_reference and couple_controller '
    'nodes of the AIRGAIT orthosis.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'gait_reference = airgait_control.nodes.gait_reference:main',
            'couple_controller = airgait_control.nodes.couple_controller:main',
        ],
    },
)
