"""What the controllers' settings share: validation, building from parameters, the fit range.

The settings' defaults and bounds are couple_controller's parameter specification
(``airgait_control/params/couple_controller.yaml``, :mod:`airgait_common.param_spec`): a
settings field named like a parameter takes its default from :func:`spec_default` and is
checked against the specification's type, range and choices by :func:`check_spec_fields`.
"""

import dataclasses
from typing import Any, cast

from airgait_common.errors import ConfigError, check_number
from airgait_common.param_spec import NodeSpec, node_spec

#: couple_controller's parameter specification: the one place the settings' defaults and
#: bounds are written.
CONTROLLER_SPEC: NodeSpec = node_spec('airgait_control', 'couple_controller')

#: Settings fields that come from the safety configuration, not from parameters.
SAFETY_FIELDS = ('min_pressure_pa', 'max_pressure_pa', 'max_slew_pa_per_s')


def spec_default(name: str) -> Any:
    """The default of the couple_controller parameter ``name`` (a settings field's default)."""
    return CONTROLLER_SPEC.default(name)


def check_spec_fields(settings: Any) -> None:
    """Check every field of ``settings`` that is a couple_controller parameter.

    Raises
    ------
    ConfigError
        Naming the first field whose type, range or choice the specification refuses.
    """
    for field in dataclasses.fields(settings):
        if field.name in CONTROLLER_SPEC:
            CONTROLLER_SPEC.check(field.name, getattr(settings, field.name))


def check_settings(settings: Any) -> None:
    """Validate a controller-settings dataclass with a pressure range.

    The parameter fields against the specification (:func:`check_spec_fields`); the
    safety fields (:data:`SAFETY_FIELDS`) finite and >= 0, with ``max_pressure_pa`` above
    ``min_pressure_pa``.

    Raises
    ------
    ConfigError
        Naming the first bad field.
    """
    check_spec_fields(settings)
    for name in SAFETY_FIELDS:
        check_number(getattr(settings, name), name, minimum=0.0)
    if settings.max_pressure_pa <= settings.min_pressure_pa:
        raise ConfigError(
            f'max_pressure_pa ({settings.max_pressure_pa}) must exceed '
            f'min_pressure_pa ({settings.min_pressure_pa})'
        )


def check_fit_range(settings: Any, fit: Any) -> None:
    """Refuse a regulator range the PAM fit does not cover (the inversion would extrapolate).

    Raises
    ------
    ConfigError
        If ``[min_pressure_pa, max_pressure_pa]`` leaves ``fit.pressure_range_pa``.
    """
    fit_lo, fit_hi = fit.pressure_range_pa
    if settings.max_pressure_pa > fit_hi + 1e-9 or settings.min_pressure_pa < fit_lo - 1e-9:
        raise ConfigError(
            f'pressure range [{settings.min_pressure_pa}, {settings.max_pressure_pa}] Pa '
            f"leaves the PAM fit's valid range [{fit_lo}, {fit_hi}] Pa: the inversion "
            'would extrapolate'
        )


class SettingsMixin:
    """``from_mapping`` and ``replace`` for a frozen settings dataclass."""

    @classmethod
    def from_mapping(cls, values: Any) -> Any:
        """Build settings from the fields present in ``values`` (e.g. a node's parameters).

        Keys that are not settings (``rate_hz``, ``model_config``...) are ignored; a
        field that is present must be valid.
        """
        names = {f.name for f in dataclasses.fields(cast(Any, cls))}
        return cls(**{k: v for k, v in values.items() if k in names})

    def replace(self, **changes: Any) -> Any:
        """Return a validated copy with ``changes`` applied."""
        return dataclasses.replace(cast(Any, self), **changes)
