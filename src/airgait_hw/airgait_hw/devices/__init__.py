"""Device back-ends of hw_bridge, chosen by its ``device`` parameter."""

from .base import Device, DeviceError
from .fake import FakeDevice

BACKENDS = ('fake',)


def make_device(name, **options):
    """Build the back-end ``name``; raise ValueError for an unknown one."""
    if name == 'fake':
        return FakeDevice(**options)
    raise ValueError(f'device: unknown back-end {name!r} (available: {", ".join(BACKENDS)})')


__all__ = ['BACKENDS', 'Device', 'DeviceError', 'FakeDevice', 'make_device']
