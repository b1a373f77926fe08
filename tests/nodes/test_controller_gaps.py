"""couple_controller through input gaps, on a controlled clock (no wall-clock waits).

The node is built in-process; its steady clock is replaced by one the test advances, its
inputs are handed to its callbacks and its publications are captured.
"""

import math

import pytest
import rclpy
from rclpy.parameter import Parameter

from airgait_control.model.gait import GaitGenerator

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]

DT_S = 0.005  # control period at 200 Hz


class FakeClock:
    def __init__(self):
        self.ns = 1_000_000_000

    def now(self):
        clock = self

        class _T:
            nanoseconds = clock.ns

        return _T()


@pytest.fixture
def rig():
    from sensor_msgs.msg import JointState

    from airgait_control.nodes.couple_controller import CoupleControllerNode
    from airgait_msgs.msg import GaitReference

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = CoupleControllerNode(
        namespace='/gaps',
        context=ctx,
        parameter_overrides=[
            Parameter('reference_carry_s', value=0.25),
            Parameter('joint_prediction_s', value=0.05),
            Parameter('input_timeout_s', value=0.05),
        ],
    )
    clock = FakeClock()
    node._steady = clock
    commands, states = [], []
    node._cmd_pub.publish = commands.append
    node._state_pub.publish = states.append
    gen = GaitGenerator(period_s=2.0, ramp_time_s=0.5)

    class Rig:
        pass

    r = Rig()
    r.node, r.clock, r.commands, r.states, r.gen = node, clock, commands, states, gen
    r.t = 0.0

    def advance(seconds, reference=True, joints=True, offset_rad=(-0.01, 0.02)):
        """Advance time by ``seconds`` in 5 ms steps, feeding the inputs asked for, with the
        leg ``offset_rad`` (hip, knee) off the reference."""
        for _ in range(int(round(seconds / DT_S))):
            clock.ns += int(DT_S * 1e9)
            r.t += DT_S
            s = gen.step(DT_S)
            if reference:
                msg = GaitReference()
                msg.phase, msg.period_s = s.phase, s.period_s
                msg.hip_position_rad, msg.knee_position_rad = s.hip, s.knee
                msg.hip_velocity_rad_s, msg.knee_velocity_rad_s = s.hip_vel, s.knee_vel
                msg.hip_acceleration_rad_s2, msg.knee_acceleration_rad_s2 = s.hip_acc, s.knee_acc
                node._on_reference(msg)
            if joints:
                js = JointState()
                js.name = ['hip', 'knee']
                js.position = [s.hip + offset_rad[0], s.knee + offset_rad[1]]
                sec = int(r.t)
                js.header.stamp.sec, js.header.stamp.nanosec = sec, int((r.t - sec) * 1e9)
                node._on_joint_states(js)
            node._tick()

    r.advance = advance
    yield r
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _walk_into_steady_gait(rig):
    rig.advance(0.5 + 2.2)  # past the ramp, into the gait
    assert rig.node._carrier.on_curve
    assert rig.states[-1].commanding and rig.states[-1].status == 'ok'


def test_gait_reference_gap_is_carried_on_by_the_curve(rig):
    _walk_into_steady_gait(rig)
    n = len(rig.commands)
    rig.advance(0.2, reference=False)  # gait_reference stalls 200 ms
    # Commanding on every tick through the gap, saying so.
    assert len(rig.commands) - n == 40
    assert all(s.commanding for s in rig.states[-40:])
    assert 'gait_reference carried' in rig.states[-1].status
    # The carried reference is the gait generator's own curve (independent: rig.gen).
    truth = rig.gen.sample()
    assert rig.states[-1].reference_position_rad[0] == pytest.approx(truth.hip, abs=1e-6)
    assert rig.states[-1].reference_position_rad[1] == pytest.approx(truth.knee, abs=1e-6)
    rig.advance(0.1, reference=False)  # past reference_carry_s
    assert not rig.states[-1].commanding
    assert rig.states[-1].status.startswith('gait_reference stale')
    rig.advance(DT_S)  # the reference is back
    assert rig.states[-1].commanding and rig.states[-1].status == 'ok'


