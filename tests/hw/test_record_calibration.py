"""The calibrate command against the DAQ emulator: it recovers known potentiometers."""

import math
import os
import subprocess
import sys
import threading
import time

import pytest
import yaml
from conftest import CONFIG_DIR
from hwtest import source_env

from airgait_common.calibration import Calibration, PotCalibration
from airgait_hw.devices.emulator import DaqEmulator
from airgait_hw.record_calibration import CalibrationAborted, build_parser, run

pytestmark = [pytest.mark.timing, pytest.mark.timeout(120)]

TRUE_HIP = PotCalibration(offset_v=2.41, gain_rad_per_v=1.013, sign=1)
TRUE_KNEE = PotCalibration(offset_v=2.77, gain_rad_per_v=0.987, sign=-1)
POSE_A = (0.0, 0.0)
POSE_B = (math.radians(30.0), math.radians(60.0))


def leg_volts(pose):
    return (TRUE_HIP.volts(pose[0]), TRUE_KNEE.volts(pose[1]))


class Operator:
    """Stands in for the person at the goniometer: sets each pose, then presses Enter."""

    def __init__(self, emu, poses, answers=None):
        self.emu = emu
        self.poses = list(poses)
        self.answers = list(answers or [])

    def readline(self):
        if self.answers:
            return self.answers.pop(0)
        self.emu.volts = self.poses.pop(0)
        return '\n'


def args_for(emu, out, *extra):
    return build_parser().parse_args(
        [
            '--device',
            'serial',
            '--port',
            emu.port,
            '--pose-a',
            '0,0',
            '--pose-b',
            '30,60',
            '--out',
            str(out),
            '--samples',
            '100',
            '--rate-hz',
            '500',
            *extra,
        ]
    )


@pytest.fixture
def emu():
    emulator = DaqEmulator(noise_v=0.002, seed=7).start()
    yield emulator
    emulator.stop()


def test_two_poses_recover_the_potentiometers(emu, tmp_path):
    out = tmp_path / 'cal.yaml'
    t0 = time.monotonic()
    run(args_for(emu, out), stdin=Operator(emu, [leg_volts(POSE_A), leg_volts(POSE_B)]))
    cal = Calibration.load(out)
    assert not cal.nominal
    for true, got in zip((TRUE_HIP, TRUE_KNEE), cal.pots, strict=True):
        assert got.sign == true.sign
        assert got.offset_v == pytest.approx(true.offset_v, abs=0.001)
        assert got.gain_rad_per_v == pytest.approx(true.gain_rad_per_v, rel=0.005)
    # A third pose the command never saw reads within 0.2 deg.
    third = (math.radians(15.0), math.radians(35.0))
    q = cal.angles((TRUE_HIP.volts(third[0]), TRUE_KNEE.volts(third[1])))
    assert math.degrees(q[0]) == pytest.approx(15.0, abs=0.2)
    assert math.degrees(q[1]) == pytest.approx(35.0, abs=0.2)
    recorded = yaml.safe_load(out.read_text())['recorded']
    assert recorded['poses_deg'] == {'A': [0.0, 0.0], 'B': [30.0, 60.0]}
    assert recorded['device'].startswith('serial ')
    # The regulators and rails come from the shipped calibration, unchanged.
    shipped = Calibration.load(os.path.join(CONFIG_DIR, 'hw_calibration.yaml'))
    assert cal.regulators == shipped.regulators and cal.rail_low_v == shipped.rail_low_v
    # Outputs held vented the whole time, and the DAQ's watchdog kept fed.
    applied = emu.applied_since(t0)
    assert len(applied) >= 200 and all(not any(o) for _, _, o in applied)
    assert emu.counts['watchdog_vents'] == 0


def test_a_moving_leg_is_refused(emu, tmp_path):
    emu.noise_v = 0.05
    with pytest.raises(CalibrationAborted, match='moved during the pose'):
        run(args_for(emu, tmp_path / 'c.yaml'), stdin=Operator(emu, [leg_volts(POSE_A)]))
    assert not (tmp_path / 'c.yaml').exists()


def test_an_open_wire_is_refused(emu, tmp_path):
    with pytest.raises(CalibrationAborted, match='hip potentiometer at the ADC rail'):
        run(args_for(emu, tmp_path / 'c.yaml'), stdin=Operator(emu, [(0.0, 2.5)]))


def test_a_dead_channel_is_refused(emu, tmp_path):
    with pytest.raises(CalibrationAborted, match='knee: the reading changed by only'):
        run(
            args_for(emu, tmp_path / 'c.yaml'),
            stdin=Operator(emu, [leg_volts(POSE_A), (leg_volts(POSE_B)[0], 2.77)]),
        )


def test_quit_and_existing_file(emu, tmp_path):
    with pytest.raises(CalibrationAborted, match='aborted'):
        run(args_for(emu, tmp_path / 'c.yaml'), stdin=Operator(emu, [], answers=['q\n']))
    existing = tmp_path / 'e.yaml'
    existing.write_text('keep me\n')
    with pytest.raises(CalibrationAborted, match='--force'):
        run(args_for(emu, existing), stdin=Operator(emu, []))
    assert existing.read_text() == 'keep me\n'


def test_the_command_line_end_to_end(emu, tmp_path):
    out = tmp_path / 'lab.yaml'
    proc = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'airgait_hw.record_calibration',
            '--device',
            'serial',
            '--port',
            emu.port,
            '--pose-a',
            '0,0',
            '--pose-b',
            '30,60',
            '--out',
            str(out),
            '--samples',
            '100',
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=source_env(),
    )
    seen = bytearray()

    def reader():
        while chunk := os.read(proc.stdout.fileno(), 4096):
            seen.extend(chunk)

    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    try:
        for prompt, pose in ((b'Pose A:', POSE_A), (b'Pose B:', POSE_B)):
            deadline = time.monotonic() + 20.0
            while prompt not in seen and time.monotonic() < deadline:
                time.sleep(0.01)
            assert prompt in seen, seen.decode()
            emu.volts = leg_volts(pose)
            proc.stdin.write(b'\n')
            proc.stdin.flush()
        assert proc.wait(timeout=30) == 0, seen.decode()
    finally:
        if proc.poll() is None:
            proc.kill()
    thread.join(timeout=2)
    text = seen.decode()
    assert 'wrote' in text and 'Traceback' not in text
    cal = Calibration.load(out)
    assert cal.pots[1].sign == -1
    assert cal.pots[0].offset_v == pytest.approx(2.41, abs=0.001)


def test_the_command_without_a_device_says_why(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            '-m',
            'airgait_hw.record_calibration',
            '--device',
            'serial',
            '--port',
            '/dev/does-not-exist',
            '--pose-a',
            '0,0',
            '--pose-b',
            '30,60',
            '--out',
            str(tmp_path / 'x.yaml'),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env=source_env(),
    )
    assert proc.returncode == 1
    assert 'calibrate: serial /dev/does-not-exist: cannot open' in proc.stderr
    assert 'Traceback' not in proc.stderr
