"""The shipped controller from parameters: model + settings + plans -> the law of a mode.

The one place the controller is assembled, for the couple_controller node, the offline
harness, the experiments and the bench: every couple_controller parameter (the
specification's defaults with a parameter file's overrides,
:func:`airgait_common.param_spec.node_parameters`), the safety configuration's pressure
range and slew limit, the model, the plans of ``mode: plan`` and the QP of ``mode: mpc``.
"""

import dataclasses
import os
from collections.abc import Iterable, Mapping
from typing import Any

from airgait_common.config_files import resolve_config
from airgait_common.errors import ConfigError
from airgait_common.safety_config import SafetyConfig, load_safety_config

from .cocontraction import CoContractionLaw, CoContractionSettings
from .couple_law import CoupleControlLaw, LawSettings
from .engage import EngageBlend
from .mpc import MpcSettings, PredictiveCoupleLaw
from .params import ModelConfig, load_model
from .planned_law import PlannedCoupleLaw, load_plans, model_fingerprint
from .safety_limits import safety_limits
from .settings import CONTROLLER_SPEC, SAFETY_FIELDS

#: The control laws couple_controller's ``mode`` picks from.
MODES: tuple[str, ...] = CONTROLLER_SPEC['mode'].choices or ()
Law = CoupleControlLaw | CoContractionLaw | PlannedCoupleLaw | PredictiveCoupleLaw


@dataclasses.dataclass(frozen=True)
class Settings:
    """The settings of every law, from one set of parameters and the safety limits."""

    couple: LawSettings
    cocontraction: CoContractionSettings
    mpc: MpcSettings


