"""Record a potentiometer calibration from two known poses.

``python -m airgait_hw.record_calibration --device serial --port /dev/ttyACM0 --pose-a 0,0
--pose-b 30,60 --out config/hw_calibration_lab.yaml`` (``hw_calibrate`` when installed).

For each pose it asks the operator to set the leg with a goniometer (hip, knee in degrees,
flexion positive) and press Enter, averages the potentiometer readings, refuses a pose
whose readings moved, sat at an ADC rail or were lost, then solves offset, gain and sign
of each potentiometer and writes a calibration YAML.  The regulator map and ADC rails are
copied from ``--base`` (datasheet values; check them with a gauge, see the README).  The
outputs are held vented the whole time: calibrating never pressurizes a muscle.
hw_bridge must not be running (the serial port is opened exclusively).
"""

import argparse
import math
import os
import statistics
import sys
import time

from airgait_common.calibration import Calibration, pots_from_two_poses, recorded_block
from airgait_common.config_files import resolve_config
from airgait_common.conventions import JOINTS
from airgait_common.errors import ConfigError
from airgait_common.safety import at_adc_rail
from airgait_hw.devices import DeviceError, make_device


class CalibrationAborted(RuntimeError):
    """The operator quit, or a pose could not be recorded; the message says why."""


def _pose(text):
    try:
        hip, knee = (float(v) for v in text.split(','))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f'expected HIP,KNEE in degrees, got {text!r}') from exc
    if not (math.isfinite(hip) and math.isfinite(knee)):
        raise argparse.ArgumentTypeError(f'non-finite pose {text!r}')
    return math.radians(hip), math.radians(knee)


def build_parser():
    """The command line of hw_calibrate."""
    p = argparse.ArgumentParser(
        prog='python -m airgait_hw.record_calibration',
        description='Record the potentiometer calibration of the orthosis from two poses.',
    )
    p.add_argument('--device', choices=('serial', 'nidaqmx', 'fake'), required=True)
    p.add_argument('--port', default='/dev/ttyACM0', help='serial: DAQ port')
    p.add_argument('--baud', type=int, default=921600, help='serial: line rate')
    # Recording drives nothing, so a slow reply costs nothing: be patient, unlike hw_bridge.
    p.add_argument(
        '--timeout-s', type=float, default=0.05, help='serial: longest wait for one DAQ reply, s'
    )
    p.add_argument(
        '--ai-channels', default='cDAQ1Mod1/ai0,cDAQ1Mod1/ai1', help='nidaqmx: hip,knee'
    )
    p.add_argument(
        '--ao-channels',
        default='cDAQ1Mod2/ao0,cDAQ1Mod2/ao1,cDAQ1Mod2/ao2,cDAQ1Mod2/ao3,cDAQ1Mod3/ao0,cDAQ1Mod3/ao1',
        help='nidaqmx: the six regulator outputs',
    )
    p.add_argument(
        '--pose-a',
        type=_pose,
        required=True,
        metavar='HIP,KNEE',
        help='first pose, degrees (e.g. 0,0: upright standing)',
    )
    p.add_argument(
        '--pose-b',
        type=_pose,
        required=True,
        metavar='HIP,KNEE',
        help='second pose, degrees (at least 10 deg away on both joints)',
    )
    p.add_argument(
        '--base',
        default='',
        help='calibration to copy regulators and ADC rails '
        'from (default: the shipped hw_calibration.yaml)',
    )
    p.add_argument('--out', required=True, help='calibration YAML to write')
    p.add_argument('--force', action='store_true', help='overwrite --out if it exists')
    p.add_argument('--samples', type=int, default=200, help='readings averaged per pose')
    p.add_argument('--rate-hz', type=float, default=200.0, help='sampling rate')
    p.add_argument(
        '--max-std-v',
        type=float,
        default=0.01,
        help='largest standard deviation of a pose reading, V (leg held still)',
    )
    return p


def _device(args):
    if args.device == 'serial':
        return make_device(
            'serial', port=args.port, baudrate=args.baud, timeout_s=args.timeout_s, max_errors=5
        )
    if args.device == 'nidaqmx':
        return make_device('nidaqmx', ai_channels=args.ai_channels, ao_channels=args.ao_channels)
    return make_device('fake')


