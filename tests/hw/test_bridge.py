"""hw_bridge in-process with a recording device: lifecycle, command rules, e-stops, diagnostics."""

import math
import os
import threading
import time

import numpy as np
import pytest
import yaml
from conftest import CONFIG_DIR
from lifecycle_msgs.msg import Transition
from rclpy.qos import ReliabilityPolicy

from airgait_common.node_helpers import StartupError
from airgait_hw.devices import DeviceError, FakeDevice
from airgait_hw.nodes.hw_bridge import spin_bridge

# The ctx and rig_factory fixtures (hwtest.py, not a second conftest.py).
pytest_plugins = ['hwtest']

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]

SHIPPED = os.path.join(CONFIG_DIR, 'hw_calibration.yaml')
GAIN = 1.0471976  # rad/V of the shipped nominal calibration, 2.5 V at zero
MAX = 600000.0
WALK = (100000.0, 200000.0, 300000.0, 150000.0, 250000.0, 50000.0)
VENT_V = (0.0,) * 6


def volts(q_hip, q_knee):
    return (2.5 + q_hip / GAIN, 2.5 + q_knee / GAIN)


def pressures_now(rig):
    return rig.pressures(rig.device.written[-1]) if rig.device.written else None


def applying(rig, target):
    def check():
        got = pressures_now(rig)
        return got is not None and got == pytest.approx(target, abs=1e-3)

    return check


class BreakableDevice(FakeDevice):
    """A fake whose cable can be cut (every call raises DeviceError while broken)."""

    broken = False

    def open(self):
        if self.broken:
            raise DeviceError('no device (test)')
        super().open()

    def read_joint_volts(self):
        if self.broken:
            raise DeviceError('cable cut (test)')
        return super().read_joint_volts()

    def write_outputs(self, outputs_v):
        if self.broken:
            raise DeviceError('cable cut (test)')
        return super().write_outputs(outputs_v)


class BuggyDevice(FakeDevice):
    """A fake that raises a programming error (not a DeviceError) after 50 reads."""

    def read_joint_volts(self):
        if self.reads >= 50:
            raise ZeroDivisionError('a bug in the I/O path (test)')
        return super().read_joint_volts()


# -- lifecycle -------------------------------------------------------------------------------


def test_nothing_is_driven_unless_active(rig_factory):
    rig = rig_factory('life')
    dev = rig.device
    assert rig.node.state == 'unconfigured' and rig.get_state() == 'unconfigured'
    rig.spin(0.3, command=WALK)
    assert dev.open_count == 0 and dev.written == []
    assert 'unconfigured' in rig.node.guard.last_problem
    assert not rig.transition(Transition.TRANSITION_ACTIVATE)

    assert rig.transition(Transition.TRANSITION_CONFIGURE)
    assert rig.get_state() == 'inactive'
    assert dev.is_open and dev.written == [VENT_V]  # configure vents, nothing else
    reads = dev.reads
    rig.spin(0.3, command=WALK)
    assert dev.written == [VENT_V] and dev.reads == reads and rig.joints == []
    assert 'inactive' in rig.node.guard.last_problem

    assert rig.transition(Transition.TRANSITION_ACTIVATE)
    assert rig.get_state() == 'active'
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    assert rig.spin_until(lambda: len(rig.joints) > 10, command=WALK)

    assert rig.transition(Transition.TRANSITION_DEACTIVATE)
    assert dev.written[-1] == VENT_V
    rig.spin(0.1)
    n_written, n_joints = len(dev.written), len(rig.joints)
    rig.spin(0.3, command=WALK)
    assert len(dev.written) == n_written and len(rig.joints) == n_joints

    assert rig.transition(Transition.TRANSITION_CLEANUP)
    assert not dev.is_open and rig.get_state() == 'unconfigured'


