"""The best tracking any controller could reach on the simulated leg: a physics bound.

Where a tracking target is missed, is the physics or the controller to blame?  This
module answers by optimal control with perfect knowledge: it searches the six regulator
command schedules, periodic over one gait cycle, that make the simulated leg (the plant
itself, with its mismatch, regulator lags, dead time, pressure range, friction and
end-stops) follow the reference best.  No controller knows more than this search does,
so a schedule it finds shows what the hardware can do; if the search cannot reach a
target, no controller can (up to the optimizer's local minimum).

The problem is bounded nonlinear least squares (``scipy.optimize.least_squares``,
trust-region reflective):

* decision variables: command pressures at ``knot_s`` spacing over one cycle, six
  channels, linearly interpolated (periodically) onto the control steps and clipped by
  the bounds ``[p_min_pa, p_max_pa]`` of the regulators;
* plant: a copy of the closed-loop plant taken at the start of a cycle (after the ramp
  and two cycles of couple control, so the optimization starts on the gait), driven
  open loop by the schedule for ``cycles`` cycles;
* residuals: the true joint-angle errors (deg) at every control step, the first cycle
  weighted less (it absorbs the switch from the controller's commands);
* start: the couple controller's own commands of that cycle;
* Jacobian: forward differences, the columns spread over ``jobs`` processes.

The result is replayed from the same start for ``cycles + 2`` cycles and scored with the
metrics of :mod:`airgait_control.model.metrics` on the potentiometer readings of the
last two, exactly as ``airgait experiment`` scores a controller.  It is also replayed on
the leg with the model mismatch toggled: how far a schedule planned with perfect
knowledge carries to a body 10 % off is what any planned (open-loop) feed-forward can
expect, and what feedback or learning must make up.
"""

import concurrent.futures
import copy
import dataclasses
import math
import os

import numpy as np

from airgait_common.errors import ConfigError
from airgait_control.model.metrics import tracking_metrics

#: Pressure unit of the decision variables (Pa), so they are of order 1.
_SCALE_PA = 1.0e5
#: Forward-difference step in decision units (100 Pa).
_FD_STEP = 1.0e-3
#: Weight of the first simulated cycle's residuals.
_FIRST_CYCLE_WEIGHT = 0.3
# Residual per 10 kPa of a knot change beyond the slew limit: 10 deg-equivalents, so the
# optimum keeps to the limit within a few kPa.
_SLEW_WEIGHT = 10.0


