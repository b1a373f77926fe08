"""The model, the plant, the safety rules and the bridge core stay ROS-free (DEVELOPERS.md)."""

import ast
import pathlib

import pytest
from conftest import REPO_ROOT

SRC = pathlib.Path(REPO_ROOT, 'src')
ROS_FREE = sorted(
    [
        *SRC.glob('airgait_control/airgait_control/model/*.py'),
        *SRC.glob('airgait_sim/airgait_sim/plant/*.py'),
        SRC / 'airgait_sim/airgait_sim/harness.py',
        SRC / 'airgait_sim/airgait_sim/tracking_bound.py',
        SRC / 'airgait_sim/airgait_sim/plan_optimizer.py',
        SRC / 'airgait_common/airgait_common/conventions.py',
        SRC / 'airgait_common/airgait_common/errors.py',
        SRC / 'airgait_common/airgait_common/config_files.py',
        SRC / 'airgait_common/airgait_common/safety.py',
        SRC / 'airgait_hw/airgait_hw/bridge_core.py',
    ]
)
ROS_MODULES = (
    'rclpy',
    'rcl_interfaces',
    'sensor_msgs',
    'std_msgs',
    'airgait_msgs',
    'builtin_interfaces',
)


def _imports(path):
    tree = ast.parse(path.read_text(encoding='utf-8'))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


def test_there_is_something_to_check():
    assert len(ROS_FREE) >= 15


@pytest.mark.parametrize('path', ROS_FREE, ids=lambda p: str(p.relative_to(SRC)))
def test_module_imports_no_ros(path):
    bad = [name for name in _imports(path) if name.split('.')[0] in ROS_MODULES]
    assert not bad, f'{path} imports {bad}'
