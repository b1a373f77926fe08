"""The nidaqmx back-end: imported only when selected, clear errors when NI is absent."""

import subprocess
import sys

import pytest
from hwtest import source_env

from airgait_hw.devices import DeviceError, make_device
from airgait_hw.devices.nidaq import NidaqmxDevice

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]


def test_no_ni_driver_on_this_machine_is_a_clear_error():
    # The nidaqmx package is installed (requirements.txt) but NI's driver is not.
    device = make_device('nidaqmx')
    with pytest.raises(DeviceError, match='NI-DAQmx driver is not installed'):
        device.open()
    device.close()


def test_missing_package_is_a_clear_error(monkeypatch):
    # None in sys.modules makes `import nidaqmx` fail exactly as if it were absent.
    for name in [m for m in sys.modules if m == 'nidaqmx' or m.startswith('nidaqmx.')]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, 'nidaqmx', None)
    with pytest.raises(DeviceError, match='nidaqmx Python package is not installed'):
        NidaqmxDevice().open()


@pytest.mark.parametrize(
    ('kw', 'word'),
    [
        ({'ai_channels': 'Dev1/ai0'}, 'nidaqmx_ai_channels'),
        ({'ao_channels': 'Dev1/ao0,Dev1/ao1'}, 'nidaqmx_ao_channels'),
        ({'ai_terminal': 'floating'}, 'nidaqmx_ai_terminal'),
    ],
)
def test_bad_channel_lists_are_refused(kw, word):
    with pytest.raises(ValueError, match=word):
        NidaqmxDevice(**kw)


def test_io_before_open_is_a_device_error():
    device = NidaqmxDevice()
    with pytest.raises(DeviceError, match='not open'):
        device.read_joint_volts()
    with pytest.raises(DeviceError, match='not open'):
        device.write_outputs((0.0,) * 6)


def test_other_back_ends_never_import_nidaqmx():
    code = (
        'import sys\n'
        'from airgait_hw.devices import make_device\n'
        'import airgait_hw.nodes.hw_bridge\n'
        'd = make_device("fake"); d.open(); d.read_joint_volts(); d.close()\n'
        'make_device("serial", port="/dev/null")\n'
        'print("nidaqmx" in sys.modules)\n'
    )
    out = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, timeout=60, env=source_env()
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == 'False'
