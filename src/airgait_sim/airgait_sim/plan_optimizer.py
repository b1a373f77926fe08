"""`airgait plan`: make the planned feed-forward and LQR gains of ``mode: plan``.

See :mod:`airgait_control.model.planned_law` for what a plan is and how couple_controller plays
it.  The plan is made on the controller's model of the leg, never on the plant the
experiments walk: the simulated leg with the body of ``airgait_model.yaml`` (mismatch off),
the muscles and regulators of ``sim_plant_model.yaml``, no sensor noise.  On hardware,
that file holds the lab's own measured values.

1. :func:`airgait_sim.tracking_bound.optimal_schedule` on that model: the six periodic command
   schedules that track the reference best, with a small penalty on their knot-to-knot
   changes (:data:`SMOOTHNESS`), started from the commands of the couple law without
   feedback (steadier on the exact body than the tuned law).
2. The model's periodic orbit under that schedule: the state :data:`STATE_LAYOUT` at the
   start of every control step.
3. Central-difference linearization of one control step of the model along the orbit:
   ``dx_{k+1} = A_k dx_k + B_k du_k``.
4. The periodic Riccati recursion, swept backwards over the cycle until the gains repeat:
   ``K_k = (R + B_k' P_{k+1} B_k)^-1 B_k' P_{k+1} A_k``,
   ``P_k = Q + A_k' P_{k+1} (A_k - B_k K_k)``.
"""

import copy
import math
import os

import numpy as np

from airgait_common.errors import ConfigError
from airgait_control.model.params import load_model
from airgait_control.model.planned_law import STATE_LAYOUT, FeedforwardPlan, model_fingerprint

#: Schedule knots per cycle (the decision variables are 6 x this).
KNOTS_PER_CYCLE = 50
#: Weight of the schedule's knot-to-knot changes (tracking_bound.PeriodicScheduleProblem).  1.0
#: makes the 1 s plan less sensitive to timing (2.5 ms of phase error: hip RMSE 1.5-1.8
#: deg instead of 1.9-2.2 deg) and tracks better too (0.81 / 1.52 deg against 0.93 / 1.53).
SMOOTHNESS = 1.0
#: Slew penalty of the schedule search (Pa/s; 0: none).  couple_controller holds every
#: command it plays (feed-forward plus LQR correction) to the bridge's slew limit, so a
#: plan never reaches the regulators faster than the bridge passes it.  Searching with the
#: penalty instead (``airgait bound``'s formulation) ends far from the unconstrained plan
#: at the 1 s cycle: 8.7 / 2.4 deg on the model after 12 evaluations started from the
#: shipped plan, against its 0.49 / 0.34 deg.
PLAN_SLEW_PA_PER_S = 0.0
#: couple_controller parameters for the start of the search: the law without feedback, and
#: without the live loop's latency, which the lockstep model does not have.
START_LAW = {
    'loop_latency_s': 0.0,
    'kp_hip_nm_per_rad': 0.0,
    'kp_knee_nm_per_rad': 0.0,
    'kd_hip_nms_per_rad': 0.0,
    'kd_knee_nms_per_rad': 0.0,
    'max_slew_pa_per_s': PLAN_SLEW_PA_PER_S,
}
#: LQR weights (SI): joint angles (per rad²), rates (per (rad/s)²), pressures (per Pa²),
#: commands (per Pa²).  1 deg of error costs as much as about 55 kPa of correction.  The
#: command weight is 10x what the harness alone would pick (1e-10: 0.81 / 1.52 deg at 1 s
#: against 0.77 / 1.63): the live graph adds a few ms of delay the model does not have, and
#: there the gentler gains hold the knee (median cycle 1.4-3.2 deg over six runs against
#: 1.5-6.2 deg).
ANGLE_WEIGHT = 1.0e4
RATE_WEIGHT = 1.0e2
PRESSURE_WEIGHT = 1.0e-12
COMMAND_WEIGHT = 1.0e-9
#: Central-difference steps: rad, rad/s, Pa.
_FD = (1.0e-4, 1.0e-3, 100.0)


