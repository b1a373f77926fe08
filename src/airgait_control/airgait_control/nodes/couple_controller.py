"""couple_controller: joint_states + gait_reference to six pressures at a fixed rate.

``trigger: timer`` (default) computes on a steady timer at ``rate_hz`` from the latest
sample; ``trigger: joint_states`` computes in the joint_states callback, at most at
``rate_hz``, so a command leaves as soon as its sample arrives (a slow watchdog timer then
only reports missing or stale joint_states).

``mode`` (changeable at run time) picks the law: ``couple`` (the paper's couple control,
:mod:`airgait_control.model.couple_law`), ``cocontraction`` (the reconstructed baseline,
AIRGAIT's earlier co-contraction position control, :mod:`airgait_control.model.cocontraction`,
tuned by the ``cocontraction_*`` parameters) or ``plan`` (couple control with the planned
feed-forward and LQR feedback of :mod:`airgait_control.model.planned_law` wherever a plan in
``plan_dir`` fits the reference, the predictive law elsewhere) or ``mpc`` (predictive couple
control, :mod:`airgait_control.model.mpc`: the couple-control model and the regulators'
limits in a QP solved at every step, the couple law for any step it is not solved in time;
``controller_state`` counts those).  A switch takes effect at the
next step, which starts the new law from a reset state (no lead history, zero integral).
"""

from typing import NamedTuple

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from airgait_common.errors import ConfigError, InputError
from airgait_common.node_helpers import (
    COMMAND_QOS,
    SENSOR_QOS,
    STATE_QOS,
    ParameterChangeCount,
    ParameterSet,
    guarded_setup,
    run_node,
)
from airgait_common.safety_config import load_safety_config
from airgait_control.model.estimation import VelocityEstimator
from airgait_control.model.factory import build_controller, settings_from
from airgait_control.model.gaps import ReferenceCarrier, ReferencePoint, predict_angles
from airgait_control.model.input_checks import (
    RejectionCount,
    check_joint_sample,
    check_reference_sample,
)
from airgait_control.model.inputs import Measured, Reference
from airgait_control.model.settings import CONTROLLER_SPEC
from airgait_msgs.msg import CoupleControllerState, GaitReference, MusclePressures

NODE_NAME = 'couple_controller'
# trigger joint_states: how often the watchdog looks for missing/stale joint_states.
_WATCHDOG_PERIOD_S = 0.02


class JointSample(NamedTuple):
    """The last joint_states sample: angles (rad), its stamp and when it arrived."""

    q: tuple[float, float]
    stamp: object  # builtin_interfaces/Time of the sample
    stamp_s: float  # the same, s
    receipt_ns: int  # steady clock at arrival, ns


