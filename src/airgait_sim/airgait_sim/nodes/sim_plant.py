"""sim_plant: the simulated leg behind the same topics and e-stop services as hw_bridge.

``~/estop`` latches the emergency stop of the same command guard hw_bridge uses (all six
regulators vent at the next plant step, commands are dropped), ``~/reset_estop`` clears
it once the leg is within the soft limits; ``/diagnostics`` carries the e-stop and
watchdog state with hw_bridge's keys, at ``diagnostics_rate_hz`` and at once when the
regulators vent on an e-stop.  hw_bridge's one-commander rule holds here too: while a
second node publishes ``pressure_command`` every command is refused (two demos on one
domain, a ``ros2 topic pub`` beside the controller) and the guard holds, then ramps to
safe.
"""

import math
import time
from array import array

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from airgait_common.calibration import Calibration
from airgait_common.commanders import COMMANDER_CHECK_S, Commanders
from airgait_common.config_files import read_yaml, resolve_config
from airgait_common.errors import ConfigError
from airgait_common.node_helpers import (
    COMMAND_QOS,
    SENSOR_QOS,
    ParameterChangeCount,
    ParameterSet,
    guarded_setup,
    publish_diagnostic,
    run_node,
    sample_time,
    topic_publishers,
)
from airgait_common.param_spec import spec_of
from airgait_common.safety_config import load_safety_config, simulated_safety_layer
from airgait_msgs.msg import GaitReference, MusclePressures
from airgait_sim.plant.leg import LegPlant, PlantDivergedError
from airgait_sim.subject.model import plant_model, subject_named

NODE_NAME = 'sim_plant'