def test_joint_states_gap_is_predicted_then_stale_then_commanding_on_the_first_sample(rig):
    _walk_into_steady_gait(rig)
    rig.advance(0.04, joints=False)  # a 40 ms joint_states gap
    assert all(s.commanding for s in rig.states[-8:])
    assert 'joint_states predicted' in rig.states[-1].status
    rig.advance(0.03, joints=False)  # 70 ms: past joint_prediction_s
    assert not rig.states[-1].commanding
    assert rig.states[-1].status.startswith('joint_states stale')
    n = len(rig.commands)
    # The first fresh sample commands at once, without waiting for a timer tick.
    from sensor_msgs.msg import JointState

    js = JointState()
    js.name, js.position = ['knee', 'hip'], [0.2, 0.1]  # names in any order
    sec = int(rig.t)  # fresh: the rig's time now
    js.header.stamp.sec, js.header.stamp.nanosec = sec, int((rig.t - sec) * 1e9)
    rig.node._on_joint_states(js)
    assert len(rig.commands) == n + 1 and rig.states[-1].commanding


def test_prediction_uses_the_last_tracking_error(rig):
    """During a joint gap the law gets q_ref(now) - (q_ref(then) - q(then))."""
    _walk_into_steady_gait(rig)
    seen = []
    law = rig.node.active_law
    original = law.command

    def spy(dt, reference, measured):
        seen.append(measured)
        return original(dt, reference, measured)

    law.command = spy
    rig.advance(0.03, joints=False)
    ref_hip, ref_knee = rig.gen.sample().hip, rig.gen.sample().knee
    last = seen[-1]
    assert last.q_hip_rad == pytest.approx(ref_hip - 0.01, abs=1e-6)
    assert last.q_knee_rad == pytest.approx(ref_knee + 0.02, abs=1e-6)
    assert math.isfinite(last.qd_hip_rad_s) and math.isfinite(last.qd_knee_rad_s)


def test_bridges_off_restore_the_plain_timeout(rig):
    _walk_into_steady_gait(rig)
    assert rig.node.set_parameters(
        [Parameter('reference_carry_s', value=0.0), Parameter('joint_prediction_s', value=0.0)]
    )[0].successful
    rig.advance(0.06, reference=False)
    assert rig.states[-1].status.startswith('gait_reference stale')


def test_controller_state_reports_the_feedback_gain_the_law_applies(rig):
    """A 5 Hz knee disturbance drives the PD correction into the slew limit: the gain
    falls, never below saturation_min_gain, and controller_state carries it."""
    from airgait_common.config_files import config_dir
    from airgait_common.param_spec import node_parameters

    shipped = node_parameters(config_dir(), 'couple_controller')
    names = [n for n in shipped if n.startswith(('base_', 'kp_', 'kd_', 'saturation_'))]
    assert 'saturation_min_gain' in names and shipped['saturation_min_gain'] == 0.3
    done = rig.node.set_parameters([Parameter(n, value=shipped[n]) for n in names])
    assert all(r.successful for r in done), done
    _walk_into_steady_gait(rig)  # the leg 0.6 / 1.1 deg off: small corrections
    assert all(s.feedback_gain == 1.0 for s in rig.states[-100:])
    for k in range(6):  # a 5 Hz, +-17 deg knee square wave: the feedback swings
        rig.advance(0.1, offset_rad=(0.0, 0.3 * (-1) ** k))
    gains = [s.feedback_gain for s in rig.states[-120:]]
    assert min(gains) < 0.9 and min(gains) >= 0.3 - 1e-12, gains
    # Back on the reference the gain recovers (time constant 0.5 s: 1 - e^-4 in 2 s).
    rig.advance(2.0)
    assert rig.states[-1].feedback_gain > 0.95
    # Not commanding: the field says 1 (nothing lowered).
    rig.advance(0.1, joints=False)
    assert not rig.states[-1].commanding and rig.states[-1].feedback_gain == 1.0
