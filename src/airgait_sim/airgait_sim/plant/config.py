"""Load and validate ``config/sim_plant_model.yaml`` (the simulated leg's own physics).

The plant reads the controller's ``config/airgait_model.yaml`` for the leg and the
orthosis geometry (so a wrong geometry shows up as a wrong motion), and this file for
everything the controller does not know: the muscles' physics, the regulators, the
sensors, friction, end-stops, and the model-mismatch factors.

Every bad value raises :class:`~airgait_common.errors.ConfigError` naming its
key path (``regulators.tau_s``); unknown keys are errors too, so a typo cannot fall
back silently to a default.
"""

import copy
import math
import os
from dataclasses import dataclass

from airgait_common.config_files import config_dir, read_yaml
from airgait_common.conventions import JOINTS, MUSCLES
from airgait_common.errors import ConfigError, check_number, get_mapping, get_number

from .pam import MusclePhysics

__all__ = [
    'EndStop',
    'Friction',
    'Mismatch',
    'RegulatorParams',
    'SensorParams',
    'SimPlantConfig',
    'load_sim_config',
    'parse_sim_config',
    'without_mismatch',
]

SIM_CONFIG_FILE = 'sim_plant_model.yaml'
MODEL_CONFIG_FILE = 'airgait_model.yaml'
METHODS = ('velocity_verlet', 'semi_implicit_euler', 'rk4')


@dataclass(frozen=True)
class RegulatorParams:
    """First-order lag + dead time regulator parameters (s, Pa)."""

    tau_s: float
    dead_time_s: float
    p_min_pa: float
    p_max_pa: float
    initial_pa: float


@dataclass(frozen=True)
class SensorParams:
    """Potentiometer parameters: noise σ (rad), ADC bits, range per joint (rad), rate (Hz)."""

    noise_rad: float
    adc_bits: int
    ranges_rad: tuple
    rate_hz: float


@dataclass(frozen=True)
class Friction:
    """Joint friction ``τ_f = −(c_v q̇ + τ_c tanh(q̇ / v_s))`` (N·m·s/rad, N·m)."""

    viscous_nm_s_per_rad: float
    coulomb_nm: float


@dataclass(frozen=True)
class EndStop:
    """One joint's limits (rad) and the one-sided spring-damper beyond them."""

    min_rad: float
    max_rad: float
    stiffness_nm_per_rad: float
    damping_nm_s_per_rad: float


@dataclass(frozen=True)
class Mismatch:
    """Plant / controller parameter ratios (1.0 = the controller's model is exact)."""

    enabled: bool
    mass_factor: float
    inertia_factor: float
    muscle_force_factor: float

    @property
    def factors(self):
        """``(mass, inertia, muscle_force)`` actually applied (all 1.0 when disabled)."""
        if not self.enabled:
            return 1.0, 1.0, 1.0
        return self.mass_factor, self.inertia_factor, self.muscle_force_factor


@dataclass(frozen=True)
class SimPlantConfig:
    """Validated content of ``sim_plant_model.yaml``.

    ``muscles`` are the *nominal* muscles (force factor 1) in ``conventions.MUSCLES``
    order; the plant applies ``mismatch`` on top.
    """

    dt_s: float
    method: str
    max_speed_rad_s: float
    seed: int
    muscles: tuple
    regulators: RegulatorParams
    sensors: SensorParams
    friction: tuple
    friction_velocity_scale_rad_s: float
    end_stops_enabled: bool
    end_stops: tuple
    mismatch: Mismatch


def _check_keys(cfg, where, allowed):
    unknown = sorted(set(cfg) - set(allowed))
    if unknown:
        path = f'{where}.{unknown[0]}' if where else str(unknown[0])
        raise ConfigError(f'{path}: unknown key (expected one of {sorted(allowed)})')


def _get_bool(cfg, key, where, default=None):
    path = f'{where}.{key}'
    if key not in cfg:
        if default is None:
            raise ConfigError(f'{path}: missing (required)')
        return bool(default)
    value = cfg[key]
    if not isinstance(value, bool):
        raise ConfigError(f'{path}: expected true or false, got {value!r}')
    return value