def test_diagnostics_say_what_the_state_is(rig_factory):
    from diagnostic_msgs.msg import DiagnosticStatus

    rig = rig_factory('diagstate', rate_hz=250.0)

    def report():
        rig.diags.clear()
        assert rig.spin_until(lambda: bool(rig.diags), 3.0)
        status = rig.diags[-1][1]
        return status, _values(status)

    rig.activate()
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    rig.diags.clear()
    assert rig.spin_until(
        lambda: any(_values(s)['watchdog'] == 'commanding' for _, s in rig.diags),
        3.0,
        command=WALK,
    )
    assert rig.transition(Transition.TRANSITION_DEACTIVATE)
    status, v = report()
    # Inactive: not commanding anywhere in the report, and the watchdog is off.
    assert status.level == DiagnosticStatus.OK
    assert status.message == 'inactive: not commanding, regulators vented'
    assert v['lifecycle_state'] == 'inactive' and v['loop_rate_hz'] == 'not running'
    assert v['watchdog'] == 'off (inactive, regulators vented)'
    assert rig.transition(Transition.TRANSITION_CLEANUP)
    status, v = report()
    assert v['lifecycle_state'] == 'unconfigured' and v['device_state'] == 'closed'
    assert v['watchdog'] == 'off (unconfigured, regulators vented)'


def test_shutdown_transition_ends_the_spin_loop_with_status_0(rig_factory):
    from rclpy.executors import SingleThreadedExecutor

    rig = rig_factory('finalize')
    rig.activate()
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    # The bridge spins in its own loop (as in its process); the test's executor keeps
    # the probe, which asks for the transition.
    rig.executor.remove_node(rig.node)
    executor = SingleThreadedExecutor(context=rig.node.context)
    executor.add_node(rig.node)
    result = {}
    stop = threading.Event()
    thread = threading.Thread(
        target=lambda: result.update(status=spin_bridge(rig.node, executor, stop, lambda: None)),
        daemon=True,
    )
    thread.start()
    try:
        assert rig.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
        thread.join(timeout=5.0)
        assert not thread.is_alive(), 'the spin loop went on after shutdown'
    finally:
        stop.set()
        thread.join(timeout=5.0)
        executor.remove_node(rig.node)
        rig.executor.add_node(rig.node)
    assert result['status'] == 0
    assert rig.node.state == 'finalized'
    assert rig.device.written[-1] == VENT_V and not rig.device.is_open


def test_shutdown_from_active_vents_and_closes(rig_factory):
    rig = rig_factory('shutdown')
    rig.activate()
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    rig.node.shutdown_bridge()
    assert rig.device.written[-1] == VENT_V and not rig.device.is_open
    assert rig.node.state == 'finalized'


def test_configure_failures_name_the_problem(rig_factory, tmp_path):
    bad = tmp_path / 'cal.yaml'
    bad.write_text('potentiometers: {hip: {offset_v: 2.5, gain_rad_per_v: 1.0, sign: 0}}\n')
    rig = rig_factory('badcal', calibration_file=str(bad))
    with pytest.raises(StartupError, match=r'potentiometers\.hip\.sign'):
        rig.node.start()
    assert rig.node.state == 'unconfigured' and rig.device.open_count == 0

    rig = rig_factory('nominal', device='serial')
    with pytest.raises(StartupError, match='nominal calibration'):
        rig.node.start()
    assert rig.device.open_count == 0

    # A coarser potentiometer (0.5 rad/V): a 86 deg limit would read 5.5 V, past the rail.
    with open(SHIPPED, encoding='utf-8') as handle:
        data = yaml.safe_load(handle)
    data['potentiometers']['hip']['gain_rad_per_v'] = 0.5
    coarse = tmp_path / 'coarse.yaml'
    coarse.write_text(yaml.safe_dump(data))
    rig = rig_factory('limit', calibration_file=str(coarse), hip_max_rad=1.5)
    with pytest.raises(StartupError, match='hip soft limit 85.9 deg'):
        rig.node.start()
    assert not rig.device.is_open

    broken = BreakableDevice()
    broken.broken = True
    rig = rig_factory('absent', dev=broken)
    with pytest.raises(StartupError, match='no device'):
        rig.node.start()


# -- commands --------------------------------------------------------------------------------


