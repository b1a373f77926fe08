"""Gait reference generator: a smooth, stateful walk along the gait curves.

The joint curves (Fourier series of the phase, the default ones and their sources) are
:mod:`airgait_control.model.gait_curves`.

Generator
---------
``GaitGenerator`` advances its own phase by integrating a phase rate, so time enters
only as ``dt``.  The reference it returns is::

    q_ref = q_start + w · (A · θ(s) - q_start)

with ``w`` the start/stop blend weight and ``A`` the amplitude scale (the curve is
scaled about the upright zero pose, so a smaller amplitude never asks for knee
hyper-extension).  ``w``, ``A`` and the phase rate ``ṡ = 1/T`` each move between values
along a quintic (C2) transition that starts from the channel's current value, rate
and acceleration and ends at rest on the target.  Position, velocity and acceleration
of the reference are therefore continuous through the start ramp, a stop, and any
change of period or amplitude, even when a change arrives in the middle of another.
Velocity and acceleration are the analytic chain rule through ``s(t)``, ``w(t)`` and
``A(t)``, never differences.
"""

import math
from collections.abc import Mapping
from typing import NamedTuple

from airgait_common.conventions import HIP, KNEE
from airgait_common.errors import ConfigError, InputError, check_number, get_number

from .gait_curves import (
    AMPLITUDE_MAX,
    AMPLITUDE_MIN,
    DEFAULT_HIP,
    DEFAULT_KNEE,
    PERIOD_MAX_S,
    PERIOD_MIN_S,
    FourierCurve,
)

#: Accepted start-pose magnitude (rad): anything beyond a right angle is not a pose
#: the orthosis can be standing in.
START_POSE_MAX_RAD = 0.5 * math.pi

#: Largest single step accepted (s); a larger ``dt`` means the caller has stalled and
#: the reference should not leap ahead by a whole stride.
DT_MAX_S = 1.0

# Lowest phase rate (1/s) and amplitude a transition may pass through on its way; see
# _Transition.retarget.  Half the slowest accepted rate keeps the stride moving forward;
# a slightly negative amplitude is a harmless sub-degree mirror of the curve.
_RATE_FLOOR = 0.5 / PERIOD_MAX_S
_AMP_FLOOR = -0.05


class GaitSample(NamedTuple):
    """One reference sample (plain floats, SI).

    Attributes
    ----------
    phase : float
        Gait phase in [0, 1).
    period_s : float
        Instantaneous gait period 1/ṡ (s).
    hip, knee : float
        Joint reference angles (rad), flexion positive.
    hip_vel, knee_vel : float
        Reference velocities (rad/s).
    hip_acc, knee_acc : float
        Reference accelerations (rad/s²).
    """

    phase: float
    period_s: float
    hip: float
    knee: float
    hip_vel: float
    knee_vel: float
    hip_acc: float
    knee_acc: float

    @property
    def q(self):
        """``(hip, knee)`` angles (rad)."""
        return self.hip, self.knee

    @property
    def qd(self):
        """``(hip, knee)`` velocities (rad/s)."""
        return self.hip_vel, self.knee_vel

    @property
    def qdd(self):
        """``(hip, knee)`` accelerations (rad/s²)."""
        return self.hip_acc, self.knee_acc


_MAX_SHORTENINGS = 12
_FLOOR_SAMPLES = 64


def _quintic(p0, v0, a0, p1, duration):
    """Coefficients in u = τ/D of the quintic from (p0, v0, a0) to (p1, 0, 0) in D s."""
    # Normalised time: rates scale by D and accelerations by D².
    c0 = p0
    c1 = v0 * duration
    c2 = 0.5 * a0 * duration * duration
    h = p1 - c0 - c1 - c2
    g = -c1 - 2.0 * c2
    m = -2.0 * c2
    c3 = 10.0 * h - 4.0 * g + 0.5 * m
    c4 = -15.0 * h + 7.0 * g - m
    c5 = 6.0 * h - 3.0 * g + 0.5 * m
    return c0, c1, c2, c3, c4, c5


