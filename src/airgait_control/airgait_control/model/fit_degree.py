"""Least-squares fit of the PAM force surface, its sensitivity table and the degree choice.

The paper fits eq. (1) with MATLAB's ``poly{ij}`` surfaces and chooses the degrees from
the RMSE of each degree pair (Table 1): :func:`fit_surface`, :func:`sensitivity_table`
and :func:`choose_degree`.  The fitted surface itself and its run-time inverse are
:class:`airgait_control.model.muscle_fit.PamFit`.
"""

import dataclasses

import numpy as np

from airgait_common.errors import InputError

from .muscle_fit import PamFit, as_samples, check_range, poly_name, term_exponents

__all__ = [
    'PAPER_TABLE1_PAIRS',
    'SensitivityRow',
    'choose_degree',
    'fit_surface',
    'format_sensitivity_table',
    'sensitivity_table',
]

#: Degree pairs ``(deg_x, deg_y)`` of the paper's Table 1, in the table's order.
PAPER_TABLE1_PAIRS = ((1, 1), (2, 1), (2, 2), (2, 3), (2, 4), (1, 2), (1, 3), (1, 4))


def fit_surface(
    pressure_pa,
    contraction,
    force_n,
    deg_x,
    deg_y,
    *,
    pressure_range_pa=None,
    contraction_range=None,
    source='',
):
    """Least-squares fit of a ``poly{deg_x}{deg_y}`` force surface (paper eq. 1).

    The design-matrix columns use ``x / max|x|`` and ``y / max|y|`` (raw pascals would give a
    condition number of ~1e20 for poly23); the coefficients are converted back to SI.

    Parameters
    ----------
    pressure_pa : array_like, shape (n,)
        Supply pressures (Pa).
    contraction : array_like, shape (n,)
        Contractions (fraction, 0.2 = 20 %).
    force_n : array_like, shape (n,)
        Measured forces (N).
    deg_x, deg_y : int
        Degrees in pressure and contraction (0..5, MATLAB poly-ij convention).
    pressure_range_pa, contraction_range : (float, float), optional
        Valid domain of the fit; defaults to the data's bounding box.
    source : str
        Free text stored in :attr:`PamFit.source`.

    Returns
    -------
    PamFit
        With :attr:`PamFit.rmse_n` the RMSE of the SI polynomial on the data (N).

    Raises
    ------
    InputError
        If the arrays are not equal-length 1-D finite, there are fewer than
        ``n_terms + 1`` points, the data do not determine all the coefficients, contraction
        is not a fraction or a range is invalid.
    """
    x, y, f = as_samples(pressure_pa, contraction, force_n)
    exps = term_exponents(deg_x, deg_y)
    name = poly_name(deg_x, deg_y)
    need = len(exps) + 1
    if x.size < need:
        raise InputError(f'need at least {need} points for {name}, got {x.size}')
    if np.max(np.abs(y)) > 1.0:
        raise InputError(
            f'contraction must be a fraction (0.2 = 20 %), got max '
            f'{float(np.max(np.abs(y)))!r}; convert percent to a fraction'
        )
    if np.min(x) < 0.0:
        i = int(np.argmin(x))
        raise InputError(
            f'pressure_pa: {float(x[i])!r} Pa at index {i} is below 0; pressures '
            'are gauge pressures (0 = vented), subtract the atmospheric pressure '
            'from absolute readings'
        )
    # A degenerate default domain means the data cannot support a surface at all.
    if pressure_range_pa is None:
        pressure_range_pa = (float(x.min()), float(x.max()))
        if not x.min() < x.max():
            raise InputError(
                f'all pressure samples are equal ({float(x[0])!r} Pa); cannot fit {name}'
            )
    if contraction_range is None:
        contraction_range = (float(y.min()), float(y.max()))
        if not y.min() < y.max():
            raise InputError(
                f'all contraction samples are equal ({float(y[0])!r}); cannot fit {name}'
            )
    p_rng = check_range(pressure_range_pa, 'pressure_range_pa', InputError, contraction=False)
    k_rng = check_range(contraction_range, 'contraction_range', InputError, contraction=True)
    sx = float(np.max(np.abs(x))) or 1.0
    sy = float(np.max(np.abs(y))) or 1.0
    xs, ys = x / sx, y / sy
    design = np.column_stack([xs**a * ys**b for a, b in exps])
    sol, _, rank, _ = np.linalg.lstsq(design, f, rcond=None)
    if rank < len(exps):
        raise InputError(
            f'the data do not determine the {len(exps)} coefficients of {name} '
            f'(rank {rank}); need at least {deg_x + 1} distinct pressures and '
            f'{deg_y + 1} distinct contractions'
        )
    coeffs = tuple(float(c / (sx**a * sy**b)) for c, (a, b) in zip(sol, exps, strict=True))
    fit = PamFit(
        deg_x=deg_x,
        deg_y=deg_y,
        coefficients=coeffs,
        pressure_range_pa=p_rng,
        contraction_range=k_rng,
        rmse_n=0.0,
        source=source,
    )
    # RMSE of the SI polynomial actually stored, not of the scaled least-squares solution.
    rmse = float(np.sqrt(np.mean((fit.force_batch(x, y) - f) ** 2)))
    return dataclasses.replace(fit, rmse_n=rmse)


