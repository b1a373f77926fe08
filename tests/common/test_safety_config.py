"""The one safety configuration: loading, validation, and the hazard it is chosen from."""

import math
import os

import numpy as np
import pytest
import yaml
from conftest import CONFIG_DIR, write_safety_config

from airgait_common.errors import ConfigError
from airgait_common.safety_config import SafetyConfig, load_safety_config
from airgait_control.model.params import load_model
from airgait_control.model.safety_limits import max_slew_for_hazard, worst_case_torque_per_pa

SHIPPED = os.path.join(CONFIG_DIR, 'safety.yaml')


def test_shipped_file_loads_with_its_values():
    with open(SHIPPED, encoding='utf-8') as fh:
        raw = yaml.safe_load(fh)
    cfg = load_safety_config(SHIPPED)
    assert cfg.max_pressure_pa == raw['pressure']['max_pa']
    assert cfg.max_slew_pa_per_s == raw['pressure']['max_slew_pa_per_s']
    assert cfg.watchdog_timeout_s == raw['watchdog_timeout_s']
    assert cfg.max_command_age_s == raw['max_command_age_s']
    assert cfg.soft_limits_rad == tuple(
        raw['soft_limits_rad'][k] for k in ('hip_min', 'hip_max', 'knee_min', 'knee_max')
    )


def test_the_default_path_is_the_shipped_file():
    assert load_safety_config('') == load_safety_config(SHIPPED).replace(
        source=load_safety_config('').source
    )


def test_guard_gets_every_rule(tmp_path):
    cfg = load_safety_config(
        write_safety_config(
            tmp_path,
            max_slew_pa_per_s=1.0e6,
            watchdog_timeout_s=0.1,
            safe_pressure_pa=5e3,
            max_command_age_s=0.25,
        )
    )
    g = cfg.guard(update_rate_hz=500.0)
    assert g.slew == 1.0e6 and g.timeout_s == 0.1 and g.safe_pa == 5e3
    assert g.max_age_s == 0.25
    assert g.max_step_dt_s == pytest.approx(2.0 / 500.0)
    assert g.max_pa == (cfg.max_pressure_pa,) * 6


@pytest.mark.parametrize(
    ('change', 'words'),
    [
        ({'watchdog_timeout_s': 0.0}, 'watchdog_timeout_s'),
        ({'max_pressure_pa': 5.0e9}, 'max_pa'),
        ({'safe_pressure_pa': 9.0e4, 'max_pressure_pa': 5.0e4}, 'safe_pa'),
        ({'max_slew_pa_per_s': -1.0}, 'max_slew_pa_per_s'),
        ({'hip_min_rad': 1.2}, 'soft limits'),
        ({'watchdog_timeout_s': float('nan')}, 'watchdog_timeout_s'),
        ({'max_command_age_s': 0.0}, 'max_command_age_s'),
        ({'max_command_age_s': 5.0}, 'max_command_age_s'),
    ],
)
def test_bad_values_are_refused_naming_the_key(tmp_path, change, words):
    with pytest.raises(ConfigError, match=words):
        load_safety_config(write_safety_config(tmp_path, **change))


def test_unknown_and_missing_keys_are_refused(tmp_path):
    with open(SHIPPED, encoding='utf-8') as fh:
        doc = yaml.safe_load(fh)
    bad = dict(doc, slew=1.0)
    with pytest.raises(ConfigError, match='unknown keys'):
        SafetyConfig.from_mapping(bad)
    bad = {k: v for k, v in doc.items() if k != 'watchdog_timeout_s'}
    with pytest.raises(ConfigError, match='watchdog_timeout_s: missing'):
        SafetyConfig.from_mapping(bad)
    path = tmp_path / 'broken.yaml'
    path.write_text('pressure: [1, 2\n', encoding='utf-8')
    with pytest.raises(ConfigError, match='malformed YAML'):
        load_safety_config(str(path))


def _independent_worst_sensitivity(model, n=41):
    """max |dF/dp| * |dL/dq| by central differences of the fit and of the lengths."""
    geo, fit = model.geometry, model.fit
    hip = np.linspace(*geo.joint_range.hip, n)
    knee = np.linspace(*geo.joint_range.knee, n)
    h = 1e-6
    best = 0.0
    for qh in hip:
        for qk in knee:
            k = geo.contractions(qh, qk)
            arm_h = (np.asarray(geo.lengths(qh - h, qk)) - geo.lengths(qh + h, qk)) / (2 * h)
            arm_k = (np.asarray(geo.lengths(qh, qk - h)) - geo.lengths(qh, qk + h)) / (2 * h)
            for p in np.linspace(0.0, 6.0e5, 13):
                for i in range(6):
                    dfdp = (fit.force(p + 1.0, k[i]) - fit.force(p - 1.0, k[i])) / 2.0
                    best = max(best, abs(dfdp) * max(abs(arm_h[i]), abs(arm_k[i])))
    return best


def test_slew_limit_meets_the_single_channel_hazard():
    """One set-point at the slew limit adds <= max_fault_torque_nm within reaction_time_s."""
    model = load_model(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))
    cfg = load_safety_config(SHIPPED)
    sens, where = worst_case_torque_per_pa(model.geometry, model.fit)
    reference = _independent_worst_sensitivity(model)
    # The dense grid finds at least what the coarse independent one finds, and not much more.
    assert reference <= sens * (1 + 1e-3)
    assert sens <= reference * 1.05
    torque = sens * cfg.max_slew_pa_per_s * cfg.reaction_time_s
    assert torque <= cfg.max_fault_torque_nm, where
    # ...and the limit is not far below what the hazard allows (no arbitrary margin).
    allowed = max_slew_for_hazard(
        model.geometry, model.fit, cfg.max_fault_torque_nm, cfg.reaction_time_s
    )
    assert 0.95 * allowed <= cfg.max_slew_pa_per_s <= allowed
    assert math.isclose(allowed, cfg.max_fault_torque_nm / (sens * cfg.reaction_time_s))


def test_a_stamp_is_put_on_the_steady_clock_through_its_age():
    from types import SimpleNamespace as Time  # a header stamp's two fields

    from airgait_common.node_helpers import sample_time

    # Stamped 30 ms before the ROS clock's now: 30 ms before the steady clock's now,
    # whatever the two clocks' origins; the stamp as sent is kept for the order rule.
    stamp = Time(sec=1_700_000_000, nanosec=470_000_000)
    ros_now_ns = 1_700_000_000_500_000_000
    sample = sample_time(stamp, ros_now_ns, 12.0)
    assert sample.steady_s == pytest.approx(12.0 - 0.030, abs=1e-9)
    assert sample.stamp_s == 1_700_000_000.47
    # A step of the system clock moves the stamp and ROS now together: the same time.
    step_ns = -3_600 * 10**9
    stepped = Time(sec=stamp.sec - 3_600, nanosec=stamp.nanosec)
    sample = sample_time(stepped, ros_now_ns + step_ns, 12.0)
    assert sample.steady_s == pytest.approx(11.970, abs=1e-9)
