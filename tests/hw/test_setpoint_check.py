"""The hostile-input tests' set-point check (tests/hostile.py) itself: it must catch."""

from hostile import check_setpoints, safety_yaml

SAFETY = safety_yaml()
SLEW = SAFETY['pressure']['max_slew_pa_per_s']


def _writes(steps_pa, dts_s):
    t, p, out = 0.0, 1.0e5, [(0.0, (1.0e5,) * 6)]
    for dp, dt in zip(steps_pa, dts_s, strict=True):
        t, p = t + dt, p + dp
        out.append((t, (p,) * 6))
    return out


def test_a_jump_past_the_slew_limit_is_caught_at_the_update_rate():
    ok = _writes([0.9 * SLEW * 1e-3] * 20, [1e-3] * 20)
    assert check_setpoints(ok, SAFETY) == []
    # 30 kPa in one 1 ms cycle: six times the 4.9 kPa the limit passes.
    bad = _writes([0.9 * SLEW * 1e-3] * 10 + [3.0e4] + [0.0] * 5, [1e-3] * 16)
    assert [b[0] for b in check_setpoints(bad, SAFETY)] == [11]
    # Out of range.
    assert check_setpoints([(0.0, (7.0e5,) * 6)], SAFETY)[0][1] == 'range'


def test_a_write_held_up_after_its_decision_is_no_violation():
    # A 70 ms hold-up between the guard's decision and its write: the next write follows
    # 0.2 ms later with 70 ms worth of slew (the regulators held the old value meanwhile).
    held = _writes([0.0] * 5 + [0.0, 0.9 * SLEW * 0.070], [1e-3] * 5 + [0.070, 0.0002])
    assert check_setpoints(held, SAFETY) == []
