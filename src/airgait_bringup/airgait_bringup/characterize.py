"""`airgait characterize FILE.csv`: the paper's PAM characterization (§I, Table 1, Fig. 1).

Reads measured (pressure, contraction, force) points, prints the RMSE of the fit for each
degree pair like Table 1, picks the degree (<= 2 in pressure so eqs. 17-21 invert it in
closed form) or takes the one asked for, and writes the coefficient YAML the controller
loads (``pam_fit:`` of config/airgait_model.yaml points at it) plus the fitted surface
with the points as a PNG like Fig. 1.

Before writing, the data's contraction range is compared with the contractions each
muscle of the model reaches over the joint range: where the data stop short, the
controller would clip the contraction to the fit's range and command the force of
another muscle length.  That is refused unless ``--allow-partial-coverage`` is given
(then it is a warning naming each muscle).
"""

import csv
import os
from typing import NamedTuple

import yaml

from airgait_common.conventions import MUSCLES
from airgait_common.errors import ConfigError, InputError
from airgait_control.model.characterization_csv import (
    CharacterizationError,
    load_characterization_csv,
)
from airgait_control.model.fit_degree import (
    PAPER_TABLE1_PAIRS,
    SensitivityRow,
    choose_degree,
    fit_surface,
    format_sensitivity_table,
    sensitivity_table,
)
from airgait_control.model.muscle_fit import PamFit, n_terms

# Contractions within this of the data's range count as covered (rounding of the grid).
_COVERAGE_TOL = 1e-6


class Characterized(NamedTuple):
    """What :func:`characterize` produced."""

    rows: list[SensitivityRow]
    fit: PamFit
    paths: dict[str, str]
    coverage_gaps: list[str]
    skipped_pairs: list[tuple[int, int]]


def sweep_pairs(degree: tuple[int, int] | None) -> list[tuple[int, int]]:
    """Degree pairs of the sensitivity sweep: Table 1's, plus ``degree`` if it is not one."""
    pairs = list(PAPER_TABLE1_PAIRS)
    if degree is not None and tuple(degree) not in pairs:
        pairs.append(tuple(degree))
    return pairs


def rows_needed(degree: tuple[int, int] | None) -> tuple[int, str]:
    """Data rows the loader must see, and what for (said in its message).

    Without ``degree`` the choice needs the whole sweep (poly24: 12 terms, 13 rows); with
    it, only the fit asked for (the sweep then leaves out the pairs the data cannot fit).
    """
    if degree is None:
        top = max(PAPER_TABLE1_PAIRS, key=lambda pair: n_terms(*pair))
        return (
            n_terms(*top) + 1,
            f'the sensitivity sweep up to poly{top[0]}{top[1]} ({n_terms(*top)} terms; '
            'pass --degree P K to fit fewer terms)',
        )
    need = n_terms(*degree) + 1
    return need, f'the poly{degree[0]}{degree[1]} fit ({need - 1} terms)'


def coverage_gaps(
    contraction_range: tuple[float, float], muscle_ranges: dict[str, tuple[float, float]]
) -> list[str]:
    """One line per muscle whose contraction range leaves the fit's (empty: all covered).

    Parameters
    ----------
    contraction_range : (float, float)
        The fit's contraction range (fraction).
    muscle_ranges : dict
        ``{muscle: (k_min, k_max)}`` over the joint range (fraction), e.g. from
        ``LegGeometry.range_summary()``.
    """
    lo, hi = contraction_range
    gaps = []
    for name in MUSCLES:
        if name not in muscle_ranges:
            continue
        k_lo, k_hi = muscle_ranges[name]
        if k_lo < lo - _COVERAGE_TOL or k_hi > hi + _COVERAGE_TOL:
            gaps.append(
                f'{name} contracts {100 * k_lo:.1f}-{100 * k_hi:.1f} % over the joint '
                f'range, beyond the data ({100 * lo:.1f}-{100 * hi:.1f} %)'
            )
    return gaps


def model_contraction_ranges(model_path: str) -> dict[str, tuple[float, float]]:
    """``{muscle: (k_min, k_max)}`` over the joint range of the model YAML (its geometry)."""
    from airgait_common.config_files import read_yaml
    from airgait_control.model.geometry import LegGeometry

    geometry = LegGeometry.from_dict(read_yaml(model_path))
    return {name: tuple(v['contraction']) for name, v in geometry.range_summary().items()}


def model_path_or_default(path: str | None) -> str:
    """``path``, or the shipped ``airgait_model.yaml`` (see ``config_files.resolve_config``)."""
    from airgait_common.config_files import resolve_config

    return resolve_config(path, 'airgait_model.yaml')