def test_garbage_nan_oversized_and_negative_never_reach_the_device(rig_factory):
    rig = rig_factory('garbage')
    rig.activate()
    dev, guard = rig.device, rig.node.guard
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    start = len(dev.written)
    nan, inf = float('nan'), float('inf')
    non_finite = [(nan,) + WALK[1:], WALK[:3] + (inf,) + WALK[4:], (-inf,) * 6, (nan,) * 6]
    dropped0, accepted0, stale0 = guard.dropped, guard.accepted, guard.stale
    for bad in non_finite * 5:
        rig.command(bad)
        rig.spin(0.004)
        rig.command(WALK)
        rig.spin(0.004)

    def late():
        return guard.stale - stale0

    # A WALK that reached the bridge after a command loss it was stamped before is refused
    # for its stamp (docs/safety.md, Late commands): only a stall past the watchdog does it.
    assert rig.spin_until(lambda: guard.accepted - accepted0 + late() >= 20)
    assert guard.dropped - dropped0 - late() == 20
    assert late() == 0 or guard.watchdog_trips > 0, late()
    # Dropped: the last safe set-point stays, exactly.  Should this loaded machine stall
    # the test's publisher past the watchdog, the set-points follow the command-loss ramp
    # instead (every muscle down by the same amount, none below safe) until the next
    # valid command: nothing else may reach the device.
    written = dev.written[start:]
    assert sum(1 for o in written if o != VENT_V) > 0.5 * len(written)
    trips0 = guard.watchdog_trips
    for outputs in written:
        pressures = rig.pressures(outputs)
        if pressures == pytest.approx(WALK, abs=1e-3):
            continue
        drop = max(w - p for w, p in zip(WALK, pressures, strict=True))
        ramp = tuple(max(w - drop, 0.0) for w in WALK)
        assert pressures == pytest.approx(ramp, abs=1e-3), (pressures, WALK)
        assert trips0 > 0, 'off the walk set-point without a command loss'

    oversized = (1.0e12, -5.0e5, 7.0e5, MAX + 1.0, -1.0e-9, 1.7e308)
    clamped0 = guard.clamped
    assert rig.spin_until(applying(rig, (MAX, 0.0, MAX, MAX, 0.0, MAX)), command=oversized)
    assert guard.clamped > clamped0
    v_max = rig.node.calibration.outputs((MAX,) * 6)[0]
    assert v_max == pytest.approx(MAX / 900000.0 * 10.0)
    for outputs in dev.written:
        assert all(math.isfinite(v) and 0.0 <= v <= v_max + 1e-12 for v in outputs)


def test_wrong_size_command_is_clamped_whatever_arrives(rig_factory):
    # MusclePressures.pressure_pa is float64[6]: rclpy (without ROS_PYTHON_CHECK_FIELDS)
    # truncates a longer list and pads a shorter one with whatever memory follows, so the
    # bridge cannot see the size. What it can and must do: clamp whatever arrives.
    rig = rig_factory('size')
    rig.activate()
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    start = len(rig.device.written)
    rig.spin(0.2, command=(9.0e5,) * 5)
    rig.spin(0.2, command=(9.0e5,) * 9)
    v_max = rig.node.calibration.outputs((MAX,) * 6)[0]
    assert any(max(o) == pytest.approx(v_max) for o in rig.device.written[start:])
    for outputs in rig.device.written:
        assert all(math.isfinite(v) and 0.0 <= v <= v_max + 1e-12 for v in outputs)


