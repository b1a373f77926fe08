"""An in-memory device for tests and dry runs: fixed joint voltages, remembered set-points."""

from .base import Device, DeviceError


class FakeDevice(Device):
    """Records every set-point written; returns configurable potentiometer voltages."""

    def __init__(self, hip_v=2.5, knee_v=2.5):
        self.volts = (hip_v, knee_v)
        self.written = []
        self.is_open = False

    def open(self):
        """Mark the device open."""
        self.is_open = True

    def read_joint_volts(self):
        """Return the configured voltages."""
        if not self.is_open:
            raise DeviceError('fake device is not open')
        return self.volts

    def write_pressures(self, pressures_pa):
        """Remember the set-points."""
        if not self.is_open:
            raise DeviceError('fake device is not open')
        self.written.append(tuple(pressures_pa))

    def close(self):
        """Mark the device closed."""
        self.is_open = False
