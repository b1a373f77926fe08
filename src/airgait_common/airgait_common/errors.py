"""Errors raised by the model for bad configuration or bad input."""

import math
import numbers

import numpy as np


class ConfigError(ValueError):
    """A configuration value is missing, malformed or physically impossible.

    The message always names the offending key path (e.g. ``leg.thigh.mass_kg``)
    and says what was expected, so a lab engineer can fix the YAML directly.
    """


class InputError(ValueError):
    """A run-time input (angle, force, array) is non-finite, out of range or mis-sized."""


def plain(value):
    """``value`` with numpy scalars and arrays turned into Python ones, for messages.

    ``repr(np.float64(3e5))`` is ``'np.float64(300000.0)'``; a message shows ``300000.0``.
    """
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return type(value)(plain(v) for v in value)
    return value


def check_number(
    value, path, *, minimum=None, maximum=None, positive=False, error=ConfigError, unit=''
):
    """Return ``value`` as a finite float in range, or raise ``error`` naming ``path``.

    The one number check of the model: configuration readers pass ``ConfigError``, run-time
    inputs ``InputError``.  Python and numpy integers and floats are numbers; ``bool``,
    strings and ``None`` are not.

    Parameters
    ----------
    value : object
        The value to check.
    path : str
        Key path or argument name used in the message (``leg.thigh.mass_kg``).
    minimum, maximum : float, optional
        Inclusive bounds.
    positive : bool
        Require a strictly positive value.
    error : type
        Exception class raised.
    unit : str
        Unit shown after "a number" in the type message, e.g. ``'deg'``.

    Returns
    -------
    float

    Raises
    ------
    ConfigError or InputError
        ``error``, if ``value`` is not a number, not finite or out of range.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        what = f'a number ({unit})' if unit else 'a number'
        raise error(f'{path}: expected {what}, got {plain(value)!r}')
    value = float(value)
    if not math.isfinite(value):
        raise error(f'{path}: must be finite, got {value!r}')
    if positive and value <= 0.0:
        raise error(f'{path}: must be > 0, got {value!r}')
    if minimum is not None and value < minimum:
        raise error(f'{path}: must be >= {plain(minimum)}, got {value!r}')
    if maximum is not None and value > maximum:
        raise error(f'{path}: must be <= {plain(maximum)}, got {value!r}')
    return value


def get_number(cfg, key, where, *, minimum=None, maximum=None, positive=False, default=None):
    """Read a finite float ``cfg[key]`` and check its range (see :func:`check_number`).

    Parameters
    ----------
    cfg : Mapping
        The mapping holding the value.
    key : str
        Key inside ``cfg``.
    where : str
        Dotted path of ``cfg`` inside the configuration, used in the error message.
    minimum, maximum : float, optional
        Inclusive bounds.
    positive : bool
        Require a strictly positive value.
    default : float, optional
        Value used when the key is absent; without it the key is required.

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        If the key is missing (and no default), not a number, not finite or out of range.
    """
    path = f'{where}.{key}' if where else key
    if not hasattr(cfg, 'get'):
        raise ConfigError(
            f'{where or "configuration"}: expected a mapping, got {type(cfg).__name__}'
        )
    if key not in cfg:
        if default is None:
            raise ConfigError(f'{path}: missing (required)')
        return float(default)
    return check_number(cfg[key], path, minimum=minimum, maximum=maximum, positive=positive)


def get_mapping(cfg, key, where):
    """Return the sub-mapping ``cfg[key]`` or raise a ConfigError naming its path."""
    path = f'{where}.{key}' if where else key
    if not hasattr(cfg, 'get'):
        raise ConfigError(
            f'{where or "configuration"}: expected a mapping, got {type(cfg).__name__}'
        )
    if key not in cfg:
        raise ConfigError(f'{path}: missing (required section)')
    value = cfg[key]
    if not hasattr(value, 'get'):
        raise ConfigError(f'{path}: expected a mapping, got {type(value).__name__}')
    return value
