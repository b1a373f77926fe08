import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'airgait_console'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # The node parameter specifications (airgait_common.param_spec).
    package_data={package_name: ['params/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # The page and everything it loads: no asset comes from the internet.
        (os.path.join('share', package_name, 'web'), glob('airgait_console/web/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AIRGAIT developers',
    maintainer_email='airgait@example.org',
    description="The operator's console of the AIRGAIT stack: a local web page that shows "
    'the walking leg live and runs, records and stops a gait session.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'console = airgait_console.nodes.console:main',
        ],
    },
)
