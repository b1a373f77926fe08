"""hw_bridge's ROS-free core driven cycle by cycle: a fake device, a fake clock, no ROS.

Every expected set-point is computed here from config/safety.yaml (read as plain YAML)
and from the test's own linear calibration (regulators 0..1 MPa on 0..10 V, so a
pressure of p Pa is written as p / 1e5 V; potentiometers 1 rad/V about 2.5 V).
"""

import math
import os

import pytest
import yaml
from conftest import REPO_ROOT

from airgait_common.calibration import Calibration
from airgait_common.commanders import Commanders
from airgait_common.conventions import MUSCLES
from airgait_common.safety import SampleTime
from airgait_common.safety_config import load_safety_config
from airgait_hw.bridge_core import BridgeCore, Level
from airgait_hw.devices import DeviceError

SAFETY_YAML = os.path.join(REPO_ROOT, 'config', 'safety.yaml')
with open(SAFETY_YAML, encoding='utf-8') as _handle:
    RULES = yaml.safe_load(_handle)
MAX_PA = RULES['pressure']['max_pa']
MIN_PA = RULES['pressure']['min_pa']
SAFE_PA = RULES['pressure']['safe_pa']
SLEW_PA_PER_S = RULES['pressure']['max_slew_pa_per_s']
TIMEOUT_S = RULES['watchdog_timeout_s']
LOSS_RAMP_PA_PER_S = RULES['command_loss_ramp_pa_per_s']
RATE_HZ = RULES['update_rate_hz']
DT_S = 1.0 / RATE_HZ
PA_PER_V = 1.0e5
RAIL_LOW_V, RAIL_HIGH_V = 0.05, 4.95
CALIBRATION = Calibration.from_mapping(
    {
        'potentiometers': {
            joint: {'offset_v': 2.5, 'gain_rad_per_v': 1.0, 'sign': 1} for joint in ('hip', 'knee')
        },
        'adc': {'rail_low_v': RAIL_LOW_V, 'rail_high_v': RAIL_HIGH_V},
        'regulators': {
            m: {
                'pressure_min_pa': 0.0,
                'pressure_max_pa': 1.0e6,
                'output_min_v': 0.0,
                'output_max_v': 10.0,
            }
            for m in MUSCLES
        },
    },
    source='test calibration',
)
WITHIN = (1.0e5, 2.0e5, 3.0e5, 4.0e5, 5.0e5, 0.5e5)  # Pa, all within [min, max]


class Device:
    """Potentiometer volts to read, every write kept; faults on demand."""

    description = 'test device'
    max_output_v = 10.0

    def __init__(self):
        self.volts = (2.5, 2.5)  # V: both joints at 0 rad
        self.written = []
        self.is_open = False
        self.armed = False
        self.watchdog_fired = False
        self.fail_writes = False

    def open(self):
        self.is_open = True

    def close(self):
        self.is_open = False

    def arm(self):
        self.armed = True

    def disarm(self):
        self.armed = False

    def read_joint_volts(self):
        if not self.is_open:
            raise DeviceError('not open')
        return self.volts

    def write_outputs(self, outputs_v):
        if not self.is_open or self.fail_writes:
            raise DeviceError('link lost')
        self.written.append(tuple(outputs_v))
        return True

    def watchdog_expired(self):
        fired, self.watchdog_fired = self.watchdog_fired, False
        return fired

    def stats(self):
        return {'frames': len(self.written)}


class Log:
    def __init__(self):
        self.lines = []

    def info(self, message):
        self.lines.append(('info', message))

    def warning(self, message):
        self.lines.append(('warning', message))

    def error(self, message):
        self.lines.append(('error', message))