@dataclasses.dataclass
class PeriodicScheduleProblem:
    """One cycle of reference and the plant state it starts from.

    Parameters
    ----------
    plant : airgait_sim.plant.leg.LegPlant
        The plant at the start of the cycle (copied, never advanced).
    reference : ndarray, shape (n, 2)
        Reference hip and knee angles (rad) at the ``n`` control steps of one cycle.
    control_dt_s : float
        Control step (s); a whole number of plant steps.
    knot_s : float
        Spacing of the schedule's knots (s); divides the period.
    cycles : int
        Cycles simulated per residual evaluation, >= 1.
    phase0 : float
        Gait phase (cycles) of the reference at the first step.
    smoothness : float
        Weight of the knot-to-knot changes of the schedule: ``sqrt(smoothness)`` times
        each change in units of 100 kPa is one more residual, so with 1.0 a 100 kPa step
        between knots costs as much as 1 deg of error at one control step.  0 (the
        bound) leaves the schedule free; a plan uses it to stay playable with a few ms
        of timing error.
    max_slew_pa_per_s : float
        The bridge's slew limit, Pa/s (0: none): a knot-to-knot change beyond
        ``max_slew_pa_per_s * knot_s`` is penalized (:data:`_SLEW_WEIGHT` per 10 kPa of
        excess), so the schedule is one the bridge passes unchanged.
    """

    plant: object
    reference: np.ndarray
    control_dt_s: float
    knot_s: float
    cycles: int = 3
    phase0: float = 0.0
    smoothness: float = 0.0
    max_slew_pa_per_s: float = 0.0

    def __post_init__(self):
        self.reference = np.asarray(self.reference, dtype=float)
        n = self.reference.shape[0]
        self.period_s = n * self.control_dt_s
        self.n_knots = int(round(self.period_s / self.knot_s))
        if self.n_knots < 2 or abs(self.n_knots * self.knot_s - self.period_s) > 1e-9:
            raise ConfigError(
                f'knot_s: {self.knot_s!r} s must divide the period '
                f'{self.period_s:g} s into at least 2 knots'
            )
        self.n_sub = int(round(self.control_dt_s / self.plant.dt))
        if self.n_sub < 1 or abs(self.n_sub * self.plant.dt - self.control_dt_s) > 1e-9:
            raise ConfigError(
                f'control_dt_s: {self.control_dt_s!r} s is not a whole number '
                f'of plant steps ({self.plant.dt} s)'
            )
        if self.cycles < 1:
            raise ConfigError(f'cycles: must be >= 1, got {self.cycles!r}')
        regs = self.plant.regulators
        self.p_min_pa, self.p_max_pa = regs.p_min_pa, regs.p_max_pa
        self._t_ctrl = np.arange(n) * self.control_dt_s
        self._t_knot = np.r_[np.arange(self.n_knots) * self.knot_s, self.period_s]
        w = np.full(n * self.cycles, 1.0)
        if self.cycles > 1:
            w[:n] = _FIRST_CYCLE_WEIGHT
        self._sqrt_w = np.sqrt(w)[:, None]

    @property
    def n_steps(self):
        """Control steps in one cycle."""
        return self.reference.shape[0]

    def expand(self, knots_pa):
        """Schedule at the control steps (n, 6), Pa, from knot pressures (n_knots, 6), Pa."""
        k = np.asarray(knots_pa, dtype=float).reshape(self.n_knots, 6)
        closed = np.vstack([k, k[:1]])
        return np.column_stack(
            [np.interp(self._t_ctrl, self._t_knot, closed[:, i]) for i in range(6)]
        )

    def knots_from_commands(self, commands_pa):
        """Knot pressures (n_knots, 6) sampled from commands at the control steps (n, 6)."""
        c = np.asarray(commands_pa, dtype=float)
        t = self._t_knot[:-1]
        k = np.column_stack(
            [np.interp(t, self._t_ctrl, c[:, i], period=self.period_s) for i in range(6)]
        )
        return np.clip(k, self.p_min_pa, self.p_max_pa)

    def simulate(self, knots_pa, cycles=None, measured=False):
        """Drive a copy of the plant open loop with the schedule.

        Returns
        -------
        ndarray, shape (cycles * n, 2)
            True (or with ``measured`` the potentiometer) joint angles, rad, at the start
            of every control step, the convention of the harness trace.
        """
        true, meas = self.replay(knots_pa, cycles, with_measured=measured)
        return meas if measured else true

    def replay(self, knots_pa, cycles=None, with_measured=True):
        """One open-loop run: true and (optionally, else None) potentiometer angles, rad."""
        cycles = self.cycles if cycles is None else int(cycles)
        plant = copy.deepcopy(self.plant)
        schedule = self.expand(knots_pa)
        n, n_sub = self.n_steps, self.n_sub
        true = np.empty((cycles * n, 2))
        meas = np.empty((cycles * n, 2)) if with_measured else None
        row = 0
        for _ in range(cycles):
            for k in range(n):
                plant.set_pressure_command(schedule[k])
                true[row] = plant.state.q
                if with_measured:
                    meas[row] = plant.measured_angles()
                row += 1
                plant.run(n_sub)
        return true, meas

    def residuals(self, x):
        """Weighted angle errors (deg) over ``cycles`` cycles for decision vector ``x``."""
        q = self.simulate(np.asarray(x) * _SCALE_PA)
        ref = np.tile(self.reference, (self.cycles, 1))
        err = (np.degrees(q - ref) * self._sqrt_w).ravel()
        k = np.asarray(x).reshape(self.n_knots, 6)
        change = (np.roll(k, -1, axis=0) - k).ravel()
        parts = [err]
        if self.smoothness > 0.0:
            parts.append(math.sqrt(self.smoothness) * change)
        if self.max_slew_pa_per_s > 0.0:
            allowed = self.max_slew_pa_per_s * self.knot_s / _SCALE_PA
            excess = np.maximum(np.abs(change) - allowed, 0.0)
            parts.append(_SLEW_WEIGHT * excess * (_SCALE_PA / 1.0e4))
        return np.concatenate(parts) if len(parts) > 1 else err

    def cost(self, knots_pa):
        """The search's cost ``0.5 |residuals|²`` of a knot schedule (Pa, (n_knots, 6))."""
        f = self.residuals(np.asarray(knots_pa, dtype=float).ravel() / _SCALE_PA)
        return 0.5 * float(f @ f)


