"""The launch files name real packages, executables and YAML files.

This machine's ROS wheels have no `launch`, so the files are executed here against
small stand-ins of the launch API that record what they declare; on a ROS install
`ros2 launch airgait_bringup sim.launch.py` runs them for real.
"""

import ast
import importlib.util
import pathlib
import re
import sys
import types

import pytest
from conftest import CONFIG_DIR, REPO_ROOT

LAUNCH_DIR = pathlib.Path(REPO_ROOT, 'src', 'airgait_bringup', 'launch')


class _Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _Argument(_Recorder):
    @property
    def name(self):
        return self.args[0]


def _entry_points():
    """{package: {executable}} from every package's setup.py console_scripts."""
    found = {}
    for setup in pathlib.Path(REPO_ROOT, 'src').glob('*/setup.py'):
        tree = ast.parse(setup.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Dict):
                for key, value in zip(node.keys, node.values, strict=True):
                    if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                        names = {ast.literal_eval(e).split('=')[0].strip() for e in value.elts}
                        found[setup.parent.name] = names
    return found


@pytest.fixture
def fake_launch(monkeypatch, tmp_path):
    share = tmp_path / 'share'
    share.mkdir()
    (share / 'config').symlink_to(CONFIG_DIR)
    (share / 'launch').symlink_to(LAUNCH_DIR)
    # Only what the current launch API offers: a file that used the deprecated
    # LaunchConfigurationEquals fails to import here.
    mods = {
        'launch': {'LaunchDescription': _Recorder},
        'launch.actions': {
            'DeclareLaunchArgument': _Argument,
            'IncludeLaunchDescription': _Recorder,
            'OpaqueFunction': _Recorder,
        },
        'launch.conditions': {'IfCondition': _Recorder},
        'launch.substitutions': {'LaunchConfiguration': _Recorder, 'PythonExpression': _Recorder},
        'launch.launch_description_sources': {'PythonLaunchDescriptionSource': _Recorder},
        'launch_ros': {},
        'launch_ros.actions': {'Node': _Recorder},
        'ament_index_python': {},
        'ament_index_python.packages': {'get_package_share_directory': lambda pkg: str(share)},
    }
    # The launch files import the graph from the package: load it against the stand-ins.
    monkeypatch.delitem(sys.modules, 'airgait_bringup.launch_graph', raising=False)
    for name, attrs in mods.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)
    yield share
    sys.modules.pop('airgait_bringup.launch_graph', None)


