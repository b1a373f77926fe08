"""The gait reference over a prediction horizon, from one reference sample.

A predictive controller needs the reference ahead of now, but ``gait_reference`` publishes
one instant: phase ``s``, period ``T`` and the hip and knee position, rate and
acceleration.  The generator's reference is ``q = q0 + w (A θ(s) - q0)`` with the gait
curve ``θ`` (:mod:`.gait`), so the preview is::

    q(t + h)   = q   + g (θ(s + h/T) - θ(s))
    q̇(t + h)   = q̇   + g (θ'(s + h/T) - θ'(s)) / T
    q̈(t + h)   = q̈   + g (θ''(s + h/T) - θ''(s)) / T²

anchored on the sample itself (exact at ``h = 0``, whatever the start blend), with the
gain ``g = w A`` fitted by least squares to the sample's own position, rate and
acceleration over both joints (in angle units: rate × T/2π, acceleration × (T/2π)²).
In steady gait the preview is exact for constant period and amplitude; through a ramp
or a change of period or amplitude it carries the instantaneous values forward.

A reference that is not this curve (the fit leaves more than ``max_relative_residual`` of
the sample unexplained) is previewed by its Taylor expansion instead
(``q + q̇ h + q̈ h²/2``, rate and acceleration to match), and :attr:`last_on_curve` says so.
"""

import math

import numpy as np

from airgait_common.errors import InputError

from .gait import AMPLITUDE_MAX, DEFAULT_HIP, DEFAULT_KNEE, PERIOD_MAX_S, PERIOD_MIN_S

_TWO_PI = 2.0 * math.pi


class ReferencePreview:
    """Previews a gait reference sample over future times (SI units).

    Parameters
    ----------
    hip, knee : FourierCurve
        The curves ``gait_reference`` follows (default: its default curves).
    max_relative_residual : float
        Largest share of the sample (norm, angle units) the curve fit may leave
        unexplained before the Taylor preview is used.
    """

    def __init__(self, hip=DEFAULT_HIP, knee=DEFAULT_KNEE, max_relative_residual=0.2):
        self._curves = (hip, knee)
        self.max_relative_residual = float(max_relative_residual)
        self.last_gain = 0.0
        self.last_on_curve = False

    def preview(self, phase, period_s, q, qd, qdd, times_s):
        """Reference at ``times_s`` after the sample.

        Parameters
        ----------
        phase : float
            Gait phase of the sample, cycles.
        period_s : float
            Instantaneous gait period, s.
        q, qd, qdd : sequence of 2 float
            Hip and knee position (rad), rate (rad/s), acceleration (rad/s²) of the sample.
        times_s : ndarray, shape (n,)
            Times ahead of the sample, s (>= 0).

        Returns
        -------
        (ndarray, ndarray, ndarray)
            Position, rate and acceleration, each (n, 2), rad, rad/s, rad/s².

        Raises
        ------
        InputError
            If an input is not finite or the period is outside the gait's range.
        """
        values = (phase, period_s, *q, *qd, *qdd)
        if not all(map(math.isfinite, values)):
            raise InputError(f'non-finite reference sample: {values}')
        if not PERIOD_MIN_S * 0.5 <= period_s <= PERIOD_MAX_S * 2.0:
            raise InputError(f'reference period {period_s!r} s out of range')
        h = np.asarray(times_s, dtype=float)
        q0 = np.asarray(q, dtype=float)
        qd0 = np.asarray(qd, dtype=float)
        qdd0 = np.asarray(qdd, dtype=float)
        c_t = period_s / _TWO_PI
        s = phase + h / period_s
        now = [curve.evaluate(phase) for curve in self._curves]
        # Least-squares gain g of the sample against the curve, in angle units.
        a = np.array([[th, d1 / _TWO_PI, d2 / _TWO_PI**2] for th, d1, d2 in now])
        b = np.column_stack((q0, qd0 * c_t, qdd0 * c_t * c_t))
        aa = float(np.sum(a * a))
        g = float(np.sum(a * b)) / aa if aa > 0.0 else 0.0
        g = min(max(g, 0.0), AMPLITUDE_MAX)
        scale = math.sqrt(float(np.sum(b * b)))
        resid = math.sqrt(float(np.sum((b - g * a) ** 2)))
        on_curve = scale < 1e-3 or resid <= self.max_relative_residual * scale
        self.last_gain, self.last_on_curve = g, on_curve
        n = h.shape[0]
        pos = np.empty((n, 2))
        vel = np.empty((n, 2))
        acc = np.empty((n, 2))
        if not on_curve:
            hh = h[:, None]
            pos[:] = q0 + qd0 * hh + 0.5 * qdd0 * hh * hh
            vel[:] = qd0 + qdd0 * hh
            acc[:] = qdd0
            return pos, vel, acc
        inv_t = 1.0 / period_s
        for j, curve in enumerate(self._curves):
            th, d1, d2 = curve.evaluate_batch(s)
            th0, d10, d20 = now[j]
            pos[:, j] = q0[j] + g * (th - th0)
            vel[:, j] = qd0[j] + g * inv_t * (d1 - d10)
            acc[:, j] = qdd0[j] + g * inv_t * inv_t * (d2 - d20)
        return pos, vel, acc