def controller_parameters(overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Every couple_controller parameter: the specification's defaults with ``overrides``.

    Raises
    ------
    ConfigError
        On an unknown parameter or an invalid value, naming it.
    """
    return CONTROLLER_SPEC.merged(overrides or {})


def settings_from(params: Mapping[str, Any], limits: Mapping[str, float]) -> Settings:
    """Every law's settings from parameter values and the safety limits (validated).

    Raises
    ------
    ConfigError
        Naming the first bad value.
    """
    values = {**params, **limits}
    return Settings(
        LawSettings.from_mapping(values),
        CoContractionSettings.from_mapping(values),
        MpcSettings.from_mapping(params),
    )


@dataclasses.dataclass
class Controller:
    """The laws couple_controller runs, built from one set of parameters.

    Attributes
    ----------
    params : dict
        Every couple_controller parameter used.
    limits : dict
        ``min_pressure_pa``, ``max_pressure_pa``, ``max_slew_pa_per_s`` of the safety
        configuration.
    model : ModelConfig
        The controller's model.
    couple : CoupleControlLaw
        The couple law (also the base of modes plan and mpc).
    cocontraction : CoContractionLaw or None
    planned : PlannedCoupleLaw or None
    mpc : PredictiveCoupleLaw or None
        None for a mode that was not built.
    plan_dir : str
        Where the plans were read from.
    rejected : list of (period or path, reason)
        Plans left out (only when they were not required).
    engage : EngageBlend
        The blend every law engages through (``engage_rate_rad_per_s``).
    """

    params: dict[str, Any]
    limits: dict[str, float]
    model: ModelConfig
    couple: CoupleControlLaw
    cocontraction: CoContractionLaw | None
    planned: PlannedCoupleLaw | None
    mpc: PredictiveCoupleLaw | None
    plan_dir: str
    rejected: list[tuple[Any, str]]
    engage: EngageBlend

    def law(self, mode: str) -> Law:
        """The law ``mode`` runs.

        Raises
        ------
        ConfigError
            For an unknown mode or one the controller was built without.
        """
        laws = {
            'couple': self.couple,
            'cocontraction': self.cocontraction,
            'plan': self.planned,
            'mpc': self.mpc,
        }
        if mode not in laws:
            raise ConfigError(f'mode: expected one of {", ".join(MODES)}, got {mode!r}')
        law = laws[mode]
        if law is None:
            raise ConfigError(f'mode {mode}: the controller was built without it')
        return law

    def apply(self, params: Mapping[str, Any]) -> None:
        """Swap in changed run-time parameters (already validated) between two steps."""
        new = settings_from(params, self.limits)
        self.couple.set_settings(new.couple)
        if self.cocontraction is not None:
            self.cocontraction.set_settings(new.cocontraction)
        if self.mpc is not None and new.mpc != self.mpc.mpc_settings:
            # A new QP is built at the next step: only when something changed.
            self.mpc.set_settings(new.mpc)
        self.engage.rate_rad_per_s = params['engage_rate_rad_per_s']
        self.params = dict(params)


def build_controller(
    params: Mapping[str, Any],
    *,
    model: ModelConfig | None = None,
    safety: SafetyConfig | None = None,
    modes: Iterable[str] | None = None,
    limits: Mapping[str, float] | None = None,
) -> Controller:
    """The shipped controller for ``params`` (couple_controller parameters).

    Parameters
    ----------
    params : mapping
        couple_controller parameters; missing ones take the specification's default.
        ``model_config``, ``safety_config`` and ``plan_dir`` name the files ('' = the
        shipped ones; plans: ``plans/`` next to the model YAML).
    model : ModelConfig, optional
        An already loaded model (default: ``params['model_config']``).
    safety : SafetyConfig, optional
        An already loaded safety configuration (default: ``params['safety_config']``).
    modes : iterable of str, optional
        The modes to build besides couple (default: every mode, as the node does, so a
        switch at run time finds its law; plan brings mpc, its fallback where no plan
        fits).  Plans that do not fit the model, the control
        rate or the regulator model stop the build (ConfigError) when ``params['mode']``
        is ``plan`` and are left out with the reason (``rejected``) otherwise.
    limits : mapping, optional
        Offline studies only: :data:`~.settings.SAFETY_FIELDS` replacing the safety
        configuration's (e.g. ``airgait plan``'s own slew limit).  The node never sets it.

    Raises
    ------
    ConfigError
        On a bad parameter, model, safety file or (in mode plan) plan.
    """
    params = controller_parameters(params)
    modes = set(MODES if modes is None else modes)
    unknown = modes - set(MODES)
    if unknown:
        raise ConfigError(f'modes: unknown {sorted(unknown)} (known: {", ".join(MODES)})')
    if 'plan' in modes:
        # Where no plan fits (other periods, the amplitude ramp) mode plan runs the
        # predictive law: the couple law does not settle at fast gaits under the slew limit.
        modes.add('mpc')
    if safety is None:
        try:
            safety = load_safety_config(params['safety_config'])
        except ConfigError as exc:
            raise ConfigError(f'safety_config: {exc}') from None
    unknown = set(limits or {}) - set(SAFETY_FIELDS)
    if unknown:
        raise ConfigError(f'limits: unknown {sorted(unknown)} (known: {", ".join(SAFETY_FIELDS)})')
    limits = {**safety_limits(safety), **(limits or {})}
    if model is None:
        model = load_model(resolve_config(params['model_config'], 'airgait_model.yaml'))
    settings = settings_from(params, limits)
    dt = 1.0 / params['rate_hz']
    couple = CoupleControlLaw(model.dynamics, model.geometry, model.fit, settings.couple)
    cocontraction = (
        CoContractionLaw(model.geometry, model.fit, settings.cocontraction)
        if 'cocontraction' in modes
        else None
    )
    plan_dir = params['plan_dir'] or os.path.join(os.path.dirname(model.path or '.'), 'plans')
    planned = None
    rejected: list[tuple[Any, str]] = []
    # Mode plan runs the predictive law where no plan fits (the start ramp, other speeds):
    # the couple law does not settle at fast gaits under the slew limit.
    mpc = PredictiveCoupleLaw(couple, dt, settings.mpc) if modes & {'mpc', 'plan'} else None
    if 'plan' in modes:
        # Started in mode plan, a plan that does not fit stops the start-up with the
        # reason; in another mode it is left out, so a switch to mode plan cannot play it.
        sink = None if params['mode'] == 'plan' else rejected
        planned = PlannedCoupleLaw(
            couple,
            load_plans(plan_dir, sink),
            model_fingerprint(model.raw),
            dt,
            params['plan_max_correction_pa'],
            sink,
            fallback=mpc,
        )
    return Controller(
        params=params,
        limits=dict(limits),
        model=model,
        couple=couple,
        cocontraction=cocontraction,
        planned=planned,
        mpc=mpc,
        plan_dir=plan_dir,
        rejected=rejected,
        engage=EngageBlend(params['engage_rate_rad_per_s']),
    )