@dataclasses.dataclass(frozen=True)
class SensitivityRow:
    """One line of the sensitivity analysis (paper Table 1)."""

    deg_x: int
    deg_y: int
    n_terms: int
    rmse_n: float


def sensitivity_table(pressure_pa, contraction, force_n, degree_pairs=None):
    """RMSE of the fit for several degree pairs (paper Table 1).

    Parameters
    ----------
    pressure_pa, contraction, force_n : array_like, shape (n,)
        Characterization data (Pa, fraction, N).
    degree_pairs : iterable of (int, int), optional
        ``(deg_x, deg_y)`` pairs; defaults to :data:`PAPER_TABLE1_PAIRS`.

    Returns
    -------
    list of SensitivityRow
        In the order of ``degree_pairs``; RMSE in N.
    """
    pairs = PAPER_TABLE1_PAIRS if degree_pairs is None else tuple(degree_pairs)
    rows = []
    for deg_x, deg_y in pairs:
        fit = fit_surface(pressure_pa, contraction, force_n, deg_x, deg_y)
        rows.append(SensitivityRow(fit.deg_x, fit.deg_y, len(fit.exponents), fit.rmse_n))
    return rows


def format_sensitivity_table(rows):
    """Aligned text table like the paper's Table 1 (RMSE in N)."""
    header = ('Degree of x', 'Degree of y', 'Terms', 'RMSE (N)')
    body = [(str(r.deg_x), str(r.deg_y), str(r.n_terms), f'{r.rmse_n:.4g}') for r in rows]
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(len(header))]
    lines = [
        '  '.join(h.rjust(w) for h, w in zip(header, widths, strict=True)),
        '  '.join('-' * w for w in widths),
    ]
    lines += ['  '.join(c.rjust(w) for c, w in zip(line, widths, strict=True)) for line in body]
    return '\n'.join(lines)


