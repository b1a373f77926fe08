"""A stand-in controller process: publishes a walking pressure pattern.

``python tests/hw/walker.py NAMESPACE RATE_HZ [STALL_S]``.  On SIGUSR1 it stops publishing
(after STALL_S of silence and one more publish, when given) and prints
``LAST <monotonic s> <six Pa>`` (flushed): the time just before its last publish and the
pressures it sent, so a test that then kills it with SIGKILL knows when the last command
left and what it asked for.  (A line printed after
every publish would not do: SIGKILL can land between a publish and its print.)
Muscle 5 swings up to 700 kPa, above hw_bridge's 600 kPa limit, on purpose.
"""

import math
import signal
import sys
import time

import rclpy

from airgait_common.node_helpers import COMMAND_QOS
from airgait_msgs.msg import MusclePressures


def pattern(t):
    """Six pressures (Pa) of a 2 s gait-like cycle, never all zero."""
    phase = 2.0 * math.pi * t / 2.0
    out = [2.0e5 + 1.0e5 * math.sin(phase + k * math.pi / 3.0) for k in range(5)]
    out.append(4.0e5 + 3.0e5 * math.sin(phase))
    return out


def main():
    ns, rate = sys.argv[1], float(sys.argv[2])
    stall_s = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0
    rclpy.init()
    node = rclpy.create_node('walker', namespace=ns)
    pub = node.create_publisher(MusclePressures, 'pressure_command', COMMAND_QOS)
    stop = []
    signal.signal(signal.SIGUSR1, lambda *_: stop.append(True))
    t0 = time.monotonic()
    next_t = t0
    last, sent = None, ()

    def publish():
        msg = MusclePressures()
        msg.header.stamp = node.get_clock().now().to_msg()
        now = time.monotonic()
        msg.pressure_pa = pattern(now - t0)
        pub.publish(msg)
        return now, tuple(msg.pressure_pa)

    while rclpy.ok() and not stop:
        last, sent = publish()
        next_t += 1.0 / rate
        time.sleep(max(0.0, next_t - time.monotonic()))
    if stall_s > 0.0:
        # A stall longer than the bridge's watchdog, then one fresh command: it is taken.
        time.sleep(stall_s)
        last, sent = publish()
    print(f'LAST {last:.6f} ' + ' '.join(repr(float(p)) for p in sent), flush=True)
    while True:
        time.sleep(1.0)  # stopped, alive, until the test kills it


if __name__ == '__main__':
    main()