class _Transition:
    """A scalar that moves to a target along a quintic and then rests there.

    The quintic matches the current value, rate and acceleration at the start and
    reaches the target with zero rate and acceleration after ``duration`` seconds, so
    retargeting at any instant keeps the channel C2.  Time is the generator's clock.
    """

    __slots__ = ('_c', '_t0', '_dur', 'target', 'floor')

    def __init__(self, value, floor=None):
        self.target = float(value)
        self.floor = floor
        self._c = None
        self._t0 = 0.0
        self._dur = 0.0

    @property
    def active(self):
        return self._c is not None

    def retarget(self, t, target, duration):
        target = float(target)
        if target == self.target:
            # Repeating the current command (a node re-sending its parameter every
            # tick) must not restart the transition, or it would never finish.
            return
        p0, v0, a0 = self.state(t)
        self.target = target
        if p0 == self.target and v0 == 0.0 and a0 == 0.0:
            self._c = None
            return
        self._t0 = t
        for _ in range(_MAX_SHORTENINGS):
            self._c = _quintic(p0, v0, a0, self.target, duration)
            self._dur = duration
            # Carrying the current rate into the new quintic can overshoot beyond the
            # floor (a phase rate near zero would stall or reverse the stride).  A
            # shorter transition carries less of the old motion, so halve it until the
            # curve clears the floor; only a retarget in mid-transition can need this.
            if self.floor is None or self._min_value() >= self.floor:
                break
            duration *= 0.5

    def _min_value(self):
        return min(
            self.state(self._t0 + self._dur * i / _FLOOR_SAMPLES)[0]
            for i in range(_FLOOR_SAMPLES + 1)
        )

    def settle(self, t):
        """Drop a finished quintic so later calls take the constant fast path."""
        if self._c is not None and t >= self._t0 + self._dur:
            self._c = None

    def state(self, t):
        """Value, rate (1/s) and acceleration (1/s²) at time ``t``."""
        c = self._c
        if c is None:
            return self.target, 0.0, 0.0
        d = self._dur
        u = (t - self._t0) / d
        if u >= 1.0:
            return self.target, 0.0, 0.0
        c0, c1, c2, c3, c4, c5 = c
        p = c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
        dp = c1 + u * (2.0 * c2 + u * (3.0 * c3 + u * (4.0 * c4 + u * 5.0 * c5)))
        ddp = 2.0 * c2 + u * (6.0 * c3 + u * (12.0 * c4 + u * 20.0 * c5))
        return p, dp / d, ddp / (d * d)

    def integral(self, t_a, t_b):
        """Exact integral of the value over [t_a, t_b] (value · s)."""
        c = self._c
        if c is None:
            return self.target * (t_b - t_a)
        t_end = self._t0 + self._dur
        if t_a >= t_end:
            return self.target * (t_b - t_a)
        tail = 0.0
        if t_b > t_end:
            tail = self.target * (t_b - t_end)
            t_b = t_end
        return self._antideriv(t_b) - self._antideriv(t_a) + tail

    def _antideriv(self, t):
        c0, c1, c2, c3, c4, c5 = self._c
        u = (t - self._t0) / self._dur
        poly = c0 + u * (
            c1 / 2.0 + u * (c2 / 3.0 + u * (c3 / 4.0 + u * (c4 / 5.0 + u * c5 / 6.0)))
        )
        return self._dur * u * poly