class CoupleControllerNode(Node):
    """Thin ROS shell around :class:`CoupleControlLaw`: convert, check freshness, call, publish."""

    def __init__(self, *, node_name=NODE_NAME, namespace=None, **kwargs):
        super().__init__(node_name, namespace=namespace, **kwargs)
        guarded_setup(self, self._setup)
        self.parameter_changes = ParameterChangeCount(self)

    def _setup(self):
        ps = self.params = ParameterSet(self)
        v = ps.declare_spec(CONTROLLER_SPEC)
        rate, trigger, vel_cut = v['rate_hz'], v['trigger'], v['velocity_cutoff_hz']
        # Every law from the parameters, the model and the bridge's rules (commands stay
        # in its range and never change faster than it passes them).  Started in mode
        # plan, a plan that does not fit this model, rate or regulator model stops the
        # start-up with the reason; in another mode it is left out with a warning, so a
        # switch to mode plan cannot play it.
        try:
            safety = load_safety_config(v['safety_config'])
        except ConfigError as exc:
            raise ConfigError(f'safety_config: {exc}') from None
        self.controller = ctl = build_controller(v, safety=safety)
        for what, why in ctl.rejected:
            what = f'{what:g} s' if isinstance(what, float) else what
            self.get_logger().warning(f'plan {what} left out: {why}')
        self.law, self.planned_law = ctl.couple, ctl.planned
        self.mpc_law, self.cocontraction_law = ctl.mpc, ctl.cocontraction
        self._plan_active = None
        self._mode = v['mode']
        self._min_pressure_pa = ctl.limits['min_pressure_pa']
        self._soft_limits_rad = safety.soft_limits_rad
        self._max_command_age_s = safety.max_command_age_s
        self._warn_if_bridge_refuses(v)
        self.rejections = RejectionCount()
        self._ref_stamp_s = None  # stamp of the last accepted gait_reference, s
        ps.add_rule(self._check_runtime)
        ps.on_change(self._apply)

        self._estimator = VelocityEstimator(vel_cut)
        self._carrier = ReferenceCarrier()
        self._bridging = ''  # what the last step bridged ('' = nothing)
        self.bridged_gaps = 0  # input gaps bridged since start
        self._joint = None  # the last JointSample
        self._ref_receipt_ns = None  # when the last gait_reference arrived (steady clock)
        self._step = 0
        self._last_status = None
        self._last_cmd_ns = None
        self._last_tick_ns = None
        self._due_ns = None  # trigger joint_states: when the next step is due
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, SENSOR_QOS)
        self.create_subscription(GaitReference, 'gait_reference', self._on_reference, COMMAND_QOS)
        self._cmd_pub = self.create_publisher(MusclePressures, 'pressure_command', COMMAND_QOS)
        self._state_pub = self.create_publisher(
            CoupleControllerState, 'controller_state', STATE_QOS
        )
        self._period = 1.0 / rate
        self._on_sample = trigger == 'joint_states'
        if self._on_sample:
            self._timer = self.create_timer(_WATCHDOG_PERIOD_S, self._watchdog, clock=self._steady)
        else:
            self._timer = self.create_timer(self._period, self._tick, clock=self._steady)
        periods = ', '.join(f'{p:g} s' for p in self.planned_law.plan_periods_s) or 'none'
        self.get_logger().info(
            f'{self._mode} control at {rate:g} Hz ({trigger}), R = '
            f'{ps.values["base_force_n"]:g} N, bi-articular '
            f'{"on" if ps.values["use_biarticular"] else "off"}; plans: '
            f'{periods} ({ctl.plan_dir})'
        )

    @property
    def active_law(self):
        """The law the current ``mode`` runs."""
        if self._mode == 'cocontraction':
            return self.cocontraction_law
        if self._mode == 'mpc':
            return self.mpc_law
        return self.planned_law if self._mode == 'plan' else self.law

    def _check_runtime(self, values):
        try:
            # The settings classes validate on construction.
            settings_from(values, self.controller.limits)
        except ConfigError as exc:
            return str(exc)
        return None

    def _warn_if_bridge_refuses(self, values):
        """Warn when this controller would command from samples the bridge refuses."""
        oldest_s = max(values['input_timeout_s'], values['joint_prediction_s'])
        if oldest_s > self._max_command_age_s:
            # Ages here run from a sample's receipt; the bridge's from its stamp, which
            # adds the transport both ways (docs/safety.md, Late commands).
            self.get_logger().warning(
                f'commands from samples up to {oldest_s * 1e3:.0f} ms old '
                '(input_timeout_s, joint_prediction_s) are refused by the bridge past '
                f'max_command_age_s ({self._max_command_age_s * 1e3:.0f} ms)'
            )

    def _apply(self, values):
        self.controller.apply(values)
        self._warn_if_bridge_refuses(values)
        if values['mode'] != self._mode:
            self.get_logger().info(f'mode {self._mode} -> {values["mode"]}')
            self._mode = values['mode']
            # The next step starts the new law from a reset state.
            self._last_cmd_ns = None

    def _refuse(self, source, reason):
        self._report(f'{self.rejections.refuse(source, reason)}; sample ignored')

    def _on_joint_states(self, msg):
        stamp_s = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        q = check_joint_sample(
            msg.name,
            msg.position,
            stamp_s,
            None if self._joint is None else self._joint.stamp_s,
            self.get_clock().now().nanoseconds * 1e-9,
        )
        if isinstance(q, str):
            return self._refuse('joint_states', q)
        gap_s = 0.0 if self._joint is None else stamp_s - self._joint.stamp_s
        self._estimator.update(q, gap_s)
        now_ns = self._steady.now().nanoseconds
        self._joint = JointSample(q, msg.header.stamp, stamp_s, now_ns)
        if not self._on_sample and (self._last_status or '').startswith('joint_states'):
            # Idle for want of joint_states (a stall, a gap): command again on this first
            # fresh sample instead of waiting for the next timer tick.
            self._tick()
        elif self._on_sample:
            # Steps are due on a rate_hz grid (missed grid points are skipped, as a timer
            # does); a step takes the first sample at most half a sample interval before
            # its due time, so sample jitter does not skip it.
            due = now_ns if self._due_ns is None else self._due_ns
            if now_ns >= due - 0.5e9 * min(max(gap_s, 0.0), self._period):
                period_ns = int(self._period * 1e9)
                self._due_ns = due + (max(now_ns - due, 0) // period_ns + 1) * period_ns
                self._tick()

    def _watchdog(self):
        """With trigger joint_states: step (to idle and say why) when samples stop coming."""
        now_ns = self._steady.now().nanoseconds
        if (
            self._last_tick_ns is None
            or now_ns - self._last_tick_ns > self.params.values['input_timeout_s'] * 1e9
        ):
            self._tick()

    def _on_reference(self, msg):
        point = ReferencePoint(
            msg.phase,
            msg.period_s,
            (msg.hip_position_rad, msg.knee_position_rad),
            (msg.hip_velocity_rad_s, msg.knee_velocity_rad_s),
            (msg.hip_acceleration_rad_s2, msg.knee_acceleration_rad_s2),
        )
        stamp_s = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        problem = check_reference_sample(
            point,
            stamp_s,
            self._ref_stamp_s,
            self.get_clock().now().nanoseconds * 1e-9,
            self._soft_limits_rad,
        )
        if problem:
            return self._refuse('gait_reference', problem)
        self._ref_stamp_s = stamp_s
        self._ref_receipt_ns = self._steady.now().nanoseconds
        self._carrier.observe(point)

    def _inputs(self, now_ns):
        """The reference and joint angles for a step now, bridged through short gaps.

        Returns ``(reference, (q_hip, q_knee), (qd_hip, qd_knee), bridged)`` or the reason
        the step cannot command (a str).
        """
        v = self.params.values
        timeout_s = v['input_timeout_s']
        bridge_after_s = 2.0 * self._period
        if self._joint is None:
            return 'waiting for joint_states'
        if self._ref_receipt_ns is None:
            return 'waiting for gait_reference'
        carrier = self._carrier
        ref_age_s = (now_ns - self._ref_receipt_ns) * 1e-9
        joint_age_s = (now_ns - self._joint.receipt_ns) * 1e-9
        carry_s = carrier.max_carry_s(v['reference_carry_s'])
        predict_s = v['joint_prediction_s']
        if joint_age_s > max(timeout_s, predict_s):
            return f'joint_states stale ({joint_age_s * 1e3:.0f} ms)'
        if ref_age_s > max(timeout_s, carry_s):
            return f'gait_reference stale ({ref_age_s * 1e3:.0f} ms)'
        bridged = []
        h_ref = ref_age_s if ref_age_s > bridge_after_s and carry_s > 0.0 else 0.0
        h_ref = min(h_ref, carry_s)
        ref = carrier.carry(h_ref) if h_ref > 0.0 else carrier.last
        if h_ref > 0.0:
            bridged.append(f'gait_reference carried {ref_age_s * 1e3:.0f} ms')
        q = self._joint.q
        qd = self._estimator.rates
        if joint_age_s > bridge_after_s and predict_s > 0.0:
            # The reference when the sample arrived (the carrier goes back as well).
            then = carrier.carry(h_ref - joint_age_s)
            q = predict_angles(q, then.q, ref.q)
            qd = predict_angles(qd, then.qd, ref.qd)
            bridged.append(f'joint_states predicted {joint_age_s * 1e3:.0f} ms')
        return ref, q, qd, ', '.join(bridged)

    def _tick(self):
        now_ns = self._last_tick_ns = self._steady.now().nanoseconds
        self._step += 1
        inputs = self._inputs(now_ns)
        if isinstance(inputs, str):
            return self._idle(inputs)
        r, (q_hip, q_knee), (qd_hip, qd_knee), bridged = inputs
        if bridged and not self._bridging:
            self.bridged_gaps += 1
            self.get_logger().info(
                f'bridging a gap: {bridged} ({self.bridged_gaps} so far)',
                throttle_duration_sec=1.0,
            )
        self._bridging = bridged
        law = self.active_law
        reference = Reference(*r.q, *r.qd, *r.qdd)
        measured = Measured(q_hip, q_knee, qd_hip, qd_knee)
        engage = self.controller.engage
        if self._last_cmd_ns is None:
            # Commanding begins or resumes: from where the leg is, onto the reference.
            law.reset()
            engage.start(reference, measured)
            dt = self._period
        else:
            dt = max((now_ns - self._last_cmd_ns) * 1e-9, 1e-6)
        if hasattr(law, 'set_phase'):
            # The phase of the latest reference as published.  Moving it to the joint
            # sample's stamp (+ one step, the harness's convention) was measured worse on
            # the live graph: 4-6 deg hip against 0.9-2.5 deg (`airgait experiment --live
            # couple_plan --period 1`); the live path's delays differ from the harness's.
            law.set_phase(r.phase, r.period_s)
        try:
            out = law.command(dt, engage.reference(dt, reference), measured)
        except InputError as exc:
            return self._idle(f'bad input: {exc}')
        self._last_cmd_ns = now_ns
        # The plans' and the MPC's regulator models follow every command, whichever law
        # sent it (mode plan runs the predictive law where no plan fits, and tells it).
        if law is self.planned_law:
            self._report_plan(law.active_period_s, r.period_s)
        else:
            self.planned_law.observe(out.pressures)
        if law is self.cocontraction_law or law is self.law:
            self.mpc_law.observe(out.pressures)
        elif self.mpc_law.last.fallback and (law is self.mpc_law or law.active_period_s is None):
            self._report(
                f'mpc: couple law this step ({self.mpc_law.last.fallback}: '
                f'{self.mpc_law.last.status})'
            )
        cmd = MusclePressures()
        cmd.header.stamp = self._joint.stamp
        cmd.pressure_pa = list(out.pressures)
        self._cmd_pub.publish(cmd)
        # controller_state carries what was measured (the last sample), not the prediction.
        self._publish_state(
            True,
            f'ok ({bridged})' if bridged else 'ok',
            r,
            self._joint.q,
            self._estimator.rates,
            out,
        )
        if self._last_status != 'ok':
            blend = f' (engaging over {engage.duration_s:.2f} s)' if engage.active else ''
            self.get_logger().info(f'commanding{blend}')
            self._last_status = 'ok'

    def _report_plan(self, active, period_s):
        """Log once when mode plan starts or stops playing a plan."""
        if active != self._plan_active:
            self._plan_active = active
            if active is None:
                self.get_logger().info(
                    f'mode plan: no plan fits the reference (period '
                    f'{period_s:g} s): predictive law'
                )
            else:
                self.get_logger().info(f'mode plan: playing the {active:g} s plan')

    def _idle(self, reason):
        """Command nothing this step; say why once per change and in controller_state."""
        if reason.split(' (')[0] != (self._last_status or '').split(' (')[0]:
            self.get_logger().warning(f'not commanding: {reason}')
        self._last_status = reason
        if self._last_cmd_ns is not None:
            # Nothing is commanded now, so the bridge's watchdog vents the muscles.
            self.planned_law.reset_regulators(self._min_pressure_pa)
            self.mpc_law.reset_regulators(self._min_pressure_pa)
        self._last_cmd_ns = None
        q = self._joint.q if self._joint is not None else None
        self._publish_state(False, reason, self._carrier.last, q, self._estimator.rates, None)

    def _report(self, problem):
        self.get_logger().warning(problem, throttle_duration_sec=1.0)

    def _publish_state(self, commanding, status, ref, q, qd, out):
        msg = CoupleControllerState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.mode = self._mode
        msg.commanding = commanding
        msg.status = status
        msg.step = self._step
        if ref is not None:
            msg.reference_position_rad = list(ref.q)
            msg.reference_velocity_rad_s = list(ref.qd)
            msg.reference_acceleration_rad_s2 = list(ref.qdd)
        if q is not None:
            msg.joint_state_stamp = self._joint.stamp
            msg.measured_position_rad = list(q)
            msg.measured_velocity_rad_s = list(qd)
            if ref is not None:
                msg.tracking_error_rad = [ref.q[0] - q[0], ref.q[1] - q[1]]
        msg.feedback_gain = 1.0  # nothing commanded, nothing lowered
        if out is not None:
            msg.feedback_gain = out.feedback_gain
            msg.couple_c1_nm = out.c1
            msg.couple_c2_nm = out.c2
            msg.joint_torque_nm = [out.tau_hip, out.tau_knee]
            msg.contraction = list(out.contractions)
            msg.force_n = list(out.forces)
            msg.pressure_pa = list(out.pressures)
            msg.clamped = list(out.clamped)
            msg.contraction_clipped = list(out.contraction_clipped)
            msg.slew_limited = list(out.slew_limited)
        mpc_ran = self._mode == 'mpc' or (
            self._mode == 'plan' and self.planned_law.active_period_s is None
        )
        if mpc_ran:
            info = self.mpc_law.last
            msg.mpc_solved = commanding and info.solved
            msg.mpc_fallback = info.fallback if commanding else ''
            msg.mpc_solve_time_s = info.solve_time_s
            msg.mpc_step_time_s = info.step_time_s
            msg.mpc_iterations = info.iterations
        msg.mpc_fallbacks = self.mpc_law.fallbacks
        msg.joint_states_rejected = self.rejections.counts['joint_states']
        msg.gait_reference_rejected = self.rejections.counts['gait_reference']
        msg.last_input_rejection = self.rejections.last_reason
        msg.parameter_changes_rejected = self.parameter_changes.refused
        self._state_pub.publish(msg)


def main(args=None):
    """Run couple_controller until SIGINT/SIGTERM."""
    return run_node(CoupleControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
