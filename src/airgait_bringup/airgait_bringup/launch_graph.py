"""The couple-control loop as a launch description (what the three launch files return).

gait_reference -> couple_controller -> sim_plant or hw_bridge -> couple_controller, each
node in its own process with its YAML from this package's config/ (``<node>_params:=FILE``
replaces one).  ``loop.launch.py`` takes ``plant:=sim|hw``; ``sim.launch.py`` and
``hw.launch.py`` fix the plant and have no ``plant`` argument.  ``console:=true`` adds
the operator's web console (airgait_bringup.console, on http://127.0.0.1:8080/ by default), its
e-stop wired to the plant's node.

``ros2 launch`` ignores an argument that no file declares, so a misspelt one
(``controller_params:=my.yaml`` for ``couple_controller_params``) would run the shipped
configuration without a word: here the launch stops with the list of arguments it
accepts.  Include these files from another launch file with only their own arguments
(e.g. in a ``GroupAction(scoped=True, forwarding=False)``).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

#: (package, executable) of every node the loop can start; node name = executable.
NODES = (
    ('airgait_control', 'gait_reference'),
    ('airgait_control', 'couple_controller'),
    ('airgait_sim', 'sim_plant'),
    ('airgait_hw', 'hw_bridge'),
    ('airgait_bringup', 'console'),
)
#: ``plant`` value -> the node that drives the leg.
PLANTS = {'sim': 'sim_plant', 'hw': 'hw_bridge'}


def unknown_arguments(given, declared):
    """The names in ``given`` that no declared argument has, sorted."""
    return sorted(set(given) - set(declared))


def _refuse_unknown(declared):
    def check(context):
        unknown = unknown_arguments(context.launch_configurations, declared)
        if unknown:
            raise RuntimeError(
                f'unknown launch argument(s): {", ".join(unknown)}; this '
                f'launch file takes: {", ".join(sorted(declared))}'
            )
        return []

    return OpaqueFunction(function=check)


def _is(name, value):
    """The documented condition idiom: true when launch argument ``name`` is ``value``."""
    return IfCondition(PythonExpression(["'", LaunchConfiguration(name), f"' == '{value}'"]))


def loop_description(plant=None):
    """The loop; ``plant`` None declares ``plant:=sim|hw``, else that plant is fixed."""
    config = os.path.join(get_package_share_directory('airgait_bringup'), 'config')
    ns = LaunchConfiguration('namespace')
    plants = list(PLANTS) if plant is None else [plant]
    names = [
        name
        for _, name in NODES
        if name not in PLANTS.values() or name in (PLANTS[p] for p in plants)
    ]
    arguments = [
        DeclareLaunchArgument(
            'namespace', default_value='', description='Namespace of the whole graph'
        )
    ]
    if plant is None:
        arguments.append(
            DeclareLaunchArgument(
                'plant',
                default_value='sim',
                choices=list(PLANTS),
                description='sim: the simulated leg; hw: the orthosis',
            )
        )
    arguments += [
        DeclareLaunchArgument(
            f'{name}_params',
            default_value=os.path.join(config, f'{name}.yaml'),
            description=f'Parameters YAML of {name}',
        )
        for name in names
    ]
    arguments.append(
        DeclareLaunchArgument(
            'console',
            default_value='false',
            choices=['true', 'false'],
            description="Also start the operator's web console",
        )
    )
    if plant is None:
        plant_node = PythonExpression(
            ["'hw_bridge' if '", LaunchConfiguration('plant'), "' == 'hw' else 'sim_plant'"]
        )
    else:
        plant_node = PLANTS[plant]
    nodes = []
    for package, name in NODES:
        if name not in names:
            continue
        params = [LaunchConfiguration(f'{name}_params')]
        condition = None
        if name == 'console':
            params.append({'plant_node': plant_node})
            condition = IfCondition(LaunchConfiguration('console'))
        elif plant is None and name in PLANTS.values():
            condition = _is('plant', next(k for k, v in PLANTS.items() if v == name))
        nodes.append(
            Node(
                package=package,
                executable=name,
                name=name,
                namespace=ns,
                parameters=params,
                output='screen',
                condition=condition,
            )
        )
    declared = [a.name for a in arguments]
    return LaunchDescription([*arguments, _refuse_unknown(declared), *nodes])
