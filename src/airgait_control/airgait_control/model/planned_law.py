"""Planned feed-forward with time-varying LQR feedback (couple_controller ``mode: plan``).

At the 1 s gait cycle the couple control law of the paper (eqs. 8-21, with lag
compensation) saturates its regulators and misses 3° (``airgait experiment``), though the
pneumatics can do far better (``airgait bound``).  The fix is the standard
trajectory-optimization pipeline of robotics, made offline by ``airgait plan``
(:mod:`airgait_sim.plan_optimizer`) for one gait period:

1. **Plan**: the six command pressures over one cycle that make the controller's model
   of the leg (the simulated leg with the body of ``airgait_model.yaml``, no mismatch)
   follow the reference, by bounded least squares started from the couple law's own
   commands: ``U_k`` and the model's state orbit ``X_k`` at each control step ``k``.
2. **Feedback**: the model linearized along that orbit (``x_{k+1} = A_k x_k + B_k u_k``)
   and the periodic Riccati recursion give time-varying LQR gains ``K_k``.

At run time this module plays the plan by gait phase:
``u = clip(U_{k+l} + clip(K_k (X_k - x̂), ±max_correction_pa), p_min, p_max)``, with the
feed-forward taken ``l`` = the loop's own delay (``loop_latency_s``) ahead: the plan is
made on a lockstep model, and the live loop's sample-to-set-point delay and its slew
limit otherwise make every planned command act late.  The state
``x̂`` (:data:`STATE_LAYOUT`) is the measured angles, the estimated rates, and what the
regulators hold: the pressures ``p̂`` of a first-order-lag + dead-time model fed with the
commands actually sent (whichever law sent them, see :meth:`PlanTracker.observe`), and
those commands still in the dead time.  A plan is valid only for the model it was made
for (:func:`model_fingerprint`), its control step, its regulator model, and reference
periods within ``period_tolerance`` of its own; otherwise :class:`PlannedCoupleLaw` runs
the couple law and says why.
"""

import hashlib
import json
import math
import os

import numpy as np

from airgait_common.conventions import N_MUSCLES
from airgait_common.errors import ConfigError, InputError

from .couple_law import ControlOutput
from .inputs import Measured, Reference
from .saturation_gain import SaturationGain, slew_excess

#: Saturation (steps' worth of the slew limit) at which the plan's LQR correction begins
#: to lose gain (:mod:`.saturation_gain`; the couple law's ``saturation_threshold`` is 1).
#: Harness, shared loop, 1 s plan, seed 1, the controller silent 335 ms (what a stall of
#: its process does live) from each tenth of the cycle: with the gain fixed, a stall from
#: phase 0.2 left the walk on a 7-9 / 21-35 deg orbit for good.  At threshold 1 (phases
#: 0, 0.2, 0.3, 0.6, 0.8) every walk was back on its steady figures by the second cycle
#: after the stall's, but the two cycles before it tracked to 1.00 / 1.78 deg against
#: 0.90 / 1.66 with the gain fixed; at 2 the same recovery from every tenth, and 0.90 /
#: 1.57 deg before it; at 3 (phases 0.3, 0.8), 0.94 / 1.62.
PLAN_SATURATION_THRESHOLD = 2.0

#: Components of the plan's state vector, in order (SI: rad, rad/s, Pa).
STATE_LAYOUT = (
    'q_hip',
    'q_knee',
    'qd_hip',
    'qd_knee',
    'p_0..p_5',
    'commands in the dead time, oldest first (6 each)',
)
#: File format version written by :meth:`FeedforwardPlan.save`.
FORMAT_VERSION = 1


def model_fingerprint(raw_model):
    """SHA-256 of a parsed ``airgait_model.yaml`` (``ModelConfig.raw``), order-independent."""
    text = json.dumps(raw_model, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode('utf-8')).hexdigest()


