"""What one hw_bridge cycle costs in Python on the NI back-end, without NI hardware.

Runs nidaqmx's real Python layer on the mocked driver interpreter of the tests
(``tests/hw/nidaqmx_fake.py``) and prints, per I/O cycle (one read of both potentiometers,
one write of the six outputs, the watchdog timer reset as each back-end does it):

* the number of driver (interpreter) calls: on hardware each is a DAQmx call, with its
  bus round trip on USB or Ethernet;
* the Python time, µs (median and p99 of repeated cycles), with the test model's handlers
  called directly as the interpreter (a plain Python call each, no mock, no recording):
  what nidaqmx's layer and the back-end cost before any driver time.

Two ways are compared: this back-end (``AnalogMultiChannelReader.read_one_sample`` /
``AnalogMultiChannelWriter.write_one_sample`` on preallocated buffers, the timer reset
every 20 ms) and the plain ``Task.read()`` / ``Task.write(list)`` with a timer reset every
cycle.  Run: ``make bench-nidaqmx`` (or ``python tools/bench_nidaqmx.py --cycles N``).
"""

import argparse
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [
    os.path.join(ROOT, 'tests', 'hw'),
    os.path.join(ROOT, 'src', 'airgait_hw'),
    os.path.join(ROOT, 'src', 'airgait_common'),
]

from nidaqmx_fake import FakeDaqmx  # noqa: E402

from airgait_hw.devices import nidaq  # noqa: E402

AO = 'cDAQ1Mod2/ao0,cDAQ1Mod2/ao1,cDAQ1Mod2/ao2,cDAQ1Mod2/ao3,cDAQ1Mod3/ao0,cDAQ1Mod3/ao1'
RATE_HZ = 500.0


class PlainInterpreter:
    """The model's handlers as the interpreter, counting calls (no mock)."""

    driver_version = (24, 8, 0)

    def __init__(self, fake):
        self._fake = fake
        self.calls = 0

    def __getattr__(self, name):
        handler = getattr(self._fake, f'_{name}')

        def call(*args):
            self.calls += 1
            return handler(*args)

        setattr(self, name, call)
        return call


def plain(fake):
    """``fake`` with its handlers as the interpreter, called directly."""
    fake.interpreter = PlainInterpreter(fake)
    return fake


def _timed(cycle, cycles, fake):
    times, calls = [], []
    for _ in range(cycles):
        n0 = fake.interpreter.calls
        t0 = time.perf_counter()
        cycle()
        times.append(time.perf_counter() - t0)
        calls.append(fake.interpreter.calls - n0)
    return times, calls


def bench_backend(cycles):
    """Cycles of this back-end: ``(times s, driver calls)`` per cycle."""
    fake = plain(FakeDaqmx())
    clock = [1000.0]
    real_monotonic = nidaq.time.monotonic
    nidaq.time.monotonic = lambda: clock[0]
    try:
        with fake.installed():
            dev = nidaq.NidaqmxDevice(
                ai_channels='cDAQ1Mod1/ai0,cDAQ1Mod1/ai1', ao_channels=AO, rate_hz=RATE_HZ
            )
            dev.open()
            dev.arm()
            outputs = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)

            def cycle():
                clock[0] += 1.0 / RATE_HZ
                dev.read_joint_volts()
                dev.write_outputs(outputs)

            result = _timed(cycle, cycles, fake)
            dev.close()
    finally:
        nidaq.time.monotonic = real_monotonic
    return result


def bench_plain_task(cycles):
    """Cycles of Task.read() / Task.write(list) and a reset each: ``(times, calls)``."""
    import nidaqmx
    import nidaqmx.system.watchdog

    fake = plain(FakeDaqmx())
    with fake.installed():
        dog = nidaqmx.system.watchdog.WatchdogTask('cDAQ1', task_name='dog', timeout=0.1)
        ai = nidaqmx.Task('ai')
        for c in ('cDAQ1Mod1/ai0', 'cDAQ1Mod1/ai1'):
            ai.ai_channels.add_ai_voltage_chan(c, min_val=0.0, max_val=5.0)
        ao = nidaqmx.Task('ao')
        for c in AO.split(','):
            ao.ao_channels.add_ao_voltage_chan(c, min_val=0.0, max_val=10.0)
        dog.start()
        ai.start()
        ao.start()
        outputs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]

        def cycle():
            hip_v, knee_v = ai.read()
            ao.write([float(v) for v in outputs])
            dog.reset_timer()

        result = _timed(cycle, cycles, fake)
        for task in (ao, ai, dog):
            task.close()
    return result


def _row(name, result):
    times, calls = result
    times = sorted(times)
    median = statistics.median(times) * 1e6
    p99 = times[int(0.99 * (len(times) - 1))] * 1e6
    return f'{name:<52} {statistics.mean(calls):>6.2f} {median:>10.1f} {p99:>10.1f}'


def main(argv=None):
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--cycles', type=int, default=2000)
    args = parser.parse_args(argv)
    print(
        f'NI back-end, Python cost of one I/O cycle at {RATE_HZ:g} Hz '
        f'({args.cycles} cycles, nidaqmx on the test model as interpreter, no driver)'
    )
    print(f'{"":<52} {"calls":>6} {"median µs":>10} {"p99 µs":>10}')
    print(_row('this back-end (stream reader/writer, reset / 20 ms)', bench_backend(args.cycles)))
    print(_row('Task.read() / Task.write(list), reset every cycle', bench_plain_task(args.cycles)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
