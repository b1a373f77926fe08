"""Every safety rule between a pressure command and a regulator, in one place (ROS-free).

A patient wears the orthosis: each rule here decides what force reaches their leg.

Commands (:class:`CommandGuard`)
    * A command must be exactly six finite real numbers; otherwise it is dropped
      (counted, the reason kept) and the last safe set-point is kept.
    * Every value is clamped to ``[min_pressure_pa, max_pressure_pa]`` of its muscle
      (counted).
    * A command must come from a fresh sample (optional, where the caller knows when the
      sample it was computed from was taken): not from the future, not older than
      ``max_command_age_s``, not stamped before the last command taken, and not from a
      sample taken before a command loss (the watchdog's expiry), an e-stop's reset or a
      disarm.  A command that arrives late (a stall, a queue, a link that comes back)
      cannot pressurize the leg again on what it was like before (docs/safety.md, H2).
    * Set-points rise or fall at most ``max_slew_pa_per_s`` (optional), so a jump in the
      command becomes a ramp at the regulator; venting is never slowed down.
    * Command loss: the last set-points hold for ``watchdog_timeout_s`` after the last
      valid command; then all six go to the safe (vent) pressure, at once or, with
      ``loss_ramp_pa_per_s``, down a bounded ramp that reaches it within
      ``max_pressure_pa / loss_ramp_pa_per_s`` (the hazard analysis that chooses between
      them: docs/safety.md, H2).  Valid commands resuming during the ramp
      take over from where it is (slew limited).
    * Emergency stop: :meth:`CommandGuard.latch_estop` vents all six and drops every
      command until :meth:`CommandGuard.reset_estop`; after a reset nothing moves before
      a new valid command arrives.

Readings (:class:`SensorInterlock`), each of which latches the emergency stop
    * a potentiometer voltage at (or beyond) an ADC rail: open wire, broken wiper or short;
    * a joint angle outside the soft limits (:func:`within_soft_limits`);
    * a non-finite voltage or angle.

Device failures latch the emergency stop as well (hw_bridge calls
:meth:`CommandGuard.latch_estop`): a device error (unplugged, too many lost frames, a
fault the DAQ reports), and the device's own watchdog expiring while the bridge is active
(the link went silent; resuming would jump back to the old set-points).

Time enters as ``now_s`` (monotonic seconds) so the rules are testable without ROS.
"""

import math
import numbers
from typing import NamedTuple

from airgait_common.conventions import JOINTS

N_CHANNELS = 6
# Slack (s) of the future-stamp rule for the conversion of a stamp to the guard's clock
# (two clock readings apart).  The stamp and the check are on the same host's clock.
STAMP_TOLERANCE_S = 0.001


class SampleTime(NamedTuple):
    """When the joint sample a command was computed from was taken.

    Attributes
    ----------
    steady_s : float
        On the guard's clock (that of ``now_s``), s: for the age, future and loss rules.
    stamp_s : float
        The command's stamp as sent, on the clock that stamped it, s: for the order rule,
        so the jitter of converting it cannot put two commands out of order.
    """

    steady_s: float
    stamp_s: float