def test_slew_limit_in_the_bridge(rig_factory):
    rig = rig_factory('slew', max_slew_pa_per_s=5.0e6)
    rig.activate()
    dev = rig.device
    t0 = time.monotonic()
    assert rig.spin_until(applying(rig, (MAX,) * 6), command=(MAX,) * 6)
    writes = _writes(dev)
    ramp = [rig.pressures(o)[0] for _, o in writes]
    # Over any stretch of the writes the set-point rose no faster than 5 MPa/s (the write
    # log's times are taken after each write, the loop's before it: 2 ms of slack), no
    # single write rose by more than the 50 ms the guard credits a late loop, and
    # 0 -> 0.6 MPa took at least 120 ms.
    times = [t for t, _ in writes]
    for k in range(1, len(ramp)):
        assert ramp[k] - ramp[k - 1] <= 5.0e6 * 0.05 + 1e-6, k
        for j in range(k):
            bound = 5.0e6 * (times[k] - times[j] + 0.002) + 1e-6
            assert ramp[k] - ramp[j] <= bound, (j, k, ramp[j], ramp[k])
    first = next(i for i, p in enumerate(ramp) if p > 0.0)
    t_full = next(t for t, o in _writes(dev) if rig.pressures(o)[0] >= MAX - 1e-6)
    assert t_full - writes[first][0] >= 0.12 - 0.002
    assert t_full > t0


# -- e-stops ---------------------------------------------------------------------------------


def _writes(dev):
    """``(time, outputs)`` pairs written so far (the I/O thread appends to both lists)."""
    n = min(len(dev.write_times), len(dev.written))
    return list(zip(dev.write_times[:n], dev.written[:n], strict=True))


def _first_vent_after(dev, t):
    for when, outputs in _writes(dev):
        if when >= t and outputs == VENT_V:
            return when
    return None


def _all_vent_after(dev, t):
    return all(o == VENT_V for w, o in _writes(dev) if w >= t)


def test_soft_limit_latches_estop_until_reset(rig_factory):
    rig = rig_factory('soft')
    dev, guard = rig.device, rig.node.guard
    # The device's reads and writes in the order the I/O thread made them.
    events = []
    read, write = dev.read_joint_volts, dev.write_outputs

    def logged_read():
        v = read()
        events.append(('read', v))
        return v

    def logged_write(outputs_v):
        events.append(('write', tuple(outputs_v)))
        return write(outputs_v)

    dev.read_joint_volts, dev.write_outputs = logged_read, logged_write
    rig.activate()
    dev.volts = volts(0.2, 0.3)
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    t_bad = time.monotonic()
    bad = volts(1.2, 0.3)  # hip 68.8 deg, limit 60 deg
    dev.volts = bad
    assert rig.spin_until(
        lambda: guard.estop_reason is not None and _first_vent_after(dev, t_bad) is not None,
        command=WALK,
    )
    assert 'hip angle 68.8 deg' in guard.estop_reason
    t_vent = _first_vent_after(dev, t_bad)
    # Latched at the reading (docs/safety.md, H3): the write of the very cycle that read
    # the bad angle is the vent, however late the machine ran that cycle.
    first_bad = next(i for i, (kind, v) in enumerate(events) if kind == 'read' and v == bad)
    kind, outputs = next(e for e in events[first_bad:] if e[0] == 'write')
    assert outputs == VENT_V and any(o != VENT_V for k, o in events[:first_bad] if k == 'write'), (
        'not vented by the cycle that read the bad angle'
    )
    dev.volts = volts(0.1, 0.3)  # back within limits: still latched
    rig.spin(0.3, command=WALK)
    assert _all_vent_after(dev, t_vent) and guard.estop_reason is not None
    dev.volts = volts(1.2, 0.3)
    refused = rig.reset()
    assert not refused.success and 'hip angle' in refused.message
    assert guard.estop_reason is not None
    dev.volts = volts(0.1, 0.3)
    rig.spin(0.2, command=WALK)
    assert _all_vent_after(dev, t_vent)
    ok = rig.reset()
    assert ok.success and 'hip angle 68.8 deg' in ok.message
    assert rig.spin_until(applying(rig, WALK), command=WALK)


def test_estop_survives_deactivate_cleanup_and_configure(rig_factory):
    rig = rig_factory('persist')
    rig.activate()
    assert rig.estop().success
    for tid in (
        Transition.TRANSITION_DEACTIVATE,
        Transition.TRANSITION_CLEANUP,
        Transition.TRANSITION_CONFIGURE,
        Transition.TRANSITION_ACTIVATE,
    ):
        assert rig.transition(tid)
    t = time.monotonic()
    rig.spin(0.3, command=WALK)
    assert 'operator' in rig.node.guard.estop_reason
    assert _all_vent_after(rig.device, t)
    assert rig.reset().success
    assert rig.spin_until(applying(rig, WALK), command=WALK)


