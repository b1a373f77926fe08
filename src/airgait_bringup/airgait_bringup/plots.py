"""Figures for experiment reports: joint excursions (paper Fig. 6) and the PAM fit (Fig. 1).

Tools only; the controller never imports this module.  Figures are drawn on a
``matplotlib.figure.Figure`` with an explicit Agg canvas instead of through pyplot, so
no display is needed and the process-wide backend of whoever imports this (a test
run, a notebook) is left untouched.
"""

import math
import os

import numpy as np

from airgait_common.conventions import JOINTS
from airgait_common.errors import InputError

_DPI = 120


def _new_figure(width_in, height_in):
    # Imported here so that importing the module costs nothing for tools that never plot.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=_DPI)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path):
    path = os.fspath(path)
    parent = os.path.dirname(path)
    if parent:
        os.makedirs(parent, exist_ok=True)
    fig.savefig(path, format='png')
    return path


def _finite(x, name, ndim=None):
    arr = np.asarray(x, dtype=float)
    if ndim is not None and arr.ndim != ndim:
        raise InputError(f'{name}: expected a {ndim}-D array, got shape {arr.shape}')
    if arr.size == 0:
        raise InputError(f'{name}: is empty')
    if not np.all(np.isfinite(arr)):
        raise InputError(f'{name}: contains NaN or inf')
    return arr


def _metrics_label(m):
    if not m:
        return ''
    parts = []
    if m.get('rmse_deg') is not None:
        parts.append(f'RMSE {m["rmse_deg"]:.2f}°')
    if m.get('time_shift_ms') is not None:
        parts.append(f'shift {m["time_shift_ms"]:.0f} ms')
    if m.get('peak_excursion_error_pct') is not None:
        parts.append(f'excursion {m["peak_excursion_error_pct"]:+.1f} %')
    return ', '.join(parts)


def plot_excursions(path, t, ref, meas, title, metrics=None):
    """Plot reference and measured hip and knee excursion over time and save a PNG.

    Parameters
    ----------
    path : str or os.PathLike
        Output PNG file; missing parent directories are created.
    t : array_like, shape (N,)
        Time (s).
    ref, meas : array_like, shape (N, 2)
        ``(hip, knee)`` reference and measured angles (rad); drawn in degrees,
        flexion positive.
    title : str
        Figure title.
    metrics : dict, optional
        Output of ``airgait_control.model.metrics.tracking_metrics``; each panel's
        measured-curve legend then shows RMSE, time shift and excursion error.

    Returns
    -------
    str
        ``path``.

    Raises
    ------
    InputError
        If the arrays are non-finite or mis-shaped.
    """
    t = _finite(t, 't', ndim=1)
    ref = _finite(ref, 'ref', ndim=2)
    meas = _finite(meas, 'meas', ndim=2)
    for name, arr in (('ref', ref), ('meas', meas)):
        if arr.shape != (t.shape[0], len(JOINTS)):
            raise InputError(
                f'{name}: expected shape ({t.shape[0]}, {len(JOINTS)}), got {arr.shape}'
            )
    fig = _new_figure(8.0, 6.0)
    axes = fig.subplots(len(JOINTS), 1, sharex=True)
    for j, (ax, joint) in enumerate(zip(axes, JOINTS, strict=True)):
        label = _metrics_label((metrics or {}).get(joint))
        ax.plot(
            t, np.degrees(ref[:, j]), color='0.2', linestyle='--', linewidth=1.2, label='reference'
        )
        ax.plot(
            t,
            np.degrees(meas[:, j]),
            color='tab:red' if j == 0 else 'tab:blue',
            linewidth=1.2,
            label='measured' + (f' ({label})' if label else ''),
        )
        ax.set_ylabel(f'{joint} flexion (deg)')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize='small')
    axes[-1].set_xlabel('time (s)')
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


#: Most measured points drawn on the Fig. 1 surface; more would hide it.
MAX_SURFACE_POINTS = 1500


def plot_fit_surface(
    path, p_pa, k, f_n, force_fn, title='PAM force fit', n_grid=40, max_points=MAX_SURFACE_POINTS
):
    """Plot a muscle force fit as a 3-D surface over the measured points; save a PNG.

    See :func:`fit_surface_figure` for the parameters.

    Returns
    -------
    str
        ``path``.
    """
    fig = fit_surface_figure(p_pa, k, f_n, force_fn, title, n_grid, max_points)
    return _save(fig, path)


