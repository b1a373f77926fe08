"""The couple-control loop on the real orthosis: `ros2 launch airgait_bringup hw.launch.py`.

Same graph as sim.launch.py with hw_bridge in place of sim_plant.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory('airgait_bringup'), 'config')
    args = [
        DeclareLaunchArgument('namespace', default_value=''),
        DeclareLaunchArgument('gait_params',
                              default_value=os.path.join(config, 'gait_reference.yaml')),
        DeclareLaunchArgument('controller_params',
                              default_value=os.path.join(config, 'couple_controller.yaml')),
        DeclareLaunchArgument('bridge_params',
                              default_value=os.path.join(config, 'hw_bridge.yaml')),
    ]
    ns = LaunchConfiguration('namespace')
    nodes = [
        Node(package='airgait_control', executable='gait_reference', name='gait_reference',
             namespace=ns, parameters=[LaunchConfiguration('gait_params')], output='screen'),
        Node(package='airgait_control', executable='couple_controller',
             name='couple_controller', namespace=ns,
             parameters=[LaunchConfiguration('controller_params')], output='screen'),
        Node(package='airgait_hw', executable='hw_bridge', name='hw_bridge', namespace=ns,
             parameters=[LaunchConfiguration('bridge_params')], output='screen'),
    ]
    return LaunchDescription(args + nodes)