def plan_file_name(period_s):
    """Conventional file name of the plan for ``period_s`` (s), e.g. ``plan_1s.npz``."""
    return f'plan_{period_s:g}s.npz'


def orbit(plant, schedule, steps_per_command, cycles=3):
    """States at the start of each control step of the last of ``cycles`` cycles.

    Parameters
    ----------
    plant : LegPlant
        Start state (copied).
    schedule : ndarray, shape (n, 6)
        Commands of one cycle, Pa.
    steps_per_command : int
        Plant steps per control step.
    cycles : int
        Cycles walked; the last is returned (the first ones settle onto the orbit).
    """
    p = copy.deepcopy(plant)
    n = schedule.shape[0]
    states = np.empty((n, p.state_vector(steps_per_command).size))
    for c in range(cycles):
        for k in range(n):
            if c == cycles - 1:
                states[k] = p.state_vector(steps_per_command)
            p.set_pressure_command(schedule[k])
            p.run(steps_per_command)
    return states


def linearize(plant, states, commands, steps_per_command):
    """``A_k``, ``B_k`` of one control step of ``plant`` at each (state, command) pair.

    Central differences; a command at a range limit is differenced one-sided inwards.

    Returns
    -------
    (ndarray (n, nx, nx), ndarray (n, nx, 6))
    """
    work = copy.deepcopy(plant)
    n, nx = states.shape
    lo, hi = work.regulators.p_min_pa, work.regulators.p_max_pa
    h_x = np.r_[[_FD[0]] * 2, [_FD[1]] * 2, [_FD[2]] * (nx - 4)]

    def step(x, u):
        work.set_state_vector(x, steps_per_command)
        work.set_pressure_command(u)
        work.run(steps_per_command)
        return work.state_vector(steps_per_command)

    a = np.empty((n, nx, nx))
    b = np.empty((n, nx, commands.shape[1]))
    for k in range(n):
        x0, u0 = states[k], commands[k]
        for i in range(nx):
            xp, xm = x0.copy(), x0.copy()
            xp[i] += h_x[i]
            xm[i] -= h_x[i]
            a[k][:, i] = (step(xp, u0) - step(xm, u0)) / (2.0 * h_x[i])
        for i in range(commands.shape[1]):
            up, um = u0.copy(), u0.copy()
            up[i] = min(u0[i] + _FD[2], hi)
            um[i] = max(u0[i] - _FD[2], lo)
            b[k][:, i] = (step(x0, up) - step(x0, um)) / (up[i] - um[i])
    return a, b


def periodic_lqr(a, b, q, r, max_sweeps=60, tol=1e-9):
    """Time-varying LQR gains of a periodic linear system by backward Riccati sweeps.

    Parameters
    ----------
    a : ndarray, shape (n, nx, nx)
        State matrices of the steps of one period.
    b : ndarray, shape (n, nx, nu)
        Input matrices.
    q : ndarray, shape (nx, nx)
        State weight (symmetric, positive semi-definite).
    r : ndarray, shape (nu, nu)
        Input weight (symmetric, positive definite).
    max_sweeps : int
        Cycles swept backwards at most.
    tol : float
        Stop when the largest relative change of the gains over a sweep is below this.

    Returns
    -------
    (ndarray (n, nu, nx), int)
        Gains ``K_k`` (``u = -K_k x``) and the sweeps used.

    Raises
    ------
    ConfigError
        If the recursion does not settle (the periodic system is not stabilizable).
    """
    n = a.shape[0]
    p = q.copy()
    gains = np.zeros((n, b.shape[2], a.shape[1]))
    for sweep in range(1, max_sweeps + 1):
        old = gains.copy()
        for k in range(n - 1, -1, -1):
            bk = b[k]
            pb = p @ bk
            gains[k] = np.linalg.solve(r + bk.T @ pb, pb.T @ a[k])
            p = q + a[k].T @ p @ (a[k] - bk @ gains[k])
            p = 0.5 * (p + p.T)
        if not np.isfinite(gains).all():
            break
        change = np.abs(gains - old).max() / max(np.abs(gains).max(), 1e-300)
        if change < tol:
            return gains, sweep
    if not np.isfinite(gains).all():
        raise ConfigError('periodic LQR: the Riccati recursion diverged')
    return gains, max_sweeps


