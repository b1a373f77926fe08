"""Node parameter specifications: one YAML per node, read without ROS.

A node's parameters (name, type, default, description, unit, bounds, choices, read-only)
are written once, in ``<package>/params/<node>.yaml``, in the style of
generate_parameter_library::

    couple_controller:
      base_force_n:
        type: double
        default_value: 100.0
        description: Base (antagonist) force R, the joint stiffness
        unit: N
        bounds: [0.0, 1500.0]
      mode:
        type: string
        default_value: couple
        description: Control law
        choices: [couple, cocontraction, plan, mpc]

From that one table come the node's declarations
(:meth:`airgait_common.node_helpers.ParameterSet.declare_spec`), the defaults and bounds
of the model's settings dataclasses (:meth:`NodeSpec.default`, :meth:`NodeSpec.problem`),
the check of the shipped ``config/<node>.yaml`` files (:meth:`NodeSpec.check_overrides`)
and the README's parameter tables (``tools/param_tables.py``).
"""

import dataclasses
import importlib.util
import math
import os
from collections.abc import Mapping
from typing import Any

from airgait_common.config_files import read_yaml
from airgait_common.errors import ConfigError

#: Spec types and the Python values each accepts.  An integer is a valid double (what
#: people type: ``-p base_force_n:=150``), a bool is not a number.
TYPES = ('double', 'int', 'bool', 'string')
_KEYS = {'type', 'default_value', 'description', 'unit', 'bounds', 'choices', 'read_only'}


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One parameter of a node.

    Attributes
    ----------
    name : str
        Parameter name (carries its unit where a value could be misread).
    type : str
        One of :data:`TYPES`.
    default : float, int, bool or str
        The value the node starts with when no parameter file sets it.
    description : str
        What it does, one line.
    unit : str
        SI unit ('1' for a ratio, '' for a non-number).
    bounds : tuple of float or None
        Inclusive ``(low, high)`` for numbers.
    choices : tuple of str or None
        Allowed values of a string.
    read_only : bool
        True: set at start-up only.
    """

    name: str
    type: str
    default: Any
    description: str
    unit: str = ''
    bounds: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False

    def problem(self, value: Any) -> str | None:
        """Why ``value`` is not valid for this parameter, or None if it is."""
        if self.type in ('double', 'int'):
            allowed = (int, float) if self.type == 'double' else (int,)
            if isinstance(value, bool) or not isinstance(value, allowed):
                what = 'a number' if self.type == 'double' else 'an integer'
                return f'{self.name}: expected {what}, got {value!r}'
            if not math.isfinite(value):
                return f'{self.name}: expected a finite number, got {value!r}'
            if self.bounds is not None:
                low, high = self.bounds
                if not low <= value <= high:
                    unit = f' {self.unit}' if self.unit not in ('', '1') else ''
                    return f'{self.name}: must be within [{low:g}, {high:g}]{unit}, got {value!r}'
            return None
        if self.type == 'bool':
            if not isinstance(value, bool):
                return f'{self.name}: expected true/false, got {value!r}'
            return None
        if not isinstance(value, str):
            return f'{self.name}: expected a string, got {value!r}'
        if self.choices is not None and value not in self.choices:
            return f'{self.name}: expected one of {", ".join(self.choices)}, got {value!r}'
        return None


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """Every parameter of one node, in declaration order."""

    node: str
    params: tuple[ParamSpec, ...]
    path: str = ''

    def __post_init__(self) -> None:
        object.__setattr__(self, '_by_name', {p.name: p for p in self.params})

    def __contains__(self, name: object) -> bool:
        return name in self._by_name  # type: ignore[attr-defined]

    def __getitem__(self, name: str) -> ParamSpec:
        try:
            return self._by_name[name]  # type: ignore[attr-defined]
        except KeyError:
            raise KeyError(f'{self.node} has no parameter {name!r}') from None

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in declaration order."""
        return tuple(p.name for p in self.params)

    def default(self, name: str) -> Any:
        """The default value of ``name``."""
        return self[name].default

    def defaults(self) -> dict[str, Any]:
        """Every parameter's default, by name."""
        return {p.name: p.default for p in self.params}

    def problem(self, name: str, value: Any) -> str | None:
        """Why ``value`` is not valid for ``name`` (or None)."""
        return self[name].problem(value)

    def check(self, name: str, value: Any) -> None:
        """Raise ConfigError naming ``name`` if ``value`` is not valid for it."""
        why = self.problem(name, value)
        if why:
            raise ConfigError(why)

    def check_overrides(self, values: Mapping[str, Any]) -> list[str]:
        """Problems of a parameter file's ``ros__parameters`` for this node.

        Unknown keys, invalid values, and values equal to the default (a default is
        written once, here; a parameter file only sets what it changes).
        """
        problems = []
        for name, value in values.items():
            if name not in self:
                problems.append(f'{name}: not a parameter of {self.node}')
                continue
            why = self.problem(name, value)
            if why:
                problems.append(why)
            elif _same(value, self.default(name)):
                problems.append(
                    f'{name}: {value!r} is the default already; set in a '
                    'parameter file only what differs from the spec'
                )
        return problems

    def merged(self, overrides: Mapping[str, Any]) -> dict[str, Any]:
        """The defaults with ``overrides`` applied and checked (ConfigError on a bad one)."""
        values = self.defaults()
        for name, value in overrides.items():
            if name not in self:
                raise ConfigError(f'{name}: not a parameter of {self.node}')
            self.check(name, value)
            values[name] = float(value) if self[name].type == 'double' else value
        return values

    def markdown_table(self) -> str:
        """The parameter table of the README for this node."""
        rows = [
            '| parameter | type | default | unit | range | run-time | description |',
            '| --- | --- | --- | --- | --- | --- | --- |',
        ]
        for p in self.params:
            if p.bounds is not None:
                span = f'{_fmt(p.bounds[0])} … {_fmt(p.bounds[1])}'
            elif p.choices is not None:
                span = ', '.join(f'`{c}`' for c in p.choices)
            else:
                span = ''
            default = f'`{_fmt(p.default)}`' if p.default != '' else "`''`"
            rows.append(
                f'| `{p.name}` | {p.type} | {default} | {p.unit} | {span} | '
                f'{"" if p.read_only else "yes"} | {p.description} |'
            )
        return '\n'.join(rows)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    return a == b


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:g}'
    return str(value)


