"""One parameter specification per node: the config files, the settings and the README."""

import dataclasses
import os
import subprocess
import sys

import pytest
from conftest import CONFIG_DIR, REPO_ROOT

from airgait_common.errors import ConfigError
from airgait_common.param_spec import (
    NODES,
    load_spec,
    node_parameters,
    parameter_file_overrides,
    spec_of,
)
from airgait_control.model.cocontraction import CoContractionSettings
from airgait_control.model.couple_law import LawSettings
from airgait_control.model.mpc import MpcSettings
from airgait_control.model.settings import SAFETY_FIELDS


@pytest.mark.parametrize('node', sorted(NODES))
def test_shipped_config_sets_only_known_keys_with_valid_non_default_values(node):
    overrides = parameter_file_overrides(os.path.join(CONFIG_DIR, f'{node}.yaml'), node)
    assert spec_of(node).check_overrides(overrides) == []


def test_check_overrides_names_unknown_invalid_and_repeated_defaults():
    spec = spec_of('couple_controller')
    problems = spec.check_overrides(
        {
            'controller_params': 'x',
            'base_force_n': -5.0,
            'rate_hz': 200.0,
            'mode': 'fast',
            'kp_hip_nm_per_rad': 7,
            'use_biarticular': 1,
        }
    )
    text = '\n'.join(problems)
    assert len(problems) == 5, text
    assert 'controller_params: not a parameter' in text
    assert 'base_force_n: must be within [0, 1500] N' in text
    assert 'rate_hz: 200.0 is the default already' in text
    assert 'mode: expected one of couple, cocontraction, plan, mpc' in text
    assert 'use_biarticular: expected true/false' in text


@pytest.mark.parametrize('cls', [LawSettings, CoContractionSettings, MpcSettings])
def test_settings_defaults_are_the_spec_defaults(cls):
    spec = spec_of('couple_controller')
    for field in dataclasses.fields(cls):
        if field.name in SAFETY_FIELDS:
            assert field.name not in spec
        else:
            value = field.default
            assert value == spec.default(field.name) and type(value) is type(
                spec.default(field.name)
            ), field.name


@pytest.mark.parametrize(
    'name, value',
    [
        ('base_force_n', 1500.5),
        ('kp_hip_nm_per_rad', 2001.0),
        ('biarticular_share', 1.01),
        ('cocontraction_force_n', 1501.0),
        ('mpc_horizon_s', 2.01),
        ('mpc_knots', 41),
    ],
)
def test_settings_take_their_upper_bounds_from_the_spec(name, value):
    cls = {'cocontraction': CoContractionSettings, 'mpc': MpcSettings}.get(
        name.split('_')[0], LawSettings
    )
    high = spec_of('couple_controller')[name].bounds[1]
    assert value > high
    cls(**{name: high})
    with pytest.raises(ConfigError, match=name):
        cls(**{name: value})


def test_node_parameters_are_spec_defaults_with_the_file_on_top():
    params = node_parameters(CONFIG_DIR, 'couple_controller')
    shipped = parameter_file_overrides(
        os.path.join(CONFIG_DIR, 'couple_controller.yaml'), 'couple_controller'
    )
    assert params['base_force_n'] == shipped['base_force_n'] != 100.0
    assert params['rate_hz'] == 200.0
    assert set(params) == set(spec_of('couple_controller').names)
    assert node_parameters(CONFIG_DIR, 'gait_reference')['period_s'] == 2.0


def test_merged_takes_an_integer_for_a_double_and_refuses_unknown_keys():
    spec = spec_of('couple_controller')
    merged = spec.merged({'base_force_n': 150})
    assert merged['base_force_n'] == 150.0 and isinstance(merged['base_force_n'], float)
    with pytest.raises(ConfigError, match='controller_params'):
        spec.merged({'controller_params': 'my.yaml'})


@pytest.mark.parametrize(
    'entry, problem',
    [
        ({'type': 'float', 'default_value': 1.0, 'description': 'x'}, 'type'),
        ({'type': 'double', 'default_value': 'a', 'description': 'x'}, 'default_value'),
        (
            {'type': 'double', 'default_value': 5.0, 'description': 'x', 'bounds': [0, 1]},
            'default_value',
        ),
        ({'type': 'double', 'default_value': 1.0, 'description': 'x', 'unkown': 1}, 'unknown'),
        (
            {'type': 'string', 'default_value': 'b', 'description': 'x', 'choices': ['a']},
            'default_value',
        ),
        ({'type': 'double', 'default_value': 1.0}, 'description'),
    ],
)
def test_a_malformed_spec_is_refused_naming_the_entry(tmp_path, entry, problem):
    import yaml

    path = tmp_path / 'node.yaml'
    path.write_text(yaml.safe_dump({'node': {'p': entry}}))
    with pytest.raises(ConfigError, match=f'node.p.*{problem}|{problem}.*node.p|node.p'):
        load_spec(str(path))


def test_readme_tables_are_what_the_generator_prints():
    import importlib.util

    where = importlib.util.spec_from_file_location(
        'param_tables', os.path.join(REPO_ROOT, 'tools', 'param_tables.py')
    )
    param_tables = importlib.util.module_from_spec(where)
    where.loader.exec_module(param_tables)
    with open(os.path.join(REPO_ROOT, 'README.md'), encoding='utf-8') as handle:
        block = param_tables.readme_block(handle.read())
    assert block is not None, 'README.md lost its generated parameter tables'
    printed = subprocess.run(
        [sys.executable, os.path.join(REPO_ROOT, 'tools', 'param_tables.py')],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert block == printed.strip('\n'), 'run python tools/param_tables.py --write'


def test_controller_state_message_documents_every_mode_the_node_sends():
    """Each value of couple_controller's ``mode`` is named in CoupleControllerState.msg."""
    import re

    path = os.path.join(REPO_ROOT, 'src', 'airgait_msgs', 'msg', 'CoupleControllerState.msg')
    with open(path, encoding='utf-8') as handle:
        lines = handle.read().splitlines()
    end = next(i for i, line in enumerate(lines) if line.startswith('string mode'))
    start = end
    while start > 0 and lines[start - 1].startswith('#'):
        start -= 1
    documented = set(re.findall(r"'(\w+)'", ' '.join(lines[start:end])))
    assert set(spec_of('couple_controller')['mode'].choices) <= documented


def test_choices_in_the_specs_are_what_the_code_accepts():
    """The spec's choices of a string parameter and the code's own list are the same."""
    from airgait_common.node_helpers import EXECUTORS
    from airgait_hw.devices import BACKENDS
    from airgait_hw.devices.nidaq import TERMINALS

    hw = spec_of('hw_bridge')
    assert hw['device'].choices == BACKENDS
    assert hw['nidaqmx_ai_terminal'].choices == TERMINALS
    for node in NODES:
        if 'executor' in spec_of(node):
            assert spec_of(node)['executor'].choices == EXECUTORS, node


def test_a_number_without_bounds_is_refused(tmp_path):
    import yaml

    path = tmp_path / 'node.yaml'
    path.write_text(
        yaml.safe_dump(
            {'node': {'p': {'type': 'double', 'default_value': 1.0, 'description': 'x'}}}
        )
    )
    with pytest.raises(ConfigError, match='node.p.bounds'):
        load_spec(str(path))
