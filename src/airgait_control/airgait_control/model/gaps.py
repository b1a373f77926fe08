"""Bridging short input gaps: the gait reference carried on, the joint angles predicted.

A late message is not a reason to stop the loop: the gait reference is a known smooth
periodic curve, and the leg follows it.  Both bridges are bounded in time by the
controller (``reference_carry_s``, ``joint_prediction_s``); past them the input is stale
and the controller commands nothing.

Reference (:class:`ReferenceCarrier`)
    The steady gait of :mod:`airgait_control.model.gait` is ``q = A·θ(s)`` with the
    shipped curves θ, the phase ``s`` advancing at ``1/T``.  From each sample the carrier
    fits the amplitude ``A`` (least squares over both joints) and checks the sample
    against ``A·θ(s)`` and ``A·θ'(s)/T``; when it fits, a gap of ``h`` seconds is
    bridged with the curve itself at ``s + h/T``: exact for a steady gait, whatever
    ``h``.  A sample that does not fit (the start ramp, an amplitude change in progress,
    another curve) is carried on by its Taylor expansion ``q + q̇h + q̈h²/2``, which is
    accurate to 0.13° at the knee for 20 ms at the 1 s cycle but 2° for 50 ms
    (``tests/model/test_gaps.py``), so the controller then bridges at most
    ``TAYLOR_CARRY_S``.

Joint angles (:func:`predict_angles`)
    The leg is assumed to keep its tracking error through the gap: ``q̂(t+h) =
    q_ref(t+h) − (q_ref(t) − q(t))``.  The prediction error is the change of the
    tracking error over ``h``: on the harness (lockstep, shipped safety rules) at the 2 s
    cycle at most 1.5° for a 20 ms gap and 3.5° for 50 ms, where holding the last sample
    would be off by 4.6° and 11.1° (``tests/sim/test_gap_bridging.py``).  The bound grows
    with the tracking error's own rate, so keep ``joint_prediction_s`` short where the
    law misses by several degrees (the couple law at the 1 s cycle).
"""

import math
from typing import NamedTuple

from airgait_control.model.gait_curves import DEFAULT_HIP, DEFAULT_KNEE

# A sample "is the shipped curve" within these residuals (the reference node publishes
# doubles of the same curve: the residual of a steady gait is rounding, ~1e-15).
FIT_TOL_RAD = 1e-3
FIT_TOL_RAD_S = 1e-2
# Longest gap bridged by the Taylor expansion when the sample is not the shipped curve.
TAYLOR_CARRY_S = 0.02


class ReferencePoint(NamedTuple):
    """One gait reference sample: phase (cycles), period (s), angles, rates, accelerations."""

    phase: float
    period_s: float
    q: tuple
    qd: tuple
    qdd: tuple


class ReferenceCarrier:
    """Carries the last gait reference sample on through a gap (see the module notes)."""

    def __init__(self, hip=DEFAULT_HIP, knee=DEFAULT_KNEE):
        self._curves = (hip, knee)
        self.last = None
        self.amplitude = None  # fitted A of the last sample, None if it did not fit

    @property
    def on_curve(self):
        """True when the last sample is the shipped curve (a gap is bridged exactly)."""
        return self.amplitude is not None

    def observe(self, ref):
        """Take a new sample (:class:`ReferencePoint`); fit its amplitude."""
        self.last = ref
        self.amplitude = None
        if not (math.isfinite(ref.phase) and math.isfinite(ref.period_s) and ref.period_s > 0.0):
            return
        th = [c.evaluate(ref.phase) for c in self._curves]
        den = th[0][0] ** 2 + th[1][0] ** 2
        if den < 1e-9:
            return
        amp = (ref.q[0] * th[0][0] + ref.q[1] * th[1][0]) / den
        rate = 1.0 / ref.period_s
        for j in (0, 1):
            if (
                abs(ref.q[j] - amp * th[j][0]) > FIT_TOL_RAD
                or abs(ref.qd[j] - amp * th[j][1] * rate) > FIT_TOL_RAD_S
            ):
                return
        self.amplitude = amp

    def max_carry_s(self, limit_s):
        """How long (s) the last sample may be carried on, given the controller's limit."""
        return limit_s if self.on_curve else min(limit_s, TAYLOR_CARRY_S)

    def carry(self, h_s):
        """The reference ``h_s`` seconds after the last sample (:class:`ReferencePoint`)."""
        ref = self.last
        if self.amplitude is None:
            q = tuple(ref.q[j] + ref.qd[j] * h_s + 0.5 * ref.qdd[j] * h_s * h_s for j in (0, 1))
            qd = tuple(ref.qd[j] + ref.qdd[j] * h_s for j in (0, 1))
            phase = (ref.phase + h_s / ref.period_s) % 1.0
            return ReferencePoint(phase, ref.period_s, q, qd, ref.qdd)
        rate = 1.0 / ref.period_s
        phase = (ref.phase + h_s * rate) % 1.0
        amp = self.amplitude
        q, qd, qdd = [], [], []
        for curve in self._curves:
            th, th_s, th_ss = curve.evaluate(phase)
            q.append(amp * th)
            qd.append(amp * th_s * rate)
            qdd.append(amp * th_ss * rate * rate)
        return ReferencePoint(phase, ref.period_s, tuple(q), tuple(qd), tuple(qdd))


def predict_angles(q_meas, q_ref_then, q_ref_now):
    """Joint angles (rad) now, from the last sample and the reference then and now.

    Parameters
    ----------
    q_meas : sequence of 2 float
        The last measured ``(hip, knee)``, rad.
    q_ref_then : sequence of 2 float
        The reference when that sample was taken, rad.
    q_ref_now : sequence of 2 float
        The reference now, rad.

    Returns
    -------
    tuple of 2 float
        ``q_ref_now − (q_ref_then − q_meas)``: the leg keeps its tracking error.
    """
    return tuple(q_ref_now[j] - (q_ref_then[j] - q_meas[j]) for j in (0, 1))
