"""Predictive couple control (couple_controller ``mode: mpc``).

The couple law (:mod:`.couple_law`) computes the pressures of the reference motion one
instant at a time; at fast gaits it asks for more than the regulators give (range, slew
limit, a 0.1 s lag behind a dead time) and the leg falls behind where nothing can catch
it up.  This module plans the commands over a horizon instead, with the regulators'
limits as constraints, and re-plans at every control step from the measured state.

Prediction model: the couple-control model itself
    * the leg: the Newton-Euler dynamics (:mod:`.dynamics`, eqs. 8-9) driven by the six
      muscles' torques ``Σ f(p_i, k_i(q)) r_i(q)``, with the contractions and moment arms
      of the orthosis geometry (:mod:`.geometry`, eqs. 2-7) and the PAM fit
      (:mod:`.muscle_fit`, eq. 1);
    * the regulators: a first-order lag ``τ`` behind a dead time of ``d`` control steps
      (the same model as ``mode: plan``, :class:`.plan.PlanTracker`), fed with the
      commands as the safety layer passes them (clamped and slew limited), so its state
      (the six pressures and the commands still in the dead time) is known without a
      pressure sensor.

Problem solved at each step (a convex QP)
    The leg model is linearized along the reference over the horizon (the reference
    previewed by :class:`.preview.ReferencePreview`; the pressures the couple law would
    hold there), and the states are condensed into the commands, so the decision
    variables are the six commands at a few knots (linear interpolation between them:
    ``knots`` of them over the horizon less the dead time, which no command can reach)::

        min  Σ_j |q_j - q_ref,j|²_Wq + |q̇_j - q̇_ref,j|²_Wv          (tracking)
             + ρ Σ_m |u_m - u_law,m|² + σ Σ_m |u_m - u_m-1|²          (effort, smoothness)
        s.t. p_min <= u <= p_max,   |u_m - u_m-1| <= max_slew dt,
             f(u, k_ref) >= min_force_n  (as a pressure floor per muscle and knot)

    ``u_law`` is the couple law's command along the previewed reference (the inverse of
    the regulator lag applied) at the base force ``mpc_base_force_n``: it fixes the
    co-contraction the four spare directions of six muscles on two joints would otherwise
    leave free, so the MPC holds that co-contraction where the reference is within reach
    and spends it where it is not.  (Lower than the couple law's 300 N: the muscles'
    hysteresis acts as friction in proportion to co-contraction, and here the MPC's
    feedback, not the muscles' stiffness, holds the leg on its reference.)

Offset-free: the joint acceleration the model misses (mass and force errors, hysteresis,
friction) is estimated from the one-step prediction error of the joint rates (gain
``mpc_disturbance_gain`` per step) and held over the horizon.

Why OSQP on a linearization along the reference (real-time iteration in spirit): the
problem is a small dense QP (6 × ``knots`` variables, box and difference constraints)
whose constraint matrix never changes, so each step only updates the cost and the bounds
and warm-starts from the previous plan shifted by one step; OSQP is a maintained,
allocation-free C solver with a time limit, returns a status for infeasible or unsolved
problems, and solves this one in a few tens of iterations.  When it stops at its
iteration limit, its iterate is used (real-time iteration: the next step continues from
it).  A nonlinear solver
(CasADi/IPOPT) would re-linearize within the step for little gain: the reference is a
good linearization point wherever the leg tracks, which is where it matters.

Safe by construction: the command sent is the first knot, clamped to the range and slew
limited again after the solver; an infeasible or unsolved problem, a step (wall clock)
past ``mpc_budget_s`` or a non-finite number falls back to the couple law's command for
that step (the safety layer's slew limit still applies to it)
(:attr:`MpcStepInfo.fallback` says why, :attr:`PredictiveCoupleLaw.fallbacks` counts).
After a step past the budget the law backs off: it does not solve for
:data:`OVERRUN_BACKOFF_S` (``overrun``), so a host too slow for the QP runs the couple law
at its own cost instead of solving every step too late.

:class:`PredictiveCoupleLaw` has the interface of
:class:`~.couple_law.CoupleControlLaw` (``command``, ``reset``, ``settings``).
"""

import dataclasses
import math
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from airgait_common.conventions import N_MUSCLES
from airgait_common.errors import ConfigError, InputError

from .couple_law import ControlOutput, CoupleControlLaw
from .inputs import Measured, Reference
from .preview import ReferencePreview
from .settings import SettingsMixin, check_spec_fields
from .settings import spec_default as _default

