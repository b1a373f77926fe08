"""The couple-control loop on the simulated leg: `ros2 launch airgait_bringup sim.launch.py`.

gait_reference -> couple_controller -> sim_plant -> couple_controller, each node in its
own process with its YAML from this package's config/ (override with *_params:=FILE).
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
        DeclareLaunchArgument('namespace', default_value='',
                              description='Namespace of the whole graph'),
        DeclareLaunchArgument('gait_params',
                              default_value=os.path.join(config, 'gait_reference.yaml')),
        DeclareLaunchArgument('controller_params',
                              default_value=os.path.join(config, 'couple_controller.yaml')),
        DeclareLaunchArgument('plant_params',
                              default_value=os.path.join(config, 'sim_plant.yaml')),
    ]
    ns = LaunchConfiguration('namespace')
    nodes = [
        Node(package='airgait_control', executable='gait_reference', name='gait_reference',
             namespace=ns, parameters=[LaunchConfiguration('gait_params')], output='screen'),
        Node(package='airgait_control', executable='couple_controller',
             name='couple_controller', namespace=ns,
             parameters=[LaunchConfiguration('controller_params')], output='screen'),
        Node(package='airgait_sim', executable='sim_plant', name='sim_plant', namespace=ns,
             parameters=[LaunchConfiguration('plant_params')], output='screen'),
    ]
    return LaunchDescription(args + nodes)
