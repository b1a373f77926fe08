"""Calibration of one orthosis and DAQ: potentiometer volts to radians, Pa to regulator volts.

The YAML (``config/hw_calibration.yaml``; procedure in ``src/airgait_hw/README.md``)::

    potentiometers:          # angle_rad = sign * gain_rad_per_v * (volts - offset_v)
      hip:  {offset_v: 2.5, gain_rad_per_v: 1.047, sign: 1}
      knee: {offset_v: 2.5, gain_rad_per_v: 1.047, sign: -1}
    adc:                     # readings at or beyond these are an open wire or a short
      rail_low_v: 0.05
      rail_high_v: 4.95
    regulators:              # all six, by conventions.MUSCLES name; linear in between
      hip_flexor: {pressure_min_pa: 0.0, pressure_max_pa: 900000.0,
                   output_min_v: 0.0, output_max_v: 10.0}
      ...

Angles follow ``airgait_common.conventions`` (anatomical, flexion positive, zero
at upright standing). Pressures are gauge pressures in Pa; outputs are the regulators'
command signal in V (a PWM back-end maps volts to duty in its firmware).
"""

import dataclasses
import datetime
import math

import yaml

from airgait_common.config_files import read_yaml
from airgait_common.conventions import JOINTS, MUSCLES
from airgait_common.errors import ConfigError, get_mapping, get_number

TOP_LEVEL_KEYS = ('potentiometers', 'adc', 'regulators', 'nominal', 'recorded')
# Two poses closer than this (per joint) give a gain dominated by goniometer error.
MIN_POSE_SPAN_RAD = math.radians(10.0)
# Two poses whose readings differ by less than this are the same reading plus noise.
MIN_POSE_SPAN_V = 0.05


@dataclasses.dataclass(frozen=True)
class PotCalibration:
    """One potentiometer: ``angle = sign * gain_rad_per_v * (volts - offset_v)``."""

    offset_v: float
    gain_rad_per_v: float
    sign: int

    def angle(self, volts):
        """Joint angle (rad) for a reading (V)."""
        return self.sign * self.gain_rad_per_v * (volts - self.offset_v)

    def volts(self, angle_rad):
        """Reading (V) expected at a joint angle (rad): the inverse of :meth:`angle`."""
        return self.offset_v + angle_rad / (self.sign * self.gain_rad_per_v)