def _param(node: str, name: str, raw: Any, where: str) -> ParamSpec:
    at = f'{where}: {node}.{name}'
    if not isinstance(raw, dict):
        raise ConfigError(f'{at}: expected a mapping')
    unknown = set(raw) - _KEYS
    if unknown:
        raise ConfigError(f'{at}: unknown keys {sorted(unknown)}')
    kind = raw.get('type')
    if kind not in TYPES:
        raise ConfigError(f'{at}.type: expected one of {", ".join(TYPES)}, got {kind!r}')
    if 'description' not in raw or 'default_value' not in raw:
        raise ConfigError(f'{at}: needs description and default_value')
    bounds = raw.get('bounds')
    if bounds is None and kind in ('double', 'int'):
        # A ROS descriptor carries the range: a number without one is a spec mistake.
        raise ConfigError(f'{at}.bounds: a number needs [low, high]')
    if bounds is not None:
        if (
            kind not in ('double', 'int')
            or not isinstance(bounds, list)
            or len(bounds) != 2
            or not all(_is_number(b) for b in bounds)
            or not bounds[0] <= bounds[1]
        ):
            raise ConfigError(f'{at}.bounds: expected [low, high] on a number')
        convert = float if kind == 'double' else int
        bounds = (convert(bounds[0]), convert(bounds[1]))
    choices = raw.get('choices')
    if choices is not None:
        if kind != 'string' or not choices:
            raise ConfigError(f'{at}.choices: expected a list of strings on a string')
        choices = tuple(str(c) for c in choices)
    default = raw['default_value']
    if kind == 'double' and isinstance(default, int) and not isinstance(default, bool):
        default = float(default)
    spec = ParamSpec(
        name=name,
        type=kind,
        default=default,
        description=str(raw['description']).strip(),
        unit=str(raw.get('unit', '')),
        bounds=bounds,
        choices=choices,
        read_only=bool(raw.get('read_only', False)),
    )
    why = spec.problem(default)
    if why:
        raise ConfigError(f'{at}.default_value: {why}')
    return spec