class Rig:
    """An armed, active core on tick k (time k * DT_S)."""

    def __init__(self):
        self.device = Device()
        self.log = Log()
        self.core = BridgeCore(load_safety_config(SAFETY_YAML), RATE_HZ, self.log)
        sensors = self.core.interlock(
            CALIBRATION, source='test', real_device=False, allow_nominal=False
        )
        self.core.open_device(self.device, CALIBRATION, sensors)
        assert self.core.arm() is None and self.device.armed
        self.core.active = True
        self.tick = 0
        self.angles = []

    @property
    def now_s(self):
        return self.tick * DT_S

    def command(self, pressures_pa):
        return self.core.command(
            pressures_pa, self.now_s, SampleTime(self.now_s, self.now_s), 1, 'active'
        )

    def cycle(self):
        """One cycle at the current tick, then the clock moves on; set-points written, Pa."""
        self.core.cycle(self.core.read(), self.now_s, self.angles.append)
        self.tick += 1
        return tuple(v * PA_PER_V for v in self.device.written[-1])


def _slew_from_vent(target, steps):
    """Set-points after ``steps`` slew-limited updates from the vent toward ``target``, Pa."""
    rise = SLEW_PA_PER_S * DT_S * steps
    return tuple(min(t, SAFE_PA + rise) for t in target)


def _commanding(rig, target, ticks):
    """Command ``target`` every tick; the set-points written, one row per tick."""
    rows = []
    for _ in range(ticks):
        assert rig.command(target) is None
        rows.append(rig.cycle())
    return rows


def test_configure_vents_and_an_inactive_core_writes_only_the_vent():
    rig = Rig()
    assert rig.device.written[0] == tuple(SAFE_PA / PA_PER_V for _ in MUSCLES)
    assert rig.cycle() == pytest.approx((SAFE_PA,) * 6)  # no command yet
    _commanding(rig, WITHIN, 3)
    rig.core.active = False  # deactivated with the guard still holding a command
    assert 'not active' in rig.core.command(
        WITHIN, rig.now_s, SampleTime(rig.now_s, rig.now_s), 1, 'inactive'
    )
    assert rig.cycle() == pytest.approx((SAFE_PA,) * 6)


def test_a_command_within_limits_reaches_the_regulators_at_the_slew_limit():
    rig = Rig()
    rig.cycle()  # the vent, so the slew limit has a last output to ramp from
    n = math.ceil(max(WITHIN) / (SLEW_PA_PER_S * DT_S)) + 3
    rows = _commanding(rig, WITHIN, n)
    for k, row in enumerate(rows, start=1):
        assert row == pytest.approx(_slew_from_vent(WITHIN, k), abs=1e-6)
    assert rows[-1] == pytest.approx(WITHIN, abs=1e-6)
    # The angles of each reading went out: 1 rad/V about 2.5 V, so 0 rad.
    assert rig.angles[-1] == pytest.approx((0.0, 0.0))
    assert rig.core.guard.accepted == n and rig.core.guard.dropped == 0


def test_a_command_beyond_the_range_is_clamped_to_safety_yaml():
    rig = Rig()
    rig.cycle()
    high = (2.0 * MAX_PA, -1.0e5, *WITHIN[2:])
    rows = _commanding(rig, high, math.ceil(MAX_PA / (SLEW_PA_PER_S * DT_S)) + 3)
    assert rows[-1] == pytest.approx((MAX_PA, MIN_PA, *WITHIN[2:]), abs=1e-6)
    assert rig.core.guard.clamped == len(rows)


@pytest.mark.parametrize(
    'bad',
    [
        (math.nan, *WITHIN[1:]),
        (math.inf, *WITHIN[1:]),
        WITHIN[:5],
    ],
    ids=['nan', 'inf', 'five values'],
)
def test_a_bad_command_is_refused_and_the_last_safe_setpoints_kept(bad):
    rig = Rig()
    rig.cycle()
    n = math.ceil(max(WITHIN) / (SLEW_PA_PER_S * DT_S)) + 3
    held = _commanding(rig, WITHIN, n)[-1]
    problem = rig.command(bad)
    assert problem and rig.core.guard.dropped == 1
    row = rig.cycle()
    assert row == pytest.approx(held, abs=1e-6)
    assert all(math.isfinite(v) for v in rig.device.written[-1])
    values = rig.core.diagnostics(rig.now_s, state='active', backend='fake').values
    assert values['last_drop_reason'] == problem and values['commands_dropped'] == 1


