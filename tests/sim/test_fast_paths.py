"""The harness's fast paths compute what the straightforward ones compute, bit for bit.

The timing draws interpolate their quantile tables in plain Python instead of numpy
(checked against ``numpy.interp`` itself), and the lockstep loop hands the regulators
the safety layer's set-points only when they changed (checked against a loop in which
every tick hands them over, as before).
"""

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_sim.harness import build, run_closed_loop, shipped_safety_layer
from airgait_sim.timing import LEVELS, interp_scalar, load_timing_profile

TABLES = {
    'shipped delay': load_timing_profile().delay_s,
    'flat runs': (0.0, 0.0, 0.001, 0.001, 0.001, 0.002, 0.002, 0.01, 0.05, 0.05),
    'all zero': (0.0,) * len(LEVELS),
}


@pytest.mark.parametrize('name', sorted(TABLES))
def test_scalar_interp_is_numpy_interp_bit_for_bit(name):
    table = TABLES[name]
    rng = np.random.default_rng(11)
    xs = [*rng.random(20000), *LEVELS, -0.5, 1.5, 0.0, 1.0, np.nextafter(1.0, 0.0)]
    got = [interp_scalar(float(x), tuple(LEVELS), table) for x in xs]
    want = np.interp(xs, LEVELS, table)
    assert got == want.tolist()


class _FreshCopies:
    """The shipped safety layer, its set-points handed over on every tick (as before)."""

    def __init__(self, layer):
        self._layer = layer
        self.guard = layer.guard

    def offer(self, pressures, now_s):
        return self._layer.offer(pressures, now_s)

    def update(self, now_s):
        return _EveryTick(self._layer.update(now_s))

    def check_reading(self, angles_rad):
        return self._layer.check_reading(angles_rad)


class _EveryTick(tuple):
    """Set-points that never compare equal to the last ones handed over."""

    def __eq__(self, other):
        return False

    def __ne__(self, other):
        return True

    __hash__ = tuple.__hash__


def _trace(safety):
    law, plant, params = build(CONFIG_DIR, seed=2)
    calls = []
    handover = plant.set_pressure_command

    def counted(pressures):
        calls.append(1)
        return handover(pressures)

    plant.set_pressure_command = counted
    trace = run_closed_loop(law, plant, 3.0, period_s=1.0,
                            control_rate_hz=params['rate_hz'], safety=safety, timing_seed=5)
    return trace, len(calls)


def test_the_loop_gives_the_same_trace_when_every_tick_hands_over_the_set_points():
    fast, fast_calls = _trace(shipped_safety_layer(update_rate_hz=1000.0))
    every, every_calls = _trace(_FreshCopies(shipped_safety_layer(update_rate_hz=1000.0)))
    assert np.array_equal(fast.data, every.data, equal_nan=True)
    assert fast.loop == every.loop
    # Both paths ran: every tick handed over in one, only the changes in the other, and
    # the set-points did change (slew-limited steps) and hold.
    assert every_calls == fast.loop['ticks'] == 3000
    assert 0 < fast_calls < every_calls
    assert fast.column('n_slew_limited').sum() > 0