def test_open_wire_latches_and_publishes_no_angle(rig_factory):
    rig = rig_factory('wire')
    rig.activate()
    dev = rig.device
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    dev.volts = (0.0, 2.5)
    assert rig.spin_until(lambda: rig.node.guard.estop_reason is not None, command=WALK)
    assert 'open wire' in rig.node.guard.estop_reason
    rig.spin(0.2, command=WALK)
    assert all(m.position[0] > -1.0 for m in rig.joints)  # 0 V would read -137 deg
    assert not rig.reset().success
    dev.volts = (2.5, 2.5)
    assert rig.reset().success


def test_device_error_latches_and_reset_reopens(rig_factory):
    dev = BreakableDevice()
    rig = rig_factory('deverr', dev=dev)
    rig.activate()
    guard = rig.node.guard
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    dev.broken = True
    assert rig.spin_until(lambda: guard.estop_reason is not None, command=WALK)
    assert 'device error: cable cut' in guard.estop_reason
    reads = dev.reads
    assert rig.spin_until(
        lambda: any(
            s.values and 'failed' in dict((kv.key, kv.value) for kv in s.values)['device_state']
            for _, s in rig.diags
        ),
        3.0,
        command=WALK,
    )
    assert dev.reads == reads  # the I/O loop leaves a failed device
    refused = rig.reset()
    assert not refused.success and 'still failed' in refused.message
    dev.broken = False
    ok = rig.reset()
    assert ok.success and dev.open_count == 2
    assert rig.spin_until(applying(rig, WALK), command=WALK)


def test_device_watchdog_expiry_while_active_latches(rig_factory):
    rig = rig_factory('devdog')
    dev = rig.device
    assert rig.transition(Transition.TRANSITION_CONFIGURE)
    dev.watchdog_fired = True  # fired while inactive: expected, not a fault
    assert rig.transition(Transition.TRANSITION_ACTIVATE)
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    assert rig.node.guard.estop_reason is None
    t = time.monotonic()
    dev.watchdog_fired = True  # fired while commanding: the link went silent
    assert rig.spin_until(lambda: _first_vent_after(dev, t) is not None, command=WALK)
    assert 'device watchdog expired' in rig.node.guard.estop_reason
    rig.spin(0.1, command=WALK)
    assert _all_vent_after(dev, _first_vent_after(dev, t))


def test_bug_in_the_io_loop_vents_and_exits(rig_factory):
    dev = BuggyDevice()
    rig = rig_factory('bug', dev=dev)
    rig.activate()
    assert rig.spin_until(lambda: rig.node.fatal_error is not None, command=WALK)
    assert 'ZeroDivisionError' in rig.node.fatal_error
    assert dev.written[-1] == VENT_V
    t0 = time.monotonic()
    assert spin_bridge(rig.node, rig.executor, threading.Event(), lambda: None) == 1
    assert time.monotonic() - t0 < 0.5