def test_command_loss_holds_for_the_watchdog_then_ramps_as_safety_yaml_says():
    rig = Rig()
    rig.cycle()
    target = (MAX_PA,) * 6
    rows = _commanding(rig, target, math.ceil(MAX_PA / (SLEW_PA_PER_S * DT_S)) + 3)
    assert rows[-1] == pytest.approx(target, abs=1e-6)
    t_last = rig.now_s - DT_S  # the last valid command
    t_expiry = t_last + TIMEOUT_S
    # Long enough for the ramp to reach safe, and some more.
    span_s = TIMEOUT_S + (MAX_PA - SAFE_PA) / (LOSS_RAMP_PA_PER_S or math.inf) + 0.02
    seen_ramp = False
    for _ in range(math.ceil(span_s / DT_S)):
        t = rig.now_s
        row = rig.cycle()
        if abs(t - t_expiry) < 1e-9:
            continue  # on the boundary itself either side is right
        if t < t_expiry:
            assert row == pytest.approx(target, abs=1e-6), t
        elif LOSS_RAMP_PA_PER_S:
            expected = max(SAFE_PA, MAX_PA - LOSS_RAMP_PA_PER_S * (t - t_expiry))
            assert row == pytest.approx((expected,) * 6, abs=1e-3), t
            seen_ramp |= expected > SAFE_PA
        else:
            assert row == pytest.approx((SAFE_PA,) * 6), t
    assert row == pytest.approx((SAFE_PA,) * 6)
    assert seen_ramp == bool(LOSS_RAMP_PA_PER_S)
    assert rig.core.guard.watchdog_trips == 1


def test_an_estop_latches_vents_and_needs_a_reset_then_a_new_command():
    rig = Rig()
    rig.cycle()
    _commanding(rig, WITHIN, 5)
    rig.core.operator_estop()
    assert rig.cycle() == pytest.approx((SAFE_PA,) * 6)
    assert 'emergency stop latched' in rig.command(WITHIN)
    for _ in range(3):
        assert rig.cycle() == pytest.approx((SAFE_PA,) * 6)
    diag = rig.core.diagnostics(rig.now_s, state='active', backend='fake')
    assert diag.level == Level.ERROR and diag.values['estop'] == 'latched'
    ok, why = rig.core.reset_estop()
    assert ok, why
    assert rig.core.guard.estop_reason is None
    assert rig.cycle() == pytest.approx((SAFE_PA,) * 6)  # nothing moves before a command
    assert rig.command(WITHIN) is None
    assert rig.cycle() == pytest.approx(_slew_from_vent(WITHIN, 1), abs=1e-6)


@pytest.mark.parametrize('hip_v', [RAIL_LOW_V, 0.0, RAIL_HIGH_V, 5.0])
def test_a_reading_at_an_adc_rail_latches_and_publishes_no_angle(hip_v):
    rig = Rig()
    rig.cycle()
    _commanding(rig, WITHIN, 5)
    n_angles = len(rig.angles)
    rig.device.volts = (hip_v, 2.5)
    assert rig.command(WITHIN) is None
    assert rig.cycle() == pytest.approx((SAFE_PA,) * 6)
    assert 'open wire' in rig.core.guard.estop_reason
    assert len(rig.angles) == n_angles and rig.core.last_reading.angles_rad is None
    ok, why = rig.core.reset_estop()
    assert not ok and 'within limits' in why  # still at the rail
    rig.device.volts = (2.5, 2.5)
    assert rig.core.reset_estop()[0]


def test_a_reading_beyond_the_soft_limits_latches():
    rig = Rig()
    hip_max = RULES['soft_limits_rad']['hip_max']
    rig.device.volts = (2.5 + hip_max + 0.01, 2.5)  # 1 rad/V: 0.01 rad beyond
    rig.cycle()
    assert 'outside soft limits' in rig.core.guard.estop_reason