class FeedforwardPlan:
    """One gait period's planned commands, state orbit and feedback gains (SI units).

    Parameters
    ----------
    period_s : float
        Gait period the plan is for, s.
    control_dt_s : float
        Control step, s; ``n = period_s / control_dt_s`` steps per cycle.
    commands_pa : array_like, shape (n, 6)
        Planned regulator commands ``U_k``, Pa.
    states : array_like, shape (n, 10 + 6 d)
        Model state ``X_k`` at the start of each step (:data:`STATE_LAYOUT`), ``d`` the
        dead time in control steps.
    gains : array_like, shape (n, 6, 10 + 6 d)
        LQR gains ``K_k``, Pa per state unit.
    reference_rad : array_like, shape (n, 2)
        The hip and knee reference the plan tracks at each step, rad: the plan is used
        only while the live reference is this one (not during a start ramp, an
        amplitude change or another curve).
    regulator_tau_s, regulator_dead_time_s : float
        The regulator model the plan assumes (s).
    fingerprint : str
        :func:`model_fingerprint` of the controller model it was made for.
    info : dict, optional
        JSON-serializable provenance (how it was made, its figures).
    phase0 : float
        Gait phase (cycles) of step 0.

    Raises
    ------
    ConfigError
        Naming the first inconsistent or non-finite field.
    """

    def __init__(
        self,
        period_s,
        control_dt_s,
        commands_pa,
        states,
        gains,
        reference_rad,
        regulator_tau_s,
        regulator_dead_time_s,
        fingerprint,
        info=None,
        phase0=0.0,
    ):
        for name, value in (
            ('period_s', period_s),
            ('control_dt_s', control_dt_s),
            ('regulator_tau_s', regulator_tau_s),
        ):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f'plan {name}: must be a number > 0, got {value!r}')
        if not (math.isfinite(regulator_dead_time_s) and regulator_dead_time_s >= 0.0):
            raise ConfigError(
                f'plan regulator_dead_time_s: must be >= 0, got {regulator_dead_time_s!r}'
            )
        self.period_s = float(period_s)
        self.control_dt_s = float(control_dt_s)
        self.regulator_tau_s = float(regulator_tau_s)
        self.regulator_dead_time_s = float(regulator_dead_time_s)
        n = int(round(self.period_s / self.control_dt_s))
        if n < 2 or abs(n * self.control_dt_s - self.period_s) > 1e-9 * self.period_s:
            raise ConfigError(
                f'plan: period_s {period_s!r} is not a whole number of '
                f'control steps {control_dt_s!r}'
            )
        d = int(round(self.regulator_dead_time_s / self.control_dt_s))
        if abs(d * self.control_dt_s - self.regulator_dead_time_s) > 1e-9:
            raise ConfigError('plan: regulator_dead_time_s must be whole control steps')
        self.n_steps, self.delay_steps = n, d
        nx = 10 + N_MUSCLES * d
        self.commands_pa = self._array('commands_pa', commands_pa, (n, N_MUSCLES))
        self.states = self._array('states', states, (n, nx))
        self.gains = self._array('gains', gains, (n, N_MUSCLES, nx))
        self.reference_rad = self._array('reference_rad', reference_rad, (n, 2))
        if not isinstance(fingerprint, str) or len(fingerprint) != 64:
            raise ConfigError(
                f'plan fingerprint: expected a SHA-256 hex string, got {fingerprint!r}'
            )
        self.fingerprint = fingerprint
        self.info = dict(info or {})
        if not (math.isfinite(phase0) and 0.0 <= phase0 < 1.0):
            raise ConfigError(f'plan phase0: must be within [0, 1), got {phase0!r}')
        self.phase0 = float(phase0)

    @staticmethod
    def _array(name, value, shape):
        a = np.array(value, dtype=float)
        if a.shape != shape:
            raise ConfigError(f'plan {name}: expected shape {shape}, got {a.shape}')
        if not np.isfinite(a).all():
            raise ConfigError(f'plan {name}: non-finite values')
        return a

    @property
    def state_size(self):
        """Length of the state vector."""
        return self.states.shape[1]

    def save(self, path):
        """Write the plan to ``path`` (compressed ``.npz``; directories are created)."""
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        meta = {
            'format_version': FORMAT_VERSION,
            'period_s': self.period_s,
            'control_dt_s': self.control_dt_s,
            'regulator_tau_s': self.regulator_tau_s,
            'regulator_dead_time_s': self.regulator_dead_time_s,
            'fingerprint': self.fingerprint,
            'phase0': self.phase0,
            'state_layout': list(STATE_LAYOUT),
            'info': self.info,
        }
        with open(path, 'wb') as f:
            np.savez_compressed(
                f,
                commands_pa=self.commands_pa,
                states=self.states,
                gains=self.gains,
                reference_rad=self.reference_rad,
                meta=np.array(json.dumps(meta)),
            )

    @classmethod
    def load(cls, path):
        """Read a plan written by :meth:`save`; ConfigError (naming ``path``) if unusable."""
        try:
            with np.load(path, allow_pickle=False) as doc:
                meta = json.loads(str(doc['meta']))
                arrays = {k: doc[k] for k in ('commands_pa', 'states', 'gains', 'reference_rad')}
        except FileNotFoundError:
            raise ConfigError(f'{path}: no such plan file') from None
        except (OSError, KeyError, ValueError) as exc:
            raise ConfigError(f'{path}: not a plan file ({exc})') from None
        if meta.get('format_version') != FORMAT_VERSION:
            raise ConfigError(
                f'{path}: plan format {meta.get("format_version")!r}, expected {FORMAT_VERSION}'
            )
        try:
            return cls(
                meta['period_s'],
                meta['control_dt_s'],
                arrays['commands_pa'],
                arrays['states'],
                arrays['gains'],
                arrays['reference_rad'],
                meta['regulator_tau_s'],
                meta['regulator_dead_time_s'],
                meta['fingerprint'],
                meta.get('info'),
                meta['phase0'],
            )
        except KeyError as exc:
            raise ConfigError(f'{path}: plan metadata lacks {exc}') from None
        except ConfigError as exc:
            raise ConfigError(f'{path}: {exc}') from None


