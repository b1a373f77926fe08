"""Load ``config/airgait_model.yaml``: the one place the model's parameters come from.

The file holds the leg and orthosis segments (:mod:`.dynamics`), the joint limits and
muscle attachment geometry (:mod:`.geometry`) and the PAM force fit
(:mod:`.muscle_fit`), either inline under ``pam_fit:`` or as ``pam_fit: {file: NAME}``
relative to the model file (``airgait characterize`` writes such a file).  Every bad
value raises :class:`~.errors.ConfigError` naming its key path and the file.
"""

import dataclasses
import os

import yaml

from .dynamics import LegDynamics, LegParams
from .errors import ConfigError
from .geometry import LegGeometry
from .muscle_fit import PamFit


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that rejects a key given twice in one mapping.

    Plain YAML keeps the last value silently, so a pasted second ``hip_flexor:`` block
    would quietly replace the first.
    """

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key_node, _ in node.value:
                if key_node.tag == 'tag:yaml.org,2002:merge':
                    continue  # `<<:` merges may be overridden by explicit keys
                key = self.construct_object(key_node, deep=deep)
                try:
                    first = seen.setdefault(key, key_node.start_mark)
                except TypeError:
                    continue  # unhashable: the base class reports it
                if first is not key_node.start_mark:
                    raise yaml.constructor.ConstructorError(
                        'while constructing a mapping', node.start_mark,
                        f'found duplicate key {key!r} (first given on line '
                        f'{first.line + 1})', key_node.start_mark)
        return super().construct_mapping(node, deep)


def read_yaml(path):
    """Read a YAML file whose top level is a mapping.

    Raises
    ------
    ConfigError
        If the file is missing or unreadable, is not valid YAML (the message gives the
        parser's line and column), gives a key twice in one mapping or is not a mapping.
    """
    if not os.path.isfile(path):
        raise ConfigError(f'{path}: no such file')
    try:
        with open(path, encoding='utf-8') as handle:
            data = yaml.load(handle, Loader=_UniqueKeyLoader)  # a SafeLoader: no tags
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: malformed YAML: {exc}') from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f'{path}: cannot read the file ({exc})') from exc
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping at the top level, got '
                          f'{type(data).__name__}')
    return data


@dataclasses.dataclass(frozen=True)
class ModelConfig:
    """The controller's model of the orthosis, validated.

    Attributes
    ----------
    leg : LegParams
        Effective thigh and shank segments (human + orthosis).
    dynamics : LegDynamics
        Newton-Euler model built from ``leg``.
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
    return ModelConfig(leg=leg, dynamics=LegDynamics(leg), geometry=geometry, fit=fit,
                       raw=raw, path=path)


def load_model(path):
    """Read and validate a model YAML file; see :func:`model_from_dict`."""
    return model_from_dict(read_yaml(path), os.path.dirname(os.path.abspath(path)), path)