def _load(path):
    spec = importlib.util.spec_from_file_location(path.stem.replace('.', '_'), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def _parts(ld):
    actions = ld.args[0]
    nodes = [a for a in actions if 'executable' in a.kwargs]
    declared = {a.args[0]: a.kwargs for a in actions if isinstance(a, _Argument)}
    checks = [a for a in actions if 'function' in a.kwargs]
    return nodes, declared, checks


def _expression(condition):
    """The text of an IfCondition(PythonExpression([...])) with the argument names."""
    parts = condition.args[0].args[0]
    return ''.join(p if isinstance(p, str) else f'<{p.args[0]}>' for p in parts)


def test_loop_launch_declares_the_nodes_with_real_executables(fake_launch):
    nodes, declared, _ = _parts(_load(LAUNCH_DIR / 'loop.launch.py'))
    entry_points = _entry_points()
    assert {n.kwargs['executable'] for n in nodes} == {
        'gait_reference',
        'couple_controller',
        'sim_plant',
        'hw_bridge',
        'console',
    }
    for node in nodes:
        pkg, exe = node.kwargs['package'], node.kwargs['executable']
        assert exe in entry_points[pkg], (pkg, exe)
        assert node.kwargs['name'] == exe  # node name = executable name
        params_arg = node.kwargs['parameters'][0].args[0]
        assert pathlib.Path(declared[params_arg]['default_value']).is_file(), params_arg
    plant_choice = declared['plant']
    assert plant_choice['choices'] == ['sim', 'hw'] and plant_choice['default_value'] == 'sim'
    # The console is optional (console:=true) and its e-stop follows the plant.
    assert declared['console']['default_value'] == 'false'
    console = next(n for n in nodes if n.kwargs['executable'] == 'console')
    assert console.kwargs['condition'].args[0].args[0] == 'console'
    plant_node = console.kwargs['parameters'][1]['plant_node'].args[0]
    assert "'hw_bridge' if '" in plant_node[0] and plant_node[1].args[0] == 'plant'
    assert "== 'hw' else 'sim_plant'" in plant_node[2]


def test_loop_picks_the_plant_with_the_current_condition_idiom(fake_launch):
    """IfCondition(PythonExpression(...)), not the deprecated LaunchConfigurationEquals."""
    nodes, _, _ = _parts(_load(LAUNCH_DIR / 'loop.launch.py'))
    by_name = {n.kwargs['executable']: n for n in nodes}
    assert _expression(by_name['sim_plant'].kwargs['condition']) == "'<plant>' == 'sim'"
    assert _expression(by_name['hw_bridge'].kwargs['condition']) == "'<plant>' == 'hw'"
    assert by_name['couple_controller'].kwargs.get('condition') is None
    sources = [
        *LAUNCH_DIR.glob('*.launch.py'),
        pathlib.Path(REPO_ROOT, 'src/airgait_bringup/airgait_bringup/launch_graph.py'),
    ]
    for path in sources:
        assert 'LaunchConfigurationEquals' not in path.read_text(), path


@pytest.mark.parametrize(
    'which, plant_node, other',
    [('sim', 'sim_plant', 'hw_bridge'), ('hw', 'hw_bridge', 'sim_plant')],
)
def test_sim_and_hw_launch_fix_the_plant_and_take_no_plant_argument(
    fake_launch, which, plant_node, other
):
    nodes, declared, checks = _parts(_load(LAUNCH_DIR / f'{which}.launch.py'))
    assert {n.kwargs['executable'] for n in nodes} == {
        'gait_reference',
        'couple_controller',
        plant_node,
        'console',
    }
    by_name = {n.kwargs['executable']: n for n in nodes}
    assert by_name[plant_node].kwargs.get('condition') is None
    assert by_name['console'].kwargs['parameters'][1] == {'plant_node': plant_node}
    assert 'plant' not in declared and f'{other}_params' not in declared
    # `sim.launch.py plant:=hw` is refused, not silently ignored.
    with pytest.raises(RuntimeError, match='unknown launch argument.*plant'):
        checks[0].kwargs['function'](types.SimpleNamespace(launch_configurations={'plant': 'hw'}))


@pytest.mark.parametrize('which', ['loop', 'sim', 'hw'])
def test_unknown_launch_arguments_stop_the_launch_naming_the_known_ones(fake_launch, which):
    _, declared, checks = _parts(_load(LAUNCH_DIR / f'{which}.launch.py'))
    assert len(checks) == 1
    check = checks[0].kwargs['function']
    ok = types.SimpleNamespace(launch_configurations={name: '' for name in declared})
    assert check(ok) == []
    typo = types.SimpleNamespace(
        launch_configurations={'namespace': '/left', 'controller_params': 'my.yaml'}
    )
    with pytest.raises(RuntimeError) as info:
        check(typo)
    assert 'controller_params' in str(info.value)
    assert 'couple_controller_params' in str(info.value)


def test_readme_launch_commands_use_only_declared_arguments(fake_launch):
    readme = pathlib.Path(REPO_ROOT, 'README.md').read_text(encoding='utf-8')
    commands = re.findall(r'ros2 launch airgait_bringup (\w+)\.launch\.py([^\n`]*)', readme)
    assert len(commands) >= 3
    for which, rest in commands:
        _, declared, _ = _parts(_load(LAUNCH_DIR / f'{which}.launch.py'))
        for name in re.findall(r'(\w+):=', rest):
            assert name in declared, f'{which}.launch.py has no argument {name}'


def test_setup_installs_launch_and_config_files():
    setup = pathlib.Path(REPO_ROOT, 'src', 'airgait_bringup', 'setup.py').read_text()
    assert "glob('launch/*.launch.py')" in setup and "glob('config/*.yaml')" in setup
    link = pathlib.Path(REPO_ROOT, 'src', 'airgait_bringup', 'config')
    assert link.is_symlink() and link.resolve() == pathlib.Path(CONFIG_DIR).resolve()