def load_plans(folder, rejected=None):
    """Every ``*.npz`` plan in ``folder`` (sorted by name); a missing folder has none.

    Parameters
    ----------
    folder : str
        Directory to read.
    rejected : list, optional
        Without it an unreadable file raises ConfigError; with it, the file is skipped and
        ``(path, reason)`` appended.
    """
    if not os.path.isdir(folder):
        return []
    plans = []
    for name in sorted(os.listdir(folder)):
        if not name.endswith('.npz'):
            continue
        path = os.path.join(folder, name)
        try:
            plans.append(FeedforwardPlan.load(path))
        except ConfigError as exc:
            if rejected is None:
                raise
            rejected.append((path, str(exc)))
    return plans


class PlanTracker:
    """Plays one :class:`FeedforwardPlan` by gait phase, with its LQR feedback.

    Parameters
    ----------
    plan : FeedforwardPlan
    min_pressure_pa, max_pressure_pa : float
        Command range, Pa.
    max_correction_pa : float
        Bound on each channel's feedback correction ``|K_k (X_k - x̂)|``, Pa, so a bad
        estimate (or engaging the plan far from its orbit) cannot slam a muscle.
    period_tolerance : float
        Relative difference between the reference period and the plan's up to which the
        plan is used.
    reference_tolerance_rad : float
        Largest difference between the live reference and the plan's at the same phase
        (either joint) at which the plan is used, rad.
    """

    def __init__(
        self,
        plan,
        min_pressure_pa=0.0,
        max_pressure_pa=6.0e5,
        max_correction_pa=2.0e5,
        period_tolerance=0.01,
        reference_tolerance_rad=0.02,
    ):
        if not isinstance(plan, FeedforwardPlan):
            raise ConfigError('PlanTracker: plan must be a FeedforwardPlan')
        if not (
            min_pressure_pa < max_pressure_pa
            and max_correction_pa > 0.0
            and 0.0 < period_tolerance < 0.5
        ):
            raise ConfigError(
                'PlanTracker: need min < max pressure, max_correction_pa > 0 '
                'and 0 < period_tolerance < 0.5'
            )
        self.plan = plan
        self.p_lo, self.p_hi = float(min_pressure_pa), float(max_pressure_pa)
        self.max_correction_pa = float(max_correction_pa)
        self.period_tolerance = float(period_tolerance)
        if not reference_tolerance_rad > 0.0:
            raise ConfigError('PlanTracker: reference_tolerance_rad must be > 0')
        self.reference_tolerance_rad = float(reference_tolerance_rad)
        self._alpha = -math.expm1(-plan.control_dt_s / plan.regulator_tau_s)
        self.last_feedforward_pa = None
        self.reset()

    def reset(self, pressures_pa=0.0):
        """Assume the regulators hold ``pressures_pa`` (Pa, one or six) and are settled."""
        p = [
            float(v) for v in np.broadcast_to(np.asarray(pressures_pa, dtype=float), (N_MUSCLES,))
        ]
        if len(p) != N_MUSCLES or not all(map(math.isfinite, p)):
            raise InputError(f'PlanTracker.reset: need 6 finite pressures, got {pressures_pa!r}')
        self._p = p
        self._pending = [list(p) for _ in range(self.plan.delay_steps)]

    def index(self, phase):
        """Plan step (0..n-1) of gait ``phase`` (cycles)."""
        plan = self.plan
        s = phase - plan.phase0
        return int(round((s - math.floor(s)) * plan.n_steps)) % plan.n_steps

    def matches(self, period_s, phase=None, q_ref=None, tolerance_rad=None):
        """True if this plan may run a reference of ``period_s`` (s).

        With ``phase`` (cycles) and ``q_ref`` (rad, hip and knee) the reference must also
        be the plan's at that phase, within ``tolerance_rad`` (rad; default
        ``reference_tolerance_rad``).
        """
        if not (
            math.isfinite(period_s)
            and period_s > 0.0
            and abs(period_s - self.plan.period_s) <= self.period_tolerance * self.plan.period_s
        ):
            return False
        if phase is None:
            return True
        if not (math.isfinite(phase) and all(map(math.isfinite, q_ref))):
            return False
        want = self.plan.reference_rad[self.index(phase)]
        tol = self.reference_tolerance_rad if tolerance_rad is None else tolerance_rad
        return abs(q_ref[0] - want[0]) <= tol and abs(q_ref[1] - want[1]) <= tol

    def state(self, q, qd):
        """The estimated state vector x̂ from measured angles ``q`` and rates ``qd``."""
        return np.array(
            [q[0], q[1], qd[0], qd[1], *self._p, *(v for cmd in self._pending for v in cmd)]
        )

    def command(self, phase, q, qd, lead_s=0.0, gain=1.0):
        """Commands (Pa, six) at gait ``phase`` (cycles) for the measured state.

        ``lead_s`` (s, >= 0): the planned feed-forward is taken that far ahead of ``phase``
        (the feedback compares the state with the plan's at ``phase``, the measurement's
        instant).  ``gain`` (in (0, 1]) scales the LQR correction (the saturation gain).
        The planned feed-forward of this step (Pa, before clamping) stays in
        :attr:`last_feedforward_pa`.

        Returns
        -------
        (tuple, tuple of bool)
            Pressures and which were clamped (range or correction bound).

        Raises
        ------
        InputError
            If an input is not finite.
        """
        values = (phase, *q, *qd, lead_s, gain)
        if not all(map(math.isfinite, values)) or lead_s < 0.0 or not 0.0 < gain <= 1.0:
            raise InputError(
                f'non-finite plan input, negative lead or gain outside (0, 1]: {values}'
            )
        plan = self.plan
        k0, k1, w = self._steps(phase)
        x_plan = (1.0 - w) * plan.states[k0] + w * plan.states[k1]
        gains = (1.0 - w) * plan.gains[k0] + w * plan.gains[k1]
        if lead_s > 0.0:
            k0, k1, w = self._steps(phase + lead_s / plan.period_s)
        u_plan = (1.0 - w) * plan.commands_pa[k0] + w * plan.commands_pa[k1]
        self.last_feedforward_pa = u_plan
        corr = gain * (gains @ (x_plan - self.state(q, qd)))
        out, clamped = [], []
        lim = self.max_correction_pa
        for u, c in zip(u_plan, corr, strict=True):
            flag = False
            if c > lim or c < -lim:
                c, flag = (lim if c > 0 else -lim), True
            v = u + c
            if v > self.p_hi or v < self.p_lo:
                v, flag = (self.p_hi if v > self.p_hi else self.p_lo), True
            out.append(float(v))
            clamped.append(flag)
        return tuple(out), tuple(clamped)

    def _steps(self, phase):
        """The plan steps around gait ``phase`` (cycles) and the blend weight of the second.

        Between two plan steps the two are blended: a phase error then costs in
        proportion, not a whole step (5 ms is already ~2 deg of state at the 1 s swing).
        """
        plan = self.plan
        s = phase - plan.phase0
        x = (s - math.floor(s)) * plan.n_steps
        k0 = int(math.floor(x)) % plan.n_steps
        return k0, (k0 + 1) % plan.n_steps, x - math.floor(x)

    def observe(self, commands_pa):
        """Advance the regulator model by one control step in which ``commands_pa`` was sent.

        Call it once per step with whatever was actually commanded (by any law), so the
        estimate is right when the plan engages.
        """
        cmd = [float(v) for v in commands_pa]
        if len(cmd) != N_MUSCLES or not all(map(math.isfinite, cmd)):
            raise InputError(f'PlanTracker.observe: need 6 finite commands, got {commands_pa!r}')
        if self._pending:
            acting = self._pending.pop(0)
            self._pending.append(cmd)
        else:
            acting = cmd
        a = self._alpha
        self._p = [p + a * (u - p) for p, u in zip(self._p, acting, strict=True)]


