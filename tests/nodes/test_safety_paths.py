"""One command stream, three users of the safety rules: identical set-points.

hw_bridge (the orthosis), sim_plant (the live simulated leg) and the offline harness
each build their guard from config/safety.yaml.  The same recorded stream (ramps, a
full-scale jump, a NaN, out-of-range values, an 80 ms gap, and commands stamped with a
stale sample, a sample from the future, a sample older than the last one's, and after
the gap a sample from before the command loss) is fed through each one's own code path
on one clock: a command that left the controller at a 5 ms step reaches the set-points
at the next 1 ms update, as in the harness's lockstep loop.
"""

import math

import numpy as np
import pytest
from conftest import write_safety_config
from rclpy.parameter import Parameter

from airgait_common.calibration import Calibration
from airgait_common.config_files import resolve_config
from airgait_common.safety_config import load_safety_config

pytestmark = [pytest.mark.live, pytest.mark.timeout(180)]

DT_S = 0.001  # set-point update period (safety.yaml update_rate_hz)
CTRL_STEPS = 5  # plant steps per control step (200 Hz)
N_STEPS = 120  # 0.6 s of control steps
NAN_STEP, GAP = 40, range(70, 86)  # a NaN command; 16 steps (80 ms) with no command
# Commands whose sample is not the step's own: offset of its sample time from the step, s.
# Each must be refused, whatever it asks for (all six at 590 kPa).
BAD_STAMPS = {
    50: -0.15,  # 150 ms old: older than max_command_age_s
    55: +0.02,  # from the future
    60: -0.015,  # fresh enough, but older than the last command's sample
    86: -0.06,  # first after the gap: its sample was taken before the watchdog expired
}


def _stream(refused_as_silence=False):
    """``(pressures, sample time s)`` per control step (None: nothing sent).

    With ``refused_as_silence`` the commands the stamp rules must refuse are not sent at
    all: a refused command must leave the set-points exactly as silence would.
    """
    out = []
    for k in range(N_STEPS):
        if k in GAP or (refused_as_silence and k in BAD_STAMPS):
            out.append(None)
            continue
        t = k * CTRL_STEPS * DT_S
        if k in BAD_STAMPS:
            out.append(((5.9e5,) * 6, t + BAD_STAMPS[k]))
            continue
        p = [2.0e5 + 1.5e5 * math.sin(2 * math.pi * t + i) for i in range(6)]
        if 20 <= k < 30:
            p[0] = 6.0e5  # a full-scale jump: ramps at the slew limit
        if k == 30:
            p[1] = -5.0e4  # below range: clamped to 0
        if k == 31:
            p[2] = 9.0e5  # above range: clamped to the maximum
        if k == NAN_STEP:
            p[3] = float('nan')  # dropped; the last valid command stands
        out.append((tuple(p), t))
    return out


def _arrivals():
    """``{tick: (pressures, sample s)}``: each command reaches the set-points one update later."""
    return {k * CTRL_STEPS + 1: c for k, c in enumerate(_stream()) if c is not None}


def _harness_setpoints(stream):
    from airgait_common.safety_config import simulated_safety_layer
    from airgait_sim.harness import build, run_closed_loop

    class Replay:
        def __init__(self):
            self.k = 0
            self.stream = stream

        def reset(self):
            self.k = 0

        def sample_s(self):
            """The sample time the step about to command stamps (the stream's)."""
            c = self.stream[min(self.k, len(self.stream) - 1)]
            return self.k * CTRL_STEPS * DT_S if c is None else c[1]

        def command(self, dt, *args):
            c = self.stream[self.k]
            self.k += 1
            if c is None:
                return None
            return _Out(c[0])

    replay = Replay()
    _, plant, _ = build(_config_dir(), seed=1)
    # The harness stamps a command with the plant's reading time; the stream's own stamps
    # replace it, as a recording would carry them.
    stamped = {'measurement_stamp': property(lambda _: replay.sample_s())}
    plant.__class__ = type('StampedPlant', (type(plant),), stamped)
    seen = []
    plant.set_pressure_command = _spy(plant.set_pressure_command, seen)
    safety = load_safety_config(resolve_config('', 'safety.yaml'))
    calibration = Calibration.load(resolve_config('', 'hw_calibration.yaml'))
    run_closed_loop(
        replay,
        plant,
        N_STEPS * CTRL_STEPS * DT_S,
        period_s=2.0,
        safety=simulated_safety_layer(safety, calibration, 1.0 / DT_S),
        timing=None,
    )
    return np.array(seen)


class _Out:
    def __init__(self, p):
        self.pressures = p
        self.clamped = self.contraction_clipped = self.slew_limited = (False,) * 6
        self.tau_hip = self.tau_knee = 0.0


def _spy(fn, seen):
    def wrapped(pressures):
        seen.append(tuple(pressures))
        return fn(pressures)

    return wrapped


def _config_dir():
    import os

    return os.path.dirname(resolve_config('', 'safety.yaml'))


def _message(command):
    from airgait_msgs.msg import MusclePressures

    pressures, sample_s = command
    msg = MusclePressures()
    msg.pressure_pa = [float(v) for v in pressures]
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(_ns(sample_s), 1_000_000_000)
    return msg


def _ns(t_s):
    return int(round(t_s * 1e9))