#: Pressure unit of the QP's decision variables (Pa): keeps the problem well scaled.
_P_SCALE = 1.0e5
#: Finite-difference steps of the linearization: angle (rad), rate (rad/s).
_EPS_Q = 1.0e-4
_EPS_QD = 1.0e-3
#: Longest gap (control steps) over which the regulator model is advanced by elapse().
_MAX_LATE_STEPS = 20
#: Fallback reasons, in the order of :attr:`PredictiveCoupleLaw.fallback_counts`.
#: ``overrun``: a step not solved at all, in the back-off after a timeout.
FALLBACK_REASONS = ('infeasible', 'unsolved', 'timeout', 'non-finite', 'error', 'overrun')
#: Back-off after a step past ``mpc_budget_s``, s: the law does not solve for this long
#: (the couple law commands), twice as long after each timeout that ends a back-off, back
#: to the first once a step is solved within the budget.  A host too slow for the QP at
#: the control rate otherwise spends every step on a solve it then throws away: on the
#: 2-core VM at 2.5x its usual slowness (mpc step 3.0 ms median, 5.5 ms p99), the live
#: graph at the 2 s cycle walked to 16 / 28 deg RMSE that way, and to 5 / 15 deg with every
#: step on the couple law's command but the QP still solved, where the couple law alone
#: walked to 1.2 / 0.8 deg.
OVERRUN_BACKOFF_S = (0.05, 2.0)
#: Rounding of the back-off's count-down by ``dt``, s.
_BACKOFF_EPS_S = 1.0e-9


@dataclasses.dataclass(frozen=True)
class MpcSettings(SettingsMixin):
    """Tunable settings of the predictive couple controller (SI units).

    Defaults and bounds are couple_controller's parameter specification.  The regulator
    model (``regulator_tau_s``, ``regulator_dead_time_s``), the pressure
    range and the slew limit are the couple law's (:class:`.couple_law.LawSettings`, the
    range and slew limit from safety.yaml).

    Attributes
    ----------
    mpc_horizon_s : float
        Prediction horizon, s; must exceed the dead time by at least a few steps.
    mpc_knots : int
        Command knots over the horizon (decision variables: six per knot).
    mpc_weight_angle_per_rad2 : float
        Tracking weight on each joint's angle error, 1/rad² (per step).
    mpc_weight_rate_per_rad2_s2 : float
        Tracking weight on each joint's rate error, s²/rad².
    mpc_weight_effort_per_pa2 : float
        Weight on the command's distance from the couple law's, 1/Pa².
    mpc_base_force_n : float
        Base force R of the co-contraction the MPC holds where the reference is within
        reach (its effort term's couple-law commands), N.  Lower than the couple law's:
        the muscles' hysteresis acts as friction in proportion to co-contraction, and the
        MPC's feedback, not the muscles' stiffness, holds the leg on its reference.
    mpc_weight_move_per_pa2 : float
        Weight on the change of a command from one step to the next, 1/Pa².
    mpc_min_force_n : float
        Force each muscle keeps at the reference contraction, N (0: only ``p >= p_min``).
    mpc_disturbance_gain : float
        Gain (0..1 per step) of the disturbance estimate: the joint acceleration the
        model misses, learnt from its one-step prediction error of the joint rates and
        held over the horizon (offset-free MPC; 0 = off).
    mpc_max_disturbance_rad_s2 : float
        Bound on each joint's disturbance estimate, rad/s².
    mpc_budget_s : float
        Longest solve accepted, s; past it the couple law commands that step
        (0: no limit, for deterministic offline runs).
    mpc_max_iterations : int
        OSQP iteration limit per step.
    """

    mpc_horizon_s: float = _default('mpc_horizon_s')
    mpc_knots: int = _default('mpc_knots')
    mpc_weight_angle_per_rad2: float = _default('mpc_weight_angle_per_rad2')
    mpc_weight_rate_per_rad2_s2: float = _default('mpc_weight_rate_per_rad2_s2')
    mpc_weight_effort_per_pa2: float = _default('mpc_weight_effort_per_pa2')
    mpc_base_force_n: float = _default('mpc_base_force_n')
    mpc_weight_move_per_pa2: float = _default('mpc_weight_move_per_pa2')
    mpc_min_force_n: float = _default('mpc_min_force_n')
    mpc_disturbance_gain: float = _default('mpc_disturbance_gain')
    mpc_max_disturbance_rad_s2: float = _default('mpc_max_disturbance_rad_s2')
    mpc_budget_s: float = _default('mpc_budget_s')
    mpc_max_iterations: int = _default('mpc_max_iterations')

    def __post_init__(self):
        """Validate every field; raise ConfigError naming the bad one."""
        # Types and ranges: couple_controller's parameter specification.
        check_spec_fields(self)


class MpcStepInfo(NamedTuple):
    """What the last :meth:`PredictiveCoupleLaw.command` did."""

    solved: bool
    fallback: str
    status: str
    iterations: int
    solve_time_s: float
    step_time_s: float
    predicted_error_rad: float


