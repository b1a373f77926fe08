"""ROS-free figures of `airgait bench`: the control step's cost and the offline harness's speed.

Both run in the bench's own process on the shipped configuration: the control law of
``couple_controller.yaml`` on the model of ``airgait_model.yaml``, and the simulated leg
of ``sim_plant_model.yaml``.
"""

import os
import time

import numpy as np

from airgait_bringup.bench_timing import per_call_us, stats
from airgait_common.config_files import read_yaml
from airgait_common.param_spec import node_parameters
from airgait_control.model.inputs import Measured, Reference
from airgait_control.model.params import load_model


def shipped_controller(config, modes=()):
    """The shipped controller of ``config`` (model, parameters, safety rules, plans)."""
    from airgait_common.safety_config import load_safety_config
    from airgait_control.model.factory import build_controller

    return build_controller(
        node_parameters(config, 'couple_controller'),
        model=load_model(os.path.join(config, 'airgait_model.yaml')),
        safety=load_safety_config(os.path.join(config, 'safety.yaml')),
        modes=modes,
    )


def shipped_law(config):
    """The shipped couple law, its model and the parameters it was built from."""
    ctl = shipped_controller(config)
    return ctl.couple, ctl.model, ctl.params


def shipped_plant(config, model, seed=1):
    """The simulated leg of config/sim_plant_model.yaml, reset to standing."""
    from airgait_sim.plant.leg import LegPlant

    plant = LegPlant.from_config(
        model.raw, read_yaml(os.path.join(config, 'sim_plant_model.yaml')), seed=seed
    )
    plant.reset(q0=(0.0, 0.0))
    return plant


def gait_states(n=200, seed=0):
    """``n`` controller inputs over one 2 s gait cycle: reference plus a noisy measurement."""
    from airgait_control.model.gait import GaitGenerator

    gen = GaitGenerator(period_s=2.0, ramp_time_s=0.5)
    for _ in range(100):
        gen.step(0.005)
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(n):
        r = gen.step(2.0 / n)
        e = rng.normal(0.0, [0.02, 0.02, 0.1, 0.1])
        states.append(
            (
                Reference(r.hip, r.knee, r.hip_vel, r.knee_vel, r.hip_acc, r.knee_acc),
                Measured(r.hip + e[0], r.knee + e[1], r.hip_vel + e[2], r.knee_vel + e[3]),
            )
        )
    return states


def numpy_step(law, reference, measured):
    """The same step written with numpy arrays (``step_batch`` on one state)."""
    return law.step_batch(np.array([reference]), np.array([measured]))


def model_costs(config, plan):
    """Per-call costs of the control step, command(), the numpy baseline and the plant."""
    law, model, params = shipped_law(config)
    states = gait_states()
    # The baseline must compute the same thing, else the ratio means nothing.
    diff = max(
        float(
            np.max(np.abs(np.array(law.step(*s).pressures) - numpy_step(law, *s)['pressures'][0]))
        )
        for s in states
    )
    step_us = per_call_us(law.step, states, plan.step_calls)
    dt = 1.0 / params['rate_hz']
    law.reset()
    command_us = per_call_us(law.command, [(dt,) + s for s in states], plan.step_calls)
    numpy_us = per_call_us(lambda *s: numpy_step(law, *s), states, max(plan.step_calls // 10, 100))
    ref = np.array([s[0] for s in states])
    meas = np.array([s[1] for s in states])
    reps = -(-plan.batch_n // len(states))
    ref_n = np.tile(ref, (reps, 1))[: plan.batch_n]
    meas_n = np.tile(meas, (reps, 1))[: plan.batch_n]
    law.step_batch(ref_n[:100], meas_n[:100])
    batch = []
    for _ in range(plan.batch_repeats):
        t0 = time.perf_counter()
        law.step_batch(ref_n, meas_n)
        batch.append(plan.batch_n / (time.perf_counter() - t0))
    plan_us = _plan_command_us(config, dt, plan.step_calls)
    plant = shipped_plant(config, model)
    plant.set_pressure_command([150000.0] * 6)
    plant_us = per_call_us(plant.step, [()], plan.plant_calls)
    return {
        'plan_command_us': stats(plan_us),
        'step_us': stats(step_us),
        'command_us': stats(command_us),
        'numpy_step_us': stats(numpy_us),
        'numpy_over_step': float(np.median(numpy_us) / np.median(step_us)),
        'numpy_max_pressure_diff_pa': diff,
        'batch_steps_per_s': stats(batch),
        'batch_n': int(plan.batch_n),
        'plant_step_us': stats(plant_us),
        'plant_method': str(getattr(plant, 'method', '')),
    }


def _plan_command_us(config, dt, calls):
    """Per-call cost of mode plan's command() while a shipped plan plays (empty: no plan)."""
    planned = shipped_controller(config, modes=('plan',)).planned
    if not planned.trackers:
        return []
    p = planned.trackers[0].plan
    args = [
        (k, dt, Reference(*p.reference_rad[k]), Measured(*p.reference_rad[k]))
        for k in range(p.n_steps)
    ]

    def one(k, *a):
        planned.set_phase(p.phase0 + k / p.n_steps, p.period_s)
        return planned.command(*a)

    one(*args[0])
    if planned.active_period_s is None:
        raise RuntimeError('bench: the shipped plan did not engage on its own reference')
    return per_call_us(one, args, calls)


def offline_speed(config, plan):
    """Simulated seconds per wall second of the lockstep harness (1 kHz / 200 Hz)."""
    from airgait_sim.harness import run_closed_loop

    law, model, params = shipped_law(config)
    gait = node_parameters(config, 'gait_reference')
    factors = []
    plant_dt = None
    for k in range(plan.offline_repeats):
        plant = shipped_plant(config, model, seed=k + 1)
        plant_dt = plant.dt
        t0 = time.perf_counter()
        run_closed_loop(
            law,
            plant,
            plan.offline_sim_s,
            period_s=float(gait['period_s']),
            ramp_time_s=float(gait.get('ramp_time_s', 2.0)),
            control_rate_hz=200.0,
            velocity_cutoff_hz=float(params.get('velocity_cutoff_hz', 20.0)),
        )
        factors.append(plan.offline_sim_s / (time.perf_counter() - t0))
    return {
        'realtime_factor': stats(factors),
        'sim_s': plan.offline_sim_s,
        'plant_rate_hz': 1.0 / plant_dt,
        'control_rate_hz': 200.0,
    }
