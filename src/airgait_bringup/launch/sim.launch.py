"""The couple-control loop on the simulated leg: `ros2 launch airgait_bringup sim.launch.py`.

loop.launch.py with plant:=sim; every other argument passes through.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource


def generate_launch_description():
    loop = os.path.join(get_package_share_directory('airgait_bringup'), 'launch',
                        'loop.launch.py')
    return LaunchDescription([
        IncludeLaunchDescription(PythonLaunchDescriptionSource(loop),
                                 launch_arguments={'plant': 'sim'}.items()),
    ])
