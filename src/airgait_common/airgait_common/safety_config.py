"""The one safety configuration (``config/safety.yaml``) and what is built from it (ROS-free).

hw_bridge, sim_plant and the offline harness build their :class:`~.safety.CommandGuard`
and :class:`~.safety.SensorInterlock` here, and the controllers read their pressure range
and slew limit from the same object, so the rules a loop runs under are written once.
"""

import dataclasses
import math

from .config_files import read_yaml, resolve_config
from .errors import ConfigError, get_mapping, get_number
from .safety import CommandGuard, SafetyLayer, SensorInterlock

SAFETY_FILE = 'safety.yaml'
TOP_LEVEL_KEYS = (
    'pressure',
    'watchdog_timeout_s',
    'command_loss_ramp_pa_per_s',
    'max_command_age_s',
    'update_rate_hz',
    'soft_limits_rad',
    'hazard',
)
PRESSURE_KEYS = ('min_pa', 'max_pa', 'safe_pa', 'max_slew_pa_per_s')
LIMIT_KEYS = ('hip_min', 'hip_max', 'knee_min', 'knee_max')
HAZARD_KEYS = ('reaction_time_s', 'max_fault_torque_nm')
# The rules' own argument names -> their keys in the file, for error messages.
_FILE_KEYS = {
    'min_pressure_pa': 'pressure.min_pa',
    'max_pressure_pa': 'pressure.max_pa',
    'safe_pressure_pa': 'pressure.safe_pa',
    'max_slew_pa_per_s': 'pressure.max_slew_pa_per_s',
}


