"""gait_reference: publishes the desired hip and knee motion (airgait_msgs/GaitReference)."""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from airgait_common.node_helpers import (
    COMMAND_QOS,
    ParameterChangeCount,
    ParameterSet,
    guarded_setup,
    publish_diagnostic,
    run_node,
)
from airgait_common.param_spec import spec_of
from airgait_control.model.gait import GaitGenerator
from airgait_msgs.msg import GaitReference

NODE_NAME = 'gait_reference'

# Longest elapsed time one step catches up after a stall, s (couple_controller carries the
# reference through gaps up to reference_carry_s, 0.25 s shipped).
MAX_CATCH_UP_S = 0.5
# /diagnostics publication period, s.
DIAGNOSTICS_PERIOD_S = 1.0


class GaitReferenceNode(Node):
    """Steps the ROS-free GaitGenerator at a fixed rate and publishes each sample."""

    def __init__(self, *, node_name=NODE_NAME, namespace=None, **kwargs):
        super().__init__(node_name, namespace=namespace, **kwargs)
        guarded_setup(self, self._setup)
        self.parameter_changes = ParameterChangeCount(self)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=self._steady)

    def _setup(self):
        ps = self.params = ParameterSet(self)
        v = ps.declare_spec(spec_of(NODE_NAME))
        rate, period, amplitude = v['rate_hz'], v['period_s'], v['amplitude_scale']
        ramp, walking = v['ramp_time_s'], v['walking']
        self.generator = GaitGenerator(
            period_s=period, amplitude_scale=amplitude, ramp_time_s=ramp, running=walking
        )
        self._walking = walking
        ps.add_rule(self._check_runtime)
        ps.on_change(self._apply)
        self._pub = self.create_publisher(GaitReference, 'gait_reference', COMMAND_QOS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._nominal_dt = 1.0 / rate
        self._last_ns = None
        self._timer = self.create_timer(self._nominal_dt, self._tick, clock=self._steady)
        self.get_logger().info(f'publishing gait_reference at {rate:g} Hz, period {period:g} s')

    def _check_runtime(self, values):
        for name in ('period_s', 'amplitude_scale'):
            if not math.isfinite(values[name]):
                return f'{name}: must be finite'
        return None

    def _apply(self, values):
        self.generator.set_period(values['period_s'])
        self.generator.set_amplitude(values['amplitude_scale'])
        if values['walking'] != self._walking:
            # Both go through the generator's C2 ramp: no step in the reference.
            self._walking = values['walking']
            if self._walking:
                self.generator.start()
            else:
                self.generator.stop()
        self.get_logger().info(
            f'period {values["period_s"]:g} s, amplitude '
            f'{values["amplitude_scale"]:g}, '
            f'{"walking" if self._walking else "standing"} '
            '(blending smoothly)'
        )

    def _tick(self):
        now_ns = self._steady.now().nanoseconds
        # A late timer advances the reference by the real elapsed time, so after a stall
        # of this node it resumes where couple_controller, which carries the curve on by
        # the same clock, already is; only a stall longer than any carry (a debugger) is
        # capped, so the reference never leaps far ahead.
        dt = self._nominal_dt if self._last_ns is None else (now_ns - self._last_ns) * 1e-9
        dt = min(max(dt, 1e-6), MAX_CATCH_UP_S)
        self._last_ns = now_ns
        s = self.generator.step(dt)
        msg = GaitReference()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.phase = s.phase
        msg.period_s = s.period_s
        msg.hip_position_rad = s.hip
        msg.hip_velocity_rad_s = s.hip_vel
        msg.hip_acceleration_rad_s2 = s.hip_acc
        msg.knee_position_rad = s.knee
        msg.knee_velocity_rad_s = s.knee_vel
        msg.knee_acceleration_rad_s2 = s.knee_acc
        self._pub.publish(msg)

    def publish_diagnostics(self):
        """Publish the reference's state and refused parameter changes on /diagnostics."""
        v = self.params.values
        status = DiagnosticStatus()
        status.name = f'{self.get_fully_qualified_name()}: gait reference'
        status.hardware_id = 'gait_reference'
        status.level, status.message = (
            DiagnosticStatus.OK,
            ('walking' if self._walking else 'standing'),
        )
        values = {
            'period_s': f'{v["period_s"]:g}',
            'amplitude_scale': f'{v["amplitude_scale"]:g}',
            'walking': str(self._walking).lower(),
            'parameter_changes_rejected': self.parameter_changes.refused,
        }
        status.values = [KeyValue(key=k, value=str(x)) for k, x in values.items()]
        publish_diagnostic(self, self._diag_pub, status)


def main(args=None):
    """Run gait_reference until SIGINT/SIGTERM."""
    return run_node(GaitReferenceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
