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

:class:`SaturationGain` trades the limit's phase lag for gain while the feedback drives
the commands hard into the limit, as the software rate limiters of fly-by-wire controls do
against rate-limit oscillation.  Each step :func:`slew_excess` takes by how many steps'
worth of the limit ``r`` the worst muscle's asked change exceeds it,

    x = max_i max(|p_asked,i − p_sent,i−| − r dt, 0) / (r dt),

and the part of it the feed-forward alone would not ask (the law on a leg that is on its
reference: no feedback, through its own lead),

    x_fb = max_i max(|p_asked,i − p_sent,i−| − max(|p_ff,i − p_sent,i−|, r dt), 0) / (r dt),

each counted at most :data:`MAX_STEP_EXCESS`.  ``x_fb`` low-passed with ``filter_s`` is
the saturation ``s`` the gain answers,

    g* = max(min_gain, 1 / (1 + sensitivity · max(s − threshold, 0))),

falling to ``g*`` at once and recovering towards it with the time constant
``recovery_s``.  With the shipped threshold (1 step's worth) the undisturbed walk at the
2 s cycle leaves the gain at 1, while an oscillation on the limit drives it towards
``min_gain``.  Counting all of ``x`` instead cost a person in the orthosis: the belt's
stance load saturates the limit through the feed-forward, and the lower stance feedback
took the 85 kg spastic subject's hip from 1.8° to 6.6° RMSE at the 2 s cycle (harness,
identified model; with ``x_fb``: 1.8°).

A saturation ``x`` (filtered the same way) that stays over the threshold longer than
``max_hold_s`` is not an oscillation a lower gain ends: it is the gait's own demand,
at the fast cycles where the law's lead asks for more than the limit on most steps.  The
gain then returns to 1 and stays there until the saturation has fallen below the
threshold.  At the 1.2 and 1 s cycles a gain held low only let the hip drift to its soft
limit (harness, 5 % muscle hysteresis: the 5 s → 1 s → 5 s speed change latched the e-stop
with the gain held low, and peaked at 16° / 30° without one with the gain released; the
gain fixed: 12° / 29°).  The saturation over the threshold lasted 0.5 s at most after the
silences below (seeds 1-3) and at the 1.5 s cycle, and 5.6-6.7 s at a time at the 1.2 and
1 s cycles.

Measured on the harness (shipped rules and timing, 2 s cycle, seed 1), the controller
silent 100-200 ms at 7-8.5 s into the walk: every walk is back within 1.7° / 2.0° per cycle
by the last two of its eight cycles, against the growing orbit and five e-stops in sixteen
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
    max_hold_s : float
        Longest saturation the gain answers, s (> 0); past it the gain goes back to 1
        until the saturation has ended.

    Attributes
    ----------
    gain : float
        The factor for the next step's feedback torque.
    saturation : float
        The filtered feedback share of the saturation (``s``).
    total_saturation : float
        The filtered saturation ``x`` (for ``max_hold_s``).
    released : bool
        The saturation outlasted ``max_hold_s``: full gain until it ends.
    """

    def __init__(
        self,
        min_gain: float = 1.0,
        threshold: float = 1.0,
        sensitivity: float = 2.0,
        filter_s: float = 0.1,
        recovery_s: float = 0.5,
        max_hold_s: float = 1.0,
    ):
        values = {
            'min_gain': min_gain,
            'threshold': threshold,
            'sensitivity': sensitivity,
            'filter_s': filter_s,
            'recovery_s': recovery_s,
            'max_hold_s': max_hold_s,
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
        for name in ('filter_s', 'recovery_s', 'max_hold_s'):
            if values[name] <= 0.0:
                raise ConfigError(f'{name}: must be > 0, got {values[name]!r}')
        self.min_gain = float(min_gain)
        self.threshold = float(threshold)
        self.sensitivity = float(sensitivity)
        self.filter_s = float(filter_s)
        self.recovery_s = float(recovery_s)
        self.max_hold_s = float(max_hold_s)
        self.reset()

    def reset(self) -> None:
        """Full gain, no saturation (call when commanding begins)."""
        self.gain = 1.0
        self.saturation = 0.0
        self.total_saturation = 0.0
        self.released = False
        self._over_s = 0.0

    def carry_on(self, other: 'SaturationGain') -> None:
        """Go on from ``other``'s state (new settings between two steps)."""
        self.gain = max(other.gain, self.min_gain)
        self.saturation = other.saturation
        self.total_saturation = other.total_saturation
        self.released = other.released
        self._over_s = other._over_s

    @property
    def active(self) -> bool:
        """False when ``min_gain`` is 1: the gain is then 1 and nothing is tracked."""
        return self.min_gain < 1.0

    def update(self, total_excess: float, own_excess: float, dt: float) -> float:
        """Take one step's excesses (:func:`slew_excess`) and return the next step's gain.

        Parameters
        ----------
        total_excess : float
            ``x``: the asked command's excess over the slew limit, steps' worth.
        own_excess : float
            ``x_fb``: the part of it the feed-forward alone would not ask, steps' worth.
        dt : float
            Time since the previous step, s (> 0).

        Returns
        -------
        float
            :attr:`gain`.

        Raises
        ------
        InputError
            If ``dt`` is not a positive finite time, or an excess is not a finite number
            >= 0.
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise InputError(f'dt: must be > 0, got {dt!r}')
        for name, value in (('total_excess', total_excess), ('own_excess', own_excess)):
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f'{name}: must be finite and >= 0, got {value!r}')
        if not self.active:
            return self.gain
        k = dt / (self.filter_s + dt)
        self.saturation += k * (min(own_excess, MAX_STEP_EXCESS) - self.saturation)
        self.total_saturation += k * (min(total_excess, MAX_STEP_EXCESS) - self.total_saturation)
        if self.total_saturation > self.threshold:
            self._over_s += dt
            if self._over_s > self.max_hold_s:
                self.released = True
        else:
            self._over_s = 0.0
            self.released = False
        if self.released:
            target = 1.0
        else:
            over = max(self.saturation - self.threshold, 0.0)
            target = max(self.min_gain, 1.0 / (1.0 + self.sensitivity * over))
        if target < self.gain:
            self.gain = target
        else:
            self.gain += dt / (self.recovery_s + dt) * (target - self.gain)
        return self.gain


def slew_excess(asked_pa, feedforward_pa, base_pa, max_step_pa: float) -> tuple:
    """By how much the asked command exceeds the slew limit, and the feedback's share.

    Parameters
    ----------
    asked_pa : sequence of float
        The pressures asked for this step, before the slew limit, Pa.
    feedforward_pa : sequence of float
        What the feed-forward alone asks this step, Pa.
    base_pa : sequence of float or None
        The pressures sent the step before, Pa (None: nothing to compare with).
    max_step_pa : float
        The slew limit's step (``max_slew_pa_per_s * dt``), Pa; 0: no limit.

    Returns
    -------
    (float, float)
        ``x`` and ``x_fb`` of the module docstring, in steps' worth of the limit (0, 0
        without a base or a limit), each at most :data:`MAX_STEP_EXCESS`.
    """
    if base_pa is None or not max_step_pa > 0.0:
        return 0.0, 0.0
    total = own = 0.0
    for a, f, b in zip(asked_pa, feedforward_pa, base_pa, strict=True):
        change = abs(a - b)
        total = max(total, change - max_step_pa)
        own = max(own, change - max(abs(f - b), max_step_pa))
    return (
        min(max(total, 0.0) / max_step_pa, MAX_STEP_EXCESS),
        min(max(own, 0.0) / max_step_pa, MAX_STEP_EXCESS),
    )