@dataclasses.dataclass(frozen=True)
class SafetyConfig:
    """The safety rules of one orthosis, validated.

    Attributes
    ----------
    min_pressure_pa, max_pressure_pa, safe_pressure_pa : float
        Set-point range and vent pressure, Pa.
    max_slew_pa_per_s : float
        Set-point rate limit, Pa/s (0: none).
    watchdog_timeout_s : float
        Longest silence between valid commands (the set-points hold meanwhile), s.
    command_loss_ramp_pa_per_s : float
        Then the set-points fall to the safe pressure at this rate, Pa/s (0: vent at once;
        the hazard analysis that chose it: docs/safety.md, H2).
    max_command_age_s : float
        Oldest joint sample a command may be computed from when it arrives, s (H2).
    update_rate_hz : float
        Rate at which set-points are updated (the bridge's I/O rate), Hz.
    soft_limits_rad : tuple of 4 float
        ``(hip_min, hip_max, knee_min, knee_max)``, rad.
    reaction_time_s, max_fault_torque_nm : float
        The single-channel hazard the slew limit bounds (``docs/safety.md``).
    source : str
        The file it came from ('' when built in code).
    """

    min_pressure_pa: float = 0.0
    max_pressure_pa: float = 600000.0
    safe_pressure_pa: float = 0.0
    max_slew_pa_per_s: float = 4.9e6
    watchdog_timeout_s: float = 0.05
    command_loss_ramp_pa_per_s: float = 2.0e6
    max_command_age_s: float = 0.1
    update_rate_hz: float = 1000.0
    soft_limits_rad: tuple = (-0.35, 1.05, -0.09, 1.75)
    reaction_time_s: float = 0.1
    max_fault_torque_nm: float = 70.0
    source: str = ''

    def __post_init__(self):
        # Building a guard and an interlock checks every rule's own constraints once.
        self.guard()
        SensorInterlock(self.soft_limits_rad, 0.0, 1.0)
        if not (math.isfinite(self.update_rate_hz) and 10.0 <= self.update_rate_hz <= 1e4):
            raise ConfigError(
                f'{self._where}update_rate_hz: must lie in [10, 10000] Hz, '
                f'got {self.update_rate_hz!r}'
            )

    @property
    def _where(self):
        return f'{self.source}: ' if self.source else ''

    @property
    def update_period_s(self) -> float:
        """Period of the set-point updates, s."""
        return 1.0 / self.update_rate_hz

    def guard(self, update_rate_hz: float | None = None) -> CommandGuard:
        """A new command guard with these rules.

        Parameters
        ----------
        update_rate_hz : float, optional
            Rate the caller updates the guard at (default :attr:`update_rate_hz`); the slew
            limit credits at most two such periods to one update, so a stalled loop ramps
            on instead of jumping.
        """
        rate = self.update_rate_hz if update_rate_hz is None else float(update_rate_hz)
        return CommandGuard(
            self.max_pressure_pa,
            self.safe_pressure_pa,
            self.watchdog_timeout_s,
            self.max_slew_pa_per_s,
            min_pressure_pa=self.min_pressure_pa,
            max_step_dt_s=2.0 / rate,
            loss_ramp_pa_per_s=self.command_loss_ramp_pa_per_s,
            max_command_age_s=self.max_command_age_s,
        )

    def interlock(self, rail_low_v: float, rail_high_v: float) -> SensorInterlock:
        """The sensor interlock with these soft limits and a calibration's ADC rails (V)."""
        return SensorInterlock(self.soft_limits_rad, rail_low_v, rail_high_v)

    def replace(self, **changes) -> 'SafetyConfig':
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mapping(cls, data: dict, source: str = '') -> 'SafetyConfig':
        """Validate a parsed ``safety.yaml``; ConfigError names the key path and file."""
        where = f'{source}: ' if source else ''
        if not isinstance(data, dict):
            raise ConfigError(f'{where}expected a mapping')
        unknown = sorted(set(data) - set(TOP_LEVEL_KEYS))
        if unknown:
            raise ConfigError(f'{where}unknown keys {unknown} (known: {list(TOP_LEVEL_KEYS)})')
        for key in TOP_LEVEL_KEYS:
            if key not in data:
                raise ConfigError(f'{where}{key}: missing')
        try:
            pressure = _section(data, 'pressure', PRESSURE_KEYS)
            limits = _section(data, 'soft_limits_rad', LIMIT_KEYS)
            hazard = _section(data, 'hazard', HAZARD_KEYS)
            cfg = cls(
                min_pressure_pa=get_number(pressure, 'min_pa', 'pressure', minimum=0.0),
                max_pressure_pa=get_number(
                    pressure, 'max_pa', 'pressure', minimum=1.0e4, maximum=1.0e6
                ),
                safe_pressure_pa=get_number(
                    pressure, 'safe_pa', 'pressure', minimum=0.0, maximum=1.0e5
                ),
                max_slew_pa_per_s=get_number(
                    pressure, 'max_slew_pa_per_s', 'pressure', minimum=0.0, maximum=1.0e8
                ),
                watchdog_timeout_s=get_number(
                    data, 'watchdog_timeout_s', '', minimum=0.005, maximum=1.0
                ),
                command_loss_ramp_pa_per_s=get_number(
                    data, 'command_loss_ramp_pa_per_s', '', minimum=0.0, maximum=1.0e8
                ),
                max_command_age_s=get_number(
                    data, 'max_command_age_s', '', minimum=0.005, maximum=1.0
                ),
                update_rate_hz=get_number(data, 'update_rate_hz', '', minimum=10.0, maximum=1.0e4),
                soft_limits_rad=tuple(
                    get_number(limits, k, 'soft_limits_rad', minimum=-math.pi, maximum=math.pi)
                    for k in LIMIT_KEYS
                ),
                reaction_time_s=get_number(
                    hazard, 'reaction_time_s', 'hazard', minimum=0.01, maximum=1.0
                ),
                max_fault_torque_nm=get_number(
                    hazard, 'max_fault_torque_nm', 'hazard', minimum=1.0, maximum=500.0
                ),
                source=source,
            )
        except ConfigError as exc:
            raise ConfigError(f'{where}{exc}') from None
        except ValueError as exc:  # a rule's own check (e.g. safe pressure above max)
            message = str(exc)
            for field, key in _FILE_KEYS.items():
                message = message.replace(field, key)
            raise ConfigError(f'{where}{message}') from None
        return cfg


def _section(data, key, keys):
    section = get_mapping(data, key, '')
    unknown = sorted(set(section) - set(keys))
    if unknown:
        raise ConfigError(f'{key}: unknown keys {unknown} (known: {list(keys)})')
    return section


def load_safety_config(path: str = '') -> SafetyConfig:
    """Load ``path``, or the shipped ``safety.yaml`` when ``path`` is empty.

    Raises
    ------
    ConfigError
        If the file is missing or malformed, or a value is out of range.
    """
    path = resolve_config(path, SAFETY_FILE)
    return SafetyConfig.from_mapping(read_yaml(path), source=path)


def simulated_safety_layer(
    config: SafetyConfig, calibration, update_rate_hz: float | None = None
) -> SafetyLayer:
    """The safety layer of a simulated loop: the bridge's rules, the calibration's rails.

    Parameters
    ----------
    config : SafetyConfig
        The rules.
    calibration : airgait_common.calibration.Calibration
        Gives the ADC rails and the volts the potentiometers read at an angle.
    update_rate_hz : float, optional
        Rate the loop updates the set-points (default: the configuration's).
    """
    pots = calibration.pots

    def pot_volts(angles):
        return tuple(pot.volts(q) for pot, q in zip(pots, angles, strict=True))

    return SafetyLayer(
        config.guard(update_rate_hz),
        config.interlock(calibration.rail_low_v, calibration.rail_high_v),
        pot_volts,
    )
