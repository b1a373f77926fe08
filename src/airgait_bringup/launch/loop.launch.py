"""The couple-control loop: `ros2 launch airgait_bringup loop.launch.py plant:=sim|hw`.

gait_reference -> couple_controller -> sim_plant or hw_bridge -> couple_controller, each
node in its own process with its YAML from this package's config/ (replace one with
<node>_params:=FILE, e.g. couple_controller_params:=my.yaml).  `console:=true` adds the
operator's web console, its e-stop wired to the plant's node.  An argument this file does
not declare stops the launch with the list of those it takes.
"""

from airgait_bringup.launch_graph import loop_description


def generate_launch_description():
    return loop_description()
