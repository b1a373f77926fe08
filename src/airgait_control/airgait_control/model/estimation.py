"""State estimation from potentiometer samples (time enters as dt)."""

import math


class VelocityEstimator:
    """Joint rates from sampled angles: backward difference through a first-order low-pass.

    Parameters
    ----------
    cutoff_hz : float
        Low-pass cut-off, Hz.  Potentiometer noise differentiated at 1 kHz is large, so
        the rate estimate is smoothed; the cost is a lag of about ``1/(2π cutoff)`` s.
    n : int
        Number of joints.
    """

    def __init__(self, cutoff_hz=20.0, n=2):
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
            raise ValueError(f'cutoff_hz: must be > 0, got {cutoff_hz!r}')
        self._tau = 1.0 / (2.0 * math.pi * cutoff_hz)
        self._n = n
        self.reset()

    def reset(self):
        """Forget the history; the next sample starts at zero rate."""
        self._last = None
        self.rates = (0.0,) * self._n

    def update(self, angles, dt):
        """Feed a new sample ``angles`` (rad) taken ``dt`` (s) after the previous one.

        Returns the filtered rates (rad/s).  A non-positive or non-finite ``dt`` (a
        repeated or out-of-order sample) leaves the estimate unchanged.
        """
        if self._last is None:
            self._last = tuple(angles)
            return self.rates
        if not (dt > 0.0 and math.isfinite(dt)):
            return self.rates
        alpha = dt / (dt + self._tau)
        self.rates = tuple(
            v + alpha * ((a - b) / dt - v)
            for v, a, b in zip(self.rates, angles, self._last, strict=True)
        )
        self._last = tuple(angles)
        return self.rates