# -- diagnostics and joint_states -----------------------------------------------------------


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def test_diagnostics_rate_and_content(rig_factory):
    from diagnostic_msgs.msg import DiagnosticStatus

    # 250 Hz: in this process the I/O thread shares the GIL with the test's spin loop.
    rig = rig_factory('diag', rate_hz=250.0)
    # Published by a steady timer at diagnostics_rate_hz (2 Hz shipped, >= 1 Hz allowed):
    # the timer is the behaviour; when its callbacks run on a loaded machine is the
    # scheduler's business (`make bench` measures it).
    periods = [t.timer_period_ns for t in rig.node.timers]
    assert int(1e9 / rig.node.diagnostics_rate_hz) in periods
    assert rig.node.diagnostics_rate_hz >= 1.0
    rig.activate()
    rig.diags.clear()
    assert rig.spin_until(lambda: len(rig.diags) >= 3, 10.0, command=WALK)
    active = [s for _, s in rig.diags if _values(s)['watchdog'] == 'commanding']
    assert active, [s.message for _, s in rig.diags]
    status = active[-1]
    v = _values(status)
    rate = float(v['loop_rate_hz'])
    assert 0.0 < rate <= 255.0
    # OK means the loop keeps >= 90 % of its rate; a slower loop is reported as such.
    if rate >= 225.0:
        assert status.level == DiagnosticStatus.OK and status.message == 'active, commanding'
    else:
        assert status.level == DiagnosticStatus.WARN
        assert status.message == f'active, commanding, loop at {rate:.0f} of 250 Hz'
    assert status.hardware_id == 'fake (in-memory)'
    assert v['lifecycle_state'] == 'active' and v['estop'] == 'clear'
    assert v['device_state'] == 'open'
    assert 0 < int(v['commands_accepted']) <= rig.node.guard.accepted

    guard = rig.node.guard
    dropped, clamped, stale = guard.dropped, guard.clamped, guard.stale
    rig.command((float('nan'),) * 6)
    rig.command((float('nan'),) * 6)
    rig.command((2.0e6,) * 6)
    # Wait for the bridge to take all three before the walk resumes: the command topic
    # keeps the last 10, so a walk published into a busy executor could push them out.
    assert rig.spin_until(lambda: guard.clamped == clamped + 1, 5.0)
    rig.diags.clear()
    rig.spin(1.2, command=WALK)
    v = _values(rig.diags[-1][1])
    # Less any WALK a stall past the watchdog made late (refused for its stamp).
    late = int(v['commands_stale']) - stale
    assert int(v['commands_dropped']) - dropped - late == 2
    assert late == 0 or guard.watchdog_trips > 0, late
    assert int(v['commands_clamped']) - clamped == 1
    assert late or 'non-finite' in v['last_drop_reason']

    trips = rig.node.guard.watchdog_trips
    rig.diags.clear()
    rig.spin(1.2)
    status = rig.diags[-1][1]
    assert status.level == DiagnosticStatus.WARN and 'watchdog vented' in status.message
    # >= : a command still queued when `trips` was read can re-arm it once more under load
    assert int(_values(status)['watchdog_trips']) >= trips + 1

    rig.estop()
    rig.diags.clear()
    rig.spin(0.8)
    status = rig.diags[-1][1]
    assert status.level == DiagnosticStatus.ERROR and 'EMERGENCY STOP' in status.message


def test_joint_states_at_the_device_rate_with_sensor_qos(rig_factory):
    rig = rig_factory('joints', rate_hz=200.0)
    rig.device.volts = volts(0.2, 0.5)
    rig.activate()
    rig.spin(0.3)
    rig.joints.clear()
    rig.spin(1.0)
    # One sample per I/O cycle, stamped as it is read: the period of the stamps is the
    # device rate's.  Their median holds it whatever stalls the machine adds (a count in
    # a wall-clock window measures the machine, and this process's GIL, as well).
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in rig.joints])
    # A test process starved of CPU spins late and finds only the newest samples the
    # sensor queue keeps (5): consecutive still, so their period is the device's.
    assert 5 <= len(stamps) <= 205, len(stamps)
    assert np.median(np.diff(stamps)) == pytest.approx(1.0 / 200.0, rel=0.1)
    msg = rig.joints[-1]
    assert list(msg.name) == ['hip', 'knee']
    assert msg.position[0] == pytest.approx(0.2, abs=1e-6)
    assert msg.position[1] == pytest.approx(0.5, abs=1e-6)
    pubs = rig.probe.get_publishers_info_by_topic(f'{rig.ns}/joint_states')
    assert pubs and pubs[0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT


def test_decimated_joint_states_every_reading_still_checked(rig_factory):
    rig = rig_factory('decimated', rate_hz=1000.0, joint_states_decimation=5)
    rig.device.volts = volts(0.2, 0.5)
    rig.activate()
    node = rig.node
    assert rig.spin_until(lambda: node.readings > 20, 10.0)
    rig.joints.clear()
    # The I/O thread counts and stamps: a window of the ROS clock around the counts.
    t0_s = node.get_clock().now().nanoseconds * 1e-9
    readings0 = node.readings
    published0 = node.joint_states_published
    assert rig.spin_until(lambda: node.readings - readings0 >= 500, 20.0)
    readings = node.readings - readings0
    published = node.joint_states_published - published0
    t1_s = node.get_clock().now().nanoseconds * 1e-9
    # joint_states carries the first of every five readings, however fast the loop ran.
    assert abs(published - readings / 5) <= 2, (published, readings)
    rig.spin(0.2)  # what was in flight at t1
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in rig.joints])
    inside = stamps[(stamps >= t0_s) & (stamps <= t1_s)]
    assert 0 < len(inside) <= published + 2 and np.all(np.diff(stamps) > 0), (
        len(inside),
        published,
    )
    # Every reading, published or not, passes the interlock: an open wire latches.
    rig.device.volts = (0.0, rig.device.volts[1])
    assert rig.spin_until(lambda: rig.node.guard.estop_reason is not None, 2.0)
    assert 'open wire' in rig.node.guard.estop_reason


