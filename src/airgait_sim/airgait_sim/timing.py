"""The live graph's timing as the offline harness reproduces it (ROS-free).

The live graph does not run in lockstep: a control step starts a little late (period
jitter), its command reaches the plant some time after the sample it used (the
sample-to-command delay: DDS transit, executor, the control law) and, now and then, the
whole loop stalls (scheduling, garbage collection, the host of a virtual machine).
``airgait timing`` (and ``airgait bench``) measure all three on the live graph and write
them as a :class:`TimingProfile`
(``config/live_timing.yaml`` holds one measured on the reference machine); the harness
draws from it with a seed, so a run is repeatable and still sees the live graph's
timing.
"""

import bisect
import dataclasses
import math

import numpy as np

from airgait_common.config_files import read_yaml, resolve_config
from airgait_common.errors import ConfigError

TIMING_FILE = 'live_timing.yaml'
# Probability levels of the stored quantile tables.
LEVELS = (0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95, 0.99, 0.999, 1.0)


def _table(values, name, where, *, minimum=0.0):
    try:
        table = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ConfigError(f'{where}{name}: expected {len(LEVELS)} numbers (s)') from None
    if len(table) != len(LEVELS):
        raise ConfigError(
            f'{where}{name}: expected {len(LEVELS)} quantiles at levels '
            f'{list(LEVELS)}, got {len(table)}'
        )
    if not all(math.isfinite(v) and v >= minimum for v in table):
        raise ConfigError(f'{where}{name}: every quantile must be finite and >= {minimum:g}')
    if any(b < a for a, b in zip(table, table[1:], strict=False)):
        raise ConfigError(f'{where}{name}: quantiles must not decrease')
    return table


@dataclasses.dataclass(frozen=True)
class TimingProfile:
    """Distributions of the live loop's timing, as quantile tables at :data:`LEVELS`.

    Attributes
    ----------
    delay_s : tuple of float
        Sample-to-command delay: from the joint sample's stamp to the command's arrival
        at the plant, s.
    jitter_s : tuple of float
        Lateness of a control step after its nominal time, s (>= 0).
    stall_rate_per_s : float
        Mean number of loop stalls per second (Poisson).
    stall_s : tuple of float
        Duration of a stall, s; no command is sent while it lasts.
    source : str
        Where the figures come from (file, machine, date).
    """

    delay_s: tuple
    jitter_s: tuple
    stall_rate_per_s: float
    stall_s: tuple
    source: str = ''

    def __post_init__(self):
        # A loaded machine can stall several times a second; past 100/s it is no control
        # loop at all.
        if not (math.isfinite(self.stall_rate_per_s) and 0.0 <= self.stall_rate_per_s <= 100.0):
            raise ConfigError(
                f'stall_rate_per_s: must lie in [0, 100], got {self.stall_rate_per_s!r}'
            )

    @classmethod
    def ideal(cls) -> 'TimingProfile':
        """No delay beyond one plant step, no jitter, no stall (the lockstep loop)."""
        zeros = (0.0,) * len(LEVELS)
        return cls(zeros, zeros, 0.0, zeros, source='ideal')

    @classmethod
    def from_mapping(cls, data: dict, source: str = '') -> 'TimingProfile':
        """Validate a parsed timing YAML."""
        where = f'{source}: ' if source else ''
        known = ('levels', 'delay_s', 'jitter_s', 'stall_rate_per_s', 'stall_s', 'measured')
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ConfigError(f'{where}unknown keys {unknown} (known: {list(known)})')
        for key in ('delay_s', 'jitter_s', 'stall_rate_per_s', 'stall_s'):
            if key not in data:
                raise ConfigError(f'{where}{key}: missing')
        levels = data.get('levels', list(LEVELS))
        if [float(v) for v in levels] != list(LEVELS):
            raise ConfigError(f'{where}levels: expected {list(LEVELS)}')
        rate = data['stall_rate_per_s']
        if isinstance(rate, bool) or not isinstance(rate, (int, float)):
            raise ConfigError(f'{where}stall_rate_per_s: expected a number')
        return cls(
            _table(data['delay_s'], 'delay_s', where),
            _table(data['jitter_s'], 'jitter_s', where),
            float(rate),
            _table(data['stall_s'], 'stall_s', where),
            source=source,
        )

    def to_mapping(self, measured: dict | None = None) -> dict:
        """The profile as a plain mapping (what :meth:`from_mapping` reads)."""
        doc = {
            'levels': list(LEVELS),
            'delay_s': list(self.delay_s),
            'jitter_s': list(self.jitter_s),
            'stall_rate_per_s': self.stall_rate_per_s,
            'stall_s': list(self.stall_s),
        }
        if measured:
            doc['measured'] = dict(measured)
        return doc

    @classmethod
    def from_samples(
        cls, delays_s, jitters_s, stall_durations_s, duration_s, source: str = ''
    ) -> 'TimingProfile':
        """A profile from raw measurements over ``duration_s`` seconds of live loop."""

        def quantiles(values):
            values = np.asarray(values, dtype=float)
            values = values[np.isfinite(values)]
            if values.size == 0:
                return (0.0,) * len(LEVELS)
            return tuple(float(max(v, 0.0)) for v in np.quantile(values, LEVELS))

        stalls = np.asarray(stall_durations_s, dtype=float)
        rate = float(stalls.size / duration_s) if duration_s > 0 else 0.0
        return cls(
            quantiles(delays_s), quantiles(jitters_s), rate, quantiles(stalls), source=source
        )

    def summary(self) -> str:
        """One line: delay median/p99, jitter p99, stall rate and durations."""
        median, p99 = LEVELS.index(0.5), LEVELS.index(0.99)
        return (
            f'delay median {self.delay_s[median] * 1e3:.2f} ms, p99 '
            f'{self.delay_s[p99] * 1e3:.2f} ms; jitter p99 {self.jitter_s[p99] * 1e3:.2f} '
            f'ms; stalls {self.stall_rate_per_s * 60:.1f}/min, median '
            f'{self.stall_s[median] * 1e3:.0f} ms, max {self.stall_s[-1] * 1e3:.0f} ms'
        )

    def sampler(self, seed: int | None) -> 'TimingSampler':
        """Draws of this profile from a seeded generator."""
        return TimingSampler(self, np.random.default_rng(seed))


