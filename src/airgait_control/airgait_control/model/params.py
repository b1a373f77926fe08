"""Load ``config/airgait_model.yaml``: the one place the model's parameters come from.

The file holds the leg and orthosis segments (:mod:`.dynamics`), the joint limits and
muscle attachment geometry (:mod:`.geometry`) and the PAM force fit
(:mod:`.muscle_fit`), either inline under ``pam_fit:`` or as ``pam_fit: {file: NAME}``
relative to the model file (``airgait characterize`` writes such a file).  Every bad
value raises :class:`~.errors.ConfigError` naming its key path and the file.
"""

import dataclasses
import os

from airgait_common.config_files import read_yaml
from airgait_common.errors import ConfigError

from .dynamics import LegDynamics, LegParams
from .geometry import LegGeometry
from .muscle_fit import PamFit
from .subject import subject_dynamics_from_dict


@dataclasses.dataclass(frozen=True)
class ModelConfig:
    """The controller's model of the orthosis, validated.

    Attributes
    ----------
    leg : LegParams
        Effective thigh and shank segments (human + orthosis).
    dynamics : LegDynamics
        Newton-Euler model built from ``leg``; with a ``subject:`` section a
        :class:`~.subject.SubjectDynamics` (passive joints, stance load).
    geometry : LegGeometry
        Contraction and moment-arm model of the six muscles.
    fit : PamFit
        PAM force surface used for the closed-form pressure inversion.
    raw : dict
        The parsed YAML (with an inline ``pam_fit``), e.g. for the simulator.
    path : str
        Where it was read from ('' when built from a mapping).
    """

    leg: LegParams
    dynamics: LegDynamics
    geometry: LegGeometry
    fit: PamFit
    raw: dict
    path: str = ''


def model_from_dict(cfg, base_dir='.', path=''):
    """Build a :class:`ModelConfig` from a parsed mapping.

    Parameters
    ----------
    cfg : Mapping
        Parsed ``airgait_model.yaml``.
    base_dir : str
        Directory against which ``pam_fit.file`` is resolved.
    path : str
        Source file name, used in error messages.
    """
    where = f'{path}: ' if path else ''
    try:
        leg = LegParams.from_dict(cfg)
        geometry = LegGeometry.from_dict(cfg)
        dynamics = (
            subject_dynamics_from_dict(leg, cfg['subject'])
            if 'subject' in cfg
            else LegDynamics(leg)
        )
        if 'pam_fit' not in cfg:
            raise ConfigError('pam_fit: missing (inline coefficients or {file: NAME})')
        fit_cfg = cfg['pam_fit']
        if isinstance(fit_cfg, dict) and set(fit_cfg) == {'file'}:
            name = fit_cfg['file']
            if not isinstance(name, str) or not name.strip():
                raise ConfigError(f'pam_fit.file: expected a file name, got {name!r}')
            fit_path = os.path.join(base_dir, name)
            try:
                fit_doc = read_yaml(fit_path)
            except ConfigError as exc:
                raise ConfigError(f'pam_fit.file: {exc}') from exc
            try:
                fit = PamFit.from_dict(fit_doc.get('pam_fit', fit_doc), 'pam_fit')
            except ConfigError as exc:
                # The bad key is in the fit file, not in the model file.
                raise ConfigError(f'pam_fit.file -> {fit_path}: {exc}') from exc
        else:
            fit = PamFit.from_dict(fit_cfg, 'pam_fit')
    except ConfigError as exc:
        raise ConfigError(f'{where}{exc}') from exc
    raw = dict(cfg)
    raw['pam_fit'] = fit.to_dict()
    return ModelConfig(leg=leg, dynamics=dynamics, geometry=geometry, fit=fit, raw=raw, path=path)


def load_model(path):
    """Read and validate a model YAML file; see :func:`model_from_dict`."""
    return model_from_dict(read_yaml(path), os.path.dirname(os.path.abspath(path)), path)