# -- one commander ---------------------------------------------------------------------------


def test_a_second_publisher_mid_walk_is_refused_and_reported(rig_factory):
    from diagnostic_msgs.msg import DiagnosticStatus

    from airgait_common.node_helpers import COMMAND_QOS

    rig = rig_factory('commander', rate_hz=250.0)
    rig.activate()
    assert rig.spin_until(applying(rig, WALK), command=WALK)
    assert rig.spin_until(lambda: rig.node.core.commanders.commander is not None, command=WALK)
    assert rig.node.core.commanders.commander[0] == f'{rig.ns}/probe'
    # Someone else on the domain publishes pressure_command, mid-walk.
    intruder = rclpy_node(rig, 'laptop')
    pub = intruder.create_publisher(rig.msg_type, 'pressure_command', COMMAND_QOS)
    rig.executor.add_node(intruder)
    attack = (590000.0,) * 6
    n_written = len(rig.device.written)

    def publish_both():
        msg = rig.msg_type()
        # Freshly stamped: refused for being a second commander, not for its stamp.
        msg.header.stamp = intruder.get_clock().now().to_msg()
        msg.pressure_pa = list(attack)
        pub.publish(msg)
        return WALK

    dropped = rig.node.guard.dropped
    assert rig.spin_until(lambda: bool(rig.node.core.commanders.others), 5.0, command=WALK)
    rig.diags.clear()
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        rig.command(publish_both())
        rig.executor.spin_once(timeout_sec=0.002)
    # Not one of the intruder's set-points reached the device, and the commander's were
    # refused as well (messages carry no publisher id): held, then down the loss ramp.
    written = [rig.pressures(v) for v in rig.device.written[n_written:]]
    assert not any(p == pytest.approx(attack, abs=1.0) for p in written)
    assert rig.node.guard.dropped > dropped
    assert 'one commander only' in rig.node.guard.last_problem
    assert rig.node.guard.ramping or rig.node.guard.vented
    errors = [s for _, s in rig.diags if s.level == DiagnosticStatus.ERROR]
    assert errors, [s.message for _, s in rig.diags]
    v = _values(errors[-1])
    assert v['other_publishers'] == f'{rig.ns}/laptop' and v['commander'] == f'{rig.ns}/probe'
    assert 'laptop' in errors[-1].message
    # The intruder leaves: the commander drives again.
    rig.executor.remove_node(intruder)
    intruder.destroy_node()
    assert rig.spin_until(lambda: not rig.node.core.commanders.others, 5.0, command=WALK)
    assert rig.spin_until(applying(rig, WALK), 5.0, command=WALK)
    assert rig.node.core.commanders.commander[0] == f'{rig.ns}/probe'


def rclpy_node(rig, name):
    import rclpy

    return rclpy.create_node(name, namespace=rig.ns, context=rig.node.context)