def choose_degree(rows, max_deg_x=2, rel_gain=0.3, floor_tol=0.05):
    """Pick the degrees the way the paper does from a sensitivity table.

    Rule:

    1. Only rows with ``1 <= deg_x <= max_deg_x`` are candidates (``deg_x <= 2`` inverts in
       closed form).
    2. Degree in pressure: walk the ``deg_x`` values upwards, comparing consecutive ones at
       the smallest ``deg_y`` both have; keep the ``deg_x`` reached by the last step that
       lowers the RMSE by at least ``rel_gain`` times the RMSE where the walk starts (the
       smallest ``deg_x`` if there is none).
    3. Degree in contraction, in that ``deg_x`` column, with ``floor`` its smallest RMSE:

       a. *The noise floor is reached* when some ``deg_y`` below the column's last has an
          RMSE within ``floor_tol`` of ``floor`` (higher degrees then level off: what is
          left is the measurement noise).  Keep the smallest such ``deg_y``.
       b. Otherwise (the RMSE still falls at the column's end, so no floor shows in the
          table) use diminishing returns: a step is significant when it lowers the RMSE by
          at least ``rel_gain`` times the column's first RMSE; keep the ``deg_y`` reached
          by the last significant step.  Looking past a small step avoids stopping early
          when, e.g., an even degree gains little but the next odd one gains a lot.

    Why (a) comes first: a bar set by the column's first RMSE measures the gains against
    the coarsest fit's model error, which has nothing to do with the noise.  On 200,000
    rows of the virtual bench (5 N noise) poly21 leaves 16.8 N, so the bar is 5.0 N, and
    the step poly22 -> poly23 (9.5 -> 5.0 N, down to the noise) falls just under it:
    diminishing returns alone keeps poly22 with almost twice the noise.  The plateau test
    compares RMSEs with each other as ratios, so it means the same at 100 rows and at
    200,000; a statistical test (an F-test on the residuals) would not: with many rows
    it calls every tiny bias significant and always picks the largest model.

    With the paper's Table 1 no plateau shows (poly24 still gains 11.6 -> 7.4 N) and
    (b) gives poly23: 88.2 -> 36.7 N (0.58 of 88.2) picks deg_x = 2; then 36.7 -> 23.2
    -> 11.6 N gain 0.37 and 0.32 of 36.7 N, but 11.6 -> 7.4 N only 0.11, so deg_y = 3.

    Parameters
    ----------
    rows : iterable of SensitivityRow
        The sensitivity table, e.g. from :func:`sensitivity_table`.
    max_deg_x : int
        Largest admissible degree in pressure.
    rel_gain : float
        Minimum RMSE reduction, as a fraction of the starting RMSE, that justifies a
        higher degree when no noise floor shows.
    floor_tol : float
        Relative distance to the column's smallest RMSE within which a fit has reached
        the noise floor.

    Returns
    -------
    SensitivityRow
        The chosen row.

    Raises
    ------
    InputError
        If no row has ``1 <= deg_x <= max_deg_x``.
    """
    table = {(r.deg_x, r.deg_y): r for r in rows if 1 <= r.deg_x <= max_deg_x}
    if not table:
        raise InputError(f'choose_degree: no row with 1 <= deg_x <= {max_deg_x}')
    xs = sorted({dx for dx, _ in table})

    def ys_of(dx):
        return sorted(dy for ddx, dy in table if ddx == dx)

    deg_x, ref = xs[0], None
    for here, nxt in zip(xs, xs[1:], strict=False):
        common = sorted(set(ys_of(here)) & set(ys_of(nxt)))
        if not common:
            continue
        before, after = table[(here, common[0])].rmse_n, table[(nxt, common[0])].rmse_n
        if ref is None:
            ref = before
        if before - after >= rel_gain * ref:
            deg_x = nxt
    ys = ys_of(deg_x)
    rmse = [table[(deg_x, dy)].rmse_n for dy in ys]
    # The absolute term keeps exact data (RMSE ~1e-12 N, rounding only) on a plateau.
    level = (1.0 + floor_tol) * min(rmse) + 1e-9 * max(rmse)
    on_floor = [dy for dy, r in zip(ys, rmse, strict=True) if r <= level]
    if on_floor[0] != ys[-1]:
        return table[(deg_x, on_floor[0])]
    ref = rmse[0]
    deg_y = ys[0]
    for i in range(len(ys) - 1):
        if rmse[i] - rmse[i + 1] >= rel_gain * ref:
            deg_y = ys[i + 1]
    return table[(deg_x, deg_y)]
