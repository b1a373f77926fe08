"""Engaging the controller: a smooth blend from where the leg is onto the reference.

The controller starts commanding when its first inputs arrive, and again after an input
went stale (a stall, a dead node, a reset e-stop).  By then the gait reference has run on:
on the live graph ``gait_reference`` starts its ramp when its node starts, and the
controller, waiting for ``joint_states``, commands 0.5-1.5 s later, with the leg hanging
vented 10-20° from the reference.  Handed that error as a step, the couple law at the 2 s
cycle falls into a fast limit cycle on the regulators' slew limit (knee RMSE 14-15° on
the harness with the shipped rules, against 1.1-1.2° when it engages at the start of
the ramp; ``tests/sim/test_engage_late.py``).

:class:`EngageBlend` gives the law, for a time ``T``, the reference blended from the
posture measured when commanding began, ``q0``, with the quintic smoothstep
``w(u) = 10u³ − 15u⁴ + 6u⁵``, ``u = t/T``::

    q   = q0 + w (r − q0)
    q̇   = w ṙ + ẇ (r − q0)
    q̈   = w r̈ + 2 ẇ ṙ + ẅ (r − q0)

(``ẇ = w'(u)/T``, ``ẅ = w''(u)/T²``): position, rate and acceleration are continuous at
both ends (``w``, ``w'`` and ``w''`` are 0 at ``u = 0`` and 1, 0, 0 at ``u = 1``).
``T`` is the largest joint error at the start over ``engage_rate_rad_per_s``: a leg that
is already on the curve (a short stall) engages at once, a leg 15° off in 0.75 s at the
shipped 0.35 rad/s.
"""

import math

from .inputs import Measured, Reference

# Errors below this engage without a blend, rad (the potentiometers' noise is ~0.1°).
NO_BLEND_BELOW_RAD = math.radians(0.5)


def smoothstep5(u: float) -> tuple[float, float, float]:
    """``w(u) = 10u³ − 15u⁴ + 6u⁵`` and its first two derivatives, ``u`` clipped to [0, 1]."""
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

    def __init__(self, rate_rad_per_s: float = 0.35):
        self.rate_rad_per_s = rate_rad_per_s
        self._q0: tuple[float, float] | None = None
        self._t_s = 0.0
        self._first = True
        self.duration_s = 0.0

    @property
    def rate_rad_per_s(self) -> float:
        """Mean closing rate of the blend, rad/s (0 = no blend)."""
        return self._rate

    @rate_rad_per_s.setter
    def rate_rad_per_s(self, value: float) -> None:
        value = float(value)
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f'rate_rad_per_s: must be finite and >= 0, got {value!r}')
        self._rate = value

    @property
    def active(self) -> bool:
        """True while a blend is under way."""
        return self._q0 is not None

    def start(self, reference: Reference, measured: Measured) -> None:
        """Commanding begins now: the leg at ``measured``, the reference at ``reference``."""
        error = max(
            abs(reference.q_hip_rad - measured.q_hip_rad),
            abs(reference.q_knee_rad - measured.q_knee_rad),
        )
        self._t_s, self._first = 0.0, True
        if self._rate == 0.0 or not math.isfinite(error) or error < NO_BLEND_BELOW_RAD:
            self._q0, self.duration_s = None, 0.0
            return
        self._q0 = (measured.q_hip_rad, measured.q_knee_rad)
        self.duration_s = error / self._rate

    def cancel(self) -> None:
        """Drop a blend under way (the reference is passed through from now on)."""
        self._q0 = None

    def reference(self, dt: float, reference: Reference) -> Reference:
        """The reference the law gets this step; ``dt`` (s) since the previous step.

        The first call after :meth:`start` is at ``t = 0`` (the posture at engagement).
        """
        if self._q0 is None:
            return reference
        if self._first:
            self._first = False
        else:
            self._t_s += max(float(dt), 0.0)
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