def _is_number(value):
    """Return True for a real number that is not a bool (``True`` is no pressure)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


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
    max_step_dt_s : float, optional
        Longest time step (s) the slew limit credits to one :meth:`update`; a loop that
        stalled longer still ramps at the limit instead of jumping. Default:
        ``watchdog_timeout_s``.
    loss_ramp_pa_per_s : float
        After the watchdog time without a valid command, each set-point falls to the safe
        pressure at this rate (Pa/s, timed from the watchdog's expiry, however late the
        updates come); 0 (default) vents at once.
    max_command_age_s : float
        Oldest sample (s, at arrival) a command offered with its sample time may come from.

    Attributes
    ----------
    setpoints : tuple of 6 float
        The set-points returned by the last :meth:`update`, Pa.
    accepted, dropped, clamped, stale, watchdog_trips : int
        Counts of valid commands, dropped commands, commands with at least one clamped
        value, commands dropped for their sample's time (a part of ``dropped``), and
        transitions from commanding to watchdog vent.
    last_problem : str or None
        Why the last dropped command was dropped.
    last_clamped : tuple of 6 bool
        Which values of the last valid command were clamped.
    estop_reason : str or None
        Why the emergency stop is latched (``None``: not latched).
    vented : bool
        True when the last :meth:`update` vented (watchdog, e-stop or no command yet).
    slew_limited : bool
        True when the last :meth:`update` held a set-point back at the slew limit.
    ramping : bool
        True when the last :meth:`update` was on the command-loss ramp, not yet at safe.
    """

    def __init__(
        self,
        max_pressure_pa,
        safe_pressure_pa=0.0,
        watchdog_timeout_s=0.05,
        max_slew_pa_per_s=None,
        min_pressure_pa=0.0,
        max_step_dt_s=None,
        loss_ramp_pa_per_s=0.0,
        max_command_age_s=0.1,
    ):
        if _is_number(max_pressure_pa):
            max_pressure_pa = (float(max_pressure_pa),) * N_CHANNELS
        self.max_pa = tuple(float(v) for v in max_pressure_pa)
        if len(self.max_pa) != N_CHANNELS:
            raise ValueError(
                f'max_pressure_pa: expected {N_CHANNELS} values, got {len(self.max_pa)}'
            )
        self.min_pa = float(min_pressure_pa)
        if not (math.isfinite(self.min_pa) and self.min_pa >= 0.0):
            raise ValueError(f'min_pressure_pa: must be finite and >= 0, got {min_pressure_pa!r}')
        for v in self.max_pa:
            if not (math.isfinite(v) and v > self.min_pa):
                raise ValueError(
                    f'max_pressure_pa: each value must be finite and > '
                    f'min_pressure_pa ({self.min_pa}), got {v!r}'
                )
        self.safe_pa = float(safe_pressure_pa)
        if not (math.isfinite(self.safe_pa) and self.min_pa <= self.safe_pa <= min(self.max_pa)):
            raise ValueError(
                f'safe_pressure_pa: must lie within [{self.min_pa}, '
                f'{min(self.max_pa)}] Pa, got {safe_pressure_pa!r}'
            )
        if not (math.isfinite(watchdog_timeout_s) and watchdog_timeout_s > 0.0):
            raise ValueError(f'watchdog_timeout_s: must be > 0, got {watchdog_timeout_s!r}')
        self.timeout_s = float(watchdog_timeout_s)
        self.slew = float(max_slew_pa_per_s) if max_slew_pa_per_s else 0.0
        if not (math.isfinite(self.slew) and self.slew >= 0.0):
            raise ValueError(f'max_slew_pa_per_s: must be >= 0, got {max_slew_pa_per_s!r}')
        step = self.timeout_s if max_step_dt_s is None else float(max_step_dt_s)
        if not (math.isfinite(step) and step > 0.0):
            raise ValueError(f'max_step_dt_s: must be > 0, got {max_step_dt_s!r}')
        self.max_step_dt_s = step
        ramp = float(loss_ramp_pa_per_s or 0.0)
        if not (math.isfinite(ramp) and ramp >= 0.0):
            raise ValueError(f'loss_ramp_pa_per_s: must be >= 0, got {loss_ramp_pa_per_s!r}')
        self.loss_ramp = ramp
        age = float(max_command_age_s)
        if not (math.isfinite(age) and age > 0.0):
            raise ValueError(f'max_command_age_s: must be > 0, got {max_command_age_s!r}')
        self.max_age_s = age
        self._last_stamp_s = None  # stamp of the last command taken, s (its own clock)
        self._fresh_after_s = None  # samples before this (disarm, reset) are refused, s
        self._loss = None  # (set-points at the watchdog's expiry, its time)
        self.ramping = False
        self.setpoints = self.vent_setpoints
        self._target = self.setpoints
        self._last_valid_s = None
        self._last_out_s = None
        self.accepted = 0
        self.dropped = 0
        self.clamped = 0
        self.stale = 0
        self.watchdog_trips = 0
        self.last_problem = None
        self.last_clamped = (False,) * N_CHANNELS
        self.estop_reason = None
        self.vented = True
        self.slew_limited = False

    @property
    def vent_setpoints(self):
        """The six safe (vent) set-points, Pa."""
        return (self.safe_pa,) * N_CHANNELS

    @property
    def last_valid_s(self):
        """Time (s) of the last valid command, ``None`` if none since start, reset or disarm."""
        return self._last_valid_s

    def reject(self, reason):
        """Count a command dropped for a reason decided outside (e.g. bridge not active)."""
        self.dropped += 1
        self.last_problem = str(reason)
        return self.last_problem

    def accept(self, pressures, now_s, sample=None):
        """Offer a command; return ``None`` if taken, else why it was dropped.

        Parameters
        ----------
        pressures : sequence of 6 float
            The command as it arrived, Pa (checked here).
        now_s : float
            Its arrival, s (the clock of :meth:`update`).
        sample : SampleTime, optional
            When the joint sample the command was computed from was taken.  hw_bridge,
            sim_plant and the harness always give it; without it the stamp rules are not
            applied.
        """
        if self.estop_reason is not None:
            return self.reject(f'emergency stop latched ({self.estop_reason})')
        if isinstance(pressures, (str, bytes)):
            return self.reject('command is not a sequence of numbers')
        try:
            values = tuple(pressures)
        except TypeError:
            return self.reject('command is not a sequence of numbers')
        if len(values) != N_CHANNELS:
            return self.reject(f'command has {len(values)} values, expected {N_CHANNELS}')
        if not all(map(_is_number, values)):
            return self.reject('command is not a sequence of numbers')
        values = tuple(float(v) for v in values)
        if not all(map(math.isfinite, values)):
            return self.reject('command has a non-finite value')
        if sample is not None:
            sample_s, stamp_s = float(sample.steady_s), float(sample.stamp_s)
            problem = self._stamp_problem(sample_s, stamp_s, now_s)
            if problem is not None:
                self.stale += 1
                return self.reject(problem)
            self._last_stamp_s = stamp_s
        target = []
        mask = []
        for v, hi in zip(values, self.max_pa, strict=True):
            clipped = min(max(v, self.min_pa), hi)
            mask.append(clipped != v)
            target.append(clipped)
        self.last_clamped = tuple(mask)
        if any(mask):
            self.clamped += 1
        self.accepted += 1
        self._target = tuple(target)
        self._last_valid_s = now_s
        return None

    def _stamp_problem(self, sample_s, stamp_s, now_s):
        """Why a command from a sample taken at ``sample_s`` cannot be taken now, or None."""
        if not (math.isfinite(sample_s) and math.isfinite(stamp_s)):
            return 'command stamp is not a finite time'
        age_s = now_s - sample_s
        if age_s < -STAMP_TOLERANCE_S:
            return f'command stamped {-age_s * 1e3:.1f} ms in the future'
        if age_s > self.max_age_s:
            return (
                f'stale command: its sample is {age_s * 1e3:.0f} ms old '
                f'(limit {self.max_age_s * 1e3:.0f} ms)'
            )
        last = self._last_stamp_s
        # Stamped further back than any command may be old, yet fresh by its age: the
        # stamping clock stepped back, and the order starts anew from this command.
        if last is not None and 0.0 < last - stamp_s <= self.max_age_s:
            return (
                f'command out of order: stamped {(last - stamp_s) * 1e3:.1f} ms before '
                'the last command taken'
            )
        if self._last_valid_s is not None and now_s - self._last_valid_s > self.timeout_s:
            expiry_s = self._note_loss()
            if sample_s < expiry_s:
                return (
                    f'command from a sample {(expiry_s - sample_s) * 1e3:.1f} ms before '
                    'the command loss: waiting for one from a fresh sample'
                )
        fresh_s = self._fresh_after_s
        if fresh_s is not None and sample_s < fresh_s:
            return (
                f'command from a sample {(fresh_s - sample_s) * 1e3:.1f} ms before the '
                'guard was disarmed or its e-stop reset: waiting for one from a fresh sample'
            )
        return None

    def _note_loss(self):
        """Count the watchdog's expiry once (here or in :meth:`update`); its time, s."""
        if self._loss is None:
            self.watchdog_trips += 1
            self._loss = (self.setpoints, self._last_valid_s + self.timeout_s)
        return self._loss[1]

    def update(self, now_s):
        """Advance to ``now_s`` and return the six set-points to write (Pa)."""
        ramping = False
        if self.estop_reason is not None or self._last_valid_s is None:
            target = self.vent_setpoints
            vent = True
        elif now_s - self._last_valid_s > self.timeout_s:
            self._note_loss()
            target = self._loss_ramp(now_s) if self.loss_ramp else self.vent_setpoints
            vent = target == self.vent_setpoints
            ramping = not vent
        else:
            self._loss = None
            target = self._target
            vent = False
        if vent or ramping or not self.slew:
            # Venting is never slowed down: releasing force is the safe direction.
            out = target
        else:
            if self._last_out_s is None:
                # The first update: the outputs are where the guard started them (vented),
                # and there is no time to credit, so a command taken before it (the
                # commander already publishing at activation) ramps from there.
                dt = 0.0
            else:
                dt = min(max(now_s - self._last_out_s, 0.0), self.max_step_dt_s)
            step = self.slew * dt
            out = tuple(
                min(max(t, s - step), s + step)
                for t, s in zip(target, self.setpoints, strict=True)
            )
        self.vented = vent
        self.slew_limited = out != target
        self.ramping = ramping
        self._last_out_s = now_s
        self.setpoints = out
        return out

    def _loss_ramp(self, now_s):
        """Set-points on the command-loss ramp: from those at expiry toward safe, by time."""
        held, t_expiry = self._loss
        fall = self.loss_ramp * max(now_s - t_expiry, 0.0)
        safe = self.safe_pa
        return tuple(max(safe, p - fall) if p >= safe else min(safe, p + fall) for p in held)

    def disarm(self):
        """Vent from the next :meth:`update` on, until a new valid command arrives.

        A command from a sample taken before the last :meth:`update` is refused from now
        on (where the caller gives sample times).
        """
        self._fresh_after_s = self._last_out_s
        self._last_valid_s = None
        self._target = self.vent_setpoints
        self.setpoints = self.vent_setpoints
        self.vented = True
        self.ramping = False
        self._loss = None

    def latch_estop(self, reason):
        """Vent all six and ignore commands until :meth:`reset_estop`; keep the first reason."""
        if self.estop_reason is None:
            self.estop_reason = str(reason)
        self.disarm()

    def reset_estop(self):
        """Clear a latched emergency stop; commands are needed again before anything moves.

        Only a command from a sample taken after the last :meth:`update` (where the caller
        gives sample times): the reset checked a reading from then on.
        """
        self.estop_reason = None
        self._fresh_after_s = self._last_out_s
        self.disarm()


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


