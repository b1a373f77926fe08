"""The one factory of the shipped controller: every mode from one set of parameters."""

import os

import pytest
from conftest import CONFIG_DIR, flat

from airgait_common.errors import ConfigError
from airgait_common.param_spec import node_parameters
from airgait_common.safety_config import load_safety_config
from airgait_control.model.cocontraction import CoContractionLaw
from airgait_control.model.couple_law import CoupleControlLaw
from airgait_control.model.factory import MODES, build_controller, settings_from
from airgait_control.model.mpc import PredictiveCoupleLaw
from airgait_control.model.params import load_model
from airgait_control.model.planned_law import PlannedCoupleLaw
from airgait_sim.harness import build

MODEL = load_model(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))
SAFETY = load_safety_config(os.path.join(CONFIG_DIR, 'safety.yaml'))
SHIPPED = node_parameters(CONFIG_DIR, 'couple_controller')


def _build(**changes):
    return build_controller({**SHIPPED, **changes}, model=MODEL, safety=SAFETY)


def test_every_mode_of_the_spec_has_its_law():
    ctl = _build()
    kinds = {
        'couple': CoupleControlLaw,
        'cocontraction': CoContractionLaw,
        'plan': PlannedCoupleLaw,
        'mpc': PredictiveCoupleLaw,
    }
    assert set(MODES) == set(kinds)
    for mode, kind in kinds.items():
        assert isinstance(ctl.law(mode), kind), mode
    # Modes plan and mpc run on the couple law itself (one lag compensator, one slew).
    assert ctl.planned.couple is ctl.couple and ctl.mpc.couple is ctl.couple
    # Where no plan fits, mode plan runs the predictive law: it is built with it.
    assert ctl.planned.fallback is ctl.mpc
    only_plan = build_controller(SHIPPED, model=MODEL, safety=SAFETY, modes=('plan',))
    assert only_plan.planned.fallback is only_plan.mpc is not None
    assert ctl.planned.plan_periods_s == (1.0, 2.0)


def test_the_settings_are_the_parameters_and_the_safety_rules():
    ctl = _build()
    s = ctl.couple.settings
    assert s.base_force_n == SHIPPED['base_force_n'] == 225.0
    assert s.regulator_tau_s == 0.1 and s.biarticular_share == 0.8
    assert (s.min_pressure_pa, s.max_pressure_pa, s.max_slew_pa_per_s) == (
        SAFETY.min_pressure_pa,
        SAFETY.max_pressure_pa,
        SAFETY.max_slew_pa_per_s,
    )
    assert ctl.cocontraction.settings.max_slew_pa_per_s == SAFETY.max_slew_pa_per_s
    assert ctl.mpc.mpc_settings.mpc_knots == 8


def test_a_mode_not_built_or_unknown_is_refused():
    ctl = build_controller(SHIPPED, model=MODEL, safety=SAFETY, modes=())
    assert ctl.law('couple') is ctl.couple
    with pytest.raises(ConfigError, match='mode plan: the controller was built without'):
        ctl.law('plan')
    with pytest.raises(ConfigError, match="mode: expected one of .*got 'fast'"):
        ctl.law('fast')
    with pytest.raises(ConfigError, match='modes: unknown'):
        build_controller(SHIPPED, model=MODEL, safety=SAFETY, modes=('fast',))


def test_bad_parameters_and_limits_are_refused_by_name():
    with pytest.raises(ConfigError, match='base_force_n: must be within'):
        _build(base_force_n=-1.0)
    with pytest.raises(ConfigError, match='controller_params: not a parameter'):
        _build(controller_params='x.yaml')
    with pytest.raises(ConfigError, match='limits: unknown'):
        build_controller(SHIPPED, model=MODEL, safety=SAFETY, limits={'max_force_n': 1.0})


def test_apply_swaps_every_laws_settings_between_steps():
    ctl = _build()
    ctl.apply({**SHIPPED, 'base_force_n': 150, 'cocontraction_force_n': 200.0, 'mpc_knots': 6})
    assert ctl.couple.settings.base_force_n == 150.0
    assert ctl.cocontraction.settings.cocontraction_force_n == 200.0
    assert ctl.mpc.mpc_settings.mpc_knots == 6
    with pytest.raises(ConfigError, match='biarticular_share'):
        settings_from({**SHIPPED, 'biarticular_share': 1.5}, ctl.limits)


def test_mode_plan_refuses_plans_for_another_rate_other_modes_leave_them_out():
    with pytest.raises(ConfigError, match='control step is 0.005 s'):
        _build(mode='plan', rate_hz=500.0)
    ctl = _build(rate_hz=500.0)
    assert ctl.planned.plan_periods_s == ()
    assert sorted(p for p, _ in ctl.rejected) == [1.0, 2.0]


def test_the_harness_runs_the_factorys_law_for_each_mode():
    ref, meas = flat(0.2, 0.6, 0.5, -0.5, 1.0, -1.0, 0.19, 0.61, 0.4, -0.4)
    # No wall-clock budget: a late solve must not make the two differ.
    ctl = _build(mpc_budget_s=0.0)
    for mode in ('couple', 'cocontraction', 'mpc'):
        law, _, params = build(
            CONFIG_DIR, seed=1, law_overrides={'mode': mode, 'mpc_budget_s': 0.0}
        )
        assert type(law) is type(ctl.law(mode)), mode
        assert params['max_slew_pa_per_s'] == SAFETY.max_slew_pa_per_s
        ours = ctl.law(mode)
        ours.reset()
        law.reset()
        if hasattr(law, 'set_phase'):
            law.set_phase(0.3, 2.0)
            ours.set_phase(0.3, 2.0)
        assert law.command(0.005, ref, meas).pressures == pytest.approx(
            ours.command(0.005, ref, meas).pressures, abs=1e-6
        ), mode


def test_an_offline_study_may_replace_the_slew_limit_only_through_limits():
    law, _, params = build(CONFIG_DIR, seed=1, law_overrides={'max_slew_pa_per_s': 0.0})
    assert law.settings.max_slew_pa_per_s == 0.0 == params['max_slew_pa_per_s']
