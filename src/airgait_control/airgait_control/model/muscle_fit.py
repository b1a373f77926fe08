"""Pneumatic-muscle force surface f(p, k), its sensitivity table and its closed-form inverse.

The static characterization of one pneumatic artificial muscle (PAM) is fitted with a
two-variable polynomial (paper eq. 1)::

    f(x, y) = a1 + a2 x + a3 y + a4 x^2 + a5 x y + a6 y^2 + a7 x^2 y + a8 x y^2 + a9 y^3

with ``x`` the supply pressure (Pa, gauge), ``y`` the contraction (dimensionless fraction,
0.2 = 20 %) and ``f`` the force (N).  The degree in pressure is kept at two or less so that
the control law can invert the fit in closed form (eqs. 17-21)::

    A(y) x^2 + B(y) x + C(y) - f = 0

The least-squares fit and the degree choice (paper Table 1) are
:mod:`airgait_control.model.fit_degree`; characterization files are
:mod:`airgait_control.model.characterization_csv`.

Coefficients are always stored and exchanged in SI units (N, Pa), i.e. ``a4`` is in N/Pa².
Pressures in Pa make the least-squares design matrix very badly conditioned, so
:func:`~airgait_control.model.fit_degree.fit_surface` scales the columns internally and
converts back.

The run-time inverse :meth:`PamFit.pressure` is scalar pure Python (it runs six times per
control step); :meth:`PamFit.pressure_batch` is its numpy twin and returns the same values.
It never returns NaN: infeasible requests are clamped and flagged with

=========================  =====  =======================================================
flag                       value  meaning
=========================  =====  =======================================================
``PRESSURE_EXACT``         0      ``f(p, k) == force`` with ``p`` in the pressure range
``PRESSURE_CLAMPED_LOW``   1      force below ``f(p_min, k)`` (e.g. negative): ``p_min``
``PRESSURE_CLAMPED_HIGH``  2      force above ``f(p_max, k)``: ``p_max``
``PRESSURE_NON_FINITE``    3      force or contraction NaN/inf: safe value ``p_min``
``CONTRACTION_CLIPPED``    4      bit OR-ed onto 0, 1 or 2: ``k`` was outside the fit's
                                  contraction range and was clipped to it
=========================  =====  =======================================================

so ``flag & PRESSURE_STATUS_MASK`` gives the force status and ``flag & CONTRACTION_CLIPPED``
tells whether the contraction was clipped.
"""

import dataclasses
import math
import numbers
import operator

import numpy as np

from airgait_common.errors import ConfigError, InputError, check_number, plain

__all__ = [
    'CONTRACTION_CLIPPED',
    'MAX_DEGREE',
    'PRESSURE_CLAMPED_HIGH',
    'PRESSURE_CLAMPED_LOW',
    'PRESSURE_EXACT',
    'PRESSURE_NON_FINITE',
    'PRESSURE_STATUS_MASK',
    'PamFit',
    'as_samples',
    'check_degree',
    'check_range',
    'n_terms',
    'poly_name',
    'term_exponents',
    'term_names',
]

#: Relative rounding margin at the ends of the pressure range: force(p, k) for a p within
#: an ulp of p_max can exceed the edge's own force by ~1e-13 N, which is no clamping.
EDGE_REL_TOL = 1e-12
PRESSURE_EXACT = 0
PRESSURE_CLAMPED_LOW = 1
PRESSURE_CLAMPED_HIGH = 2
PRESSURE_NON_FINITE = 3
CONTRACTION_CLIPPED = 4
PRESSURE_STATUS_MASK = 3

#: MATLAB's ``poly{ij}`` fit types stop at degree 5 in each variable.
MAX_DEGREE = 5

# Below this, a pressure is almost certainly given in bar or MPa instead of Pa.
_MIN_PLAUSIBLE_P_MAX_PA = 1.0e3
# The quadratic term is dropped when its share of df/dp over the pressure range is below
# this: the linear root is then exact to rounding, and q/A would divide by ~0.
_LINEAR_TOL = 1.0e-12
# Contraction samples per check in check_invertible (critical points are added exactly).
_INVERTIBLE_GRID = 257
_INF = math.inf


# --------------------------------------------------------------------------------------
# Term sets (MATLAB poly-ij convention)
# --------------------------------------------------------------------------------------


