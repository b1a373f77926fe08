"""Tests of the model configuration loader (config/airgait_model.yaml + config/pam_fit.yaml).

References: the shipped YAML files read here with plain PyYAML (the loaded model must hold
exactly their numbers, the segments lumped by the parallel-axis theorem worked out by
hand), and modified copies written to a temporary directory, one bad value each, whose
error must be a ConfigError naming the file and the key path.
"""

import copy
import os

import pytest
import yaml

from airgait_common import conventions as cv
from airgait_common.config_files import read_yaml
from airgait_common.errors import ConfigError
from airgait_control.model.params import ModelConfig, load_model, model_from_dict

CONFIG_DIR = os.path.join(os.path.dirname(os.path.realpath(__file__)), '..', '..', 'config')
MODEL_YAML = os.path.join(CONFIG_DIR, 'airgait_model.yaml')
FIT_YAML = os.path.join(CONFIG_DIR, 'pam_fit.yaml')


def read(path):
    with open(path, encoding='utf-8') as fh:
        return yaml.safe_load(fh)


@pytest.fixture(scope='module')
def shipped():
    return read(MODEL_YAML)


@pytest.fixture(scope='module')
def shipped_fit():
    return read(FIT_YAML)


def write_model(tmp_path, cfg, fit_doc=None, fit_name='pam_fit.yaml'):
    """Write a model file (and a fit file next to it) into tmp_path; return its path."""
    path = tmp_path / 'airgait_model.yaml'
    path.write_text(yaml.safe_dump(cfg, sort_keys=False), encoding='utf-8')
    if fit_doc is not None:
        (tmp_path / fit_name).write_text(
            yaml.safe_dump(fit_doc, sort_keys=False), encoding='utf-8'
        )
    return str(path)


def expect_error(path, *fragments):
    with pytest.raises(ConfigError) as info:
        load_model(path)
    msg = str(info.value)
    assert msg.startswith(path), msg  # the file ...
    for fragment in fragments:  # ... and the key path
        assert fragment in msg, (fragment, msg)
    return msg


# ------------------------------------------------------------------ the shipped files


def test_shipped_config_loads(shipped, shipped_fit):
    model = load_model(MODEL_YAML)
    assert isinstance(model, ModelConfig)
    assert model.path == MODEL_YAML
    leg, orth = shipped['leg'], shipped['orthosis']
    # Thigh and shank lumped with their orthosis links (parallel-axis theorem by hand).
    for name, seg in (('thigh', model.leg.thigh), ('shank', model.leg.shank)):
        h, o = leg[name], orth[name]
        m = h['mass_kg'] + o['mass_kg']
        c = (h['mass_kg'] * h['com_m'] + o['mass_kg'] * o['com_m']) / m
        i = (
            h['inertia_com_kgm2']
            + h['mass_kg'] * (h['com_m'] - c) ** 2
            + o['inertia_com_kgm2']
            + o['mass_kg'] * (o['com_m'] - c) ** 2
        )
        assert seg.length_m == h['length_m']
        assert seg.mass_kg == pytest.approx(m, rel=1e-12)
        assert seg.com_m == pytest.approx(c, rel=1e-12)
        assert seg.inertia_com_kgm2 == pytest.approx(i, rel=1e-12)
    assert model.leg.gravity_mps2 == leg['gravity_mps2']
    assert model.dynamics.params == model.leg
    # Geometry: the six muscles, in order, with the YAML's numbers and limits.
    assert tuple(mg.name for mg in model.geometry.muscles) == cv.MUSCLES
    for mg in model.geometry.muscles:
        y = shipped['muscles'][mg.name]
        assert (mg.proximal_m, mg.distal_m, mg.theta0_rad, mg.rest_length_m) == (
            y['proximal_m'],
            y['distal_m'],
            y['theta0_rad'],
            y['rest_length_m'],
        )
        assert mg.gamma_rad == y.get('gamma_rad')
    jr = model.geometry.joint_range
    assert jr.hip == (
        shipped['joint_limits']['hip_min_rad'],
        shipped['joint_limits']['hip_max_rad'],
    )
    assert jr.knee == (
        shipped['joint_limits']['knee_min_rad'],
        shipped['joint_limits']['knee_max_rad'],
    )
    # The fit comes from pam_fit.yaml (the model file points there) and is invertible.
    assert shipped['pam_fit'] == {'file': 'pam_fit.yaml'}
    want = shipped_fit['pam_fit']
    assert model.fit.deg_x == want['degree_pressure'] <= 2
    assert model.fit.deg_y == want['degree_contraction']
    assert model.fit.coefficients == tuple(want['coefficients'])
    assert model.fit.pressure_range_pa == tuple(want['pressure_range_pa'])
    model.fit.check_invertible()
    # raw: the parsed file with the fit inlined (what the simulator reads).
    assert model.raw['pam_fit'] == model.fit.to_dict()
    assert model.raw['leg'] == shipped['leg']