def interp_scalar(x, xp, fp):
    """``numpy.interp`` of one float, in plain Python (the harness draws twice per step).

    The same IEEE operations as numpy's, so the same value bit for bit: ``fp[0]`` left of
    ``xp``, ``fp[-1]`` right of it and at its end, ``fp[j]`` at a knot, else the slope
    form (from the other knot if that gives NaN).  ``xp`` increasing.
    """
    if x > xp[-1]:
        return float(fp[-1])
    if x < xp[0]:
        return float(fp[0])
    j = bisect.bisect_right(xp, x) - 1
    if j >= len(xp) - 1:
        return float(fp[-1])
    if x == xp[j]:
        return float(fp[j])
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    value = slope * (x - xp[j]) + fp[j]
    if value != value:
        value = slope * (x - xp[j + 1]) + fp[j + 1]
        if value != value and fp[j] == fp[j + 1]:
            value = fp[j]
    return float(value)


class TimingSampler:
    """Seeded draws from a :class:`TimingProfile` (inverse-CDF on the quantile tables)."""

    def __init__(self, profile, rng):
        self.profile = profile
        self._rng = rng
        self._levels = tuple(float(v) for v in LEVELS)

    def _draw(self, table):
        return interp_scalar(self._rng.random(), self._levels, table)

    def delay_s(self) -> float:
        """One sample-to-command delay, s."""
        return self._draw(self.profile.delay_s)

    def jitter_s(self) -> float:
        """One control step's lateness, s."""
        return self._draw(self.profile.jitter_s)

    def stalls(self, duration_s: float) -> list:
        """Stall windows ``(start_s, end_s)`` over ``[0, duration_s)``, sorted."""
        rate = self.profile.stall_rate_per_s
        windows = []
        if rate <= 0.0:
            return windows
        t = float(self._rng.exponential(1.0 / rate))
        while t < duration_s:
            length = self._draw(self.profile.stall_s)
            windows.append((t, t + length))
            t += length + float(self._rng.exponential(1.0 / rate))
        return windows


def load_timing_profile(path: str = '') -> TimingProfile:
    """Load ``path``, or the shipped ``live_timing.yaml`` when ``path`` is empty."""
    path = resolve_config(path, TIMING_FILE)
    return TimingProfile.from_mapping(read_yaml(path), source=path)