def record_pose(device, vent_outputs, base, *, samples, rate_hz, max_std_v):
    """Average ``samples`` readings (V), writing the vent outputs each time.

    Returns ``(means, stds)``; raises CalibrationAborted for a moving, lost or railed
    reading.
    """
    period = 1.0 / rate_hz
    readings = []
    lost = 0
    deadline = time.monotonic()
    while len(readings) < samples:
        volts = device.read_joint_volts()
        # Keep the DAQ's watchdog fed with vent outputs: nothing is pressurized.
        device.write_outputs(vent_outputs)
        if volts is None:
            lost += 1
            if lost > max(3, samples // 10):
                raise CalibrationAborted(f'{lost} readings lost: check the DAQ connection')
        else:
            problem = at_adc_rail(volts, base.rail_low_v, base.rail_high_v)
            if problem:
                raise CalibrationAborted(problem)
            readings.append(volts)
        deadline += period
        time.sleep(max(0.0, deadline - time.monotonic()))
    means = tuple(statistics.fmean(r[i] for r in readings) for i in range(2))
    stds = tuple(statistics.pstdev([r[i] for r in readings]) for i in range(2))
    for joint, std in zip(JOINTS, stds, strict=True):
        if std > max_std_v:
            raise CalibrationAborted(
                f'{joint} reading moved during the pose (std '
                f'{std * 1e3:.1f} mV > {max_std_v * 1e3:.1f} mV): hold '
                'the leg still and repeat'
            )
    return means, stds


def _ask(prompt, stdin):
    print(prompt, end='', flush=True)
    line = stdin.readline()
    if not line or line.strip().lower() in ('q', 'quit'):
        raise CalibrationAborted('aborted by the operator')


def run(args, stdin=sys.stdin):
    """Record and write a calibration; raise CalibrationAborted, DeviceError or ConfigError."""
    if os.path.exists(args.out) and not args.force:
        raise CalibrationAborted(f'{args.out} exists: pass --force to overwrite it')
    base = Calibration.load(resolve_config(args.base, 'hw_calibration.yaml'))
    vent = base.outputs((0.0,) * 6)
    device = _device(args)
    device.open()
    poses = {'A': args.pose_a, 'B': args.pose_b}
    means, spreads = {}, {}
    try:
        device.write_outputs(vent)
        for name, pose in poses.items():
            hip, knee = (math.degrees(q) for q in pose)
            _ask(
                f'Pose {name}: set hip {hip:.1f} deg, knee {knee:.1f} deg (goniometer), hold '
                'the leg still, then press Enter (q to quit): ',
                stdin,
            )
            means[name], spreads[name] = record_pose(
                device,
                vent,
                base,
                samples=args.samples,
                rate_hz=args.rate_hz,
                max_std_v=args.max_std_v,
            )
            print(
                f'  pose {name}: hip {means[name][0]:.4f} V, knee {means[name][1]:.4f} V '
                f'(std {spreads[name][0] * 1e3:.2f}, {spreads[name][1] * 1e3:.2f} mV)',
                flush=True,
            )
        device.write_outputs(vent)
    finally:
        device.close()
    try:
        pots = pots_from_two_poses(poses['A'], means['A'], poses['B'], means['B'])
    except ValueError as exc:
        raise CalibrationAborted(str(exc)) from exc
    cal = Calibration(
        pots, base.rail_low_v, base.rail_high_v, base.regulators, source=args.out, nominal=False
    )
    cal.dump(args.out, recorded_block(device.description, poses, means, spreads))
    for joint, pot in zip(JOINTS, pots, strict=True):
        lo, hi = sorted(math.degrees(pot.angle(v)) for v in (base.rail_low_v, base.rail_high_v))
        print(
            f'{joint}: {pot.gain_rad_per_v:.5f} rad/V, sign {pot.sign:+d}, zero pose at '
            f'{pot.offset_v:.4f} V; readable range {lo:.1f} .. {hi:.1f} deg'
        )
    print(f'wrote {args.out}; set hw_bridge calibration_file to it')
    return cal


def main(argv=None):
    """Entry point: 0 on success, 1 when the calibration could not be recorded."""
    args = build_parser().parse_args(argv)
    try:
        run(args)
    except (CalibrationAborted, DeviceError, ConfigError, FileNotFoundError, ValueError) as exc:
        print(f'calibrate: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('calibrate: interrupted', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