def check_degree(value, path, error=InputError):
    """Return ``value`` as an int in ``[0, MAX_DEGREE]`` or raise ``error`` naming ``path``."""
    if isinstance(value, bool):
        raise error(f'{path}: expected an integer degree, got {value!r}')
    try:
        deg = int(operator.index(value))
    except TypeError:
        raise error(f'{path}: expected an integer degree, got {plain(value)!r}') from None
    if not 0 <= deg <= MAX_DEGREE:
        raise error(f'{path}: degree must be in 0..{MAX_DEGREE}, got {deg}')
    return deg


def term_exponents(deg_x, deg_y):
    """Exponents ``(a, b)`` of the terms ``x^a y^b`` of a ``poly{deg_x}{deg_y}`` surface.

    This is MATLAB's poly-ij convention (Curve Fitting Toolbox ``fittype('polyij')``): all
    terms with ``a <= deg_x``, ``b <= deg_y`` and ``a + b <= max(deg_x, deg_y)``, ordered
    by total degree and, within one total degree, by descending power of ``x``.  For
    ``poly23`` this is ``1, x, y, x^2, x y, y^2, x^2 y, x y^2, y^3``, i.e. the paper's
    coefficients ``a1 .. a9`` of eq. (1).

    Parameters
    ----------
    deg_x : int
        Degree in ``x`` (supply pressure), 0..5.
    deg_y : int
        Degree in ``y`` (contraction), 0..5.

    Returns
    -------
    tuple of (int, int)
        ``(a, b)`` pairs in coefficient order.

    Raises
    ------
    InputError
        If a degree is not an integer in 0..5.
    """
    deg_x = check_degree(deg_x, 'deg_x')
    deg_y = check_degree(deg_y, 'deg_y')
    top = max(deg_x, deg_y)
    return tuple(
        (a, total - a)
        for total in range(top + 1)
        for a in range(min(total, deg_x), -1, -1)
        if total - a <= deg_y
    )


def n_terms(deg_x, deg_y):
    """Count the terms of a ``poly{deg_x}{deg_y}`` surface.

    With ``lo = min(deg_x, deg_y)`` and ``hi = max(deg_x, deg_y)`` it is
    ``(lo + 1) (hi + 1) - lo (lo + 1) / 2`` (9 for poly23).
    """
    return len(term_exponents(deg_x, deg_y))


def _term_name(a, b):
    parts = [f'x^{a}' if a > 1 else 'x'] if a else []
    if b:
        parts.append(f'y^{b}' if b > 1 else 'y')
    return '*'.join(parts) or '1'


def term_names(deg_x, deg_y):
    """Human-readable terms, e.g. ``('1', 'x', 'y', 'x^2', 'x*y', ...)`` for poly23."""
    return tuple(_term_name(a, b) for a, b in term_exponents(deg_x, deg_y))


def poly_name(deg_x, deg_y):
    """MATLAB-style name of a degree pair, e.g. ``'poly23'``."""
    return f'poly{deg_x}{deg_y}'


# --------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------


def as_samples(pressure_pa, contraction, force_n=None):
    """Return the samples as equal-length 1-D finite float arrays or raise InputError."""
    named = [('pressure_pa', pressure_pa), ('contraction', contraction)]
    if force_n is not None:
        named.append(('force_n', force_n))
    arrays = []
    for name, values in named:
        arr = _float_array(values, name)
        if arr.ndim != 1:
            raise InputError(f'{name}: expected a 1-D array, got shape {arr.shape}')
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise InputError(f'{name}: non-finite value {float(arr[bad[0]])!r} at index {bad[0]}')
        arrays.append(arr)
    sizes = {name: arr.size for (name, _), arr in zip(named, arrays, strict=True)}
    if len(set(sizes.values())) != 1:
        raise InputError(f'samples must have equal lengths, got {sizes}')
    return arrays


def _float_array(values, name):
    """``values`` as a float array, or InputError: numbers only, never text."""
    try:
        arr = np.asarray(values)
    except (TypeError, ValueError) as exc:
        raise InputError(f'{name}: expected numbers ({exc})') from None
    if arr.dtype.kind not in 'iuf':
        raise InputError(
            f'{name}: expected numbers, got {arr.dtype.kind!r}-kind values '
            f'such as {plain(arr.ravel()[0]) if arr.size else None!r}'
        )
    return arr.astype(float)


