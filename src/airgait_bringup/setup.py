import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'airgait_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # The console's parameter spec and its page (every asset it loads ships with it).
    package_data={package_name: ['params/*.yaml', 'console/web/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'launch'), glob('launch/*.launch.py')),
        # config/ is a link to the repository's top-level config/ folder.
        (
            os.path.join('share', package_name, 'config'),
            glob('config/*.yaml') + glob('config/*.csv') + glob('config/*.xml'),
        ),
        # Plans of couple_controller mode: plan (`airgait plan`).
        (os.path.join('share', package_name, 'config', 'plans'), glob('config/plans/*.npz')),
        (os.path.join('share', package_name, 'config', 'sros2'), glob('config/sros2/*.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AIRGAIT developers',
    maintainer_email='airgait@example.org',
    description='Launch files, shipped configuration and the airgait command (demo, '
    'characterize, experiment, report) of the AIRGAIT stack.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'airgait = airgait_bringup.cli:main',
            'console = airgait_bringup.console.nodes.console:main',
        ],
    },
)