class SimPlantNode(Node):
    """Integrates the plant in real time and publishes its potentiometer readings."""

    def __init__(self, *, node_name=NODE_NAME, namespace=None, **kwargs):
        super().__init__(node_name, namespace=namespace, **kwargs)
        guarded_setup(self, self._setup)
        self.parameter_changes = ParameterChangeCount(self)

    def _setup(self):
        ps = self.params = ParameterSet(self)
        v = ps.declare_spec(spec_of(NODE_NAME))
        model_path, sim_path, seed = v['model_config'], v['sim_config'], v['seed']
        rate, diag_rate = v['publish_rate_hz'], v['diagnostics_rate_hz']
        self._decimation = v['joint_states_decimation']
        q0 = (v['initial_hip_rad'], v['initial_knee_rad'])
        safety_path, cal_path = v['safety_config'], v['calibration_file']
        model_cfg = read_yaml(resolve_config(model_path, 'airgait_model.yaml'))
        sim_cfg = read_yaml(resolve_config(sim_path, 'sim_plant_model.yaml'))
        subject = None
        if v['subject']:
            subject = subject_named(
                resolve_config(v['subjects_config'], 'subjects.yaml'), v['subject']
            )
        self.plant = LegPlant.from_config(
            plant_model(model_cfg, subject),
            sim_cfg,
            seed=None if seed < 0 else seed,
            subject=subject,
        )
        self.plant.reset(q0=q0)
        # The rules hw_bridge applies, from the same file and at the same rate semantics.
        try:
            safety = load_safety_config(safety_path)
        except ConfigError as exc:
            raise ConfigError(f'safety_config: {exc}') from None
        calibration = Calibration.load(resolve_config(cal_path, 'hw_calibration.yaml'))
        self.safety = simulated_safety_layer(safety, calibration, rate)
        self.guard = self.safety.guard
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._pub = self.create_publisher(JointState, 'joint_states', SENSOR_QOS)
        self._true_pub = self.create_publisher(JointState, 'sim/true_joint_states', SENSOR_QOS)
        self._cmd_sub = self.create_subscription(
            MusclePressures, 'pressure_command', self._on_command, COMMAND_QOS
        )
        # Resolved once: it is looked up at every command (one commander).
        self._cmd_topic = self._cmd_sub.topic_name
        self.commanders = Commanders(self.get_logger())
        if subject is not None:
            # The subject's effort follows the gait phase and the treadmill's belt the
            # gait speed, both of the reference (the belt speed an operator sets to it).
            self.create_subscription(
                GaitReference, 'gait_reference', self._on_reference, COMMAND_QOS
            )
        # The clocks every guard decision uses (steady s; ROS ns for the stamps of
        # joint_states and so of the commands); a test replaces them to replay a stream.
        self._now = time.monotonic
        self._ros_now_ns = lambda: self.get_clock().now().nanoseconds
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_service(Trigger, '~/estop', self._on_estop)
        self.create_service(Trigger, '~/reset_estop', self._on_reset)
        self._rate_hz = rate
        self._ticks = 0
        # joint_states published so far: /diagnostics carries it, so a recording can be
        # checked against the publisher's own count.
        self.joint_states_published = 0
        self._rate_mark = (time.monotonic(), 0)
        self._loop_rate_hz = None
        # Wall time (s) of the plant step that vented the regulators on a latched e-stop.
        self._estop_vented_at = None
        self._wall0 = None
        self._failed = False
        self._timer = self.create_timer(1.0 / rate, self._tick, clock=self._steady)
        self.create_timer(1.0 / diag_rate, self.publish_diagnostics, clock=self._steady)
        self.create_timer(COMMANDER_CHECK_S, self._check_commanders, clock=self._steady)
        who = f', subject {v["subject"]}' if subject is not None else ''
        self.get_logger().info(
            f'simulated leg{who}, dt {self.plant.dt * 1e3:g} ms, '
            f'{self.plant.method}, ticking at {rate:g} Hz, joint_states at '
            f'{rate / self._decimation:g} Hz'
        )

    def _on_reference(self, msg):
        if not (math.isfinite(msg.phase) and math.isfinite(msg.period_s) and msg.period_s > 0.0):
            self.get_logger().warning(
                f'gait_reference ignored: phase {msg.phase!r}, period {msg.period_s!r} s',
                throttle_duration_sec=1.0,
            )
            return
        self.plant.subject.set_gait(self.plant.t, msg.phase, msg.period_s)

    def _check_commanders(self):
        """Claim the sole publisher; refuse everything while a second one publishes."""
        self.commanders.update(topic_publishers(self, self._cmd_topic))

    def _on_command(self, msg):
        now = self._now()
        refusal = self.commanders.refusal(self.count_publishers(self._cmd_topic))
        if refusal:
            problem = self.guard.reject(refusal)
        else:
            sample = sample_time(msg.header.stamp, self._ros_now_ns(), now)
            problem = self.safety.offer(msg.pressure_pa, now, sample)
        if problem:
            self.get_logger().warning(f'command dropped: {problem}', throttle_duration_sec=1.0)

    def _tick(self):
        if self._failed:
            return
        now = self._now()
        if self._wall0 is None:
            self._wall0 = now - self.plant.t
        # Catch up with wall time, but never more than 50 ms at once after a stall.
        behind = (now - self._wall0) - self.plant.t
        n = int(behind / self.plant.dt)
        if n > 50:
            self._wall0 += (n - 50) * self.plant.dt
            n = 50
        self.plant.set_pressure_command(self.safety.update(now))
        self._ticks += 1
        if self.guard.estop_reason is not None and self._estop_vented_at is None:
            self._estop_vented_at = time.time()
            self.publish_diagnostics()
        try:
            self.plant.run(n)
        except PlantDivergedError as exc:
            self._failed = True
            self.get_logger().error(f'plant diverged, stopping the simulation: {exc}')
            return
        sec, nanosec = divmod(self._ros_now_ns(), 1_000_000_000)
        q_meas = self.plant.measured_angles()
        problem = self.safety.check_reading((float(q_meas[0]), float(q_meas[1])))
        if problem and self.guard.estop_reason == problem:
            self.get_logger().error(
                f'EMERGENCY STOP: {problem}; vented', throttle_duration_sec=5.0
            )
        if (self._ticks - 1) % self._decimation:
            return  # every reading was checked; joint_states at the rate the control needs
        msg = JointState(name=['hip', 'knee'])
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        msg.position = array('d', (q_meas[0], q_meas[1]))
        self._pub.publish(msg)
        self.joint_states_published += 1
        if self._true_pub.get_subscription_count():
            # The true state is for whoever inspects the simulation (a recording, an
            # echo): unread, it would double this node's publications.
            st = self.plant.state
            true = JointState(name=['hip', 'knee'])
            true.header.stamp.sec, true.header.stamp.nanosec = sec, nanosec
            true.position = array('d', (st.q[0], st.q[1]))
            true.velocity = array('d', (st.qd[0], st.qd[1]))
            self._true_pub.publish(true)

    def _on_estop(self, request, response):
        self.guard.latch_estop('operator request (~/estop)')
        self.get_logger().error('EMERGENCY STOP: operator request; regulators vented')
        response.success = True
        response.message = 'emergency stop latched'
        return response

    def _on_reset(self, request, response):
        reason = self.guard.estop_reason
        if reason is None:
            response.success, response.message = True, 'no emergency stop latched'
            return response
        if self._failed:
            response.success, response.message = False, 'not reset: the simulation diverged'
            return response
        q = self.plant.measured_angles()
        # hw_bridge's rule: the reading must pass the interlock before anything refills.
        problem = self.safety.check_reading((float(q[0]), float(q[1])))
        if problem:
            response.success = False
            response.message = f'not reset: {problem}; bring the leg within limits first'
            return response
        self.guard.reset_estop()
        self._estop_vented_at = None
        self.get_logger().warning(
            f'emergency stop reset (was: {reason}); nothing moves before a new command'
        )
        response.success = True
        response.message = f'emergency stop cleared (was: {reason}); waiting for commands'
        return response

    def diagnostic_status(self):
        """The simulated boundary's DiagnosticStatus, with hw_bridge's keys where they apply."""
        now = time.monotonic()
        t0, n0 = self._rate_mark
        if now - t0 >= 0.2:
            self._loop_rate_hz = (self._ticks - n0) / (now - t0)
            self._rate_mark = (now, self._ticks)
        g = self.guard
        estop = g.estop_reason
        last_valid = g.last_valid_s
        age = 'none' if last_valid is None else f'{self._now() - last_valid:.3f}'
        status = DiagnosticStatus()
        status.name = f'{self.get_fully_qualified_name()}: simulated leg'
        status.hardware_id = 'simulation'
        others = self.commanders.others
        if self._failed:
            status.level, status.message = DiagnosticStatus.ERROR, 'plant diverged, stopped'
        elif estop is not None:
            status.level, status.message = (
                DiagnosticStatus.ERROR,
                (f'EMERGENCY STOP latched: {estop}; vented until ~/reset_estop'),
            )
        elif others:
            status.level, status.message = (
                DiagnosticStatus.ERROR,
                f'refusing commands: pressure_command has other publishers '
                f'({", ".join(others)}); commander {self.commanders.name or "(none)"}',
            )
        elif g.vented:
            status.level, status.message = (
                DiagnosticStatus.WARN,
                (
                    'vented: waiting for commands'
                    if last_valid is None
                    else f'watchdog vented: no valid command for {age} s'
                ),
            )
        else:
            status.level, status.message = DiagnosticStatus.OK, 'commanding'
        values = {
            'lifecycle_state': 'unmanaged (simulation)',
            'loop_rate_hz': (
                'not running' if self._loop_rate_hz is None else f'{self._loop_rate_hz:.1f}'
            ),
            'nominal_rate_hz': f'{self._rate_hz:g}',
            'watchdog': 'vented' if g.vented else 'commanding',
            'watchdog_timeout_s': f'{g.timeout_s:g}',
            'max_command_age_s': f'{g.max_age_s:g}',
            'last_command_age_s': age,
            'watchdog_trips': g.watchdog_trips,
            'estop': 'latched' if estop is not None else 'clear',
            'estop_reason': estop or '',
            'estop_vented_at_s': (
                '' if self._estop_vented_at is None else f'{self._estop_vented_at:.6f}'
            ),
            'joint_states_published': self.joint_states_published,
            'commands_accepted': g.accepted,
            'commands_dropped': g.dropped,
            'commander': self.commanders.name,
            'other_publishers': ', '.join(others),
            'commands_clamped': g.clamped,
            'commands_stale': g.stale,
            'last_drop_reason': g.last_problem or '',
            'parameter_changes_rejected': self.parameter_changes.refused,
            'setpoints_pa': ', '.join(f'{p:.0f}' for p in g.setpoints),
            'pressures_pa': ', '.join(f'{p:.0f}' for p in self.plant.pressures()),
        }
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        return status

    def publish_diagnostics(self):
        """Publish the simulated boundary's status on /diagnostics."""
        publish_diagnostic(self, self._diag_pub, self.diagnostic_status())


def main(args=None):
    """Run sim_plant until SIGINT/SIGTERM."""
    return run_node(SimPlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