@dataclasses.dataclass(frozen=True)
class RegulatorCalibration:
    """One regulator: pressure (Pa) linear in its command signal (V) between two points."""

    pressure_min_pa: float
    pressure_max_pa: float
    output_min_v: float
    output_max_v: float

    def output(self, pressure_pa):
        """Command signal (V) for a pressure (Pa), clamped to the regulator's range."""
        p = min(max(pressure_pa, self.pressure_min_pa), self.pressure_max_pa)
        span = (p - self.pressure_min_pa) / (self.pressure_max_pa - self.pressure_min_pa)
        v = self.output_min_v + span * (self.output_max_v - self.output_min_v)
        return min(max(v, self.output_min_v), self.output_max_v)

    def pressure(self, output_v):
        """Pressure (Pa) the regulator makes for a command signal (V): inverse of output."""
        span = (output_v - self.output_min_v) / (self.output_max_v - self.output_min_v)
        return self.pressure_min_pa + span * (self.pressure_max_pa - self.pressure_min_pa)


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Everything hw_bridge needs to turn device units into SI and back.

    Attributes
    ----------
    pots : tuple of 2 PotCalibration
        Hip, knee.
    rail_low_v, rail_high_v : float
        ADC readings at or beyond these (V) mean an open wire or a short.
    regulators : tuple of 6 RegulatorCalibration
        In ``conventions.MUSCLES`` order.
    source : str
        Where it was loaded from (for logs and diagnostics).
    nominal : bool
        True for datasheet values not recorded on an orthosis (``nominal: true`` in the
        YAML); hw_bridge refuses one with a real device unless told otherwise.
    """

    pots: tuple
    rail_low_v: float
    rail_high_v: float
    regulators: tuple
    source: str = ''
    nominal: bool = False

    def angles(self, volts):
        """``(q_hip, q_knee)`` (rad) from ``(hip_v, knee_v)``."""
        return tuple(pot.angle(v) for pot, v in zip(self.pots, volts, strict=True))

    def outputs(self, pressures_pa):
        """Six command signals (V) for six pressures (Pa)."""
        return tuple(reg.output(p) for reg, p in zip(self.regulators, pressures_pa, strict=True))

    def pressures(self, outputs_v):
        """Six pressures (Pa) the regulators make for six command signals (V)."""
        return tuple(reg.pressure(v) for reg, v in zip(self.regulators, outputs_v, strict=True))

    @classmethod
    def load(cls, path):
        """Read and validate a calibration YAML; raise ConfigError naming the key path."""
        return cls.from_mapping(read_yaml(path), source=str(path))

    @classmethod
    def from_mapping(cls, data, source=''):
        """Validate a parsed calibration mapping; raise ConfigError naming the key path."""
        if not hasattr(data, 'get'):
            raise ConfigError(f'{source or "calibration"}: expected a mapping')
        unknown = sorted(set(map(str, data)) - set(TOP_LEVEL_KEYS))
        if unknown:
            raise ConfigError(
                f'{", ".join(unknown)}: unknown key(s) in the calibration '
                f'(expected {", ".join(TOP_LEVEL_KEYS)})'
            )
        pots_cfg = get_mapping(data, 'potentiometers', '')
        pots = []
        for joint in JOINTS:
            where = f'potentiometers.{joint}'
            cfg = get_mapping(pots_cfg, joint, 'potentiometers')
            sign = cfg.get('sign')
            if isinstance(sign, bool) or sign not in (1, -1):
                raise ConfigError(f'{where}.sign: expected 1 or -1, got {sign!r}')
            pots.append(
                PotCalibration(
                    offset_v=get_number(cfg, 'offset_v', where, minimum=-20.0, maximum=20.0),
                    gain_rad_per_v=get_number(
                        cfg, 'gain_rad_per_v', where, positive=True, maximum=100.0
                    ),
                    sign=int(sign),
                )
            )
        adc = get_mapping(data, 'adc', '')
        low = get_number(adc, 'rail_low_v', 'adc', minimum=-20.0, maximum=20.0)
        high = get_number(adc, 'rail_high_v', 'adc', minimum=-20.0, maximum=20.0)
        if not low < high:
            raise ConfigError(f'adc.rail_high_v: must be > adc.rail_low_v ({low:g}), got {high:g}')
        regs_cfg = get_mapping(data, 'regulators', '')
        unknown = sorted(set(regs_cfg) - set(MUSCLES))
        if unknown:
            raise ConfigError(
                f'regulators: unknown muscle(s) {", ".join(map(str, unknown))} '
                f'(expected {", ".join(MUSCLES)})'
            )
        regs = []
        for muscle in MUSCLES:
            where = f'regulators.{muscle}'
            cfg = get_mapping(regs_cfg, muscle, 'regulators')
            p_lo = get_number(cfg, 'pressure_min_pa', where, minimum=0.0, maximum=2.0e6)
            p_hi = get_number(cfg, 'pressure_max_pa', where, minimum=0.0, maximum=2.0e6)
            v_lo = get_number(cfg, 'output_min_v', where, minimum=-10.0, maximum=24.0)
            v_hi = get_number(cfg, 'output_max_v', where, minimum=-10.0, maximum=24.0)
            if not p_hi > p_lo:
                raise ConfigError(
                    f'{where}.pressure_max_pa: must be > pressure_min_pa ({p_lo:g}), got {p_hi:g}'
                )
            # A regulator whose pressure falls with its signal would turn every clamp into
            # its opposite: refuse it rather than invert it silently.
            if not v_hi > v_lo:
                raise ConfigError(
                    f'{where}.output_max_v: must be > output_min_v ({v_lo:g}), got {v_hi:g}'
                )
            regs.append(RegulatorCalibration(p_lo, p_hi, v_lo, v_hi))
        nominal = data.get('nominal', False)
        if not isinstance(nominal, bool):
            raise ConfigError(f'nominal: expected true or false, got {nominal!r}')
        return cls(tuple(pots), low, high, tuple(regs), source, nominal)

    def check_against(
        self, *, max_pressure_pa, safe_pressure_pa, soft_limits_rad, max_output_v=None
    ):
        """Raise ConfigError if the bridge's limits do not fit this calibration.

        Parameters
        ----------
        max_pressure_pa, safe_pressure_pa : float
            hw_bridge's clamp and vent pressures, Pa.
        soft_limits_rad : sequence of 4 float
            ``(hip_min, hip_max, knee_min, knee_max)``, rad.
        max_output_v : float, optional
            Highest command signal the device can output, V.
        """
        where = self.source or 'calibration'
        for muscle, reg in zip(MUSCLES, self.regulators, strict=True):
            if max_pressure_pa > reg.pressure_max_pa:
                raise ConfigError(
                    f'{where}: regulators.{muscle}.pressure_max_pa is {reg.pressure_max_pa:g}'
                    f' Pa, below max_pressure_pa {max_pressure_pa:g} Pa: the clamp would '
                    'allow pressures the regulator cannot be told to make'
                )
            if safe_pressure_pa < reg.pressure_min_pa:
                raise ConfigError(
                    f'{where}: regulators.{muscle}.pressure_min_pa is {reg.pressure_min_pa:g}'
                    f' Pa, above safe_pressure_pa {safe_pressure_pa:g} Pa: it cannot vent'
                )
            if max_output_v is not None and reg.output_max_v > max_output_v + 1e-9:
                raise ConfigError(
                    f'{where}: regulators.{muscle}.output_max_v {reg.output_max_v:g} V is '
                    f'above what the device can output ({max_output_v:g} V)'
                )
        # Each soft limit must be visible as a reading strictly inside the rails, or a
        # leg past the limit could read as an open wire (or the limit never trip).
        hip_min, hip_max, knee_min, knee_max = soft_limits_rad
        for joint, pot, bounds in (
            (JOINTS[0], self.pots[0], (hip_min, hip_max)),
            (JOINTS[1], self.pots[1], (knee_min, knee_max)),
        ):
            for q in bounds:
                v = pot.volts(q)
                if not self.rail_low_v < v < self.rail_high_v:
                    raise ConfigError(
                        f'{where}: the {joint} soft limit {math.degrees(q):.1f} deg reads '
                        f'{v:.3f} V, outside the ADC rails {self.rail_low_v:g}..'
                        f'{self.rail_high_v:g} V: check potentiometers.{joint} or the limit'
                    )

    def to_mapping(self, recorded=None):
        """The calibration as a plain mapping (what :meth:`from_mapping` reads back)."""
        data = {
            'potentiometers': {
                joint: {
                    'offset_v': float(pot.offset_v),
                    'gain_rad_per_v': float(pot.gain_rad_per_v),
                    'sign': int(pot.sign),
                }
                for joint, pot in zip(JOINTS, self.pots, strict=True)
            },
            'adc': {'rail_low_v': float(self.rail_low_v), 'rail_high_v': float(self.rail_high_v)},
            'regulators': {
                muscle: dataclasses.asdict(reg)
                for muscle, reg in zip(MUSCLES, self.regulators, strict=True)
            },
        }
        if self.nominal:
            data['nominal'] = True
        if recorded:
            data['recorded'] = recorded
        return data

    def dump(self, path, recorded=None):
        """Write the calibration YAML to ``path`` (with a header saying what it is)."""
        header = (
            '# AIRGAIT orthosis calibration (see src/airgait_hw/README.md, '
            '"Calibration").\n'
            '# angle_rad = sign * gain_rad_per_v * (volts - offset_v); regulators '
            'linear between\n# (pressure_min_pa, output_min_v) and '
            '(pressure_max_pa, output_max_v).\n'
        )
        with open(path, 'w', encoding='utf-8') as handle:
            handle.write(header)
            yaml.safe_dump(
                self.to_mapping(recorded), handle, sort_keys=False, default_flow_style=False
            )


def pots_from_two_poses(pose_a_rad, volts_a, pose_b_rad, volts_b):
    """Potentiometer calibrations from two known poses and their mean readings.

    Parameters
    ----------
    pose_a_rad, pose_b_rad : sequence of 2 float
        ``(q_hip, q_knee)`` set with a goniometer, rad.
    volts_a, volts_b : sequence of 2 float
        Mean ``(hip_v, knee_v)`` read in each pose, V.

    Returns
    -------
    tuple of 2 PotCalibration

    Raises
    ------
    ValueError
        If a joint moved less than ``MIN_POSE_SPAN_RAD`` between the poses, or its reading
        changed by less than ``MIN_POSE_SPAN_V`` (wrong channel, loose coupling).
    """
    pots = []
    for i, joint in enumerate(JOINTS):
        dq = pose_b_rad[i] - pose_a_rad[i]
        dv = volts_b[i] - volts_a[i]
        if abs(dq) < MIN_POSE_SPAN_RAD:
            raise ValueError(
                f'{joint}: poses A and B differ by {math.degrees(dq):.1f} deg; '
                f'need at least {math.degrees(MIN_POSE_SPAN_RAD):.0f} deg'
            )
        if abs(dv) < MIN_POSE_SPAN_V:
            raise ValueError(
                f'{joint}: the reading changed by only {dv * 1e3:.1f} mV between '
                'the poses (same voltage): is the potentiometer wired to its '
                'channel and coupled to the joint?'
            )
        slope = dq / dv
        sign = 1 if slope > 0 else -1
        # offset: the voltage at the zero pose, from pose A.
        offset = volts_a[i] - pose_a_rad[i] / slope
        pots.append(PotCalibration(offset_v=offset, gain_rad_per_v=abs(slope), sign=sign))
    return tuple(pots)


def recorded_block(device_description, poses, readings, spreads):
    """Provenance kept in a recorded calibration (when, which device, what it read)."""
    return {
        'by': 'airgait_hw.record_calibration',
        'at': datetime.datetime.now(datetime.UTC).isoformat(timespec='seconds'),
        'device': device_description,
        'poses_deg': {
            name: [round(math.degrees(q), 3) for q in pose] for name, pose in poses.items()
        },
        'mean_v': {name: [round(v, 5) for v in vs] for name, vs in readings.items()},
        'std_v': {name: [round(v, 5) for v in vs] for name, vs in spreads.items()},
    }
