"""StallTrace: a loop that stops stepping leaves every thread's stack in the log."""

import subprocess
import sys

import pytest

pytestmark = [pytest.mark.timing, pytest.mark.timeout(120)]

# A child process, so faulthandler's one watchdog and its stderr are its own.
CHILD = """
import sys, time
from airgait_common.node_helpers import StallTrace

def held_in_here(trace, seconds):
    time.sleep(seconds)

trace = StallTrace(float(sys.argv[1]))
for _ in range(int(sys.argv[2])):
    trace.step()
    time.sleep(0.01)
trace.step()
held_in_here(trace, float(sys.argv[3]))
trace.stop()
time.sleep(float(sys.argv[4]))
print('done')
"""


def _run(after_s, steps, held_s, after_stop_s):
    return subprocess.run(
        [sys.executable, '-c', CHILD, str(after_s), str(steps), str(held_s), str(after_stop_s)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )


def test_a_stalled_loop_writes_where_it_was_held():
    run = _run(0.1, 5, 0.5, 0.0)
    assert run.stdout.strip() == 'done'
    # The stalled thread's stack names the function that held it.
    assert 'held_in_here' in run.stderr and 'Thread' in run.stderr, run.stderr


def test_a_loop_that_keeps_stepping_or_stops_the_trace_writes_nothing():
    # Steps every 10 ms against a 2 s bound, then a stop: nothing, even a second later.
    run = _run(2.0, 50, 0.0, 1.0)
    assert run.stdout.strip() == 'done' and run.stderr == '', run.stderr
    # Off (0 s): a long hold writes nothing.
    run = _run(0.0, 1, 0.5, 0.0)
    assert run.stderr == '', run.stderr


# A node run by run_node that declares stall_trace_s, as every AIRGAIT node does: one
# callback holds the executor's thread, then the node idles until SIGTERM.
NODE = """
import sys, threading, time, os, signal
from rclpy.node import Node
from rclpy.parameter import Parameter
from airgait_common.node_helpers import run_node

HOLD_S = float(sys.argv[2])

class Held(Node):
    def __init__(self):
        super().__init__('stall_trace_probe')
        self.declare_parameter('stall_trace_s', float(sys.argv[1]))
        self._timer = self.create_timer(0.3, self._once)

    def _once(self):
        self._timer.cancel()
        held_in_callback(HOLD_S)
        print('held', flush=True)

def held_in_callback(seconds):
    time.sleep(seconds)

stopper = threading.Timer(float(sys.argv[3]), lambda: os.kill(os.getpid(), signal.SIGTERM))
stopper.daemon = True  # a node that cannot start exits at once
stopper.start()
sys.exit(run_node(Held))
"""


def _run_node(after_s, hold_s, run_s):
    return subprocess.run(
        [sys.executable, '-c', NODE, str(after_s), str(hold_s), str(run_s)],
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.live
def test_run_node_traces_a_callback_that_holds_the_executor():
    run = _run_node(0.2, 0.6, 1.5)
    assert run.returncode == 0 and 'held' in run.stdout, run.stderr
    assert 'held_in_callback' in run.stderr and 'Thread' in run.stderr, run.stderr


@pytest.mark.live
def test_run_node_idle_or_untraced_writes_no_stack():
    # Idle for 1.5 s against 0.2 s: the executor's 50 ms wait for work still steps it.
    run = _run_node(0.2, 0.0, 1.5)
    assert run.returncode == 0 and 'Thread' not in run.stderr, run.stderr
    # Off: a 0.6 s hold writes nothing.
    run = _run_node(0.0, 0.6, 1.5)
    assert run.returncode == 0 and 'Thread' not in run.stderr, run.stderr


@pytest.mark.live
def test_run_node_refuses_a_stall_trace_shorter_than_its_idle_step():
    run = _run_node(0.05, 0.0, 1.5)
    assert run.returncode == 2, run.stderr
    assert 'stall_trace_s 0.05 s: 0 (off) or at least 0.1 s' in run.stderr, run.stderr