def check_range(value, path, error, *, contraction):
    """Validate a ``[min, max]`` pair (finite, min < max, plausible units, gauge >= 0)."""
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise error(f'{path}: expected [min, max], got {plain(value)!r}') from None
    lo = check_number(lo, f'{path}[0]', error=error)
    hi = check_number(hi, f'{path}[1]', error=error)
    if not lo < hi:
        raise error(f'{path}: min must be < max, got [{lo!r}, {hi!r}]')
    if contraction and not (-1.0 <= lo and hi <= 1.0):
        raise error(
            f'{path}: contraction is a fraction (0.2 = 20 %), got [{lo!r}, {hi!r}]; '
            'convert percent to a fraction'
        )
    if not contraction and lo < 0.0:
        raise error(
            f'{path}: min = {lo!r} Pa is below 0; pressures are gauge pressures '
            '(0 = vented to the atmosphere), subtract the atmospheric pressure from '
            'absolute readings'
        )
    if not contraction and hi < _MIN_PLAUSIBLE_P_MAX_PA:
        raise error(
            f'{path}: max = {hi!r} Pa is implausibly low; pressures must be in Pa (1 bar = 1e5 Pa)'
        )
    return lo, hi


def _check_coefficients(values, count, fit_name, path, error):
    if isinstance(values, (str, bytes)) or not hasattr(values, '__len__'):
        raise error(f'{path}: expected a list of {count} numbers, got {plain(values)!r}')
    if len(values) != count:
        raise error(f'{path}: {fit_name} has {count} terms, got {len(values)} coefficients')
    return tuple(check_number(c, f'{path}[{i}]', error=error) for i, c in enumerate(values))


def _finite_pair(a, b, where, name_a, name_b):
    """Whether two scalars are finite numbers; InputError if either is not a number."""
    for name, value in ((name_a, a), (name_b, b)):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise InputError(f'{where}: {name} must be a number, got {plain(value)!r}')
    return math.isfinite(a) and math.isfinite(b)


def _horner(coeffs_desc, t):
    """Evaluate a polynomial (highest power first) at ``t``; works for floats and arrays.

    Always starts from ``0 * t + c_top`` so that scalar and array evaluation perform the
    same IEEE operations in the same order and agree bit for bit.
    """
    acc = 0.0 * t
    for c in coeffs_desc:
        acc = acc * t + c
    return acc


