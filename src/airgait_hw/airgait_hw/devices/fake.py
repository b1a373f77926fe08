"""An in-memory device for tests and dry runs: settable joint voltages, remembered outputs."""

import time

from .base import Device, DeviceError


class FakeDevice(Device):
    """Records every output written with its time; returns settable potentiometer voltages.

    Parameters
    ----------
    hip_v, knee_v : float
        Initial potentiometer readings, V (change ``volts`` to move the "leg").
    max_output_v : float
        Highest command signal accepted, V.
    """

    description = 'fake (in-memory)'

    def __init__(self, hip_v=2.5, knee_v=2.5, max_output_v=10.0):
        self.volts = (float(hip_v), float(knee_v))
        self.max_output_v = float(max_output_v)
        self.written = []
        self.write_times = []
        self.reads = 0
        self.is_open = False
        self.open_count = 0
        self.watchdog_fired = False

    def open(self):
        """Mark the device open."""
        self.is_open = True
        self.open_count += 1

    def read_joint_volts(self):
        """Return the configured voltages."""
        if not self.is_open:
            raise DeviceError('fake device is not open')
        self.reads += 1
        return self.volts

    def write_outputs(self, outputs_v):
        """Remember the outputs (and when); refuse what a real DAQ could not output."""
        if not self.is_open:
            raise DeviceError('fake device is not open')
        values = tuple(float(v) for v in outputs_v)
        if len(values) != 6 or not all(0.0 <= v <= self.max_output_v for v in values):
            raise DeviceError(f'fake device: outputs out of range: {values!r}')
        self.written.append(values)
        self.write_times.append(time.monotonic())
        return True

    def watchdog_expired(self):
        """Report (once) a device watchdog expiry set by a test (``watchdog_fired``)."""
        fired, self.watchdog_fired = self.watchdog_fired, False
        return fired

    def close(self):
        """Mark the device closed."""
        self.is_open = False