class _Clock:
    """The replay's one clock: steady s for the guard, ROS ns for stamps (same origin)."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now

    def ros_ns(self):
        return _ns(self.now)


def _sim_plant_setpoints(ctx):
    from airgait_sim.nodes.sim_plant import SimPlantNode

    node = SimPlantNode(context=ctx, parameter_overrides=[Parameter('seed', value=1)])
    try:
        clock = _Clock()
        node._now, node._ros_now_ns = clock, clock.ros_ns
        seen = []
        node.plant.set_pressure_command = _spy(node.plant.set_pressure_command, seen)
        arrivals = _arrivals()
        for tick in range(N_STEPS * CTRL_STEPS):
            clock.now = tick * DT_S  # the harness's own clock: t = tick * dt
            if tick in arrivals:
                node._on_command(_message(arrivals[tick]))
            node._tick()
        return np.array(seen), node.guard.stale
    finally:
        node.destroy_node()


def _hw_bridge_setpoints(ctx):
    from airgait_hw.devices import FakeDevice
    from airgait_hw.nodes.hw_bridge import HwBridgeNode

    device = FakeDevice()
    node = HwBridgeNode(
        context=ctx, device=device, parameter_overrides=[Parameter('autostart', value=False)]
    )
    try:
        node.trigger_configure()
        assert node.state == 'inactive', node.last_error
        node.trigger_activate()
        assert node.state == 'active'
        node._stop_io()  # the test drives the cycles itself, on its own clock
        clock = _Clock()
        node._now, node._ros_now_ns = clock, clock.ros_ns
        del device.written[:]
        arrivals = _arrivals()
        for tick in range(N_STEPS * CTRL_STEPS):
            clock.now = tick * DT_S  # the harness's own clock: t = tick * dt
            if tick in arrivals:
                node._on_command(_message(arrivals[tick]))
            node._cycle()
        written = np.array([node.calibration.pressures(v) for v in device.written])
        return written, node.guard.stale
    finally:
        node.shutdown_bridge()
        node.destroy_node()


def test_three_paths_give_identical_setpoints(ctx):
    harness = _harness_setpoints(_stream())
    sim, sim_stale = _sim_plant_setpoints(ctx)
    hw, hw_stale = _hw_bridge_setpoints(ctx)
    n = N_STEPS * CTRL_STEPS
    assert harness.shape == sim.shape == hw.shape == (n, 6)
    np.testing.assert_array_equal(harness, sim)
    np.testing.assert_allclose(hw, sim, rtol=0, atol=1e-6)  # Pa, through volts and back
    # The rules really acted (an independent reading of the stream):
    cfg = load_safety_config(resolve_config('', 'safety.yaml'))
    step = cfg.max_slew_pa_per_s * DT_S
    assert np.max(np.abs(np.diff(sim[1:], axis=0))[~_vent_edges(sim)]) <= step + 1e-6
    jump = sim[20 * CTRL_STEPS + 1 : 30 * CTRL_STEPS + 1, 0]
    assert np.all(np.diff(jump) <= step + 1e-6) and jump[-1] < 6.0e5  # ramping, not there
    assert sim[30 * CTRL_STEPS + 2, 1] >= 0.0 and sim[31 * CTRL_STEPS + 2 :, 2].max() <= 6.0e5
    gap_start = (GAP.start - 1) * CTRL_STEPS + 1  # last command before the gap
    vent_at = gap_start + int(round(cfg.watchdog_timeout_s / DT_S)) + 1
    # Command loss (docs/safety.md, H2): held up to the watchdog, then down the ramp.
    span = sim[vent_at + 1 : GAP.stop * CTRL_STEPS]
    assert np.any(sim[vent_at - 2] > 0.0)
    assert np.all(np.diff(span, axis=0) <= 1e-6)  # never rising
    ramp = cfg.command_loss_ramp_pa_per_s
    if ramp:
        drop = span[0] - span[-1]
        on_ramp = span[-1] > 0.0
        assert on_ramp.any()
        np.testing.assert_allclose(drop[on_ramp], ramp * DT_S * (len(span) - 1), atol=ramp * DT_S)
    else:
        assert np.all(span == 0.0)
    # Every command the stamp rules refuse left the set-points exactly as if it had never
    # been sent, in every path.
    np.testing.assert_array_equal(harness, _harness_setpoints(_stream(refused_as_silence=True)))
    assert sim_stale == hw_stale == len(BAD_STAMPS)


def _vent_edges(p):
    """Steps whose change is a vent (all six to 0): the one change not slew limited."""
    return np.all(p[2:] == 0.0, axis=1)


def test_a_custom_safety_file_reaches_every_path(ctx, tmp_path):
    path = write_safety_config(tmp_path, max_slew_pa_per_s=1.0e6, watchdog_timeout_s=0.1)
    from airgait_hw.nodes.hw_bridge import HwBridgeNode
    from airgait_sim.nodes.sim_plant import SimPlantNode

    sim = SimPlantNode(context=ctx, parameter_overrides=[Parameter('safety_config', value=path)])
    hw = HwBridgeNode(
        context=ctx,
        parameter_overrides=[
            Parameter('autostart', value=False),
            Parameter('safety_config', value=path),
        ],
    )
    try:
        for guard in (sim.guard, hw.guard):
            assert guard.slew == 1.0e6 and guard.timeout_s == 0.1
    finally:
        sim.destroy_node()
        hw.destroy_node()
