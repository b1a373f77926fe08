"""Every safety rule between a pressure command and a regulator, in one place (ROS-free).

A patient wears the orthosis: each rule here decides what force reaches their leg.

* A command must have exactly six finite values; otherwise it is dropped (counted)
  and the last safe set-point is kept.
* Every value is clamped to ``[0, max_pressure_pa]`` of its muscle (counted).
* Set-points move at most ``max_slew_pa_per_s`` (optional), so a jump in the command
  becomes a ramp at the regulator.
* Watchdog: when no valid command arrived for ``watchdog_timeout_s``, all six go to the
  safe (vent) pressure until valid commands resume.
* Emergency stop: :meth:`CommandGuard.latch_estop` (soft joint limit, open wire, device
  error) vents all six and ignores every command until :meth:`CommandGuard.reset_estop`.

Time enters as ``now_s`` (monotonic seconds) so the rules are testable without ROS.
"""

import math

N_CHANNELS = 6


class CommandGuard:
    """Turns untrusted pressure commands into safe regulator set-points.

    Parameters
    ----------
    max_pressure_pa : float or sequence of 6 float
        Highest set-point per muscle, Pa.
    safe_pressure_pa : float
        Vent pressure used by the watchdog and the emergency stop, Pa.
    watchdog_timeout_s : float
        Longest silence (s) tolerated between valid commands.
    max_slew_pa_per_s : float, optional
        Rate limit of each set-point, Pa/s; ``None`` or 0 disables it.
    min_pressure_pa : float
        Lowest set-point, Pa (regulators cannot make vacuum: default 0).
    """

    def __init__(self, max_pressure_pa, safe_pressure_pa=0.0, watchdog_timeout_s=0.05,
                 max_slew_pa_per_s=None, min_pressure_pa=0.0):
        if isinstance(max_pressure_pa, (int, float)):
            max_pressure_pa = (float(max_pressure_pa),) * N_CHANNELS
        self.max_pa = tuple(float(v) for v in max_pressure_pa)
        if len(self.max_pa) != N_CHANNELS:
            raise ValueError(f'max_pressure_pa: expected {N_CHANNELS} values, '
                             f'got {len(self.max_pa)}')
        self.min_pa = float(min_pressure_pa)
        for v in self.max_pa:
            if not (math.isfinite(v) and v > self.min_pa):
                raise ValueError(f'max_pressure_pa: each value must be finite and > '
                                 f'min_pressure_pa ({self.min_pa}), got {v!r}')
        self.safe_pa = float(safe_pressure_pa)
        if not (math.isfinite(self.safe_pa) and self.min_pa <= self.safe_pa <= min(self.max_pa)):
            raise ValueError(f'safe_pressure_pa: must lie within [{self.min_pa}, '
                             f'{min(self.max_pa)}] Pa, got {safe_pressure_pa!r}')
        if not (math.isfinite(watchdog_timeout_s) and watchdog_timeout_s > 0.0):
            raise ValueError(f'watchdog_timeout_s: must be > 0, got {watchdog_timeout_s!r}')
        self.timeout_s = float(watchdog_timeout_s)
        self.slew = float(max_slew_pa_per_s) if max_slew_pa_per_s else 0.0
        if not (math.isfinite(self.slew) and self.slew >= 0.0):
            raise ValueError(f'max_slew_pa_per_s: must be >= 0, got {max_slew_pa_per_s!r}')
        self.setpoints = (self.safe_pa,) * N_CHANNELS
        self._target = self.setpoints
        self._last_valid_s = None
        self._last_out_s = None
        self.dropped = 0
        self.clamped = 0
        self.watchdog_trips = 0
        self.estop_reason = None
        self.vented = True

    def accept(self, pressures, now_s):
        """Offer a command; return ``None`` if taken, else why it was dropped."""
        if self.estop_reason is not None:
            self.dropped += 1
            return f'emergency stop latched ({self.estop_reason})'
        try:
            values = tuple(float(v) for v in pressures)
        except (TypeError, ValueError):
            self.dropped += 1
            return 'command is not a sequence of numbers'
        if len(values) != N_CHANNELS:
            self.dropped += 1
            return f'command has {len(values)} values, expected {N_CHANNELS}'
        if not all(map(math.isfinite, values)):
            self.dropped += 1
            return 'command has a non-finite value'
        target = []
        clamped = False
        for v, hi in zip(values, self.max_pa, strict=True):
            if v > hi:
                v, clamped = hi, True
            elif v < self.min_pa:
                v, clamped = self.min_pa, True
            target.append(v)
        if clamped:
            self.clamped += 1
        self._target = tuple(target)
        self._last_valid_s = now_s
        return None

    def update(self, now_s):
        """Advance to ``now_s`` and return the six set-points to write (Pa)."""
        if self.estop_reason is not None:
            target = (self.safe_pa,) * N_CHANNELS
            vent = True
        elif self._last_valid_s is None or now_s - self._last_valid_s > self.timeout_s:
            if not self.vented and self._last_valid_s is not None:
                self.watchdog_trips += 1
            target = (self.safe_pa,) * N_CHANNELS
            vent = True
        else:
            target = self._target
            vent = False
        if vent or not self.slew or self._last_out_s is None:
            # Venting is never slowed down: releasing force is the safe direction.
            out = target
        else:
            step = self.slew * max(now_s - self._last_out_s, 0.0)
            out = tuple(min(max(t, s - step), s + step)
                        for t, s in zip(target, self.setpoints, strict=True))
        self.vented = vent
        self._last_out_s = now_s
        self.setpoints = out
        return out

    def latch_estop(self, reason):
        """Vent all six and ignore commands until :meth:`reset_estop`."""
        if self.estop_reason is None:
            self.estop_reason = str(reason)

    def reset_estop(self):
        """Clear a latched emergency stop; commands are needed again before anything moves."""
        self.estop_reason = None
        self._last_valid_s = None
        self._target = (self.safe_pa,) * N_CHANNELS


def within_soft_limits(q_hip, q_knee, limits):
    """Return ``None`` if both angles (rad) are inside ``limits``, else the violation.

    ``limits`` is ``(hip_min, hip_max, knee_min, knee_max)`` in rad.
    """
    hip_min, hip_max, knee_min, knee_max = limits
    if not (math.isfinite(q_hip) and math.isfinite(q_knee)):
        return 'non-finite joint angle'
    if not hip_min <= q_hip <= hip_max:
        return f'hip angle {math.degrees(q_hip):.1f} deg outside soft limits'
    if not knee_min <= q_knee <= knee_max:
        return f'knee angle {math.degrees(q_knee):.1f} deg outside soft limits'
    return None
