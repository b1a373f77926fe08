"""Device back-ends of hw_bridge, chosen by its ``device`` parameter.

Only the selected back-end's module is imported, so ``nidaqmx`` (and its driver) is only
needed where ``device: nidaqmx`` is used.
"""

from .base import Device, DeviceError
from .fake import FakeDevice

BACKENDS = ('fake', 'serial', 'nidaqmx')


def make_device(name, **options):
    """Build the back-end ``name`` with its options; raise ValueError for an unknown one."""
    if name == 'fake':
        return FakeDevice(**options)
    if name == 'serial':
        from .serial_daq import SerialDaq

        return SerialDaq(**options)
    if name == 'nidaqmx':
        from .nidaq import NidaqmxDevice

        return NidaqmxDevice(**options)
    raise ValueError(f'device: unknown back-end {name!r} (available: {", ".join(BACKENDS)})')


__all__ = ['BACKENDS', 'Device', 'DeviceError', 'FakeDevice', 'make_device']