@dataclasses.dataclass
class ScheduleBound:
    """What :func:`optimal_schedule` found (SI units; angles in the metrics in deg)."""

    period_s: float
    knot_s: float
    knots_pa: np.ndarray
    metrics: dict
    start_metrics: dict
    start_knots_pa: np.ndarray
    controller_metrics: dict
    other_plant_metrics: dict
    mismatch: bool
    true_rmse_deg: tuple
    at_bounds_share: float
    evaluations: int
    optimizer_message: str
    reference: np.ndarray
    replay_measured: np.ndarray
    control_dt_s: float
    problem: PeriodicScheduleProblem = None

    def to_dict(self):
        """JSON-ready summary (the schedule as a list of rows, Pa)."""
        return {
            'period_s': self.period_s,
            'knot_s': self.knot_s,
            'optimal_schedule': self.metrics,
            'controller_commands_open_loop': self.start_metrics,
            'couple_controller_closed_loop': self.controller_metrics,
            'same_schedule_with_mismatch_toggled': self.other_plant_metrics,
            'mismatch': self.mismatch,
            'true_rmse_deg_last_cycle': list(self.true_rmse_deg),
            'at_bounds_share': self.at_bounds_share,
            'evaluations': self.evaluations,
            'optimizer_message': self.optimizer_message,
            'knots_pa': self.knots_pa.tolist(),
        }


_WORKER_PROBLEM = None


def _init_worker(problem):
    global _WORKER_PROBLEM
    _WORKER_PROBLEM = problem


def _column_of(problem, x, j, h):
    xp = x.copy()
    xp[j] += h
    return problem.residuals(xp)


def _column(args):
    return _column_of(_WORKER_PROBLEM, *args)


