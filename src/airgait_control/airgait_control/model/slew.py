"""The bridge's set-point slew limit, applied by the controller itself (ROS-free).

hw_bridge passes each set-point at most ``max_slew_pa_per_s`` per second.  A controller
that asks for faster changes gets a different pressure than it planned for, and with a
delay in the loop that mismatch can destabilize it.  Each controller therefore limits its
own commands to the same rate, so what it sends is what the regulators are told, and its
state (lag compensator, regulator model) follows what was sent.
"""

import math

from airgait_common.errors import ConfigError, InputError


class SlewLimiter:
    """Limits each command to move at most ``max_slew_pa_per_s * dt`` from the last one sent.

    Parameters
    ----------
    max_slew_pa_per_s : float
        Rate limit, Pa/s; 0 disables it.

    Attributes
    ----------
    last_limited : tuple of bool
        Which of the last command's values were held back.
    """

    def __init__(self, max_slew_pa_per_s: float = 0.0):
        rate = float(max_slew_pa_per_s)
        if not (math.isfinite(rate) and rate >= 0.0):
            raise ConfigError(f'max_slew_pa_per_s: must be >= 0, got {max_slew_pa_per_s!r}')
        self.max_slew_pa_per_s = rate
        self.reset()

    def reset(self):
        """Forget the last command (call when commanding resumes: nothing to ramp from)."""
        self._sent = None
        self._base = None
        self._step = 0.0
        self.last_limited = (False,) * 6

    def limit(self, pressures_pa, dt: float) -> tuple:
        """The command to send this step (Pa), within the rate of the last one sent.

        Raises
        ------
        InputError
            If ``dt`` is not a positive finite time (s).
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise InputError(f'dt: must be > 0, got {dt!r}')
        self._base = self._sent
        self._step = self.max_slew_pa_per_s * dt
        return self._apply(pressures_pa)

    @property
    def base_pa(self):
        """The command this step is limited against (the last one sent), Pa, or None."""
        return self._base

    @property
    def step_pa(self) -> float:
        """The largest change of the current step, Pa (0: no limit)."""
        return self._step if self.max_slew_pa_per_s else 0.0

    def replace(self, pressures_pa) -> tuple:
        """Limit a command that replaces this step's (same base and step as :meth:`limit`)."""
        return self._apply(pressures_pa)

    def record(self, pressures_pa):
        """Take ``pressures_pa`` (Pa) as this step's command: another law sent it.

        A law that wraps this one (the predictive law) and sends something else records
        it, so the next step's limit starts from what the regulators were told.
        """
        self._sent = tuple(float(v) for v in pressures_pa)

    def _apply(self, pressures_pa):
        cmd = tuple(pressures_pa)
        base = self._base
        if not self.max_slew_pa_per_s or base is None:
            self.last_limited = (False,) * len(cmd)
        else:
            step = self._step
            out = tuple(min(max(c, b - step), b + step) for c, b in zip(cmd, base, strict=True))
            self.last_limited = tuple(o != c for o, c in zip(out, cmd, strict=True))
            cmd = out
        self._sent = cmd
        return cmd