def fit_surface_figure(
    p_pa, k, f_n, force_fn, title='PAM force fit', n_grid=40, max_points=MAX_SURFACE_POINTS
):
    """Draw a muscle force fit as a 3-D surface over the measured points (paper Fig. 1).

    Above ``max_points`` points a fixed random subset of that size is drawn (the same
    file gives the same figure), so the surface stays visible; the residual in the title
    is over all points.

    Parameters
    ----------
    path : str or os.PathLike
        Output PNG file; missing parent directories are created.
    p_pa : array_like, shape (N,)
        Measured gauge pressures (Pa); drawn in kPa.
    k : array_like, shape (N,)
        Measured contractions (fraction, 0.25 = 25 %); drawn in %.
    f_n : array_like, shape (N,)
        Measured forces (N).
    force_fn : callable
        ``force_fn(p_array_pa, k_array) -> f_array_n``, vectorised over equally shaped
        arrays; the fit to draw.
    title : str
        Figure title.
    n_grid : int
        Surface grid points per axis, ≥ 2.
    max_points : int
        Most measured points drawn, ≥ 1.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InputError
        If the arrays are non-finite, differ in length, or ``force_fn`` returns an
        array of the wrong shape or with NaN.
    """
    p_pa = _finite(p_pa, 'p_pa', ndim=1)
    k = _finite(k, 'k', ndim=1)
    f_n = _finite(f_n, 'f_n', ndim=1)
    if not (p_pa.shape == k.shape == f_n.shape):
        raise InputError(
            f'p_pa, k and f_n differ in length: {p_pa.shape[0]}, {k.shape[0]}, {f_n.shape[0]}'
        )
    n_grid = int(n_grid)
    if n_grid < 2:
        raise InputError(f'n_grid: must be >= 2, got {n_grid}')
    max_points = int(max_points)
    if max_points < 1:
        raise InputError(f'max_points: must be >= 1, got {max_points}')
    # The surface spans the measured ranges (the fit is only trusted there); widen a
    # degenerate range so the grid is never a line.
    p_lo, p_hi = _span(p_pa)
    k_lo, k_hi = _span(k)
    pg, kg = np.meshgrid(np.linspace(p_lo, p_hi, n_grid), np.linspace(k_lo, k_hi, n_grid))
    fg = np.asarray(force_fn(pg, kg), dtype=float)
    if fg.shape != pg.shape:
        raise InputError(f'force_fn: returned shape {fg.shape} for inputs of shape {pg.shape}')
    if not np.all(np.isfinite(fg)):
        raise InputError('force_fn: returned NaN or inf inside the measured range')

    fig = _new_figure(8.0, 6.5)
    ax = fig.add_subplot(projection='3d')
    ax.plot_surface(
        pg / 1e3, kg * 100.0, fg, cmap='viridis', alpha=0.6, linewidth=0, antialiased=True
    )
    n = f_n.shape[0]
    shown = np.arange(n)
    label = 'measured'
    if n > max_points:
        shown = np.sort(np.random.default_rng(0).choice(n, max_points, replace=False))
        label = f'measured ({max_points:,} of {n:,} shown)'
    ax.scatter(
        p_pa[shown] / 1e3,
        k[shown] * 100.0,
        f_n[shown],
        color='k',
        s=10 if n <= max_points else 4,
        depthshade=False,
        label=label,
    )
    f_fit = np.asarray(force_fn(p_pa, k), dtype=float)
    if f_fit.shape == f_n.shape and np.all(np.isfinite(f_fit)):
        rms = math.sqrt(float(np.mean((f_fit - f_n) ** 2)))
        ax.set_title(f'{title}\nRMS residual {rms:.1f} N over {f_n.shape[0]} points')
    else:
        ax.set_title(title)
    ax.set_xlabel('pressure (kPa)')
    ax.set_ylabel('contraction (%)')
    ax.set_zlabel('force (N)')
    # Look from the low-contraction side so the high-force corner (full pressure, no
    # contraction) faces the reader instead of hiding behind the surface.
    ax.view_init(elev=25.0, azim=-60.0)
    ax.invert_yaxis()
    ax.legend(loc='upper left', fontsize='small')
    return fig


