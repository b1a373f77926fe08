"""Calibration YAML checks, the two-pose solution and the regulator map (no ROS)."""

import copy
import math
import os

import pytest
import yaml
from conftest import CONFIG_DIR

from airgait_common.calibration import (
    Calibration,
    PotCalibration,
    RegulatorCalibration,
    pots_from_two_poses,
)
from airgait_common.conventions import MUSCLES
from airgait_common.errors import ConfigError

SHIPPED = os.path.join(CONFIG_DIR, 'hw_calibration.yaml')
LIMITS = (-0.35, 1.05, -0.09, 1.75)


@pytest.fixture
def data():
    with open(SHIPPED, encoding='utf-8') as handle:
        return yaml.safe_load(handle)


def test_shipped_calibration_loads_is_nominal_and_fits_the_shipped_limits():
    cal = Calibration.load(SHIPPED)
    assert cal.nominal is True
    assert cal.angles((2.5, 2.5)) == (0.0, 0.0)
    # 300 deg over 5 V: one volt is 60 deg.
    assert math.degrees(cal.angles((3.5, 1.5))[0]) == pytest.approx(60.0, abs=1e-4)
    assert math.degrees(cal.angles((3.5, 1.5))[1]) == pytest.approx(-60.0, abs=1e-4)
    cal.check_against(
        max_pressure_pa=6e5, safe_pressure_pa=0.0, soft_limits_rad=LIMITS, max_output_v=10.0
    )


def test_regulator_map_0_10_v_for_0_09_mpa():
    reg = RegulatorCalibration(0.0, 900000.0, 0.0, 10.0)
    assert reg.output(0.0) == 0.0
    assert reg.output(450000.0) == pytest.approx(5.0)
    assert reg.output(900000.0) == pytest.approx(10.0)
    assert reg.output(600000.0) == pytest.approx(6.6666667)
    # Clamped at both ends, whatever the input.
    assert reg.output(-1e9) == 0.0 and reg.output(1e9) == 10.0
    for p in (0.0, 12345.0, 600000.0, 899999.0):
        assert reg.pressure(reg.output(p)) == pytest.approx(p)


def test_regulator_map_with_an_offset_range():
    # 1-5 V for 5 kPa-500 kPa: the point-slope form, checked at three points by hand.
    reg = RegulatorCalibration(5000.0, 500000.0, 1.0, 5.0)
    assert reg.output(5000.0) == pytest.approx(1.0)
    assert reg.output(500000.0) == pytest.approx(5.0)
    assert reg.output(252500.0) == pytest.approx(3.0)
    assert reg.output(0.0) == pytest.approx(1.0)


def test_pot_round_trip_and_sign():
    pot = PotCalibration(offset_v=2.2, gain_rad_per_v=0.9, sign=-1)
    assert pot.angle(2.2) == 0.0
    assert pot.angle(3.2) == pytest.approx(-0.9)
    for q in (-0.3, 0.0, 0.7, 1.5):
        assert pot.angle(pot.volts(q)) == pytest.approx(q)


@pytest.mark.parametrize(
    ('hip', 'knee'),
    [
        (PotCalibration(2.41, 1.013, 1), PotCalibration(2.77, 0.987, -1)),
        (PotCalibration(1.20, 0.500, -1), PotCalibration(3.90, 2.100, 1)),
    ],
)
def test_two_poses_recover_known_potentiometers(hip, knee):
    pose_a = (0.0, 0.0)
    pose_b = (math.radians(30.0), math.radians(60.0))
    volts_a = (hip.volts(pose_a[0]), knee.volts(pose_a[1]))
    volts_b = (hip.volts(pose_b[0]), knee.volts(pose_b[1]))
    got = pots_from_two_poses(pose_a, volts_a, pose_b, volts_b)
    for true, est in zip((hip, knee), got, strict=True):
        assert est.sign == true.sign
        assert est.gain_rad_per_v == pytest.approx(true.gain_rad_per_v, rel=1e-9)
        assert est.offset_v == pytest.approx(true.offset_v, abs=1e-9)


