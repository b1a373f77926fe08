from setuptools import find_packages, setup

package_name = 'airgait_hw'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # The node parameter specifications (airgait_common.param_spec).
    package_data={package_name: ['params/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AIRGAIT developers',
    maintainer_email='airgait@example.org',
    description='The hardware boundary of the AIRGAIT orthosis: hw_bridge and its safety rules.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'hw_bridge = airgait_hw.nodes.hw_bridge:main',
            'hw_calibrate = airgait_hw.record_calibration:main',
            'daq_emulator = airgait_hw.devices.emulator:main',
        ],
    },
)
