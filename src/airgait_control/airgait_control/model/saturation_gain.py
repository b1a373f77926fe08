"""The couple law's feedback gain, lowered while its commands saturate the slew limit.

The bridge passes each set-point at most ``max_slew_pa_per_s`` per second, and the couple
law limits its own commands to the same rate (:mod:`.slew`).  A rate limit in a feedback
loop is benign while the loop's commands stay within it, and a phase lag once they do
not: the limited command of an oscillation of amplitude ``A`` at frequency ``w`` is a
triangle wave that lags the asked one more the further ``A w`` exceeds the limit.  The
couple law's PD correction and its regulator-lag lead hold a 1° orbit at the 2 s cycle
with the commands within the limit on most steps; a large error (the muscles vented by a
100-200 ms command loss, a late engagement) asks for faster changes, the limit takes the
phase the lead put in, and the law falls into a fast (about 5 Hz) oscillation of the knee
pair that grows cycle by cycle, at times to the hip's soft limit (harness, shipped rules
and timing, 2 s cycle, seed 1: the controller silent 150 ms, 7.5 s into the walk, ends in
an e-stop).  The same loop with half the feedback gains is stable after every such
silence, but tracks 50 % worse when nothing went wrong.

:class:`SaturationGain` trades the limit's phase lag for gain while the limit is hit
hard, as the software rate limiters of fly-by-wire controls do against rate-limit
oscillation.  Each step it takes the saturation

    x = max_i max(|p_asked,i − p_sent,i−| − r dt, 0) / (r dt)

(by how many steps' worth of the limit ``r`` the worst muscle's asked change exceeds it,
counted at most :data:`MAX_STEP_EXCESS`), low-passes it with ``filter_s`` into ``s``,
and scales the feedback by

    g* = max(min_gain, 1 / (1 + sensitivity · max(s − threshold, 0)))

falling to ``g*`` at once and recovering towards it with the time constant
``recovery_s``.  With the shipped threshold (1 step's worth) the filtered saturation of
the undisturbed walk at the 2 s cycle (99th percentile 0.7-0.9 over 8 cycles, two seeds)
leaves the gain at 1, while an oscillation on the limit drives it to 2-5 and the gain
towards ``min_gain``.  Measured on the harness (shipped rules and timing, 2 s cycle), the
controller silent 100-200 ms at 7-8.5 s into the walk: the walk is back within 1.5° per
cycle by the second cycle after the silence, against the growing orbit and two e-stops
with the gain fixed (README, "Stalls and command loss"; ``tests/sim/test_stall_recovery.py``).
"""

import math

from airgait_common.errors import ConfigError, InputError

#: The largest excess one step can count, in steps' worth of the limit: a single jump (the
#: first command after a command loss, whose base the bridge has ramped away from) moves
#: the filtered saturation by a bounded amount.
MAX_STEP_EXCESS = 5.0


class SaturationGain:
    """Feedback gain factor in [``min_gain``, 1] from how hard the slew limit is hit.

    Parameters
    ----------
    min_gain : float
        Least gain factor, in (0, 1]; 1 keeps the gain at 1 (off).
    threshold : float
        Filtered saturation (steps' worth of the limit) at which the gain begins to fall.
    sensitivity : float
        Fall of ``1/g`` per unit of filtered saturation over the threshold.
    filter_s : float
        Time constant of the saturation's low-pass, s (> 0).
    recovery_s : float
        Time constant with which the gain rises back, s (> 0).

    Attributes
    ----------
    gain : float
        The factor for the next step's feedback torque.
    saturation : float
        The filtered saturation.
    """

    def __init__(
        self,
        min_gain: float = 1.0,
        threshold: float = 1.0,
        sensitivity: float = 2.0,
        filter_s: float = 0.1,
        recovery_s: float = 0.5,
    ):
        values = {
            'min_gain': min_gain,
            'threshold': threshold,
            'sensitivity': sensitivity,
            'filter_s': filter_s,
            'recovery_s': recovery_s,
        }
        for name, value in values.items():
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ConfigError(f'{name}: must be a finite number, got {value!r}')
        if not 0.0 < min_gain <= 1.0:
            raise ConfigError(f'min_gain: must be in (0, 1], got {min_gain!r}')
        if threshold < 0.0 or sensitivity < 0.0:
            raise ConfigError(
                f'threshold and sensitivity: must be >= 0, got {threshold!r}, {sensitivity!r}'
            )
        if filter_s <= 0.0 or recovery_s <= 0.0:
            raise ConfigError(
                f'filter_s and recovery_s: must be > 0, got {filter_s!r}, {recovery_s!r}'
            )
        self.min_gain = float(min_gain)
        self.threshold = float(threshold)
        self.sensitivity = float(sensitivity)
        self.filter_s = float(filter_s)
        self.recovery_s = float(recovery_s)
        self.reset()

    def reset(self) -> None:
        """Full gain, no saturation (call when commanding begins)."""
        self.gain = 1.0
        self.saturation = 0.0

    def update(self, asked_pa, base_pa, max_step_pa: float, dt: float) -> float:
        """Take one step's asked command and return the gain for the next step.

        Parameters
        ----------
        asked_pa : sequence of float
            The pressures the law asked for this step, before the slew limit, Pa.
        base_pa : sequence of float or None
            The pressures sent the step before, Pa (None: nothing to compare with).
        max_step_pa : float
            The slew limit's step this step (``max_slew_pa_per_s * dt``), Pa; 0: no limit.
        dt : float
            Time since the previous step, s (> 0).

        Returns
        -------
        float
            :attr:`gain`.

        Raises
        ------
        InputError
            If ``dt`` is not a positive finite time.
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise InputError(f'dt: must be > 0, got {dt!r}')
        if self.min_gain >= 1.0:
            return self.gain
        excess = 0.0
        if base_pa is not None and max_step_pa > 0.0:
            worst = max(abs(a - b) for a, b in zip(asked_pa, base_pa, strict=True))
            excess = min(max(worst - max_step_pa, 0.0) / max_step_pa, MAX_STEP_EXCESS)
        self.saturation += dt / (self.filter_s + dt) * (excess - self.saturation)
        over = max(self.saturation - self.threshold, 0.0)
        target = max(self.min_gain, 1.0 / (1.0 + self.sensitivity * over))
        if target < self.gain:
            self.gain = target
        else:
            self.gain += dt / (self.recovery_s + dt) * (target - self.gain)
        return self.gain
