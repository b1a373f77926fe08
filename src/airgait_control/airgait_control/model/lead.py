"""The regulator-lag lead ``p + tau dp/dt``, its rate low-passed (ROS-free).

The electro-pneumatic regulators follow their set-point with a first-order lag ``tau``;
asking for ``p + tau dp/dt`` gives the pressure ``p`` at the muscle.  The rate is the
backward difference of the asked pressures through a first-order low-pass of time
constant ``filter_s``, so sensor noise in the feedback is not amplified without bound.
"""

from airgait_common.conventions import N_MUSCLES


class RegulatorLead:
    """The lead's state: the last pressures it was given and their filtered rate.

    Attributes
    ----------
    prev : tuple of float or None
        The pressures of the last call, Pa (None: none yet, the first rate is 0).
    rate : list of float
        The filtered rate of each pressure, Pa/s.
    """

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        """Forget the history (the next call starts from a zero rate)."""
        self.prev = None
        self.rate = [0.0] * N_MUSCLES

    def apply(self, pressures_pa, dt: float, tau_s: float, filter_s: float) -> list:
        """``p + tau_s * rate`` for each pressure (Pa, not clamped); ``dt`` in s (> 0)."""
        p = pressures_pa
        prev = self.prev if self.prev is not None else p
        alpha = dt / (dt + filter_s)
        rate = self.rate
        out = [0.0] * N_MUSCLES
        for i in range(N_MUSCLES):
            rate[i] += alpha * ((p[i] - prev[i]) / dt - rate[i])
            out[i] = p[i] + tau_s * rate[i]
        self.prev = p
        return out