def _span(x):
    lo, hi = float(np.min(x)), float(np.max(x))
    if hi - lo <= 0.0:
        pad = max(abs(lo) * 0.05, 1e-6)
        lo, hi = lo - pad, hi + pad
    return lo, hi


def plot_speed_sweep(path, rows, title):
    """RMSE and time shift (hip, knee) against gait cycle, one line per controller.

    Parameters
    ----------
    path : str
        PNG to write.
    rows : sequence of dict
        Rows of :func:`airgait_bringup.experiment.run_sweep` (amplitude 1 rows are used).
    title : str
        Figure title.
    """
    fig = _new_figure(10.0, 7.0)
    axes = fig.subplots(2, 2, sharex=True)
    controllers = list(dict.fromkeys(r['controller'] for r in rows))
    for controller in controllers:
        sel = sorted(
            (
                r
                for r in rows
                if r['controller'] == controller and (r.get('amplitude_scale') or 1.0) == 1.0
            ),
            key=lambda r: r['period_s'],
        )
        if not sel:
            continue
        x = [r['period_s'] for r in sel]
        for j, joint in enumerate(JOINTS):
            axes[0, j].plot(x, [r[f'{joint}_rmse_deg'] for r in sel], marker='o', label=controller)
            axes[1, j].plot(
                x,
                [
                    math.nan
                    if r[f'{joint}_time_shift_ms'] is None
                    else r[f'{joint}_time_shift_ms']
                    for r in sel
                ],
                marker='o',
                label=controller,
            )
    for j, joint in enumerate(JOINTS):
        axes[0, j].set_ylabel(f'{joint} RMSE (deg)')
        axes[0, j].set_yscale('log')
        axes[1, j].set_ylabel(f'{joint} time shift (ms)')
        axes[1, j].axhline(0.0, color='0.5', linewidth=0.8)
        axes[1, j].set_xlabel('gait cycle (s)')
        for ax in axes[:, j]:
            ax.grid(True, alpha=0.3, which='both')
    axes[0, 0].legend(loc='best', fontsize='small')
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


def plot_speed_change(path, data, title):
    """Reference, measured angles and the six pressures through a change of gait speed.

    Parameters
    ----------
    path : str
        PNG to write.
    data : dict
        ``t_s`` (n,), ``period_s`` (n,), ``ref_rad`` and ``meas_rad`` (n, 2),
        ``pressure_pa`` (n, 6), as :func:`airgait_bringup.speed.run_speed_change` returns.
    title : str
        Figure title.
    """
    from airgait_common.conventions import MUSCLES

    t = _finite(data['t_s'], 't_s', 1)
    ref = _finite(data['ref_rad'], 'ref_rad', 2)
    meas = _finite(data['meas_rad'], 'meas_rad', 2)
    p = _finite(data['pressure_pa'], 'pressure_pa', 2)
    period = _finite(data['period_s'], 'period_s', 1)
    n = t.shape[0]
    if ref.shape != (n, 2) or meas.shape != (n, 2) or p.shape != (n, 6) or period.shape != (n,):
        raise InputError(
            f'plot_speed_change: expected {n} samples of 2 angles, 2 angles, '
            f'6 pressures and a period, got {ref.shape}, {meas.shape}, '
            f'{p.shape}, {period.shape}'
        )
    fig = _new_figure(11.0, 9.0)
    axes = fig.subplots(4, 1, sharex=True)
    for j, joint in enumerate(JOINTS):
        ax = axes[j]
        ax.plot(
            t, np.degrees(ref[:, j]), color='0.2', linestyle='--', linewidth=0.9, label='reference'
        )
        ax.plot(
            t,
            np.degrees(meas[:, j]),
            color='tab:red' if j == 0 else 'tab:blue',
            linewidth=0.9,
            label='measured',
        )
        ax.set_ylabel(f'{joint} (deg)')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize='small')
    for i, name in enumerate(MUSCLES):
        axes[2].plot(t, p[:, i] / 1e3, linewidth=0.7, label=name)
    axes[2].set_ylabel('command (kPa)')
    axes[2].legend(loc='upper right', fontsize='x-small', ncol=3)
    axes[2].grid(True, alpha=0.3)
    axes[3].plot(t, period, color='k')
    axes[3].set_ylabel('gait cycle (s)')
    axes[3].set_xlabel('time (s)')
    axes[3].grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)
