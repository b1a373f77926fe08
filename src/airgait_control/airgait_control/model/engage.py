"""Engaging the controller: from where the leg is onto the reference, not as a step.

The controller starts commanding when its first inputs arrive, and again after an input
went stale past what it bridges (a stalled plant, a dead node) or its mode was switched.
By then the gait reference has run on: on the live graph ``gait_reference`` starts its
ramp when its node starts, and the controller, waiting for ``joint_states``, commands
0.5-1.5 s later, with the leg hanging vented 10-20° from the reference.  Handed that error
as a step, the couple law at the 2 s cycle falls into a fast orbit on the regulators' slew
limit that ends on the hip's soft limit (harness with the shipped rules and the feedback
gain fixed, engaging 1.6 s into the ramp: e-stop in 3 of 3 seeds;
``tests/sim/test_engage_late.py``).  The law's saturation gain (:mod:`.saturation_gain`)
brings such a walk back on its own, after 2-3 cycles of 2.5-4.9° hip error; the blend avoids
the error in the first place.

:class:`EngageBlend` gives the law, for a time ``T``, the reference blended from the
posture measured at engagement, ``q0``, onto the gait reference ``r`` with the quintic
smoothstep ``w(u) = 10u³ − 15u⁴ + 6u⁵``, ``u = t/T``::

    q   = q0 + w (r − q0)
    q̇   = w ṙ + ẇ (r − q0)
    q̈   = w r̈ + 2 ẇ ṙ + ẅ (r − q0)

(``ẇ = w'(u)/T``, ``ẅ = w''(u)/T²``): it starts still at the leg and ends on the
reference, position, rate and acceleration continuous (``w'`` and ``w''`` are 0 at both
ends).  ``T`` is the largest joint error over ``engage_rate_rad_per_s``, at least
``MIN_BLEND_S``: a leg 15° off engages in 0.75 s at the shipped 0.35 rad/s; a leg within
``NO_BLEND_BELOW_RAD`` of the reference engages at once.  Even a small error matters when
the leg is still and the reference moves: engaging 0.8 s into the ramp (about 1.5° off)
with a step, the couple law fell into the orbit in 2 of 2 seeds.  A blend starting still
brakes a leg engaged mid-stride for up to ``T``; the law's feedback then pulls it back.

Two other blends were worse on the harness (couple law, 2 s cycle, engaging 0.2-1.9 s
into the ramp, two seeds each): fading out only the position error, with the reference's
own rate from the first step, fell into the orbit engaging 1.2 and 1.6 s in (e-stop in 2
of 2 seeds at 1.6 s); starting from the leg's measured rate as well (its course coming to
rest by ``T``) fell into it engaging 0.8 s in, the leg still swinging after its vent.
"""

import math

from .inputs import Measured, Reference

#: Errors below this engage without a blend, rad (the potentiometers' noise is ~0.1°).
NO_BLEND_BELOW_RAD = math.radians(0.5)
#: Shortest blend, s: bounds the blend's own acceleration (2 ẇ ṙ + ẅ e, ẇ up to 1.9/T) for
#: the smallest errors.  Longer is not safer: 0.2 s (about 2° off, 0.8 s into the ramp)
#: held the reference back long enough for the couple law to fall into the orbit.
MIN_BLEND_S = 0.05


def smoothstep5(u: float) -> tuple[float, float, float]:
    """The quintic smoothstep and its first two derivatives.

    Parameters
    ----------
    u : float
        Normalized time, clipped to [0, 1].

    Returns
    -------
    (float, float, float)
        ``w(u) = 10u³ − 15u⁴ + 6u⁵``, ``w'(u)`` and ``w''(u)``.
    """
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    u2 = u * u
    return (
        u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - u) ** 2,
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
    )


class EngageBlend:
    """Blends the reference from the posture at engagement (see the module notes).

    Parameters
    ----------
    rate_rad_per_s : float
        Mean rate at which the blend closes the largest joint error, rad/s, ≥ 0
        (0 = engage with a step, as the paper's law).
    """

    def __init__(self, rate_rad_per_s: float):
        self._q0: tuple[float, float] | None = None
        self._t_s = 0.0
        self._first = True
        self.duration_s = 0.0
        self.rate_rad_per_s = rate_rad_per_s

    @property
    def rate_rad_per_s(self) -> float:
        """Mean closing rate of the blend, rad/s (0 = no blend; setting 0 ends one)."""
        return self._rate

    @rate_rad_per_s.setter
    def rate_rad_per_s(self, value: float) -> None:
        value = float(value)
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f'rate_rad_per_s: must be finite and >= 0, got {value!r}')
        self._rate = value
        if value == 0.0:
            self.cancel()

    @property
    def active(self) -> bool:
        """True while a blend is under way."""
        return self._q0 is not None

    def start(self, reference: Reference, measured: Measured) -> None:
        """Commanding begins now.

        Parameters
        ----------
        reference : Reference
            The reference now (rad, rad/s, rad/s²).
        measured : Measured
            The leg now (rad; the rates are not used).
        """
        q0 = (measured.q_hip_rad, measured.q_knee_rad)
        error = max(abs(reference.q_hip_rad - q0[0]), abs(reference.q_knee_rad - q0[1]))
        self._t_s, self._first = 0.0, True
        if self._rate == 0.0 or not math.isfinite(error) or error < NO_BLEND_BELOW_RAD:
            self._q0, self.duration_s = None, 0.0
            return
        self._q0 = q0
        self.duration_s = max(error / self._rate, MIN_BLEND_S)

    def cancel(self) -> None:
        """End a blend under way: the reference is passed through from the next step."""
        self._q0 = None

    def reference(self, dt: float, reference: Reference) -> Reference:
        """The reference the law gets this step.

        Parameters
        ----------
        dt : float
            Time since the previous step, s (the first call after :meth:`start` is at
            ``t = 0``, whatever ``dt``).
        reference : Reference
            The gait reference now.

        Returns
        -------
        Reference
            The blend from the leg onto ``reference``; ``reference`` itself once
            the blend is over or when none is under way.
        """
        if self._q0 is None:
            return reference
        if self._first:
            self._first = False
        elif math.isfinite(dt) and dt > 0.0:
            self._t_s += dt
        u = self._t_s / self.duration_s
        if u >= 1.0:
            self._q0 = None
            return reference
        w, dw, ddw = smoothstep5(u)
        dw /= self.duration_s
        ddw /= self.duration_s**2
        r = reference
        e_h = r.q_hip_rad - self._q0[0]
        e_k = r.q_knee_rad - self._q0[1]
        return Reference(
            self._q0[0] + w * e_h,
            self._q0[1] + w * e_k,
            w * r.qd_hip_rad_s + dw * e_h,
            w * r.qd_knee_rad_s + dw * e_k,
            w * r.qdd_hip_rad_s2 + 2.0 * dw * r.qd_hip_rad_s + ddw * e_h,
            w * r.qdd_knee_rad_s2 + 2.0 * dw * r.qd_knee_rad_s + ddw * e_k,
        )