def at_adc_rail(volts, rail_low_v, rail_high_v):
    """Return ``None`` if each potentiometer voltage lies strictly between the rails.

    Otherwise return why: a wiper reading at (or beyond) a rail means an open wire, a
    broken wiper or a short, and the angle computed from it is meaningless.
    """
    for name, v in zip(JOINTS, volts, strict=True):
        if not math.isfinite(v):
            return f'{name} potentiometer reading is not finite'
        if v <= rail_low_v or v >= rail_high_v:
            return (
                f'{name} potentiometer at the ADC rail ({v:.3f} V, valid '
                f'{rail_low_v:g}..{rail_high_v:g} V): open wire or short'
            )
    return None


class SensorInterlock:
    """The checks every potentiometer reading passes; a failed check latches the e-stop.

    Parameters
    ----------
    soft_limits_rad : sequence of 4 float
        ``(hip_min, hip_max, knee_min, knee_max)``, rad.
    rail_low_v, rail_high_v : float
        A reading at or below ``rail_low_v`` or at or above ``rail_high_v`` (V) counts as
        an ADC rail (open wire or short).
    """

    def __init__(self, soft_limits_rad, rail_low_v, rail_high_v):
        limits = tuple(float(v) for v in soft_limits_rad)
        if len(limits) != 4 or not all(map(math.isfinite, limits)):
            raise ValueError(f'soft limits: expected 4 finite angles (rad), got {limits!r}')
        if not (limits[0] < limits[1] and limits[2] < limits[3]):
            raise ValueError(
                f'soft limits: each minimum must be below its maximum, got '
                f'hip {limits[0]:g}..{limits[1]:g}, knee {limits[2]:g}..'
                f'{limits[3]:g} rad'
            )
        low, high = float(rail_low_v), float(rail_high_v)
        if not (math.isfinite(low) and math.isfinite(high) and 0.0 <= low < high):
            raise ValueError(
                f'ADC rails: need 0 <= rail_low_v < rail_high_v, got '
                f'{rail_low_v!r}, {rail_high_v!r}'
            )
        self.soft_limits_rad = limits
        self.rail_low_v = low
        self.rail_high_v = high

    def check_volts(self, volts):
        """Return ``None`` or why the raw reading (V) cannot be trusted."""
        return at_adc_rail(volts, self.rail_low_v, self.rail_high_v)

    def check(self, volts, angles):
        """Return ``None`` if the reading (V) and its angles (rad) are safe, else why not."""
        return self.check_volts(volts) or within_soft_limits(*angles, self.soft_limits_rad)


