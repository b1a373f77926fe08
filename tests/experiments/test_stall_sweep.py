"""`airgait stalls --harness`: its options, its table, and one silence against the harness."""

import math

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_bringup.demo import cycle_rmse_deg
from airgait_bringup.stall_sweep import CYCLES, law_overrides, main, sweep, table, walk
from airgait_bringup.stalls import build_parser
from airgait_sim.harness import build, run_closed_loop


def test_law_overrides_parse_numbers_and_words():
    assert law_overrides(['saturation_min_gain=1', 'mode=mpc']) == {
        'saturation_min_gain': 1.0,
        'mode': 'mpc',
    }
    assert law_overrides(None) == {}
    with pytest.raises(ValueError, match='key=value'):
        law_overrides(['saturation_min_gain'])


@pytest.mark.parametrize('option', ['--silences', '--at'])
@pytest.mark.parametrize('value', ['', 'x', '-5', 'nan', '100,inf'])
def test_bad_lists_are_refused(option, value):
    with pytest.raises(SystemExit):
        build_parser().parse_args(['--harness', option, value])


def test_a_start_outside_the_walk_is_refused():
    with pytest.raises(ValueError, match='--at'):
        sweep([100.0], [1.0], config_dir=CONFIG_DIR)  # inside the ramp


def test_cli_refuses_an_unknown_parameter(capsys):
    args = build_parser().parse_args(
        ['--harness', '--silences', '100', '--at', '7', '--law', 'no_such_parameter=1']
    )
    assert main(args) == 2
    assert 'no_such_parameter' in capsys.readouterr().out


def test_one_silence_is_the_harness_walk_with_that_stall():
    # The reference: the harness run here with the same stall window, cycles cut by hand.
    got = walk(0.1, 7.0, seed=2, config_dir=CONFIG_DIR)
    law, plant, params = build(CONFIG_DIR, seed=2)
    trace = run_closed_loop(
        law,
        plant,
        2.0 * (CYCLES + 1),
        period_s=2.0,
        ramp_time_s=2.0,
        control_rate_hz=params['rate_hz'],
        timing_seed=0,
        stalls=[(7.0, 7.1)],
    )
    d = trace.data
    t = d[:, 0] - d[0, 0]
    want = []
    for c in range(CYCLES):
        m = (t >= 2.0 + 2.0 * c) & (t < 4.0 + 2.0 * c)
        want.append(math.degrees(math.sqrt(np.mean((d[m, 3] - d[m, 1]) ** 2))))
    assert got['hip'] == pytest.approx(want, rel=1e-9)
    assert got['watchdog_trips'] >= 1  # 100 ms of silence is past the 50 ms watchdog
    cycles = cycle_rmse_deg(d[t >= 2.0, 0], d[t >= 2.0, 1:3], d[t >= 2.0, 3:5], 2.0)
    assert got['knee'] == cycles['knee']


def test_table_cells():
    flat = {'hip': [1.0] * CYCLES, 'knee': [1.2] * CYCLES, 'estop': None, 'watchdog_trips': 0}
    bump = dict(flat, hip=[1.0, 1.0, 3.0, 2.0, 1.0, 1.0, 1.1, 1.3])
    stop = dict(flat, estop='hip angle -20.1 deg outside soft limits')
    text = table({(0.0, None): flat, (100.0, 7.0): bump, (100.0, 7.5): stop})
    lines = text.splitlines()
    assert lines[1] == '  none | 1.0-1.0 / 1.2-1.2 [1.0/1.2]'
    # 7.0 s falls in the third cycle after the ramp: the range starts there.
    assert lines[2].startswith('100 ms | 1.0-3.0 / 1.2-1.2 [1.3/1.2]')
    assert lines[2].rstrip().endswith('e-stop')
    assert 'e-stop, silent 100 ms at 7.50 s: hip angle -20.1 deg' in text