def test_inline_fit_gives_the_same_model(shipped, shipped_fit):
    cfg = copy.deepcopy(shipped)
    cfg['pam_fit'] = shipped_fit['pam_fit']
    inline = model_from_dict(cfg)
    ref = load_model(MODEL_YAML)
    assert inline.fit == ref.fit
    assert inline.leg == ref.leg
    assert inline.geometry.muscles == ref.geometry.muscles
    assert inline.path == ''


def test_fit_file_without_a_top_level_key_is_read_too(tmp_path, shipped, shipped_fit):
    path = write_model(tmp_path, shipped, shipped_fit['pam_fit'])
    assert load_model(path).fit == load_model(MODEL_YAML).fit


def test_read_yaml_returns_the_mapping():
    assert read_yaml(MODEL_YAML) == read(MODEL_YAML)


# ------------------------------------------------------------------ the file itself


def test_missing_file(tmp_path):
    path = str(tmp_path / 'nope.yaml')
    with pytest.raises(ConfigError, match='no such file') as info:
        load_model(path)
    assert path in str(info.value)


def test_malformed_yaml_says_the_line(tmp_path):
    lines = open(MODEL_YAML, encoding='utf-8').read().splitlines()
    n = next(i for i, line in enumerate(lines) if line.strip().startswith('mass_kg:'))
    lines[n] = lines[n].replace('mass_kg:', 'mass_kg: [7.0,')  # unclosed flow sequence
    path = tmp_path / 'airgait_model.yaml'
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    with pytest.raises(ConfigError, match='malformed YAML') as info:
        load_model(str(path))
    msg = str(info.value)
    assert str(path) in msg
    assert f'line {n + 1}' in msg  # where the bad sequence starts (1-based)


def test_duplicate_key_says_the_line(tmp_path):
    text = open(MODEL_YAML, encoding='utf-8').read()
    lines = text.splitlines()
    n = next(i for i, line in enumerate(lines) if line.strip().startswith('com_m:'))
    lines.insert(n + 1, lines[n])  # thigh com_m given twice
    path = tmp_path / 'airgait_model.yaml'
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    with pytest.raises(ConfigError, match="duplicate key 'com_m'") as info:
        load_model(str(path))
    assert f'line {n + 2}' in str(info.value)


@pytest.mark.parametrize(
    'text, kind',
    [('- 1\n- 2\n', 'list'), ('', 'NoneType'), ('42\n', 'int'), ('just text\n', 'str')],
)
def test_top_level_must_be_a_mapping(tmp_path, text, kind):
    path = tmp_path / 'airgait_model.yaml'
    path.write_text(text, encoding='utf-8')
    with pytest.raises(ConfigError, match=f'top level, got {kind}'):
        load_model(str(path))


def test_undecodable_file(tmp_path):
    path = tmp_path / 'airgait_model.yaml'
    path.write_bytes(b'leg:\n  thigh: \xff\xfe\n')
    with pytest.raises(ConfigError, match='cannot read'):
        load_model(str(path))


# ------------------------------------------------------------------ one bad value each


def setkey(cfg, keys, value):
    node = cfg
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value


def delkey(cfg, keys):
    node = cfg
    for k in keys[:-1]:
        node = node[k]
    del node[keys[-1]]


BAD_VALUES = [
    # (key path, value, fragment the message must contain besides the key path)
    ('leg.thigh.mass_kg', -7.0, '> 0'),
    ('leg.shank.mass_kg', 0.0, '> 0'),
    ('orthosis.thigh.mass_kg', -1.5, '>= 0'),
    ('leg.thigh.mass_kg', 'heavy', 'number'),
    ('leg.thigh.mass_kg', '7.0e0', 'number'),  # YAML 1.1 reads this as text
    ('leg.thigh.length_m', 0.0, '> 0'),
    ('leg.shank.length_m', 0.0, '> 0'),
    ('leg.thigh.length_m', -0.4, '> 0'),
    ('leg.thigh.com_m', 0.5, 'on the link'),
    ('leg.shank.com_m', -0.1, '>= 0'),
    ('orthosis.thigh.com_m', 0.45, 'on the link'),
    ('orthosis.shank.com_m', 0.9, 'on the link'),
    ('leg.thigh.inertia_com_kgm2', 0.0, '> 0'),
    ('leg.thigh.inertia_com_kgm2', 134000.0, 'unit'),  # g·cm² slip
    ('leg.gravity_mps2', 981.0, '<='),
    ('joint_limits.hip_max_rad', -0.5, 'hip_min_rad'),
    ('muscles.hip_flexor.theta0_rad', 3.5, '<='),
    ('muscles.knee_flexor.proximal_m', 0.5, 'beyond the thigh'),
]