class SafetyLayer:
    """The command guard and the sensor interlock as one simulated loop applies them.

    sim_plant and the offline harness step this object exactly as hw_bridge steps its
    guard and interlock: commands are offered as they arrive, every potentiometer reading
    is checked (a failed check latches the e-stop), and the set-points are updated at the
    safety configuration's update rate.

    Parameters
    ----------
    guard : CommandGuard
        Built by :meth:`airgait_common.safety_config.SafetyConfig.guard`.
    interlock : SensorInterlock
        Built by :meth:`airgait_common.safety_config.SafetyConfig.interlock`.
    pot_volts : callable
        ``pot_volts(angles_rad) -> volts``: what the potentiometers would read (V) at the
        two joint angles (the calibration's inverse), so the ADC-rail check sees volts.
    """

    def __init__(self, guard, interlock, pot_volts):
        self.guard = guard
        self.interlock = interlock
        self._pot_volts = pot_volts

    def offer(self, pressures, now_s, sample=None):
        """Offer a command (Pa) from the sample taken at ``sample``; ``None`` if taken."""
        return self.guard.accept(pressures, now_s, sample)

    def check_reading(self, angles_rad):
        """Check one reading (rad); latch the e-stop and return why if it fails."""
        volts = self._pot_volts(angles_rad)
        problem = self.interlock.check(volts, angles_rad)
        if problem:
            self.guard.latch_estop(problem)
        return problem

    def update(self, now_s):
        """Advance to ``now_s`` and return the six set-points (Pa)."""
        return self.guard.update(now_s)