def test_two_poses_from_non_zero_poses():
    hip = PotCalibration(2.0, 1.1, 1)
    knee = PotCalibration(2.6, 0.8, -1)
    pose_a = (math.radians(-10.0), math.radians(10.0))
    pose_b = (math.radians(25.0), math.radians(80.0))
    got = pots_from_two_poses(
        pose_a,
        (hip.volts(pose_a[0]), knee.volts(pose_a[1])),
        pose_b,
        (hip.volts(pose_b[0]), knee.volts(pose_b[1])),
    )
    assert got[0].offset_v == pytest.approx(2.0) and got[1].offset_v == pytest.approx(2.6)


def test_two_poses_refuse_too_close_poses_or_a_dead_channel():
    with pytest.raises(ValueError, match='hip: poses A and B differ by 5.0 deg'):
        pots_from_two_poses(
            (0.0, 0.0), (2.5, 2.5), (math.radians(5), math.radians(60)), (2.6, 3.5)
        )
    with pytest.raises(ValueError, match='knee: the reading changed by only'):
        pots_from_two_poses(
            (0.0, 0.0), (2.5, 2.5), (math.radians(30), math.radians(60)), (3.0, 2.51)
        )


def _mutate(data, path, value):
    data = copy.deepcopy(data)
    node = data
    *parents, last = path.split('.')
    for key in parents:
        node = node[key]
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return data


@pytest.mark.parametrize(
    ('path', 'value', 'message'),
    [
        ('potentiometers.hip.sign', 0, 'potentiometers.hip.sign'),
        ('potentiometers.hip.sign', True, 'potentiometers.hip.sign'),
        ('potentiometers.knee.gain_rad_per_v', -1.0, 'potentiometers.knee.gain_rad_per_v'),
        ('potentiometers.knee.offset_v', 'x', 'potentiometers.knee.offset_v'),
        ('potentiometers.knee', KeyError, 'potentiometers.knee'),
        ('adc.rail_high_v', 0.01, 'adc.rail_high_v'),
        ('regulators.hamstring', KeyError, 'regulators.hamstring'),
        ('regulators.hip_flexor.pressure_max_pa', 0.0, 'regulators.hip_flexor.pressure_max_pa'),
        ('regulators.knee_flexor.output_max_v', -1.0, 'regulators.knee_flexor.output_max_v'),
        (
            'regulators.knee_flexor.output_min_v',
            float('nan'),
            'regulators.knee_flexor.output_min_v',
        ),
        ('regulators.quadriceps', {'pressure_min_pa': 0.0}, 'quadriceps'),
        ('regulator', {}, 'regulator'),
        ('nominal', 'yes', 'nominal'),
    ],
)
def test_bad_calibration_names_the_key(data, path, value, message):
    with pytest.raises(ConfigError, match=message.replace('.', r'\.')):
        Calibration.from_mapping(_mutate(data, path, value))


def test_check_against_refuses_limits_the_calibration_cannot_honour(data):
    cal = Calibration.from_mapping(data, source='cal.yaml')
    with pytest.raises(ConfigError, match='max_pressure_pa'):
        cal.check_against(max_pressure_pa=950000.0, safe_pressure_pa=0.0, soft_limits_rad=LIMITS)
    with pytest.raises(ConfigError, match='can output'):
        cal.check_against(
            max_pressure_pa=6e5, safe_pressure_pa=0.0, soft_limits_rad=LIMITS, max_output_v=5.0
        )
    # A soft limit of 170 deg reads beyond the 4.95 V rail: it could never trip.
    with pytest.raises(ConfigError, match='hip soft limit 160.0 deg'):
        cal.check_against(
            max_pressure_pa=6e5,
            safe_pressure_pa=0.0,
            soft_limits_rad=(-0.35, math.radians(160.0), -0.09, 1.75),
        )
    raised = _mutate(data, 'regulators.hip_flexor.pressure_min_pa', 10000.0)
    with pytest.raises(ConfigError, match='cannot vent'):
        Calibration.from_mapping(raised).check_against(
            max_pressure_pa=6e5, safe_pressure_pa=0.0, soft_limits_rad=LIMITS
        )


def test_dump_and_load_round_trip(tmp_path, data):
    cal = Calibration.from_mapping(_mutate(data, 'potentiometers.knee.sign', -1))
    path = tmp_path / 'cal.yaml'
    cal.dump(path, recorded={'by': 'test'})
    back = Calibration.load(path)
    assert back.pots == cal.pots and back.regulators == cal.regulators
    assert back.nominal == cal.nominal
    assert yaml.safe_load(path.read_text())['recorded'] == {'by': 'test'}
    assert len(back.regulators) == len(MUSCLES)