@pytest.mark.parametrize('key, value, fragment', BAD_VALUES)
def test_bad_value_names_its_key(tmp_path, shipped, shipped_fit, key, value, fragment):
    cfg = copy.deepcopy(shipped)
    setkey(cfg, key.split('.'), value)
    path = write_model(tmp_path, cfg, shipped_fit)
    expect_error(path, key, fragment)


@pytest.mark.parametrize(
    'key',
    [
        'muscles.hamstring',
        'muscles.hip_flexor',
        'pam_fit',
        'leg.thigh.mass_kg',
        'orthosis.shank',
        'leg',
        'muscles.rectus_femoris.gamma_rad',
    ],
)
def test_missing_key_is_named(tmp_path, shipped, shipped_fit, key):
    cfg = copy.deepcopy(shipped)
    delkey(cfg, key.split('.'))
    path = write_model(tmp_path, cfg, shipped_fit)
    expect_error(path, key, 'missing')


def test_misspelt_key_is_named(tmp_path, shipped, shipped_fit):
    cfg = copy.deepcopy(shipped)
    cfg['leg']['thigh']['mas_kg'] = cfg['leg']['thigh'].pop('mass_kg')
    expect_error(write_model(tmp_path, cfg, shipped_fit), 'leg.thigh.mas_kg', 'unknown')


def test_swapped_muscle_order_is_still_read_in_order(tmp_path, shipped, shipped_fit):
    # The loader picks the muscles by name, so the order in the file does not matter.
    cfg = copy.deepcopy(shipped)
    cfg['muscles'] = dict(reversed(list(cfg['muscles'].items())))
    model = load_model(write_model(tmp_path, cfg, shipped_fit))
    assert tuple(m.name for m in model.geometry.muscles) == cv.MUSCLES


# ------------------------------------------------------------------ geometry that cannot work


def test_biarticular_triangle_that_lets_the_muscle_vanish(tmp_path, shipped, shipped_fit):
    # CB inside [|l1 - AD|, l1 + AD]: the pelvis attachment can meet the shank one.
    cfg = copy.deepcopy(shipped)
    cfg['muscles']['rectus_femoris']['proximal_m'] = cfg['leg']['thigh']['length_m']
    expect_error(
        write_model(tmp_path, cfg, shipped_fit), 'muscles.rectus_femoris.proximal_m', 'reach 0'
    )


def test_biarticular_shank_attachment_on_the_hip(tmp_path, shipped, shipped_fit):
    # AD = thigh length: AC (hip to shank attachment) can vanish.
    cfg = copy.deepcopy(shipped)
    cfg['muscles']['hamstring']['distal_m'] = cfg['leg']['thigh']['length_m']
    expect_error(write_model(tmp_path, cfg, shipped_fit), 'muscles.hamstring.distal_m')


def test_mono_triangle_with_equal_sides(tmp_path, shipped, shipped_fit):
    cfg = copy.deepcopy(shipped)
    cfg['muscles']['hip_flexor']['distal_m'] = cfg['muscles']['hip_flexor']['proximal_m']
    expect_error(write_model(tmp_path, cfg, shipped_fit), 'muscles.hip_flexor.distal_m')


def test_negative_contraction_names_the_rest_length(tmp_path, shipped, shipped_fit):
    # Rest length shorter than the muscle somewhere in the range: contraction < 0.
    cfg = copy.deepcopy(shipped)
    cfg['muscles']['hip_flexor']['rest_length_m'] = 0.30
    expect_error(
        write_model(tmp_path, cfg, shipped_fit), 'muscles.hip_flexor.rest_length_m', 'negative'
    )


def test_contraction_beyond_the_maximum_names_the_muscle(tmp_path, shipped, shipped_fit):
    cfg = copy.deepcopy(shipped)
    cfg['muscles']['knee_extensor']['rest_length_m'] = 0.6  # 0.27 m of 0.6 m: > 30 %
    expect_error(
        write_model(tmp_path, cfg, shipped_fit), 'muscles.knee_extensor', 'max_contraction'
    )


