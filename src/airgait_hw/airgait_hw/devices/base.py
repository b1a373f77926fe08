"""The one small interface every hw_bridge device back-end implements."""

import abc


class DeviceError(RuntimeError):
    """The device failed (unplugged, timeout, bad frame): hw_bridge vents and reports."""


class Device(abc.ABC):
    """Read two potentiometer voltages, write six regulator set-points."""

    @abc.abstractmethod
    def open(self):
        """Open the device; raise DeviceError if it is absent."""

    @abc.abstractmethod
    def read_joint_volts(self):
        """Return ``(hip_v, knee_v)``, V; raise DeviceError on failure."""

    @abc.abstractmethod
    def write_pressures(self, pressures_pa):
        """Send six set-points, Pa, in conventions.MUSCLES order; raise DeviceError on failure."""

    @abc.abstractmethod
    def close(self):
        """Release the device (idempotent)."""
