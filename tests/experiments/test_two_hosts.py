"""The graph on two hosts (network namespaces joined by a veth pair) through link cuts.

Opt-in (marker ``two_hosts``, ``make test-two-hosts``): it needs root and changes the
machine's network namespaces (its own two only), so other runs do not collect it; asked
for where namespaces cannot be made, it fails with the reason.  The figures are also
printed by ``airgait two-hosts``.
"""

import os

import pytest

from airgait_bringup.two_hosts import RATE_WINDOW_S, cut_figures

SAFETY = {
    'watchdog_timeout_s': 0.05,
    'safe_pa': 0.0,
    'max_pa': 6e5,
    'command_loss_ramp_pa_per_s': 2e6,
}


def _synthetic(cut=(10.0, 10.5, 10.0), last_cmd=9.998, ramp=2e6, held=2e5, dt=0.001):
    """Set-points of a guard that holds 50 ms after ``last_cmd`` then ramps at ``ramp``."""
    expiry = last_cmd + 0.05
    setpoints, t = [], 9.9
    while t < cut[1] + 0.01:
        lost = t > expiry
        p = max(held - ramp * (t - expiry), 0.0) if lost else held
        setpoints.append((t, [p] * 6, lost))
        t += dt
    arrivals = [(9.9 + 0.005 * k, 9.9 + 0.005 * k) for k in range(19)] + [
        (last_cmd, last_cmd),
        (cut[1] + 0.003, cut[1] + 0.002),
        (cut[1] + 0.008, 9.99),
    ]
    states = [(cut[1] + 0.001, True, 'ok')]
    samples = [9.95, cut[1] + 0.0005]
    return cut_figures(cut, arrivals, setpoints, states, samples, SAFETY)


def test_cut_figures_on_a_known_guard():
    f = _synthetic()
    assert f['hold_ms'] == pytest.approx(50.0, abs=1.01)
    assert f['safe_ms'] == pytest.approx(50.0 + 1e3 * 2e5 / 2e6, abs=1.01)
    assert f['ramp_fall_kpa'] == pytest.approx(200.0)
    assert f['ramp_rate_pa_per_s'] == pytest.approx(2e6, rel=0.06)
    assert f['first_command_after_ms'] == pytest.approx(3.0)
    assert f['first_sample_after_ms'] == pytest.approx(0.5)
    assert f['controller_commanding_after_ms'] == pytest.approx(1.0)
    assert f['late_commands'] == 1  # stamped 9.99 s, before the cut at 10 s


def test_cut_figures_short_cut_does_not_reach_safe():
    f = _synthetic(cut=(10.0, 10.1, 10.0))
    assert f['safe_ms'] is None and 0.0 < f['ramp_fall_kpa'] < 200.0
    assert RATE_WINDOW_S < 0.05


@pytest.mark.live
@pytest.mark.two_hosts
@pytest.mark.timeout(240)
def test_link_cuts_vent_by_design_and_commanding_resumes(tmp_path):
    from airgait_bringup.two_hosts import format_figures, run, why_unavailable

    problem = why_unavailable()
    if problem:
        pytest.fail(f'two hosts unavailable here: {problem}')
    import yaml
    from conftest import CONFIG_DIR

    with open(os.path.join(CONFIG_DIR, 'safety.yaml'), encoding='utf-8') as handle:
        safety = yaml.safe_load(handle)
    watchdog_ms = 1e3 * safety['watchdog_timeout_s']
    ramp = safety['command_loss_ramp_pa_per_s']
    # The lab configuration the README gives: the shipped Fast DDS profile and the peer's
    # MAC as a permanent ARP entry (without it, more cuts wait 1 s for the first packet).
    result = run(str(tmp_path), cuts_s=(0.2, 2.0), static_neighbours=True, log=lambda *_: None)
    print(format_figures(result['cuts'], os.getloadavg()[0]))
    assert all(code == 0 for code in result['exit_codes'].values()), result['exit_codes']
    # No e-stop: a lost link is command loss (docs/safety.md H2), not a fault to latch.
    assert not result['estops'], result['estops']
    period_ms = 5.0  # couple_controller at 200 Hz
    for row in result['cuts']:
        # Held for the watchdog after the last command that arrived, then the ramp
        # (1 ms set-point period, and a few ms for a plant step held back by the machine).
        assert watchdog_ms - 1.0 <= row['hold_ms'] <= watchdog_ms + 5.0, row
        assert row['ramp_rate_pa_per_s'] <= 1.1 * ramp, row
        # joint_states flow again once the link is back: mostly within 1-3 ms of both
        # ends' carrier, but in about one cut in six only after 1.0 s, with or without
        # the static ARP entries: below the nodes (kernel link and neighbour timers, the
        # DDS transport), measured and bounded here, not hidden.
        assert row['first_sample_after_ms'] is not None
        assert row['first_sample_after_ms'] <= 1500.0, row
        # The controller commands on the first of them; its command reaches the plant
        # once Fast DDS has repaired the reliable stream's gap (the commands lost in the
        # cut), in order: measured 1-13 ms after that sample, at times more than one
        # control period; bounded here at three.
        assert row['first_command_after_ms'] is not None
        assert row['first_command_after_ms'] - row['first_sample_after_ms'] <= 3 * period_ms, row
        # Nothing computed before the cut is applied after it.
        assert row['late_commands'] == 0, row
    short, long = result['cuts']
    assert short['safe_ms'] is None or short['safe_ms'] <= short['cut_ms'] + watchdog_ms
    # The long cut reaches the safe pressure by the watchdog plus the ramp from what was
    # held (0.35 s from full scale).
    full_ms = watchdog_ms + 1e3 * safety['pressure']['max_pa'] / ramp
    assert long['safe_ms'] is not None and long['safe_ms'] <= full_ms + 5.0, long