def load_spec(path: str) -> NodeSpec:
    """Read and check one node's parameter specification.

    Raises
    ------
    ConfigError
        Naming the file and the parameter of a malformed entry.
    """
    doc = read_yaml(path)
    if len(doc) != 1:
        raise ConfigError(f'{path}: expected one node name at the top level')
    node, table = next(iter(doc.items()))
    if not isinstance(table, dict) or not table:
        raise ConfigError(f'{path}: {node}: expected a mapping of parameters')
    return NodeSpec(
        node=str(node),
        params=tuple(_param(node, n, raw, path) for n, raw in table.items()),
        path=path,
    )


def spec_path(package: str, node: str) -> str:
    """Where ``<package>/params/<node>.yaml`` is (source tree or install), without importing.

    The package is located by name, so a lower package can read a higher one's spec
    without depending on it.
    """
    found = importlib.util.find_spec(package)
    if found is None or not found.submodule_search_locations:
        raise ConfigError(f'parameter spec of {node}: package {package} not found')
    folder = list(found.submodule_search_locations)[0]
    return os.path.join(folder, 'params', f'{node}.yaml')


_CACHE: dict[tuple[str, str], NodeSpec] = {}


def node_spec(package: str, node: str) -> NodeSpec:
    """The (cached) specification of ``node`` in ``package``."""
    key = (package, node)
    if key not in _CACHE:
        _CACHE[key] = load_spec(spec_path(package, node))
    return _CACHE[key]


#: The nodes with a parameter specification: node name -> package.
NODES = {
    'couple_controller': 'airgait_control',
    'gait_reference': 'airgait_control',
    'sim_plant': 'airgait_sim',
    'hw_bridge': 'airgait_hw',
    'console': 'airgait_bringup',
}


def spec_of(node: str) -> NodeSpec:
    """The specification of one of :data:`NODES` by node name."""
    if node not in NODES:
        raise ConfigError(f'no parameter spec for node {node!r} (known: {", ".join(NODES)})')
    return node_spec(NODES[node], node)


def parameter_file_overrides(path: str, node: str) -> dict[str, Any]:
    """The ``ros__parameters`` a parameter file sets for ``node`` (``/**/node`` or ``node``).

    Raises
    ------
    ConfigError
        If the file has no entry for ``node``.
    """
    doc = read_yaml(path)
    for key, value in doc.items():
        if str(key).rsplit('/', 1)[-1] == node and isinstance(value, dict):
            params = value.get('ros__parameters') or {}
            if not isinstance(params, dict):
                raise ConfigError(f'{path}: {key}.ros__parameters: expected a mapping')
            return dict(params)
    raise ConfigError(f'{path}: no ros__parameters for {node}')


def node_parameters(config_dir: str, node: str) -> dict[str, Any]:
    """Every parameter of ``node`` as it starts with ``config_dir/<node>.yaml``.

    The specification's defaults with the file's overrides applied, checked: what
    ``<node> --ros-args --params-file config_dir/<node>.yaml`` declares.
    """
    return spec_of(node).merged(
        parameter_file_overrides(os.path.join(config_dir, f'{node}.yaml'), node)
    )
