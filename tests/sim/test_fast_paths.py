"""The harness's timing draws interpolate in plain Python what numpy.interp computes.

The draws interpolate their quantile tables in plain Python instead of numpy (a numpy
call on one float, twice per control step); checked against ``numpy.interp`` itself,
bit for bit.
"""

import numpy as np
import pytest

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
