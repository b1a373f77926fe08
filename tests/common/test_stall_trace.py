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