class GaitGenerator:
    """Stateful gait reference with a smooth start from standing and smooth retargeting.

    Parameters
    ----------
    period_s : float
        Gait period T (s), in [``PERIOD_MIN_S``, ``PERIOD_MAX_S``].  Default 2.0.
    amplitude_scale : float
        Multiplies both curves about the upright zero pose, in
        [``AMPLITUDE_MIN``, ``AMPLITUDE_MAX``].  Default 1.0.
    start_pose : tuple of float
        ``(hip, knee)`` pose (rad) the reference starts from and returns to on
        ``stop``.  Default upright standing ``(0, 0)``.
    ramp_time_s : float, optional
        Duration of the start ramp and of a ``stop`` (s), > 0.  Default one period.
    smoothing_time_s : float
        Duration of a period or amplitude transition (s), > 0.  Default 1.0.
    start_phase : float
        Phase (cycles) at which the gait starts, in [0, 1).  Default 0 (heel strike).
    hip, knee : FourierCurve
        Joint curves; default ``DEFAULT_HIP`` and ``DEFAULT_KNEE``.
    running : bool
        Start ramping into the gait immediately (default) or stand still until
        ``start()``.

    Raises
    ------
    ConfigError
        If a parameter is non-finite or out of range; the message names it.

    Notes
    -----
    ``sample()`` is the reference at the current internal time (at construction: the
    start pose, exactly, with zero velocity and acceleration); ``step(dt)`` advances
    the clock by ``dt`` and returns the new sample.  Only ``math`` is used per step.
    """

    def __init__(
        self,
        period_s=2.0,
        amplitude_scale=1.0,
        start_pose=(0.0, 0.0),
        ramp_time_s=None,
        smoothing_time_s=1.0,
        start_phase=0.0,
        hip=DEFAULT_HIP,
        knee=DEFAULT_KNEE,
        running=True,
    ):
        period_s = _check_cfg(period_s, 'period_s', PERIOD_MIN_S, PERIOD_MAX_S)
        amp = _check_cfg(amplitude_scale, 'amplitude_scale', AMPLITUDE_MIN, AMPLITUDE_MAX)
        if ramp_time_s is None:
            ramp_time_s = period_s
        self._ramp_time = _check_cfg(ramp_time_s, 'ramp_time_s', positive=True)
        self._smooth_time = _check_cfg(smoothing_time_s, 'smoothing_time_s', positive=True)
        phase0 = _check_cfg(start_phase, 'start_phase', 0.0, 1.0)
        if phase0 >= 1.0:
            raise ConfigError(f'start_phase: must be < 1 (cycles), got {phase0!r}')
        if isinstance(start_pose, (str, bytes)) or len(start_pose) != 2:
            raise ConfigError(f'start_pose: expected (hip, knee) in rad, got {start_pose!r}')
        self._q0 = tuple(
            _check_cfg(x, f'start_pose[{j}]', -START_POSE_MAX_RAD, START_POSE_MAX_RAD)
            for j, x in enumerate(start_pose)
        )
        for name, curve in (('hip', hip), ('knee', knee)):
            if not isinstance(curve, FourierCurve):
                raise ConfigError(f'{name}: expected a FourierCurve, got {type(curve).__name__}')
        self._curves = (hip, knee)
        self._t = 0.0
        self._phase = phase0
        self._rate = _Transition(1.0 / period_s, _RATE_FLOOR)
        self._amp = _Transition(amp, _AMP_FLOOR)
        self._w = _Transition(0.0)
        self._running = False
        if running:
            self.start()

    @classmethod
    def from_dict(cls, cfg, where='gait'):
        """Build a generator from a config section.

        Keys (all optional, defaults as in the constructor): ``period_s``,
        ``amplitude_scale``, ``ramp_time_s``, ``smoothing_time_s``, ``start_phase``,
        ``start_hip_rad``, ``start_knee_rad``, and ``hip``/``knee`` curve sections read by
        ``FourierCurve.from_dict``.

        Raises
        ------
        ConfigError
            Naming the key path of a missing or malformed entry.
        """
        if not isinstance(cfg, Mapping):
            raise ConfigError(f'{where}: expected a mapping, got {type(cfg).__name__}')
        period = get_number(
            cfg, 'period_s', where, minimum=PERIOD_MIN_S, maximum=PERIOD_MAX_S, default=2.0
        )
        kwargs = {
            'period_s': period,
            'amplitude_scale': get_number(
                cfg,
                'amplitude_scale',
                where,
                minimum=AMPLITUDE_MIN,
                maximum=AMPLITUDE_MAX,
                default=1.0,
            ),
            'ramp_time_s': get_number(cfg, 'ramp_time_s', where, positive=True, default=period),
            'smoothing_time_s': get_number(
                cfg, 'smoothing_time_s', where, positive=True, default=1.0
            ),
            'start_phase': get_number(cfg, 'start_phase', where, minimum=0.0, default=0.0),
            'start_pose': tuple(
                get_number(
                    cfg,
                    key,
                    where,
                    minimum=-START_POSE_MAX_RAD,
                    maximum=START_POSE_MAX_RAD,
                    default=0.0,
                )
                for key in ('start_hip_rad', 'start_knee_rad')
            ),
        }
        if kwargs['start_phase'] >= 1.0:
            raise ConfigError(
                f'{where}.start_phase: must be < 1 (cycles), got {kwargs["start_phase"]!r}'
            )
        for name in ('hip', 'knee'):
            if name in cfg:
                kwargs[name] = FourierCurve.from_dict(cfg[name], f'{where}.{name}')
        return cls(**kwargs)

    # -- commands -----------------------------------------------------------------------

    def start(self):
        """Blend from the start pose into the gait over ``ramp_time_s`` (C2-smooth).

        From rest this is the quintic smoothstep ``w = 10u³ - 15u⁴ + 6u⁵``,
        ``u = t/ramp_time_s``.  Called while a ``stop`` is still under way, the blend
        starts from the current weight and its rate, so it may dip a few percent below
        0 (past the start pose) before rising.  A no-op when already running.
        """
        self._running = True
        self._w.retarget(self._t, 1.0, self._ramp_time)

    def stop(self):
        """Blend back to the start pose over ``ramp_time_s`` (C2-smooth).

        The phase keeps advancing underneath, so ``start()`` resumes the stride where
        it would have been.  Called during the start ramp, the blend carries the ramp's
        rate over and may rise a few percent further before it falls.  A no-op when
        already stopping.
        """
        self._running = False
        self._w.retarget(self._t, 0.0, self._ramp_time)

    def set_period(self, period_s):
        """Move the gait period to ``period_s`` (s) over ``smoothing_time_s``.

        The phase rate 1/T follows a C2 transition and the phase is integrated, so the
        phase never jumps and the reference stays continuous in q, q̇ and q̈.

        Raises
        ------
        InputError
            If ``period_s`` is not finite or outside [PERIOD_MIN_S, PERIOD_MAX_S].
        """
        period_s = _check_input(period_s, 'period_s', PERIOD_MIN_S, PERIOD_MAX_S)
        self._rate.retarget(self._t, 1.0 / period_s, self._smooth_time)

    def set_amplitude(self, scale):
        """Move the amplitude scale to ``scale`` over ``smoothing_time_s``.

        Raises
        ------
        InputError
            If ``scale`` is not finite or outside [AMPLITUDE_MIN, AMPLITUDE_MAX].
        """
        scale = _check_input(scale, 'amplitude_scale', AMPLITUDE_MIN, AMPLITUDE_MAX)
        self._amp.retarget(self._t, scale, self._smooth_time)

    def reset(self, start_phase=0.0, running=True):
        """Return to the start pose at rest, clock zero, phase ``start_phase``.

        This jumps the reference if it was not already at the start pose; use
        ``stop()`` first when the leg is moving.
        """
        phase0 = _check_input(start_phase, 'start_phase', 0.0, 1.0)
        if phase0 >= 1.0:
            raise InputError(f'start_phase: must be < 1 (cycles), got {phase0!r}')
        self._t = 0.0
        self._phase = phase0
        self._rate = _Transition(self._rate.target, _RATE_FLOOR)
        self._amp = _Transition(self._amp.target, _AMP_FLOOR)
        self._w = _Transition(0.0)
        self._running = False
        if running:
            self.start()

    # -- state --------------------------------------------------------------------------

    @property
    def time_s(self):
        """Internal clock (s): the sum of all ``dt`` since construction or ``reset``."""
        return self._t

    @property
    def phase(self):
        """Current gait phase in [0, 1)."""
        return self._phase

    @property
    def period_s(self):
        """Instantaneous period 1/ṡ (s)."""
        return 1.0 / self._rate.state(self._t)[0]

    @property
    def target_period_s(self):
        """Period the generator is moving to (s)."""
        return 1.0 / self._rate.target

    @property
    def amplitude_scale(self):
        """Instantaneous amplitude scale."""
        return self._amp.state(self._t)[0]

    @property
    def blend(self):
        """Instantaneous start/stop weight w in [0, 1] (0: start pose, 1: full gait)."""
        return self._w.state(self._t)[0]

    @property
    def running(self):
        """True after ``start()`` (ramping in or walking), False after ``stop()``."""
        return self._running

    @property
    def at_rest(self):
        """True when stopped and the stop ramp has finished (reference = start pose)."""
        return not self._running and not self._w.active

    @property
    def start_pose(self):
        """``(hip, knee)`` start/stop pose (rad)."""
        return self._q0

    # -- evaluation ---------------------------------------------------------------------

    def step(self, dt):
        """Advance the clock by ``dt`` seconds and return the reference there.

        Parameters
        ----------
        dt : float
            Time step (s), 0 < dt ≤ DT_MAX_S.

        Returns
        -------
        GaitSample

        Raises
        ------
        InputError
            If ``dt`` is not finite, not positive or larger than DT_MAX_S.
        """
        # One chained comparison on the hot path; NaN fails it, a non-number raises.
        try:
            ok = 0.0 < dt <= DT_MAX_S and not isinstance(dt, bool)
        except TypeError:
            ok = False
        if not ok:
            raise InputError(f'dt: expected a finite time step in (0, {DT_MAX_S}] s, got {dt!r}')
        t0 = self._t
        t1 = t0 + dt
        # Exact integral of the rate over the step keeps ṡ the true derivative of s.
        s = self._phase + self._rate.integral(t0, t1)
        self._phase = s - math.floor(s)
        if self._phase >= 1.0:  # floor rounding when s is a hair below an integer
            self._phase = 0.0
        self._t = t1
        self._rate.settle(t1)
        self._amp.settle(t1)
        self._w.settle(t1)
        return self.sample()

    def sample(self):
        """Return the reference at the current internal time without advancing it."""
        t = self._t
        s = self._phase
        r, rd, _ = self._rate.state(t)
        amp, amp_d, amp_dd = self._amp.state(t)
        w, w_d, w_dd = self._w.state(t)
        out = [0.0] * 6
        for j in (HIP, KNEE):
            th, th_s, th_ss = self._curves[j].evaluate(s)
            # θ(s(t)): chain rule with ṡ = r and s̈ = ṙ.
            th_t = th_s * r
            th_tt = th_ss * r * r + th_s * rd
            # G = A·θ, the scaled gait.
            g = amp * th
            g_t = amp_d * th + amp * th_t
            g_tt = amp_dd * th + 2.0 * amp_d * th_t + amp * th_tt
            # q = q0 + w·(G - q0).
            q0 = self._q0[j]
            dg = g - q0
            out[j] = q0 + w * dg
            out[2 + j] = w_d * dg + w * g_t
            out[4 + j] = w_dd * dg + 2.0 * w_d * g_t + w * g_tt
        return GaitSample(s, 1.0 / r, out[0], out[1], out[2], out[3], out[4], out[5])


def _check_cfg(x, name, minimum=None, maximum=None, positive=False):
    return check_number(x, name, minimum=minimum, maximum=maximum, positive=positive)


def _check_input(x, name, minimum=None, maximum=None, positive=False):
    return check_number(
        x, name, minimum=minimum, maximum=maximum, positive=positive, error=InputError
    )
