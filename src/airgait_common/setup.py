from setuptools import find_packages, setup

package_name = 'airgait_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AIRGAIT developers',
    maintainer_email='airgait@example.org',
    description='Conventions, errors, safety rules, safety configuration and node helpers '
    'shared by every AIRGAIT package.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
)
