"""Real-time scheduling for the stand-in processes of the hardware tests."""

import os

# SCHED_FIFO priority of an emulated DAQ (Python emulator or the firmware on simavr):
# above every node (hw_bridge 40), as hardware that answers in microseconds.
EMULATOR_PRIORITY = 45


def realtime(priority):
    """A ``preexec_fn`` asking SCHED_FIFO at ``priority`` for a stand-in process.

    The emulated DAQ stands in for firmware that answers in microseconds and the walker
    for a controller that runs real-time (``realtime_priority`` in its YAML): on a loaded
    machine they get the same scheduling as what they stand in for, where the OS allows
    it (otherwise they run normally).
    """

    def apply():
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError:
            pass

    return apply