def test_a_device_error_latches_and_a_reset_reopens_the_device():
    rig = Rig()
    rig.cycle()
    _commanding(rig, WITHIN, 5)
    rig.device.fail_writes = True
    rig.core.cycle(rig.core.read(), rig.now_s)
    assert rig.core.device_failed == 'link lost'
    assert rig.core.guard.estop_reason == 'device error: link lost'
    assert sum('device failed' in line for _, line in rig.log.lines) == 1
    ok, why = rig.core.reset_estop()
    assert not ok and 'still failed' in why
    rig.device.fail_writes = False
    assert rig.core.reset_estop()[0]
    assert rig.core.device_failed is None and rig.device.armed
    assert rig.device.written[-1] == pytest.approx((SAFE_PA / PA_PER_V,) * 6)


def test_the_device_watchdog_expiring_latches():
    rig = Rig()
    rig.cycle()
    rig.device.watchdog_fired = True
    assert rig.cycle() == pytest.approx((SAFE_PA,) * 6)
    assert 'device watchdog expired' in rig.core.guard.estop_reason


def test_a_second_publisher_refuses_every_command():
    rig = Rig()
    rig.core.commanders.update([('/ctl', b'1')])
    assert rig.core.commanders.commander == ('/ctl', b'1')
    rig.core.commanders.update([('/ctl', b'1'), ('/intruder', b'2')])
    assert rig.core.commanders.others == ('/intruder',)
    assert 'one commander only' in rig.core.command(WITHIN, 0.0, SampleTime(0.0, 0.0), 2, 'active')
    assert 'one commander only' in rig.core.command(WITHIN, 0.0, SampleTime(0.0, 0.0), 1, 'active')
    rig.core.commanders.update([('/ctl', b'1')])
    assert rig.core.command(WITHIN, 0.0, SampleTime(0.0, 0.0), 1, 'active') is None


def test_the_commander_is_its_endpoint_whose_node_name_may_come_later():
    log = Log()
    commanders = Commanders(log)
    unknown = '_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_'
    commanders.update([(unknown, b'1')])
    assert commanders.commander == (unknown, b'1')
    # The graph learns the node's name: the same endpoint, not a departure and a newcomer.
    commanders.update([('/couple_controller', b'1')])
    assert commanders.commander == ('/couple_controller', b'1')
    assert commanders.others == () and not any('left' in m for _, m in log.lines)
    # Another endpoint of the same name is another publisher.
    commanders.update([('/couple_controller', b'1'), ('/couple_controller', b'2')])
    assert commanders.others == ('/couple_controller',) and commanders.refusal(2)
    commanders.update([])
    assert commanders.commander is None and any('left' in m for _, m in log.lines)


def test_without_an_open_device_every_use_is_a_clear_device_error():
    log = Log()
    core = BridgeCore(load_safety_config(SAFETY_YAML), RATE_HZ, log)
    with pytest.raises(DeviceError, match='no device is open'):
        core.read()
    assert (
        core.arm()
        == 'cannot arm the device watchdog: no device is open (the bridge is not configured)'
    )
    # A cycle without a device latches the e-stop as a device error, it does not crash.
    core.cycle((2.5, 2.5), 0.0)
    assert core.guard.estop_reason.startswith('device error: no device is open')
    assert core.device_failed is not None


def test_a_slow_loop_is_reported_with_the_rate_its_key_shows():
    # 498.549 Hz: the key shows 498.5 (to 0.1 Hz), and the message must say what that
    # figure rounds to (498), not what the raw rate does (499).
    rig = Rig()
    rig.core.start_rate(0.0)
    _commanding(rig, WITHIN, 200)
    cycles = rig.core.counts['cycles']
    rate_hz = 0.5 * RATE_HZ - 1.451
    diag = rig.core.diagnostics(cycles / rate_hz, state='active', backend='fake')
    assert diag.values['loop_rate_hz'] == f'{rate_hz:.1f}' == f'{0.5 * RATE_HZ - 1.5:.1f}'
    shown = float(diag.values['loop_rate_hz'])
    assert diag.message == f'active, commanding, loop at {shown:.0f} of {RATE_HZ:g} Hz'
    assert f'{shown:.0f}' != f'{rate_hz:.0f}'  # the case that tells the two apart