def test_wider_joint_range_makes_a_moment_arm_flip(tmp_path, shipped, shipped_fit):
    cfg = copy.deepcopy(shipped)
    # 160 deg of knee flexion: the knee extensor's angle ACB (45 deg + q_knee) passes 180.
    cfg['joint_limits']['knee_max_rad'] = 2.8
    expect_error(
        write_model(tmp_path, cfg, shipped_fit), 'muscles.knee_extensor.theta0_rad', 'changes sign'
    )


# ------------------------------------------------------------------ the PAM fit


def test_missing_fit_file(tmp_path, shipped):
    cfg = copy.deepcopy(shipped)
    cfg['pam_fit'] = {'file': 'nope.yaml'}
    msg = expect_error(write_model(tmp_path, cfg), 'pam_fit.file', 'nope.yaml', 'no such file')
    assert str(tmp_path) in msg.split('pam_fit.file', 1)[1]  # where it was looked for


@pytest.mark.parametrize('name', [None, '', 3])
def test_fit_file_name_must_be_text(tmp_path, shipped, name):
    cfg = copy.deepcopy(shipped)
    cfg['pam_fit'] = {'file': name}
    expect_error(write_model(tmp_path, cfg), 'pam_fit.file', 'file name')


def cubic_fit(shipped_fit):
    """A poly31 fit: degree 3 in pressure (7 terms), otherwise plausible."""
    doc = copy.deepcopy(shipped_fit)
    fit = doc['pam_fit']
    fit['degree_pressure'] = 3
    fit['degree_contraction'] = 1
    fit.pop('terms')
    fit['coefficients'] = [0.0, 1e-3, -100.0, 0.0, 0.0, 0.0, 1e-18]
    return doc


def test_fit_of_degree_three_in_pressure_in_the_fit_file(tmp_path, shipped, shipped_fit):
    path = write_model(tmp_path, shipped, cubic_fit(shipped_fit))
    msg = expect_error(path, 'pam_fit.degree_pressure', 'degree 3')
    # The bad key lives in the fit file: the message says which file.
    assert str(tmp_path / 'pam_fit.yaml') in msg


def test_fit_of_degree_three_in_pressure_inline(tmp_path, shipped, shipped_fit):
    cfg = copy.deepcopy(shipped)
    cfg['pam_fit'] = cubic_fit(shipped_fit)['pam_fit']
    expect_error(write_model(tmp_path, cfg), 'pam_fit.degree_pressure', 'degree 3')


@pytest.mark.parametrize(
    'key, value, fragment',
    [
        ('coefficients', [1.0, 2.0], '9 terms'),
        ('coefficients', [0.0] * 8 + ['x'], 'coefficients[8]'),
        ('terms', ['1', 'x'], 'pam_fit.terms'),
        ('pressure_range_pa', [0.0, 6.0], 'pam_fit.pressure_range_pa'),  # bar, not Pa
        ('contraction_range', [0.0, 28.0], 'pam_fit.contraction_range'),  # percent
        ('rmse_n', -1.0, 'pam_fit.rmse_n'),
        ('degree_pressure', 'two', 'pam_fit.degree_pressure'),
    ],
)
def test_bad_fit_values_name_the_key(tmp_path, shipped, shipped_fit, key, value, fragment):
    doc = copy.deepcopy(shipped_fit)
    doc['pam_fit'][key] = value
    expect_error(write_model(tmp_path, shipped, doc), fragment)


def test_fit_not_monotone_in_pressure(tmp_path, shipped, shipped_fit):
    doc = copy.deepcopy(shipped_fit)
    doc['pam_fit']['coefficients'][3] = -1e-8  # strong negative x^2: df/dp < 0 at 6 bar
    expect_error(write_model(tmp_path, shipped, doc), 'pam_fit.coefficients', 'monotone')


def test_malformed_fit_file(tmp_path, shipped):
    write_model(tmp_path, shipped)
    (tmp_path / 'pam_fit.yaml').write_text('pam_fit: {degree_pressure: 2\n', encoding='utf-8')
    expect_error(str(tmp_path / 'airgait_model.yaml'), 'pam_fit.file', 'malformed YAML', 'line')


def test_every_error_is_a_config_error_with_one_message(tmp_path, shipped, shipped_fit):
    # Two bad values: the first one met is reported, as a single ConfigError.
    cfg = copy.deepcopy(shipped)
    cfg['leg']['thigh']['mass_kg'] = -1.0
    cfg['muscles']['hip_flexor']['rest_length_m'] = 0.1
    with pytest.raises(ConfigError) as info:
        load_model(write_model(tmp_path, cfg, shipped_fit))
    assert 'leg.thigh.mass_kg' in str(info.value)
    assert isinstance(info.value, ValueError)  # callers may catch ValueError