# --------------------------------------------------------------------------------------
# The fitted surface
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class PamFit:
    """A fitted force surface ``f(p, k)`` of one pneumatic muscle, in SI units.

    Parameters
    ----------
    deg_x : int
        Degree in supply pressure ``x = p`` (Pa).  The closed-form inverse needs <= 2.
    deg_y : int
        Degree in contraction ``y = k`` (fraction).
    coefficients : sequence of float
        SI coefficients of the terms :func:`term_exponents` ``(deg_x, deg_y)``, in that
        order (N / (Pa^a)), e.g. the paper's ``a1 .. a9`` for poly23.
    pressure_range_pa : (float, float)
        Valid supply-pressure domain ``(p_min, p_max)`` (Pa); the inverse is clamped to it.
    contraction_range : (float, float)
        Valid contraction domain ``(k_min, k_max)`` (fraction); the inverse clips ``k``.
    rmse_n : float
        Root-mean-square error of the fit against its data (N).
    source : str
        Free text: where the data came from.

    Attributes
    ----------
    exponents : tuple of (int, int)
        ``(a, b)`` of each term ``x^a y^b``, derived from the degrees.

    Notes
    -----
    :meth:`force` evaluates the polynomial as given (no clipping, so extrapolation is the
    caller's choice); :meth:`pressure` works on the valid domain only.
    """

    deg_x: int
    deg_y: int
    exponents: tuple = dataclasses.field(init=False)
    coefficients: tuple
    pressure_range_pa: tuple
    contraction_range: tuple
    rmse_n: float
    source: str = ''

    def __post_init__(self):
        deg_x = check_degree(self.deg_x, 'PamFit.deg_x', ConfigError)
        deg_y = check_degree(self.deg_y, 'PamFit.deg_y', ConfigError)
        exps = term_exponents(deg_x, deg_y)
        coeffs = _check_coefficients(
            self.coefficients,
            len(exps),
            poly_name(deg_x, deg_y),
            'PamFit.coefficients',
            ConfigError,
        )
        p_rng = check_range(
            self.pressure_range_pa, 'PamFit.pressure_range_pa', ConfigError, contraction=False
        )
        k_rng = check_range(
            self.contraction_range, 'PamFit.contraction_range', ConfigError, contraction=True
        )
        rmse = check_number(self.rmse_n, 'PamFit.rmse_n', minimum=0.0)
        if not isinstance(self.source, str):
            raise ConfigError(f'PamFit.source: expected text, got {self.source!r}')
        for name, value in (
            ('deg_x', deg_x),
            ('deg_y', deg_y),
            ('exponents', exps),
            ('coefficients', coeffs),
            ('pressure_range_pa', p_rng),
            ('contraction_range', k_rng),
            ('rmse_n', rmse),
        ):
            object.__setattr__(self, name, value)
        self._precompute()

    def _precompute(self):
        """Cache the per-power-of-x polynomials in y that every evaluation uses."""
        top = max(self.deg_x, self.deg_y)
        # rows[a] holds the coefficients of x^a as a polynomial in y, highest power first,
        # all padded to degree `top` (leading zeros do not change Horner's result).
        rows = [[0.0] * (top + 1) for _ in range(self.deg_x + 1)]
        for (a, b), c in zip(self.exponents, self.coefficients, strict=True):
            rows[a][top - b] = c
        rows = tuple(tuple(r) for r in rows)
        # Polynomial in x whose coefficients are the rows: df/dp has rows a * rows[a].
        drows = tuple(tuple(a * c for c in rows[a]) for a in range(1, self.deg_x + 1))
        object.__setattr__(self, '_rows_desc', rows[::-1])
        object.__setattr__(self, '_drows_desc', drows[::-1])
        p_min, p_max = self.pressure_range_pa
        k_min, k_max = self.contraction_range
        lin = _LINEAR_TOL / max(abs(p_min), abs(p_max))
        quad = fast = None
        if self.deg_x <= 2:
            zero = (0.0,) * (top + 1)
            c_row = rows[0]
            b_row = rows[1] if self.deg_x >= 1 else zero
            a_row = rows[2] if self.deg_x >= 2 else zero
            # A(y), B(y), C(y) of eqs. 17-19 (C without the -f), highest power first.
            quad = (p_min, p_max, k_min, k_max, a_row, b_row, c_row, lin)
            if top <= 3:
                # Unrolled fast path in the poly23 shape: A, B, C of degrees 1, 2, 3 in y.
                # Padding with leading zeros leaves Horner's result bit-identical, and with
                # top <= 3 the degree of A is <= top - 2 <= 1 and that of B <= 2.
                pad = (0.0,) * (3 - top)
                a_c, b_c, c_c = pad + a_row, pad + b_row, pad + c_row
                fast = (
                    p_min,
                    p_max,
                    k_min,
                    k_max,
                    a_c[2],
                    a_c[3],
                    b_c[1],
                    b_c[2],
                    b_c[3],
                    c_c[0],
                    c_c[1],
                    c_c[2],
                    c_c[3],
                    lin,
                )
        object.__setattr__(self, '_quad', quad)
        object.__setattr__(self, '_fast', fast)

    # ---- evaluation -------------------------------------------------------------------

    @property
    def fit_name(self):
        """MATLAB-style name, e.g. ``'poly23'``."""
        return poly_name(self.deg_x, self.deg_y)

    @property
    def terms(self):
        """Human-readable terms in coefficient order, e.g. ``('1', 'x', 'y', ...)``."""
        return term_names(self.deg_x, self.deg_y)

    def force(self, p, k):
        """Force ``f(p, k)`` (N) of eq. (1) at pressure ``p`` (Pa) and contraction ``k``.

        Scalar pure-Python evaluation; no clipping to the valid domain.

        Raises
        ------
        InputError
            If ``p`` or ``k`` is not finite.
        """
        if not _finite_pair(p, k, 'force', 'p', 'k'):
            raise InputError(f'force: p and k must be finite, got p={plain(p)!r}, k={plain(k)!r}')
        fast = self._fast
        if fast is not None:
            a1, a0, b2, b1, b0, c3, c2, c1, c0 = fast[4:13]
            return ((a1 * k + a0) * p + ((b2 * k + b1) * k + b0)) * p + (
                ((c3 * k + c2) * k + c1) * k + c0
            )
        acc = 0.0
        for row in self._rows_desc:
            acc = acc * p + _horner(row, k)
        return acc

    def force_batch(self, p, k):
        """Numpy twin of :meth:`force` over broadcastable arrays ``p`` (Pa), ``k``; N."""
        p, k = np.broadcast_arrays(
            _float_array(p, 'force_batch: p'), _float_array(k, 'force_batch: k')
        )
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(k))):
            raise InputError('force_batch: p and k must be finite')
        acc = np.zeros(p.shape)
        for row in self._rows_desc:
            acc = acc * p + _horner(row, k)
        return acc

    def dforce_dpressure(self, p, k):
        """Slope ``df/dp`` (N/Pa) at pressure ``p`` (Pa) and contraction ``k``.

        Raises
        ------
        InputError
            If ``p`` or ``k`` is not finite.
        """
        if not _finite_pair(p, k, 'dforce_dpressure', 'p', 'k'):
            raise InputError(
                f'dforce_dpressure: p and k must be finite, got p={plain(p)!r}, k={plain(k)!r}'
            )
        acc = 0.0
        for row in self._drows_desc:
            acc = acc * p + _horner(row, k)
        return acc

    def dforce_dpressure_batch(self, p, k):
        """Numpy twin of :meth:`dforce_dpressure`; N/Pa."""
        p, k = np.broadcast_arrays(
            _float_array(p, 'dforce_dpressure_batch: p'),
            _float_array(k, 'dforce_dpressure_batch: k'),
        )
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(k))):
            raise InputError('dforce_dpressure_batch: p and k must be finite')
        acc = np.zeros(p.shape)
        for row in self._drows_desc:
            acc = acc * p + _horner(row, k)
        return acc

    # ---- closed-form inverse (eqs. 17-21) ------------------------------------------------

    def pressure(self, force_n, k):
        """Supply pressure (Pa) that makes the muscle pull ``force_n`` (N) at contraction ``k``.

        Solves ``A(k) p^2 + B(k) p + C(k) - f = 0`` (eqs. 17-20) with the numerically stable
        form ``q = -(B + sign(B) sqrt(D)) / 2``, roots ``q / A`` and ``C / q``, and returns
        the physical root ``(-B + sqrt(D)) / (2 A)``, the one where ``df/dp = +sqrt(D) > 0``
        (for ``B >= 0`` that is ``C / q``, else ``q / A``).  When ``|A|`` is negligible
        against ``B`` over the pressure range the linear root ``-C / B`` is used.

        ``k`` outside :attr:`contraction_range` is clipped to it (flag bit
        ``CONTRACTION_CLIPPED``); a force outside ``[f(p_min, k), f(p_max, k)]`` is clamped
        to the nearest end of the pressure range.  The result is always finite and inside
        :attr:`pressure_range_pa`, and it is unique when :meth:`check_invertible` passes.

        Parameters
        ----------
        force_n : float
            Wanted muscle force (N).
        k : float
            Contraction (fraction, 0.2 = 20 %).

        Returns
        -------
        p_pa : float
            Supply pressure (Pa).
        flag : int
            ``PRESSURE_EXACT`` (0), ``PRESSURE_CLAMPED_LOW`` (1), ``PRESSURE_CLAMPED_HIGH``
            (2) or ``PRESSURE_NON_FINITE`` (3, returns ``p_min``), plus
            ``CONTRACTION_CLIPPED`` (4) when ``k`` was clipped.

        Raises
        ------
        ConfigError
            If ``deg_x > 2`` (no closed-form inverse).
        InputError
            If ``force_n`` or ``k`` is not a number (text, None); NaN and inf are numbers
            and give the safe value.
        """
        fast = self._fast
        if fast is None:
            return self._pressure_generic(force_n, k)
        p_min, p_max, k_min, k_max, a1, a0, b2, b1, b0, c3, c2, c1, c0, lin = fast
        # Chained comparisons are False for NaN, so this rejects NaN and +-inf in one go;
        # they raise TypeError for text or None (a try costs nothing when nothing raises).
        try:
            finite = -_INF < force_n < _INF and -_INF < k < _INF
        except (TypeError, ValueError):
            finite = _finite_pair(force_n, k, 'pressure', 'force_n', 'k')
        if not finite:
            return p_min, PRESSURE_NON_FINITE
        clip = 0
        if k < k_min:
            k, clip = k_min, CONTRACTION_CLIPPED
        elif k > k_max:
            k, clip = k_max, CONTRACTION_CLIPPED
        a = a1 * k + a0
        b = (b2 * k + b1) * k + b0
        c = ((c3 * k + c2) * k + c1) * k + c0
        # The same expression as force(), so force(p_min, k) maps back to p_min exactly;
        # a force within rounding of an edge (EDGE_REL_TOL) is in range, not clamped.
        f_lo = (a * p_min + b) * p_min + c
        if force_n < f_lo - EDGE_REL_TOL * (abs(f_lo) + 1.0):
            return p_min, PRESSURE_CLAMPED_LOW | clip
        f_hi = (a * p_max + b) * p_max + c
        if force_n > f_hi + EDGE_REL_TOL * (abs(f_hi) + 1.0):
            return p_max, PRESSURE_CLAMPED_HIGH | clip
        # Kept identical to _root() (inlined here: a call costs ~10 % of the budget).
        c -= force_n
        if abs(a) <= lin * abs(b):
            x = -c / b if b != 0.0 else p_min
        else:
            d = b * b - 4.0 * a * c
            # f(p_min) <= f <= f(p_max) guarantees a real root, so d < 0 is rounding only.
            s = math.sqrt(d) if d > 0.0 else 0.0
            if b >= 0.0:
                q = -0.5 * (b + s)
                x = c / q if q != 0.0 else 0.0
            else:
                x = 0.5 * (s - b) / a
        if x < p_min:
            x = p_min
        elif x > p_max:
            x = p_max
        return x, clip

    def _pressure_generic(self, force_n, k):
        """:meth:`pressure` for fits with a degree > 3 in y (Horner loops instead)."""
        quad = self._quad
        if quad is None:
            raise ConfigError(
                f'pressure: {self.fit_name} has degree {self.deg_x} in '
                'pressure; the closed-form inverse needs deg_x <= 2'
            )
        p_min, p_max, k_min, k_max, a_row, b_row, c_row, lin = quad
        if not _finite_pair(force_n, k, 'pressure', 'force_n', 'k'):
            return p_min, PRESSURE_NON_FINITE
        clip = 0
        if k < k_min:
            k, clip = k_min, CONTRACTION_CLIPPED
        elif k > k_max:
            k, clip = k_max, CONTRACTION_CLIPPED
        a = _horner(a_row, k)
        b = _horner(b_row, k)
        c = _horner(c_row, k)
        f_lo = (a * p_min + b) * p_min + c
        if force_n < f_lo - EDGE_REL_TOL * (abs(f_lo) + 1.0):
            return p_min, PRESSURE_CLAMPED_LOW | clip
        f_hi = (a * p_max + b) * p_max + c
        if force_n > f_hi + EDGE_REL_TOL * (abs(f_hi) + 1.0):
            return p_max, PRESSURE_CLAMPED_HIGH | clip
        return _root(a, b, c - force_n, p_min, p_max, lin), clip

    def pressure_batch(self, force_n, k):
        """Numpy twin of :meth:`pressure` over broadcastable arrays.

        Parameters
        ----------
        force_n : array_like
            Wanted forces (N); any values, NaN and inf included.
        k : array_like
            Contractions (fraction).

        Returns
        -------
        p_pa : ndarray of float
            Supply pressures (Pa), equal to :meth:`pressure` element by element.
        flag : ndarray of int
            Flags as in :meth:`pressure`.
        """
        quad = self._quad
        if quad is None:
            raise ConfigError(
                f'pressure_batch: {self.fit_name} has degree {self.deg_x} in '
                'pressure; the closed-form inverse needs deg_x <= 2'
            )
        p_min, p_max, k_min, k_max, a_row, b_row, c_row, lin = quad
        f, k = np.broadcast_arrays(
            _float_array(force_n, 'pressure_batch: force_n'), _float_array(k, 'pressure_batch: k')
        )
        bad = ~(np.isfinite(f) & np.isfinite(k))
        any_bad = bool(bad.any())
        if any_bad:
            f = np.where(bad, 0.0, f)
            k = np.where(bad, k_min, k)
        clipped = (k < k_min) | (k > k_max)
        k = np.clip(k, k_min, k_max)
        a = _horner(a_row, k)
        b = _horner(b_row, k)
        c = _horner(c_row, k)
        f_lo = (a * p_min + b) * p_min + c
        f_hi = (a * p_max + b) * p_max + c
        low = f < f_lo - EDGE_REL_TOL * (np.abs(f_lo) + 1.0)
        high = f > f_hi + EDGE_REL_TOL * (np.abs(f_hi) + 1.0)
        high &= ~low
        c = c - f
        with np.errstate(all='ignore'):
            # Every branch is computed everywhere and the right one selected, as in _root
            # (in place where a temporary is not needed again: same operations, fewer
            # passes over memory).
            x_lin = np.divide(-c, b, where=b != 0.0, out=np.full_like(b, p_min))
            d = b * b
            d -= 4.0 * a * c
            np.copyto(d, 0.0, where=~(d > 0.0))
            s = np.sqrt(d, out=d)
            q = b + s
            q *= -0.5
            x_pos = np.divide(c, q, where=q != 0.0, out=np.zeros_like(q))
            x_neg = s
            x_neg -= b
            x_neg *= 0.5
            x_neg /= a
        x = np.where(b >= 0.0, x_pos, x_neg)
        np.copyto(x, x_lin, where=np.abs(a) <= lin * np.abs(b))
        np.clip(x, p_min, p_max, out=x)
        x[high] = p_max
        flag = high.astype(int)
        flag *= PRESSURE_CLAMPED_HIGH
        flag[low] = PRESSURE_CLAMPED_LOW
        flag[clipped] |= CONTRACTION_CLIPPED
        x[low] = p_min
        if any_bad:
            x[bad] = p_min
            flag[bad] = PRESSURE_NON_FINITE
        return x, flag

    # ---- validity ---------------------------------------------------------------------

    def check_invertible(self, where='pam_fit'):
        """Check that the fit can be inverted in closed form on its valid domain.

        Requires ``deg_x`` in 1..2 and ``df/dp > 0`` everywhere on
        ``pressure_range_pa x contraction_range``.  For ``deg_x <= 2`` ``df/dp`` is linear in
        ``p``, so it is checked exactly at ``p_min`` and ``p_max`` over a grid of contractions
        plus the interior critical points in ``k``.

        Parameters
        ----------
        where : str
            Key path used in the error message.

        Raises
        ------
        ConfigError
            If the degree in pressure is 0 or > 2, or the fit is not monotone in pressure
            (then two pressures give the same force and the inversion is ambiguous).
        """
        if self.deg_x > 2:
            raise ConfigError(
                f'{where}.degree_pressure: {self.fit_name} has degree '
                f'{self.deg_x} in pressure; the closed-form inverse (eqs. 17-20) '
                'needs <= 2'
            )
        if self.deg_x == 0:
            raise ConfigError(
                f'{where}.degree_pressure: {self.fit_name} does not depend on '
                'pressure; it cannot be inverted'
            )
        k_min, k_max = self.contraction_range
        for p in self.pressure_range_pa:
            # df/dp at fixed p as a polynomial in k (highest power first).
            slope = np.array([_horner(col, p) for col in zip(*self._drows_desc, strict=True)])
            ks = [np.linspace(k_min, k_max, _INVERTIBLE_GRID)]
            if slope.size > 2:
                crit = np.roots(np.polyder(slope))
                crit = crit[np.abs(crit.imag) <= 1e-12 * (1.0 + np.abs(crit.real))].real
                ks.append(crit[(crit > k_min) & (crit < k_max)])
            ks = np.concatenate(ks)
            values = self.dforce_dpressure_batch(np.full(ks.shape, p), ks)
            i = int(np.argmin(values))
            if not values[i] > 0.0:
                raise ConfigError(
                    f'{where}.coefficients: the {self.fit_name} fit is not monotone in '
                    f'pressure: df/dp = {values[i]:.4g} N/Pa <= 0 at p = {p:.6g} Pa, '
                    f'k = {ks[i]:.4g}, so the inversion p(f, k) is ambiguous; narrow '
                    'pressure_range_pa/contraction_range or refit'
                )

    # ---- YAML -------------------------------------------------------------------------

    def to_dict(self):
        """Plain mapping for YAML (SI coefficients, terms as strings for humans)."""
        return {
            'degree_pressure': self.deg_x,
            'degree_contraction': self.deg_y,
            'terms': list(self.terms),
            'coefficients': list(self.coefficients),
            'pressure_range_pa': list(self.pressure_range_pa),
            'contraction_range': list(self.contraction_range),
            'rmse_n': self.rmse_n,
            'source': self.source,
        }

    @classmethod
    def from_dict(cls, d, where='pam_fit', *, require_invertible=True):
        """Build a fit from a mapping as written by :meth:`to_dict`.

        Parameters
        ----------
        d : Mapping
            Keys ``degree_pressure``, ``degree_contraction``, ``coefficients`` (SI),
            ``pressure_range_pa``, ``contraction_range``, ``rmse_n``; optional ``terms``
            (must then match the degrees) and ``source``.
        where : str
            Key path of ``d`` in the configuration, used in error messages.
        require_invertible : bool
            Also run :meth:`check_invertible` (what the controller needs).

        Raises
        ------
        ConfigError
            Naming the offending key.
        """
        if not hasattr(d, 'get'):
            raise ConfigError(f'{where}: expected a mapping, got {type(d).__name__}')
        for key in (
            'degree_pressure',
            'degree_contraction',
            'coefficients',
            'pressure_range_pa',
            'contraction_range',
            'rmse_n',
        ):
            if key not in d:
                raise ConfigError(f'{where}.{key}: missing (required)')
        known = {
            'degree_pressure',
            'degree_contraction',
            'terms',
            'coefficients',
            'pressure_range_pa',
            'contraction_range',
            'rmse_n',
            'source',
        }
        unknown = sorted(str(key) for key in d if key not in known)
        if unknown:
            raise ConfigError(
                f'{where}: unknown key(s) {", ".join(unknown)}; expected '
                f'{", ".join(sorted(known))}'
            )
        deg_x = check_degree(d['degree_pressure'], f'{where}.degree_pressure', ConfigError)
        deg_y = check_degree(d['degree_contraction'], f'{where}.degree_contraction', ConfigError)
        name = poly_name(deg_x, deg_y)
        coeffs = _check_coefficients(
            d['coefficients'], n_terms(deg_x, deg_y), name, f'{where}.coefficients', ConfigError
        )
        if 'terms' in d:
            expected = list(term_names(deg_x, deg_y))
            terms = d['terms']
            if not isinstance(terms, (list, tuple)) or [str(t) for t in terms] != expected:
                raise ConfigError(
                    f'{where}.terms: {name} terms are {expected}, got {terms!r}'
                    ' (coefficients copied from a fit of other degrees?)'
                )
        p_rng = check_range(
            d['pressure_range_pa'], f'{where}.pressure_range_pa', ConfigError, contraction=False
        )
        k_rng = check_range(
            d['contraction_range'], f'{where}.contraction_range', ConfigError, contraction=True
        )
        rmse = check_number(d['rmse_n'], f'{where}.rmse_n', minimum=0.0, unit='N')
        source = d.get('source', '')
        if source is None:
            source = ''
        if not isinstance(source, str):
            raise ConfigError(f'{where}.source: expected text, got {source!r}')
        fit = cls(
            deg_x=deg_x,
            deg_y=deg_y,
            coefficients=coeffs,
            pressure_range_pa=p_rng,
            contraction_range=k_rng,
            rmse_n=float(rmse),
            source=source,
        )
        if require_invertible:
            fit.check_invertible(where)
        return fit


def _root(a, b, c, p_min, p_max, lin):
    """Physical root of ``a p^2 + b p + c = 0`` clipped to ``[p_min, p_max]``.

    See :meth:`PamFit.pressure`, which inlines this code for speed.
    """
    if abs(a) <= lin * abs(b):
        x = -c / b if b != 0.0 else p_min
    else:
        d = b * b - 4.0 * a * c
        s = math.sqrt(d) if d > 0.0 else 0.0
        if b >= 0.0:
            q = -0.5 * (b + s)
            x = c / q if q != 0.0 else 0.0
        else:
            x = 0.5 * (s - b) / a
    if x < p_min:
        x = p_min
    elif x > p_max:
        x = p_max
    return x
