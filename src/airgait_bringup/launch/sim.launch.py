"""The couple-control loop on the simulated leg: `ros2 launch airgait_bringup sim.launch.py`.

loop.launch.py's graph with the plant fixed to sim: the same arguments but `plant`
(an argument this file does not declare stops the launch with the list of those it takes).
"""

from airgait_bringup.launch_graph import loop_description


def generate_launch_description():
    return loop_description(plant='sim')