class PlannedCoupleLaw:
    """Couple control with planned feed-forward where a plan fits (``mode: plan``).

    Same interface as :class:`~.couple_law.CoupleControlLaw` (``command``, ``reset``,
    ``settings``), plus :meth:`set_phase`.  Each step runs the couple law (its output
    fills the state message and keeps its lag compensator warm); when the reference
    matches one of the plans, that plan's commands replace its pressures, and otherwise
    ``fallback`` commands.  A plan engages when the reference is within the tracker's
    ``reference_tolerance_rad`` of the plan's and lets go past twice that, so the end of
    an amplitude ramp does not toggle between plan and fallback every few steps.  The
    plan's LQR correction loses gain while it drives the commands into the slew limit
    (:attr:`plan_gain`, the couple law's ``saturation_*`` settings at
    :data:`PLAN_SATURATION_THRESHOLD`), and starts at full gain each time a plan engages.

    Parameters
    ----------
    couple : CoupleControlLaw
        The source of couples, forces and contractions, and the default fallback.
    plans : sequence of FeedforwardPlan
        Candidate plans; each must fit ``fingerprint``, ``control_dt_s`` and the
        couple law's regulator settings, else ConfigError says which and why.
    fingerprint : str
        :func:`model_fingerprint` of the controller's model.
    control_dt_s : float
        The controller's step, s.
    max_correction_pa : float
        See :class:`PlanTracker`.
    rejected : list, optional
        Without it a plan that does not fit raises ConfigError (the caller asked for
        plans); with it, the plan is left out and ``(period_s, reason)`` appended.
    fallback : law, optional
        What commands where no plan fits (the couple law without it).  A fallback other
        than ``couple`` (the predictive law of :mod:`.mpc`) must run on ``couple`` and
        have ``observe`` and ``elapse``: it is told every plan command, so its regulator
        model is right when it takes over.  At fast gaits the couple law under the slew
        limit does not settle (see README), so the controller node passes the predictive
        law: the amplitude ramp before a plan engages is then tracked, and the plan
        starts from its orbit.
    """

    def __init__(
        self,
        couple,
        plans,
        fingerprint,
        control_dt_s,
        max_correction_pa=2.0e5,
        rejected=None,
        fallback=None,
    ):
        s = couple.settings
        self.couple = couple
        if (
            fallback is not None
            and fallback is not couple
            and getattr(fallback, 'couple', None) is not couple
        ):
            raise ConfigError('PlannedCoupleLaw: the fallback must run on the same couple law')
        self.fallback = couple if fallback is None else fallback
        self.trackers = []
        for plan in plans:
            why = None
            if plan.fingerprint != fingerprint:
                why = (
                    'it was made for another model (airgait_model.yaml or the PAM fit '
                    'changed): run `airgait plan` again'
                )
            elif abs(plan.control_dt_s - control_dt_s) > 1e-9:
                why = (
                    f'its control step is {plan.control_dt_s} s, the controller runs at '
                    f'{control_dt_s} s'
                )
            elif (
                abs(plan.regulator_tau_s - s.regulator_tau_s) > 1e-9
                or abs(plan.regulator_dead_time_s - s.regulator_dead_time_s) > 1e-9
            ):
                why = (
                    'its regulator model (tau, dead time) differs from regulator_tau_s / '
                    'regulator_dead_time_s'
                )
            if why:
                if rejected is None:
                    raise ConfigError(f'plan for {plan.period_s:g} s: {why}')
                rejected.append((plan.period_s, why))
                continue
            self.trackers.append(
                PlanTracker(plan, s.min_pressure_pa, s.max_pressure_pa, max_correction_pa)
            )
        self._phase = None
        self._period = None
        self.active_period_s = None
        self._regulator = (s.regulator_tau_s, s.regulator_dead_time_s)
        self._gain_settings = None
        self.plan_gain = self._saturation_gain()

    @property
    def settings(self):
        """The couple law's settings."""
        return self.couple.settings

    @property
    def plan_periods_s(self):
        """Periods (s) of the loaded plans."""
        return tuple(t.plan.period_s for t in self.trackers)

    def _saturation_gain(self):
        """The plan feedback's :class:`.saturation_gain.SaturationGain`.

        On the couple law's ``saturation_*`` settings but its threshold
        (:data:`PLAN_SATURATION_THRESHOLD`); made anew, from the last one's state, when
        they change.
        """
        s = self.couple.settings
        values = (
            s.saturation_min_gain,
            PLAN_SATURATION_THRESHOLD,
            s.saturation_sensitivity,
            s.saturation_filter_s,
            s.saturation_recovery_s,
            s.saturation_max_hold_s,
        )
        if values != self._gain_settings:
            gain = SaturationGain(*values)
            previous = getattr(self, 'plan_gain', None)
            if previous is not None:
                gain.carry_on(previous)
            self.plan_gain, self._gain_settings = gain, values
        return self.plan_gain

    def reset(self):
        """Forget the law's history (couple lag compensator, phase), not the regulators'.

        The regulators keep their pressures when a law restarts; :meth:`reset_regulators`
        is for when they are known to have changed without us (vented after an idle).
        """
        self.fallback.reset()
        self.couple.reset()
        self.plan_gain.reset()
        self._phase = self._period = None
        self.active_period_s = None

    def reset_regulators(self, pressures_pa=0.0):
        """Assume the regulators hold ``pressures_pa`` (Pa), settled."""
        for t in self.trackers:
            t.reset(pressures_pa)
        if self.fallback is not self.couple:
            self.fallback.reset_regulators(pressures_pa)

    def observe(self, commands_pa):
        """Tell the plans' regulator models about a command another law sent this step."""
        for t in self.trackers:
            t.observe(commands_pa)

    def set_phase(self, phase, period_s):
        """The gait phase (cycles) and period (s) of the reference of the next step."""
        self._phase, self._period = float(phase), float(period_s)
        self.fallback.set_phase(phase, period_s)
        if self.fallback is not self.couple:
            self.couple.set_phase(phase, period_s)

    def _tracker(self, q_ref):
        """The plan that runs this step, or None."""
        s = self.couple.settings
        # The plans assume the regulator model they were checked against at start and all
        # six muscles; if either is changed at run time they no longer apply.
        same_regulators = (s.regulator_tau_s, s.regulator_dead_time_s) == self._regulator
        if not (
            same_regulators
            and s.use_biarticular
            and self._phase is not None
            and math.isfinite(self._phase)
        ):
            return None
        for t in self.trackers:
            # Engaged: let go only past twice the engaging tolerance.
            if t.plan.period_s == self.active_period_s and t.matches(
                self._period, self._phase, q_ref, 2.0 * t.reference_tolerance_rad
            ):
                return t
        return next(
            (t for t in self.trackers if t.matches(self._period, self._phase, q_ref)), None
        )

    def command(self, dt: float, reference: Reference, measured: Measured) -> ControlOutput:
        """One step: a matching plan's pressures, else the fallback's command."""
        tracker = self._tracker((reference.q_hip_rad, reference.q_knee_rad))
        if tracker is None:
            out = self.fallback.command(dt, reference, measured)
            self.active_period_s = None
            self.observe(out.pressures)
            return out
        out = self.couple.command(dt, reference, measured, schedule_gain=False)
        q, qd = measured[:2], measured[2:]
        scheduler = self._saturation_gain()
        if self.active_period_s is None:
            # Engaging (again): the LQR correction starts at full gain.
            scheduler.reset()
        gain = scheduler.gain if scheduler.active else 1.0
        pressures, clamped = tracker.command(
            self._phase, q, qd, lead_s=self.couple.settings.loop_latency_s, gain=gain
        )
        # Within the slew limit of the last command sent, like the couple law's own.
        # The plan's pressures do not go through the fit's inversion: no contraction
        # was clipped to make them.
        slew = self.couple.slew
        if scheduler.active:
            # The LQR correction in a rate limit is the couple law's feedback again: a
            # large error (the leg after a command loss) drives it into the same fast
            # orbit on the limit, which the plan's feed-forward does not leave.
            lo, hi = tracker.p_lo, tracker.p_hi
            feedforward = [min(max(float(u), lo), hi) for u in tracker.last_feedforward_pa]
            total, own = slew_excess(pressures, feedforward, slew.base_pa, slew.step_pa)
            scheduler.update(total, own, dt)
        out = out._replace(
            pressures=slew.replace(pressures),
            clamped=clamped,
            slew_limited=slew.last_limited,
            contraction_clipped=(False,) * N_MUSCLES,
            feedback_gain=gain,
        )
        self.active_period_s = tracker.plan.period_s
        self.observe(out.pressures)
        if self.fallback is not self.couple:
            # The fallback's regulator model follows the plan, to take over from it.
            self.fallback.elapse(dt)
            self.fallback.observe(out.pressures)
        return out
