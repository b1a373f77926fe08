"""hw_bridge: potentiometer angles out (joint_states), six guarded pressures in."""

import time

from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from sensor_msgs.msg import JointState

from airgait_control.nodes.common import (
    COMMAND_QOS,
    SENSOR_QOS,
    ParameterSet,
    StartupError,
    run_node,
)
from airgait_hw.devices import BACKENDS, DeviceError, make_device
from airgait_hw.safety import CommandGuard
from airgait_msgs.msg import MusclePressures

NODE_NAME = 'hw_bridge'


class HwBridgeNode(Node):
    """Device I/O loop: read angles, publish them, write the guarded set-points."""

    def __init__(self, *, node_name=NODE_NAME, namespace=None, device=None, **kwargs):
        super().__init__(node_name, namespace=namespace, **kwargs)
        try:
            self._setup(device)
        except (InvalidParameterValueException, InvalidParameterTypeException, ValueError,
                DeviceError) as exc:
            self.destroy_node()
            raise StartupError(node_name, str(exc)) from exc

    def _setup(self, device):
        ps = self.params = ParameterSet(self)
        backend = ps.string('device', 'fake', 'Device back-end', choices=BACKENDS,
                            read_only=True)
        rate = ps.float('rate_hz', 1000.0, 'Device I/O and joint_states rate', 'Hz',
                        10.0, 5000.0, read_only=True)
        max_p = ps.float('max_pressure_pa', 600000.0, 'Highest regulator set-point', 'Pa',
                         1.0e4, 1.0e6, read_only=True)
        safe_p = ps.float('safe_pressure_pa', 0.0, 'Vent pressure on watchdog or stop', 'Pa',
                          0.0, 1.0e5, read_only=True)
        timeout = ps.float('watchdog_timeout_s', 0.05,
                           'Vent when no valid command arrives for this long', 's',
                           0.005, 1.0, read_only=True)
        slew = ps.float('max_slew_pa_per_s', 0.0, 'Set-point rate limit (0 = off)', 'Pa/s',
                        0.0, 1.0e8, read_only=True)
        self._cal = tuple(
            ps.float(name, default, text, unit, -100.0, 100.0, read_only=True)
            for name, default, text, unit in (
                ('hip_offset_v', 2.5, 'Hip potentiometer voltage at the zero pose', 'V'),
                ('hip_gain_rad_per_v', 1.0, 'Hip angle per volt above the offset', 'rad/V'),
                ('knee_offset_v', 2.5, 'Knee potentiometer voltage at the zero pose', 'V'),
                ('knee_gain_rad_per_v', 1.0, 'Knee angle per volt above the offset', 'rad/V')))
        self.guard = CommandGuard(max_p, safe_p, timeout, slew)
        self.device = device if device is not None else make_device(backend)
        self.device.open()
        self._failed = None
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._pub = self.create_publisher(JointState, 'joint_states', SENSOR_QOS)
        self.create_subscription(MusclePressures, 'pressure_command', self._on_command,
                                 COMMAND_QOS)
        self._timer = self.create_timer(1.0 / rate, self._io, clock=self._steady)
        self.get_logger().info(f'hw_bridge on device {backend!r} at {rate:g} Hz, '
                               f'max {max_p:g} Pa, watchdog {timeout * 1e3:g} ms')

    def _on_command(self, msg):
        problem = self.guard.accept(msg.pressure_pa, time.monotonic())
        if problem:
            self.get_logger().warning(f'command dropped: {problem}', throttle_duration_sec=1.0)

    def _io(self):
        if self._failed:
            return
        try:
            hip_v, knee_v = self.device.read_joint_volts()
            ho, hg, ko, kg = self._cal
            msg = JointState()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.name = ['hip', 'knee']
            msg.position = [(hip_v - ho) * hg, (knee_v - ko) * kg]
            self._pub.publish(msg)
            self.device.write_pressures(self.guard.update(time.monotonic()))
        except DeviceError as exc:
            self._failed = str(exc)
            self.get_logger().error(f'device failed: {exc}; venting and stopping I/O')
            self._vent()

    def _vent(self):
        try:
            self.device.write_pressures((self.guard.safe_pa,) * 6)
        except DeviceError as exc:
            self.get_logger().error(f'could not vent: {exc}')

    def on_shutdown(self):
        """Vent and close the device before the process exits."""
        self._vent()
        self.device.close()


def main(args=None):
    """Run hw_bridge until SIGINT/SIGTERM; the muscles are vented on the way out."""
    return run_node(HwBridgeNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