def knot_steps(n_input, n_knots):
    """Control steps of the command knots: dense near now, sparse at the horizon's end.

    Returns
    -------
    ndarray of int
        Increasing, first 0, last ``n_input - 1``, at most ``n_knots`` of them.
    """
    if n_input < 2:
        raise ConfigError(
            f'MPC horizon leaves {n_input} command steps past the dead '
            'time; lengthen mpc_horizon_s'
        )
    x = np.linspace(0.0, 1.0, min(n_knots, n_input)) ** 1.5 * (n_input - 1)
    steps = np.unique(np.round(x).astype(int))
    return steps


def interpolation_matrix(steps, n_input):
    """(n_input, len(steps)) matrix of the piecewise-linear command between knots."""
    t = np.zeros((n_input, len(steps)))
    for m in range(n_input):
        b = np.searchsorted(steps, m, side='right') - 1
        if b >= len(steps) - 1:
            t[m, -1] = 1.0
            continue
        w = (m - steps[b]) / (steps[b + 1] - steps[b])
        t[m, b] = 1.0 - w
        t[m, b + 1] = w
    return t


class PredictiveCoupleLaw:
    """Model-predictive couple control with the regulators' limits as constraints.

    Parameters
    ----------
    couple : CoupleControlLaw
        The couple law: its model (dynamics, geometry, fit), its settings (base force,
        range, regulator model) and the fallback when the QP is not solved in time.
    control_dt_s : float
        Control step, s.
    settings : MpcSettings, optional
    preview : ReferencePreview, optional
        How the reference is previewed over the horizon.
    clock : callable, optional
        Monotonic seconds for the solve budget (default ``time.perf_counter``).  The
        solver's own time limit runs on the host's clock, so with another clock (a
        simulated host) the budget is judged on that clock alone.
    """

    def __init__(self, couple, control_dt_s, settings=None, preview=None, clock=None):
        import osqp  # noqa: PLC0415 - only this mode needs the solver

        if not isinstance(couple, CoupleControlLaw):
            raise ConfigError('PredictiveCoupleLaw: couple must be a CoupleControlLaw')
        if not (math.isfinite(control_dt_s) and control_dt_s > 0.0):
            raise ConfigError(f'control_dt_s: must be > 0, got {control_dt_s!r}')
        self._osqp = osqp
        self.couple = couple
        self.dt = float(control_dt_s)
        self.preview = preview or ReferencePreview()
        self._clock = time.perf_counter
        self._solver_time_limit = True
        if clock is not None:
            self.use_clock(clock)
        # The nominal pressures along the reference: the couple law's model without its
        # own preview or feedback (the MPC predicts the delay itself).
        self._nominal = CoupleControlLaw(couple.dynamics, couple.geometry, couple.fit)
        self.fallbacks = 0
        self.fallback_counts = dict.fromkeys(FALLBACK_REASONS, 0)
        self.solves = 0
        self._backoff_left_s = 0.0
        self._backoff_s = OVERRUN_BACKOFF_S[0]
        self._backoff_ended = False
        self.last = MpcStepInfo(False, 'not run', '', 0, 0.0, 0.0, 0.0)
        self._regulator_key = None
        self.set_settings(settings or MpcSettings())
        self.reset_regulators(couple.settings.min_pressure_pa)

    # -- set-up -------------------------------------------------------------------------

    def use_clock(self, clock: Callable[[], float]) -> None:
        """Judge the solve budget on ``clock`` (monotonic s), e.g. a simulated host.

        OSQP's own time limit runs on the real clock, so it is off from here on: only
        ``clock`` decides whether a step was in time.  Takes effect at the next QP build.
        """
        if not callable(clock):
            raise ConfigError(f'clock: expected a callable, got {type(clock).__name__}')
        self._clock = clock
        self._solver_time_limit = False
        self._regulator_key = None

    @property
    def settings(self):
        """The couple law's settings (what the node's parameters change)."""
        return self.couple.settings

    def set_settings(self, settings):
        """Swap in new MPC settings (rebuilds the QP at the next step)."""
        if not isinstance(settings, MpcSettings):
            raise ConfigError(f'settings: expected MpcSettings, got {type(settings).__name__}')
        self.mpc_settings = settings
        self._regulator_key = None

    def _build(self):
        """(Re)build the constant parts of the QP for the current settings."""
        law = self.couple.settings
        s = self.mpc_settings
        tau = law.regulator_tau_s if law.regulator_tau_s > 0.0 else 1e-3
        dt = self.dt
        d = int(round(law.regulator_dead_time_s / dt))
        n = int(round(s.mpc_horizon_s / dt))
        n_in = n - d - 1
        steps = knot_steps(n_in, s.mpc_knots)
        nk = len(steps)
        alpha = -math.expm1(-dt / tau)
        self._n, self._d, self._nk, self._n_in = n, d, nk, n_in
        self._alpha = alpha
        self._steps = steps
        t = interpolation_matrix(steps, n_in)
        self._t = t
        # Pressure at the start of step j (j = 0..n-1) from the commands u_0..u_{n_in-1}:
        # p_{j} = (1-α)^j p_0 + Σ_{l<j} α (1-α)^{j-1-l} a_l, a_l = pending_l or u_{l-d}.
        decay = (1.0 - alpha) ** np.arange(n + 1)
        g = np.zeros((n, n_in))
        f_pend = np.zeros((n, d))
        for j in range(n):
            for l_ in range(j):
                w = alpha * decay[j - 1 - l_]
                if l_ < d:
                    f_pend[j, l_] = w
                elif l_ - d < n_in:
                    g[j, l_ - d] = w
        self._f_p0 = decay[:n]
        self._f_pend = f_pend
        self._h = g @ t  # (n, nk): knot weights of each p_j
        nz = nk * N_MUSCLES
        self._nz = nz
        # Constant cost: effort ρ |T z - u_law|², smoothness σ |u_m - u_{m-1}|².
        rho = s.mpc_weight_effort_per_pa2 * _P_SCALE**2
        sig = s.mpc_weight_move_per_pa2 * _P_SCALE**2
        diff = np.eye(n_in) - np.eye(n_in, k=-1)  # u_m - u_{m-1}, row 0: u_0 (- u_prev)
        dt_ = diff @ t
        p_const = rho * (t.T @ t) + sig * (dt_.T @ dt_)
        self._p_const = np.kron(p_const, np.eye(N_MUSCLES))
        self._rho, self._sig = rho, sig
        self._t6 = np.kron(t, np.eye(N_MUSCLES))  # (6 n_in, nz)
        self._dt0 = dt_[0]  # row of u_0 (for the u_prev term)
        # Constraints: rows 0..nz-1 the knots (range, slew from u_prev on knot 0), then
        # the differences of consecutive knots (slew).
        rows = [sp.identity(nz, format='csc')]
        if nk > 1:
            dk = sp.kron(sp.eye(nk - 1, nk, k=1) - sp.eye(nk - 1, nk), sp.identity(N_MUSCLES))
            rows.append(dk)
        a = sp.vstack(rows, format='csc')
        self._gap = np.diff(steps).astype(float)
        # Full upper triangle as the (constant) sparsity pattern of P.
        iu = np.triu_indices(nz)
        order = np.lexsort((iu[0], iu[1]))  # CSC: column-major
        self._pi, self._pj = iu[0][order], iu[1][order]
        p_pattern = sp.csc_matrix((np.ones(len(self._pi)), (self._pi, self._pj)), shape=(nz, nz))
        self._solver = self._osqp.OSQP()
        lo = np.full(a.shape[0], -1.0)
        hi = np.full(a.shape[0], 1.0)
        self._solver.setup(
            P=p_pattern + sp.identity(nz, format='csc') * nz,
            q=np.zeros(nz),
            A=a,
            l=lo,
            u=hi,
            verbose=False,
            warm_starting=True,
            polishing=False,
            max_iter=s.mpc_max_iterations,
            eps_abs=1e-4,
            eps_rel=1e-4,
            adaptive_rho=True,
            check_termination=5,
            time_limit=(
                s.mpc_budget_s if s.mpc_budget_s > 0.0 and self._solver_time_limit else 1.0e10
            ),
        )
        self._m = a.shape[0]

        self._z = None
        self._regulator_key = (
            law.regulator_tau_s,
            law.regulator_dead_time_s,
            law.min_pressure_pa,
            law.max_pressure_pa,
        )
        # The regulator model's state is kept across rebuilds only if its shape holds.
        if len(self._pending) != d:
            self.reset_regulators(self._sent)

    # -- regulator model ----------------------------------------------------------------

    def reset(self):
        """Forget the law's history (couple lag compensator, warm start), not the regulators'.

        The regulators keep their pressures when a law restarts; :meth:`reset_regulators`
        is for when they are known to have changed without us (vented after an idle).
        """
        self.couple.reset()
        self._z = None
        self._x_pred = None
        self._backoff_left_s = 0.0
        self._backoff_s = OVERRUN_BACKOFF_S[0]
        self._backoff_ended = False

    def reset_regulators(self, pressures_pa=0.0):
        """Assume the regulators hold ``pressures_pa`` (Pa, one or six), settled."""
        p = [
            float(v) for v in np.broadcast_to(np.asarray(pressures_pa, dtype=float), (N_MUSCLES,))
        ]
        if len(p) != N_MUSCLES or not all(map(math.isfinite, p)):
            raise InputError(f'reset_regulators: need 6 finite pressures, got {pressures_pa!r}')
        law = self.couple.settings
        d = int(round(law.regulator_dead_time_s / self.dt))
        self._p = np.array(p)
        self._pending = [np.array(p) for _ in range(d)]
        self._sent = np.array(p)
        self._z = None
        self._x_pred = None
        self.disturbance = np.zeros(2)

    def _limit(self, commands):
        """What the safety layer makes of ``commands``: clamped, slew limited from the last."""
        law = self.couple.settings
        step = self._slew_step()
        u = np.clip(commands, law.min_pressure_pa, law.max_pressure_pa)
        return np.clip(u, self._sent - step, self._sent + step)

    def observe(self, commands_pa):
        """Advance the regulator model by one step in which ``commands_pa`` was sent."""
        cmd = np.asarray(commands_pa, dtype=float)
        if cmd.shape != (N_MUSCLES,) or not np.isfinite(cmd).all():
            raise InputError(f'observe: need 6 finite commands, got {commands_pa!r}')
        passed = self._limit(cmd)
        self._sent = passed
        if self._pending:
            acting = self._pending.pop(0)
            self._pending.append(passed)
        else:
            acting = passed
        self._p = self._p + self._alpha_now() * (acting - self._p)

    def elapse(self, dt):
        """Advance the regulator model over a late step (the last command held for ``dt``).

        :meth:`observe` advances it by one control step per command; a step that comes
        ``dt`` after the last instead (a loaded machine, a stalled timer) holds the last
        command the rest of the time.  Returns the control steps added (at most
        :data:`_MAX_LATE_STEPS`).
        """
        extra = int(round(dt / self.dt)) - 1 if math.isfinite(dt) else 0
        extra = min(max(extra, 0), _MAX_LATE_STEPS)
        for _ in range(extra):
            self.observe(self._sent)
        if extra:
            # The one-step prediction was for a step on time: nothing to learn from it.
            self._x_pred = None
        return extra

    def _slew_step(self):
        """Largest command change per control step, Pa: the safety layer's slew limit.

        The couple law's ``max_slew_pa_per_s`` (from safety.yaml); without one, the whole
        range.
        """
        law = self.couple.settings
        full = law.max_pressure_pa - law.min_pressure_pa
        slew = law.max_slew_pa_per_s
        return min(slew * self.dt, full) if slew > 0.0 else full

    def _alpha_now(self):
        tau = self.couple.settings.regulator_tau_s
        return -math.expm1(-self.dt / tau) if tau > 0.0 else 1.0

    # -- one step -------------------------------------------------------------------------

    def set_phase(self, phase, period_s):
        """The gait phase (cycles) and period (s) of the reference of the next step."""
        self._phase, self._period = float(phase), float(period_s)

    _phase: float | None = None
    _period: float | None = None

    def command(self, dt: float, reference: Reference, measured: Measured) -> ControlOutput:
        """One control step: the MPC's command, or the couple law's if the QP fails.

        Parameters
        ----------
        dt : float
            Time since the previous call, s.
        reference, measured
            As :meth:`.CoupleControlLaw.step`.

        Returns
        -------
        ControlOutput
            The couple law's output (couples, forces, contractions of the reference) with
            the pressures sent; ``clamped`` flags muscles at their range, ``slew_limited``
            those at the slew limit.
        """
        t0 = self._clock()
        backing_off = self._backoff_left_s > _BACKOFF_EPS_S
        # In a back-off the couple law's command is what is sent: it runs as in mode couple,
        # its feedback scaled by its saturation gain.  At full gain, a host too slow for the
        # QP (every step in back-off) walked the harness after a 335 ms controller stall at
        # the 2 s cycle onto a 5-7 / 11-20 deg orbit from three of five phases, where the
        # couple law recovers within three cycles.
        out = self.couple.command(dt, reference, measured, schedule_gain=backing_off)
        self.elapse(dt)
        law = self.couple.settings
        key = (
            law.regulator_tau_s,
            law.regulator_dead_time_s,
            law.min_pressure_pa,
            law.max_pressure_pa,
        )
        fallback = ''
        status = ''
        iters = 0
        solve_s = 0.0
        pred_err = 0.0
        u_mpc: np.ndarray | None = None
        budget = self.mpc_settings.mpc_budget_s
        try:
            if backing_off:
                self._backoff_left_s -= dt
                raise _Fallback('overrun', f'not solved for {self._backoff_s:g} s after a timeout')
            if key != self._regulator_key:
                self._build()
            if self._phase is None or self._period is None:
                raise _Fallback('error', 'no gait phase')
            u_mpc, status, iters, solve_s, pred_err = self._solve(reference, measured)
        except _Fallback as exc:
            fallback, status = exc.reason, exc.detail
        except (InputError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            fallback, status = 'error', str(exc)
        step_s = self._clock() - t0
        if not fallback and budget > 0.0 and step_s > budget:
            fallback = 'timeout'
        if not backing_off:
            if fallback == 'timeout':  # only with a budget (else no time limit)
                # A timeout right after a back-off doubles the next one.
                if self._backoff_ended:
                    self._backoff_s = min(2.0 * self._backoff_s, OVERRUN_BACKOFF_S[1])
                self._backoff_left_s = self._backoff_s
            elif not fallback:
                self._backoff_s = OVERRUN_BACKOFF_S[0]
        self._backoff_ended = backing_off and self._backoff_left_s <= _BACKOFF_EPS_S
        if fallback:
            self._x_pred = None
            self.fallbacks += 1
            self.fallback_counts[fallback] += 1
            self._z = None
            cmd = np.asarray(out.pressures, dtype=float)
        else:
            cmd = u_mpc if u_mpc is not None else np.asarray(out.pressures, dtype=float)
        passed = self._limit(cmd)
        step = self._slew_step()
        clamped = tuple(bool(v <= law.min_pressure_pa or v >= law.max_pressure_pa) for v in passed)
        at_slew = tuple(
            bool(abs(v - s) >= step * (1.0 - 1e-9))
            for v, s in zip(passed, self._sent, strict=True)
        )
        pressures = tuple(float(v) for v in (cmd if fallback else passed))
        self.observe(pressures)
        self.couple.slew.record(pressures)
        self.solves += 0 if fallback else 1
        self.last = MpcStepInfo(not fallback, fallback, status, iters, solve_s, step_s, pred_err)
        if fallback:
            return out._replace(pressures=pressures)
        return out._replace(pressures=pressures, clamped=clamped, slew_limited=at_slew)

    def _solve(self, reference, measured):
        """Build and solve this step's QP; return the command (Pa, ndarray of 6)."""
        law = self.couple.settings
        s = self.mpc_settings
        n, d, nk, n_in, nz = self._n, self._d, self._nk, self._n_in, self._nz
        dt = self.dt
        q_ref0 = reference[0:2]
        qd_ref0 = reference[2:4]
        qdd_ref0 = reference[4:6]
        x0 = np.array(measured, dtype=float)
        if not np.isfinite(x0).all():
            raise InputError('non-finite measured state')
        times = np.arange(n + 1) * dt
        rq, rqd, rqdd = self.preview.preview(
            self._phase, self._period, q_ref0, qd_ref0, qdd_ref0, times
        )
        # Nominal pressures along the reference (the couple law's model, at the instant).
        self._sync_nominal(law)
        # One geometry evaluation for the nominal pressures and the linearization.
        geo = self._geometry_at(rq, n)
        tau_ref = self.couple.dynamics.inverse_dynamics_batch(rq, rqd, rqdd)
        nom = self._nominal.allocate_batch(
            tau_ref, geo[0][: n + 1], geo[1][: n + 1], geo[2][: n + 1]
        )
        p_nom = nom['pressures']  # (n+1, 6)
        kk_ref = geo[0][: n + 1]
        # The couple law's command along the reference: the inverse of the lag, d ahead.
        a = self._alpha
        u_law = np.empty((n_in, N_MUSCLES))
        j = np.arange(n_in) + d
        u_law[:] = p_nom[j] + (p_nom[j + 1] - p_nom[j]) / a
        u_law = np.clip(u_law, law.min_pressure_pa, law.max_pressure_pa)
        # Linearize the leg along (q_ref, qd_ref, p_nom) for steps 0..n-1.
        acc, jq, jqd, jp = self._linearize(rq[:n], rqd[:n], p_nom[:n], geo)
        # Pressures the regulators will hold without new commands (state + dead time).
        pend = np.array(self._pending).reshape(d, N_MUSCLES) if d else np.zeros((0, 6))
        p_free = self._f_p0[:, None] * self._p[None, :] + self._f_pend @ pend  # (n, 6)
        # Condense x_{j+1} = A_j x_j + B_j p_j + e_j into x_j = S_j z + s_j, z in _P_SCALE.
        # (Semi-implicit Euler: q̇' = q̇ + dt q̈, q' = q + dt q̇'.)
        dt2 = dt * dt
        eye2 = np.eye(2)
        a_all = np.empty((n, 4, 4))
        a_all[:, 0:2, 0:2] = eye2 + dt2 * jq
        a_all[:, 0:2, 2:4] = dt * eye2 + dt2 * jqd
        a_all[:, 2:4, 0:2] = dt * jq
        a_all[:, 2:4, 2:4] = eye2 + dt * jqd
        b_all = np.concatenate((dt2 * jp, dt * jp), axis=1)  # (n, 4, 6)
        self._learn_disturbance(x0)
        c = (
            self.disturbance
            + acc
            - np.einsum('kij,kj->ki', jq, rq[:n])
            - np.einsum('kij,kj->ki', jqd, rqd[:n])
            - np.einsum('kij,kj->ki', jp, p_nom[:n])
        )
        f_all = np.concatenate((dt2 * c, dt * c), axis=1) + np.einsum('kij,kj->ki', b_all, p_free)
        # The next state does not depend on this step's command (dead time): kept to
        # learn the disturbance from at the next step.
        self._x_pred = a_all[0] @ x0 + f_all[0]
        bhf = np.empty((n, 4, nz + 1))
        bhf[:, :, :nz] = (b_all[:, :, None, :] * (self._h * _P_SCALE)[:, None, :, None]).reshape(
            n, 4, nz
        )
        bhf[:, :, nz] = f_all
        s_all = np.empty((n, 4, nz + 1))
        cur = np.zeros((4, nz + 1))
        cur[:, nz] = x0
        for k in range(n):
            cur = a_all[k] @ cur
            cur += bhf[k]
            s_all[k] = cur
        r_all = s_all[:, :, nz].copy()
        big_s, small_s = cur[:, :nz], cur[:, nz]
        s_all = s_all[:, :, :nz]
        r_all[:, 0:2] -= rq[1:]
        r_all[:, 2:4] -= rqd[1:]
        s2 = s_all.reshape(4 * n, nz)
        wrep = np.tile(
            [
                s.mpc_weight_angle_per_rad2,
                s.mpc_weight_angle_per_rad2,
                s.mpc_weight_rate_per_rad2_s2,
                s.mpc_weight_rate_per_rad2_s2,
            ],
            n,
        )
        ws = s2 * wrep[:, None]
        hess = s2.T @ ws
        grad = ws.T @ r_all.reshape(-1)
        # Effort and smoothness (constant Hessian part, linear terms of this step).
        hess += self._p_const
        grad -= self._rho * (self._t6.T @ (u_law.reshape(-1) / _P_SCALE))
        grad -= (
            self._sig * np.kron(self._dt0, np.ones(N_MUSCLES)) * np.tile(self._sent / _P_SCALE, nk)
        )
        # Bounds: range (with the force floor), slew from the last command sent.
        lo_p, hi_p = law.min_pressure_pa, law.max_pressure_pa
        slew = self._slew_step()
        steps = self._steps
        lo = np.full((nk, N_MUSCLES), lo_p)
        hi = np.full((nk, N_MUSCLES), hi_p)
        if s.mpc_min_force_n > 0.0:
            kk = kk_ref[np.minimum(steps + d + 1, n)]
            floor, _ = self.couple.fit.pressure_batch(np.full(kk.shape, s.mpc_min_force_n), kk)
            # Never a floor the slew limit cannot reach: the problem stays feasible.
            reach = self._sent[None, :] + slew * (steps[:, None] + 1)
            lo = np.maximum(lo, np.minimum(np.minimum(floor, reach), hi_p))
        lo[0] = np.maximum(lo[0], self._sent - slew)
        hi[0] = np.minimum(hi[0], self._sent + slew)
        lo[0] = np.minimum(lo[0], hi[0])
        l_all = [lo.reshape(-1) / _P_SCALE]
        u_all = [hi.reshape(-1) / _P_SCALE]
        if nk > 1:
            gap = np.repeat(self._gap * slew / _P_SCALE, N_MUSCLES)
            l_all.append(-gap)
            u_all.append(gap)
        l_vec = np.concatenate(l_all)
        u_vec = np.concatenate(u_all)
        if not (np.isfinite(hess).all() and np.isfinite(grad).all()):
            raise _Fallback('non-finite', 'non-finite QP data')
        solver = self._solver
        solver.update(q=grad, l=l_vec, u=u_vec, Px=hess[self._pi, self._pj])
        if self._z is not None:
            solver.warm_start(x=self._z)
        res = solver.solve(raise_error=False)
        info = res.info
        status = info.status
        # Solved, solved inaccurate, or the iteration limit: the iterate is a plan as good
        # as the iterations allowed (real-time iteration), and the command is clamped and
        # slew limited after the solver whatever it holds.
        st = self._osqp.SolverStatus
        if info.status_val not in (
            st.OSQP_SOLVED,
            st.OSQP_SOLVED_INACCURATE,
            st.OSQP_MAX_ITER_REACHED,
        ):
            self._z = None
            reason = (
                'timeout'
                if info.status_val == st.OSQP_TIME_LIMIT_REACHED
                else 'infeasible'
                if 'infeasible' in status
                else 'unsolved'
            )
            raise _Fallback(reason, status)
        z = res.x
        if z is None or not np.isfinite(z).all():
            raise _Fallback('non-finite', 'solver returned non-finite values')
        # Warm start of the next step: the plan shifted by one control step.
        zk = z.reshape(nk, N_MUSCLES)
        u_plan = self._t @ zk
        shifted = np.vstack((u_plan[1:], u_plan[-1:]))
        self._z = shifted[steps].reshape(-1)
        pred = big_s @ z + small_s
        pred_err = float(np.max(np.abs(pred[0:2] - rq[n])))
        return zk[0] * _P_SCALE, status, int(info.iter), float(info.solve_time), pred_err

    def _learn_disturbance(self, x0):
        """Move the disturbance estimate by the last one-step prediction error of the rates."""
        s = self.mpc_settings
        if self._x_pred is None or s.mpc_disturbance_gain <= 0.0:
            return
        err = (x0[2:4] - self._x_pred[2:4]) / self.dt
        lim = s.mpc_max_disturbance_rad_s2
        self.disturbance = np.clip(self.disturbance + s.mpc_disturbance_gain * err, -lim, lim)

    def _sync_nominal(self, law):
        """The nominal law: the couple law's allocation without preview, lead or feedback."""
        want = law.replace(
            base_force_n=self.mpc_settings.mpc_base_force_n,
            regulator_tau_s=0.0,
            regulator_dead_time_s=0.0,
            kp_hip_nm_per_rad=0.0,
            kp_knee_nm_per_rad=0.0,
            kd_hip_nms_per_rad=0.0,
            kd_knee_nms_per_rad=0.0,
            contraction_source='reference',
        )
        if self._nominal.settings != want:
            self._nominal.set_settings(want)

    def _geometry_at(self, rq, n):
        """Contractions and arms at the n+1 reference poses, then the first n moved.

        The first n poses moved by the finite-difference step at the hip, then at the
        knee, for the linearization.
        """
        poses = np.concatenate((rq, rq[:n] + (_EPS_Q, 0.0), rq[:n] + (0.0, _EPS_Q)))
        _, kk, arm_h, arm_k = self.couple.geometry.evaluate_batch(poses[:, 0], poses[:, 1])
        return kk, arm_h, arm_k, poses

    def _linearize(self, q, qd, p, geo):
        """Accelerations and their Jacobians along n states (finite differences in q, q̇).

        Returns
        -------
        acc (n, 2), d acc/dq (n, 2, 2), d acc/dq̇ (n, 2, 2), d acc/dp (n, 2, 6)
        """
        n = q.shape[0]
        kk_all, arm_h_all, arm_k_all, poses = geo
        sel = np.r_[0:n, n + 1 : 3 * n + 1]  # nominal, hip moved, knee moved
        kk, arm_h, arm_k, qq = kk_all[sel], arm_h_all[sel], arm_k_all[sel], poses[sel]
        dyn = self.couple.dynamics
        fit = self.couple.fit
        pp = np.concatenate((p, p, p))
        force = fit.force_batch(pp, kk)
        tau = np.column_stack(((force * arm_h).sum(axis=1), (force * arm_k).sum(axis=1)))
        m = dyn.mass_matrix_batch(qq)
        # The rate enters through the bias only: its Jacobian by differences of it.  One
        # batch for the 3n poses and the two rate-moved copies of the nominal states.
        bias = dyn.bias_batch(
            np.concatenate((qq, q, q)),
            np.concatenate((qd, qd, qd, qd + (_EPS_QD, 0.0), qd + (0.0, _EPS_QD))),
        )
        r = tau - bias[: 3 * n]
        dh_h = (bias[3 * n : 4 * n] - bias[:n]) / _EPS_QD
        dh_k = (bias[4 * n :] - bias[:n]) / _EPS_QD
        det = m[:, 0] * m[:, 2] - m[:, 1] ** 2
        inv = np.stack((m[:, 2] / det, -m[:, 1] / det, m[:, 0] / det), axis=1)

        def solve(v, rows=slice(None)):
            i = inv[rows]
            return np.column_stack(
                (i[:, 0] * v[:, 0] + i[:, 1] * v[:, 1], i[:, 1] * v[:, 0] + i[:, 2] * v[:, 1])
            )

        acc = solve(r).reshape(3, n, 2)
        jq = np.stack(((acc[1] - acc[0]) / _EPS_Q, (acc[2] - acc[0]) / _EPS_Q), axis=2)
        nom = slice(0, n)
        jqd = -np.stack((solve(dh_h, nom), solve(dh_k, nom)), axis=2)
        slope = fit.dforce_dpressure_batch(p, kk[:n])
        th = slope * arm_h[:n]
        tk = slope * arm_k[:n]
        i = inv[:n]
        jp = np.empty((n, 2, N_MUSCLES))
        jp[:, 0, :] = i[:, 0, None] * th + i[:, 1, None] * tk
        jp[:, 1, :] = i[:, 1, None] * th + i[:, 2, None] * tk
        return acc[0], jq, jqd, jp


class _Fallback(Exception):
    """Raised when a step falls back to the couple law (``reason`` in FALLBACK_REASONS)."""

    def __init__(self, reason, detail):
        super().__init__(detail)
        self.reason = reason
        self.detail = detail