def characterize(
    csv_path,
    out_dir,
    degree=None,
    yaml_path=None,
    *,
    model_path=None,
    allow_partial_coverage=False,
) -> Characterized:
    """Run the analysis and write the YAML, the table and the figure.

    Parameters
    ----------
    csv_path : str
        Characterization CSV (header names columns with units, e.g. ``pressure_pa``).
    out_dir : str
        Folder for ``sensitivity.csv`` and ``fit_surface.png``.
    degree : tuple of int, optional
        ``(deg_pressure, deg_contraction)``; default: chosen by the sensitivity rule.
    yaml_path : str, optional
        Where to write the coefficient YAML (default ``out_dir/pam_fit.yaml``).
    model_path : str, optional
        Model YAML whose muscles the data must cover (default: the shipped one).
    allow_partial_coverage : bool
        Write the fit even when a muscle's contraction range leaves the data's.

    Raises
    ------
    InputError
        Bad file (the message names it), too few rows, a fit the data cannot determine,
        or, without ``allow_partial_coverage``, data that do not cover a muscle.
    ConfigError
        A bad model YAML, or a fit that cannot be inverted.
    """
    from airgait_bringup.plots import plot_fit_surface

    degree = None if degree is None else (int(degree[0]), int(degree[1]))
    need, purpose = rows_needed(degree)
    data = load_characterization_csv(csv_path, min_rows=need, rows_for=purpose)
    pairs = sweep_pairs(degree)
    usable = [pair for pair in pairs if n_terms(*pair) + 1 <= len(data)]
    skipped = [pair for pair in pairs if pair not in usable]
    try:
        rows = sensitivity_table(data.pressure_pa, data.contraction, data.force_n, usable)
        if degree is None:
            chosen = choose_degree(rows)
            degree = (chosen.deg_x, chosen.deg_y)
        fit = fit_surface(
            data.pressure_pa,
            data.contraction,
            data.force_n,
            *degree,
            source=f'airgait characterize {os.path.basename(csv_path)} ({data.source})',
        )
        fit.check_invertible()
    except (InputError, ConfigError) as exc:
        if isinstance(exc, CharacterizationError):
            raise
        raise type(exc)(f'{csv_path}: {exc}') from exc
    model_path = model_path_or_default(model_path)
    gaps = coverage_gaps(fit.contraction_range, model_contraction_ranges(model_path))
    if gaps and not allow_partial_coverage:
        raise InputError(
            f'{csv_path}: the data do not cover the muscles of '
            f'{model_path}: '
            + '; '.join(gaps)
            + '. The controller would clip those contractions to the data and '
            'command the force of another muscle length. Characterize over the '
            'full range, or pass --allow-partial-coverage to write the fit anyway'
        )
    os.makedirs(out_dir, exist_ok=True)
    yaml_path = yaml_path or os.path.join(out_dir, 'pam_fit.yaml')
    with open(yaml_path, 'w', encoding='utf-8') as handle:
        handle.write(
            f'# PAM force fit f(pressure, contraction), eq. (1); written by airgait '
            f'characterize from {os.path.basename(csv_path)}.\n'
        )
        yaml.safe_dump({'pam_fit': fit.to_dict()}, handle, sort_keys=False)
    table_path = os.path.join(out_dir, 'sensitivity.csv')
    with open(table_path, 'w', newline='', encoding='utf-8') as handle:
        writer = csv.writer(handle)
        writer.writerow(['degree_pressure', 'degree_contraction', 'terms', 'rmse_n'])
        for row in rows:
            writer.writerow([row.deg_x, row.deg_y, row.n_terms, f'{row.rmse_n:.6g}'])
    png_path = plot_fit_surface(
        os.path.join(out_dir, 'fit_surface.png'),
        data.pressure_pa,
        data.contraction,
        data.force_n,
        fit.force_batch,
        title=f'PAM force fit {fit.fit_name}, RMSE {fit.rmse_n:.1f} N',
    )
    return Characterized(
        rows, fit, {'yaml': yaml_path, 'table': table_path, 'png': png_path}, gaps, skipped
    )


def main(args):
    """Entry point of ``airgait characterize``."""
    from airgait_bringup.results import results_folder

    out_dir = args.out_dir or results_folder(args.results, 'characterize')
    try:
        result = characterize(
            args.csv,
            out_dir,
            tuple(args.degree) if args.degree else None,
            args.yaml,
            model_path=args.model,
            allow_partial_coverage=args.allow_partial_coverage,
        )
    except (InputError, ConfigError, OSError) as exc:
        print(f'airgait characterize: {exc}')
        return 1
    fit = result.fit
    print('Sensitivity analysis (RMSE of the fit per degree pair, like Table 1):')
    print(format_sensitivity_table(result.rows))
    if result.skipped_pairs:
        names = ', '.join(f'poly{dx}{dy}' for dx, dy in result.skipped_pairs)
        print(f'not fitted (more terms than the data have rows): {names}')
    print(
        f'chosen: degree {fit.deg_x} in pressure, {fit.deg_y} in contraction '
        f'({fit.fit_name}, {len(fit.coefficients)} terms), RMSE {fit.rmse_n:.2f} N'
    )
    for gap in result.coverage_gaps:
        print(f'warning: {gap}: the controller clips its contraction to the data there')
    for key, label in (('yaml', 'coefficients'), ('table', 'table'), ('png', 'surface')):
        print(f'wrote {label}: {result.paths[key]}')
    return 0