def make_plan(config_dir, period_s, *, max_evaluations=40, jobs=1, seed=1, start=None, log=None):
    """Make the :class:`FeedforwardPlan` of one gait period from the shipped config.

    Parameters
    ----------
    config_dir : str
        Folder with ``airgait_model.yaml``, ``sim_plant_model.yaml`` and
        ``couple_controller.yaml``.
    period_s : float
        Gait period, s.
    max_evaluations : int
        Budget of the schedule search (see :func:`~airgait_sim.tracking_bound.optimal_schedule`).
    jobs : int
        Processes for its Jacobian.
    seed : int
        Seed of the start run (sensor noise only enters the start, not the plan).
    start : FeedforwardPlan, optional
        An earlier plan of this period whose schedule starts the search (fewer
        evaluations than starting from the couple law's commands).
    log : callable, optional
        ``log(str)`` for progress lines.

    Returns
    -------
    FeedforwardPlan
    """
    from airgait_sim.tracking_bound import optimal_schedule

    log = log or (lambda text: None)
    if not (math.isfinite(period_s) and period_s > 0.0):
        raise ConfigError(f'period_s: must be > 0, got {period_s!r}')
    model = load_model(os.path.join(config_dir, 'airgait_model.yaml'))
    knot_s = period_s / KNOTS_PER_CYCLE
    log(f'schedule search on the model (no mismatch), {6 * KNOTS_PER_CYCLE} variables')
    bound = optimal_schedule(
        config_dir,
        period_s,
        seed=seed,
        mismatch=False,
        knot_s=knot_s,
        max_evaluations=max_evaluations,
        jobs=jobs,
        law_overrides=START_LAW,
        smoothness=SMOOTHNESS,
        max_slew_pa_per_s=PLAN_SLEW_PA_PER_S,
        start=None if start is None else (start.commands_pa, start.phase0),
        log=log,
    )
    problem = bound.problem
    every = problem.n_sub
    commands = problem.expand(bound.knots_pa)
    states = orbit(problem.plant, commands, every)
    log('linearizing the model along the planned orbit')
    a, b = linearize(problem.plant, states, commands, every)
    nx = states.shape[1]
    q = np.diag(
        np.r_[[ANGLE_WEIGHT] * 2, [RATE_WEIGHT] * 2, [PRESSURE_WEIGHT] * 6, [0.0] * (nx - 10)]
    )
    r = COMMAND_WEIGHT * np.eye(6)
    gains, sweeps = periodic_lqr(a, b, q, r)
    log(f'periodic LQR settled after {sweeps} sweeps')
    regs = problem.plant.regulators
    info = {
        'made_by': 'airgait plan',
        'model': 'sim_plant_model.yaml with the body of '
        'airgait_model.yaml (mismatch off), no sensor noise',
        'model_tracking': {j: bound.metrics[j] for j in ('hip', 'knee')},
        'open_loop_on_mismatched_leg': {j: bound.other_plant_metrics[j] for j in ('hip', 'knee')},
        'evaluations': bound.evaluations,
        'knot_s': knot_s,
        'smoothness': SMOOTHNESS,
        'weights': {
            'angle': ANGLE_WEIGHT,
            'rate': RATE_WEIGHT,
            'pressure': PRESSURE_WEIGHT,
            'command': COMMAND_WEIGHT,
        },
        'lqr_sweeps': sweeps,
        'state_layout': list(STATE_LAYOUT),
    }
    # u = U + K (X - x): the Riccati K acts on the deviation x - X with u = -K dx.
    return FeedforwardPlan(
        period_s,
        problem.control_dt_s,
        commands,
        states,
        gains,
        problem.reference,
        regs.tau_s,
        regs.dead_time_s,
        model_fingerprint(model.raw),
        info,
        phase0=problem.phase0,
    )