def _get_int(cfg, key, where, minimum, maximum):
    path = f'{where}.{key}' if where else key
    if key not in cfg:
        raise ConfigError(f'{path}: missing (required)')
    value = cfg[key]
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f'{path}: expected an integer, got {value!r}')
    if not minimum <= value <= maximum:
        raise ConfigError(f'{path}: must be in [{minimum}, {maximum}], got {value!r}')
    return value


def _get_range(cfg, key, where):
    path = f'{where}.{key}'
    if key not in cfg:
        raise ConfigError(f'{path}: missing (required)')
    value = cfg[key]
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(f'{path}: expected [lo, hi] in rad, got {value!r}')
    out = []
    for i, v in enumerate(value):
        out.append(check_number(v, f'{path}[{i}]'))
    if not out[0] < out[1]:
        raise ConfigError(f'{path}: need lo < hi, got {value!r}')
    return tuple(out)


def parse_sim_config(cfg):
    """Validate a ``sim_plant_model.yaml`` mapping.

    Parameters
    ----------
    cfg : Mapping
        The parsed YAML (root mapping).

    Returns
    -------
    SimPlantConfig

    Raises
    ------
    ConfigError
        Naming the key path of the first missing, unknown or bad value.
    """
    if not hasattr(cfg, 'get'):
        raise ConfigError(f'sim plant configuration: expected a mapping, got {type(cfg).__name__}')
    _check_keys(
        cfg,
        '',
        (
            'integration',
            'seed',
            'muscles',
            'regulators',
            'sensors',
            'friction',
            'end_stops',
            'mismatch',
        ),
    )

    integ = get_mapping(cfg, 'integration', '')
    _check_keys(integ, 'integration', ('dt_s', 'method', 'max_speed_rad_s'))
    dt = get_number(integ, 'dt_s', 'integration', positive=True, maximum=0.001)
    method = integ.get('method', 'velocity_verlet')
    if method not in METHODS:
        raise ConfigError(f'integration.method: expected one of {METHODS}, got {method!r}')
    max_speed = get_number(integ, 'max_speed_rad_s', 'integration', positive=True, default=50.0)
    seed = _get_int(cfg, 'seed', '', 0, 2**63 - 1)

    mus = get_mapping(cfg, 'muscles', '')
    _check_keys(mus, 'muscles', MUSCLES)
    muscles = tuple(
        MusclePhysics.from_dict(get_mapping(mus, name, 'muscles'), f'muscles.{name}')
        for name in MUSCLES
    )

    reg = get_mapping(cfg, 'regulators', '')
    _check_keys(reg, 'regulators', ('tau_s', 'dead_time_s', 'p_min_pa', 'p_max_pa', 'initial_pa'))
    p_min = get_number(reg, 'p_min_pa', 'regulators', minimum=0.0, default=0.0)
    p_max = get_number(reg, 'p_max_pa', 'regulators', positive=True, maximum=1.0e6)
    if not p_min < p_max:
        raise ConfigError(f'regulators.p_max_pa: must exceed p_min_pa ({p_min}), got {p_max}')
    dead = get_number(reg, 'dead_time_s', 'regulators', minimum=0.0, maximum=1.0)
    if abs(dead / dt - round(dead / dt)) > 1e-6:
        raise ConfigError(
            f'regulators.dead_time_s: must be a whole number of steps of '
            f'integration.dt_s = {dt} s, got {dead}'
        )
    regulators = RegulatorParams(
        tau_s=get_number(reg, 'tau_s', 'regulators', positive=True, maximum=10.0),
        dead_time_s=dead,
        p_min_pa=p_min,
        p_max_pa=p_max,
        initial_pa=get_number(
            reg, 'initial_pa', 'regulators', minimum=p_min, maximum=p_max, default=p_min
        ),
    )

    sen = get_mapping(cfg, 'sensors', '')
    _check_keys(sen, 'sensors', ('noise_rad', 'adc_bits', 'range_rad', 'rate_hz'))
    rng_cfg = get_mapping(sen, 'range_rad', 'sensors')
    _check_keys(rng_cfg, 'sensors.range_rad', JOINTS)
    sensors = SensorParams(
        noise_rad=get_number(sen, 'noise_rad', 'sensors', minimum=0.0, maximum=0.1),
        adc_bits=_get_int(sen, 'adc_bits', 'sensors', 1, 24),
        ranges_rad=tuple(_get_range(rng_cfg, j, 'sensors.range_rad') for j in JOINTS),
        rate_hz=get_number(sen, 'rate_hz', 'sensors', positive=True, maximum=1.0 / dt),
    )

    fr = get_mapping(cfg, 'friction', '')
    _check_keys(fr, 'friction', ('velocity_scale_rad_s',) + JOINTS)
    v_s = get_number(fr, 'velocity_scale_rad_s', 'friction', positive=True, maximum=1.0)
    friction = []
    for j in JOINTS:
        fj = get_mapping(fr, j, 'friction')
        where = f'friction.{j}'
        _check_keys(fj, where, ('viscous_nm_s_per_rad', 'coulomb_nm'))
        friction.append(
            Friction(
                viscous_nm_s_per_rad=get_number(fj, 'viscous_nm_s_per_rad', where, minimum=0.0),
                coulomb_nm=get_number(fj, 'coulomb_nm', where, minimum=0.0),
            )
        )

    es = get_mapping(cfg, 'end_stops', '')
    _check_keys(es, 'end_stops', ('enabled',) + JOINTS)
    stops = []
    for j in JOINTS:
        sj = get_mapping(es, j, 'end_stops')
        where = f'end_stops.{j}'
        _check_keys(
            sj, where, ('min_rad', 'max_rad', 'stiffness_nm_per_rad', 'damping_nm_s_per_rad')
        )
        lo = get_number(sj, 'min_rad', where, minimum=-math.pi, maximum=math.pi)
        hi = get_number(sj, 'max_rad', where, minimum=-math.pi, maximum=math.pi)
        if not lo < hi:
            raise ConfigError(f'{where}.max_rad: must exceed min_rad ({lo}), got {hi}')
        stops.append(
            EndStop(
                min_rad=lo,
                max_rad=hi,
                stiffness_nm_per_rad=get_number(sj, 'stiffness_nm_per_rad', where, positive=True),
                damping_nm_s_per_rad=get_number(sj, 'damping_nm_s_per_rad', where, minimum=0.0),
            )
        )

    mm = get_mapping(cfg, 'mismatch', '')
    _check_keys(
        mm, 'mismatch', ('enabled', 'mass_factor', 'inertia_factor', 'muscle_force_factor')
    )
    mismatch = Mismatch(
        enabled=_get_bool(mm, 'enabled', 'mismatch'),
        mass_factor=get_number(mm, 'mass_factor', 'mismatch', minimum=0.2, maximum=5.0),
        inertia_factor=get_number(mm, 'inertia_factor', 'mismatch', minimum=0.2, maximum=5.0),
        muscle_force_factor=get_number(
            mm, 'muscle_force_factor', 'mismatch', minimum=0.0, maximum=5.0
        ),
    )

    return SimPlantConfig(
        dt_s=dt,
        method=method,
        max_speed_rad_s=max_speed,
        seed=seed,
        muscles=muscles,
        regulators=regulators,
        sensors=sensors,
        friction=tuple(friction),
        friction_velocity_scale_rad_s=v_s,
        end_stops_enabled=_get_bool(es, 'enabled', 'end_stops'),
        end_stops=tuple(stops),
        mismatch=mismatch,
    )


def without_mismatch(sim_cfg):
    """Return a deep copy of a ``sim_plant_model.yaml`` mapping with mismatch disabled."""
    out = copy.deepcopy(dict(sim_cfg))
    out['mismatch'] = dict(out.get('mismatch', {}), enabled=False)
    return out


def load_sim_config(path=None):
    """Load and validate ``sim_plant_model.yaml`` (default: in :func:`default_config_dir`).

    Returns
    -------
    SimPlantConfig
    """
    if path is None:
        path = os.path.join(config_dir(), SIM_CONFIG_FILE)
    return parse_sim_config(read_yaml(path))