def _fd_jacobian(problem, x, f0, pool):
    """Forward-difference Jacobian, stepping away from the nearer bound."""
    ub = problem.p_max_pa / _SCALE_PA
    steps = np.where(x + _FD_STEP > ub, -_FD_STEP, _FD_STEP)
    jobs = [(x, j, steps[j]) for j in range(x.size)]
    if pool is None:
        cols = [_column_of(problem, *job) for job in jobs]
    else:
        cols = list(pool.map(_column, jobs, chunksize=max(1, x.size // 16)))
    return (np.column_stack(cols) - f0[:, None]) / steps[None, :]


def score(problem, knots_pa, eval_cycles=2):
    """Tracking metrics of a schedule replayed for ``cycles + eval_cycles`` cycles.

    Scored on the potentiometer readings of the last ``eval_cycles`` cycles with
    :func:`airgait_control.model.metrics.tracking_metrics`.

    Returns
    -------
    (dict, ndarray, tuple)
        The metrics, the measured angles of the scored cycles (rad) and the true-angle
        RMSE (deg) of the last cycle per joint.
    """
    n = problem.n_steps
    total = problem.cycles + eval_cycles
    # One replay gives both: the sensor noise does not feed back into an open-loop run.
    true, meas = problem.replay(knots_pa, cycles=total)
    true, meas = true[-n:], meas[-eval_cycles * n :]
    ref = np.tile(problem.reference, (eval_cycles, 1))
    t = np.arange(eval_cycles * n) * problem.control_dt_s
    m = tracking_metrics(t, ref, meas, period_s=problem.period_s)
    err = np.degrees(true - problem.reference)
    true_rmse = tuple(float(v) for v in np.sqrt(np.mean(err**2, axis=0)))
    return m, meas, true_rmse


def controller_metrics(
    config_dir, period_s, *, seed=1, mismatch=True, law_overrides=None, sim_overrides=None
):
    """The shipped couple controller's metrics on the loop of ``airgait experiment``.

    The bridge's rules and the live timing, a ramp of one cycle, one settling cycle and
    four scored cycles: the figures the bound is set against.  ``sim_overrides``: plant
    settings of :func:`airgait_sim.harness.build` (e.g. ``hysteresis_fraction``).
    """
    from airgait_sim.harness import build, run_closed_loop

    law, plant, params = build(
        config_dir,
        seed=seed,
        law_overrides=law_overrides,
        mismatch=mismatch,
        sim_overrides=sim_overrides,
    )
    trace = run_closed_loop(
        law, plant, 6 * period_s, period_s=period_s, control_rate_hz=params['rate_hz']
    )
    return trace.metrics(settle_cycles=1)


def slew_feasible(knots_pa, max_change_pa, sweeps=50):
    """Periodic knots (n, 6), Pa, whose cyclic knot-to-knot changes stay within the limit.

    Forward and backward passes each move a knot toward its neighbour until no change
    exceeds ``max_change_pa``; the result stays within the knots' own range.
    """
    k = np.array(knots_pa, dtype=float)
    n = k.shape[0]
    for _ in range(sweeps):
        for i in list(range(n)) + list(range(n - 1, -1, -1)):
            j = (i - 1) % n
            k[i] = np.clip(k[i], k[j] - max_change_pa, k[j] + max_change_pa)
        if np.all(np.abs(np.roll(k, -1, axis=0) - k) <= max_change_pa * (1 + 1e-9)):
            break
    return k


def third_cycle(law, plant, params, period_s, **loop):
    """Walk ``law`` on ``plant`` for six cycles and take the third (the bound's cycle).

    A ramp of one cycle, then two; ``loop`` are :func:`airgait_sim.harness.run_closed_loop`
    keywords (the safety layer and timing).  Returns ``(trace, rows, snap)``: the run's
    trace, its rows over the third cycle, and ``snap`` with the plant (a copy) and the
    gait phase at that cycle's first step (``'plant'``, ``'phase0'``).
    """
    from airgait_sim.harness import run_closed_loop

    dt_c = 1.0 / float(params['rate_hz'])
    start_k = int(round(3 * period_s / dt_c))  # ramp (one cycle) + two cycles
    snap = {}

    def on_step(k, t, gait, law_):
        if k == start_k:
            snap['plant'] = copy.deepcopy(plant)
            # The step's reference is sampled after advancing the gait by one step.
            snap['phase0'] = (gait.phase + dt_c / period_s) % 1.0

    trace = run_closed_loop(
        law,
        plant,
        6 * period_s,
        period_s=period_s,
        control_rate_hz=params['rate_hz'],
        on_step=on_step,
        **loop,
    )
    return trace, trace.data[start_k : start_k + int(round(period_s / dt_c))], snap


def cycle_problem(
    config_dir,
    period_s,
    *,
    seed=1,
    mismatch=True,
    knot_s=0.02,
    cycles=3,
    law_overrides=None,
    smoothness=0.0,
    max_slew_pa_per_s=None,
    sim_overrides=None,
):
    """The couple controller's run and the schedule problem of one of its cycles.

    Walks the shipped couple controller on the harness for the run of ``airgait
    experiment`` (ramp, one settling cycle, four scored cycles) and copies the plant at
    the start of the third cycle.

    Returns
    -------
    (PeriodicScheduleProblem, ndarray, dict)
        The problem of that cycle, the controller's commands over it (n, 6), Pa, and the
        controller's metrics on that run.

    The controller's run is the start of the search only: it walks the lockstep loop
    without rules (at fast cycles the couple law under the bridge's rules can trip the
    soft limits, and a vented leg is no start).  The schedule itself is held to the
    slew limit (``max_slew_pa_per_s``, default: the config folder's ``safety.yaml``)
    and to the regulators' range.
    """
    from airgait_sim.harness import build

    if not (math.isfinite(period_s) and period_s > 0.0):
        raise ConfigError(f'period_s: must be > 0, got {period_s!r}')
    law, plant, params = build(
        config_dir,
        seed=seed,
        law_overrides=law_overrides,
        mismatch=mismatch,
        sim_overrides=sim_overrides,
    )
    dt_c = 1.0 / float(params['rate_hz'])
    trace, rows, snap = third_cycle(law, plant, params, period_s, safety=None, timing=None)
    if max_slew_pa_per_s is None:
        from airgait_common.safety_config import load_safety_config

        max_slew_pa_per_s = load_safety_config(
            os.path.join(config_dir, 'safety.yaml')
        ).max_slew_pa_per_s
    problem = PeriodicScheduleProblem(
        snap['plant'],
        rows[:, 1:3],
        dt_c,
        knot_s,
        cycles,
        snap['phase0'],
        smoothness,
        max_slew_pa_per_s,
    )
    return problem, rows[:, 9:15], trace.metrics(settle_cycles=1)


def optimal_schedule(
    config_dir,
    period_s,
    *,
    seed=1,
    mismatch=True,
    knot_s=0.02,
    cycles=3,
    max_evaluations=40,
    jobs=1,
    law_overrides=None,
    smoothness=0.0,
    max_slew_pa_per_s=None,
    start=None,
    log=None,
    sim_overrides=None,
):
    """Search the periodic open-loop pressure schedule that tracks the gait best.

    Parameters
    ----------
    config_dir : str
        Folder with the shipped YAML (``airgait_model.yaml``, ``sim_plant_model.yaml``,
        ``couple_controller.yaml``).
    period_s : float
        Gait cycle (s).
    seed : int
        Sensor-noise seed of the plant.
    mismatch : bool
        Keep the sim config's model mismatch (the plant the experiments use).
    knot_s : float
        Knot spacing of the schedule (s); divides ``period_s``.
    cycles : int
        Cycles simulated per evaluation (the first is weighted less).
    max_evaluations : int
        Budget of residual evaluations of the optimizer (each Jacobian is one more).
    jobs : int
        Processes for the Jacobian columns.
    law_overrides : dict, optional
        couple_controller parameters for the closed-loop run that provides the start.
    smoothness : float
        See :class:`PeriodicScheduleProblem` (0: the unconstrained bound).
    max_slew_pa_per_s : float, optional
        See :class:`PeriodicScheduleProblem`; default: the config folder's safety.yaml
        (the bound under the bridge's rules), 0 for none.
    start : tuple, optional
        ``(commands_pa (n, 6), phase0)``: a schedule to start from instead of the
        controller's commands (e.g. an earlier plan of this period), made slew-feasible.
    log : callable, optional
        ``log(str)`` for progress lines.
    sim_overrides : dict, optional
        Plant settings of :func:`airgait_sim.harness.build` (e.g. ``hysteresis_fraction``,
        which the schedule then meets too).

    Returns
    -------
    ScheduleBound
    """
    from scipy.optimize import least_squares

    if max_evaluations < 1 or jobs < 1:
        raise ConfigError('max_evaluations and jobs must be >= 1')
    log = log or (lambda text: None)
    problem, commands, _ = cycle_problem(
        config_dir,
        period_s,
        seed=seed,
        mismatch=mismatch,
        knot_s=knot_s,
        cycles=cycles,
        law_overrides=law_overrides,
        smoothness=smoothness,
        max_slew_pa_per_s=max_slew_pa_per_s,
        sim_overrides=sim_overrides,
    )
    origin = "the controller's commands"
    if start is not None:
        earlier, phase0 = start
        shift = int(round((problem.phase0 - phase0) * problem.n_steps)) % problem.n_steps
        commands = np.roll(np.asarray(earlier, dtype=float), -shift, axis=0)
        origin = 'the given schedule'
    knots = problem.knots_from_commands(commands)
    if problem.max_slew_pa_per_s > 0.0:
        knots = slew_feasible(knots, problem.max_slew_pa_per_s * problem.knot_s)
    x0 = knots.ravel() / _SCALE_PA
    start, _, _ = score(problem, x0 * _SCALE_PA)
    log(
        f'start ({origin}, open loop): hip '
        f'{start["hip"]["rmse_deg"]:.2f} deg, knee {start["knee"]["rmse_deg"]:.2f} deg; '
        f'{x0.size} variables'
    )

    pool = None
    if jobs > 1:
        pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=jobs, initializer=_init_worker, initargs=(problem,)
        )
    evaluations = [0]
    cache = {}

    def fun(x):
        evaluations[0] += 1
        f = problem.residuals(x)
        cache['x'], cache['f'] = x.copy(), f
        if evaluations[0] % 5 == 0:
            log(f'evaluation {evaluations[0]}: cost {0.5 * float(f @ f):.1f}')
        return f

    def jac(x):
        f0 = cache['f'] if 'x' in cache and np.array_equal(cache['x'], x) else problem.residuals(x)
        return _fd_jacobian(problem, x, f0, pool)

    try:
        res = least_squares(
            fun,
            x0,
            jac=jac,
            bounds=(problem.p_min_pa / _SCALE_PA, problem.p_max_pa / _SCALE_PA),
            method='trf',
            max_nfev=max_evaluations,
        )
    finally:
        if pool is not None:
            pool.shutdown()
    knots = res.x.reshape(problem.n_knots, 6) * _SCALE_PA
    metrics, meas, true_rmse = score(problem, knots)
    # What the perfect knowledge is worth: the same schedule on the leg with the mismatch
    # toggled (started the same way, from its own couple-controlled cycle).
    other, _, _ = cycle_problem(
        config_dir,
        period_s,
        seed=seed,
        mismatch=not mismatch,
        knot_s=knot_s,
        cycles=cycles,
        law_overrides=law_overrides,
        max_slew_pa_per_s=problem.max_slew_pa_per_s,
        sim_overrides=sim_overrides,
    )
    other_metrics, _, _ = score(other, knots)
    span = problem.p_max_pa - problem.p_min_pa
    at_bounds = float(
        np.mean(
            (knots <= problem.p_min_pa + 1e-3 * span) | (knots >= problem.p_max_pa - 1e-3 * span)
        )
    )
    controller = controller_metrics(
        config_dir,
        period_s,
        seed=seed,
        mismatch=mismatch,
        law_overrides=law_overrides,
        sim_overrides=sim_overrides,
    )
    return ScheduleBound(
        period_s=problem.period_s,
        knot_s=knot_s,
        knots_pa=knots,
        metrics=metrics,
        start_metrics=start,
        start_knots_pa=x0.reshape(problem.n_knots, 6) * _SCALE_PA,
        controller_metrics=controller,
        true_rmse_deg=true_rmse,
        at_bounds_share=at_bounds,
        other_plant_metrics=other_metrics,
        mismatch=mismatch,
        evaluations=int(res.nfev),
        optimizer_message=str(res.message),
        reference=problem.reference,
        replay_measured=meas,
        control_dt_s=problem.control_dt_s,
        problem=problem,
    )
