"""Tests for the report figures: each writes a valid, non-empty PNG."""

import numpy as np
import pytest

from airgait_common.errors import InputError
from airgait_control.model.gait_curves import sample_batch
from airgait_control.model.metrics import tracking_metrics

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


def assert_png(path, width_px, height_px):
    import matplotlib.image

    data = path.read_bytes()
    assert len(data) > 1000
    assert data[:8] == PNG_SIGNATURE
    img = matplotlib.image.imread(str(path))
    assert img.shape[0] == height_px and img.shape[1] == width_px
    assert img.shape[2] in (3, 4)
    # Not a blank canvas: the curves put more than one colour on it.
    assert np.unique(img.reshape(-1, img.shape[2]), axis=0).shape[0] > 10


@pytest.fixture
def trial():
    period = 2.0
    t = np.arange(0.0, 6.0, 0.005)
    ref = sample_batch(t / period, period).q
    meas = 0.9 * sample_batch((t - 0.08) / period, period).q
    return t, ref, meas


def test_plot_excursions_writes_png(tmp_path, trial):
    import matplotlib

    from airgait_bringup.plots import plot_excursions

    backend = matplotlib.get_backend()
    t, ref, meas = trial
    m = tracking_metrics(t, ref, meas, settle_s=1.0)
    out = tmp_path / 'sub' / 'excursions.png'
    assert plot_excursions(out, t, ref, meas, 'steady gait, T = 2 s', metrics=m) == str(out)
    assert_png(out, 960, 720)  # 8 × 6 in at 120 dpi
    plot_excursions(tmp_path / 'plain.png', t, ref, meas, 'no metrics')
    assert_png(tmp_path / 'plain.png', 960, 720)
    # Drawing did not switch the caller's backend.
    assert matplotlib.get_backend() == backend


def test_plot_excursions_rejects_bad_shapes(tmp_path, trial):
    from airgait_bringup.plots import plot_excursions

    t, ref, meas = trial
    with pytest.raises(InputError, match='meas'):
        plot_excursions(tmp_path / 'x.png', t, ref, meas[:, :1], 'bad')
    bad = ref.copy()
    bad[3, 0] = np.nan
    with pytest.raises(InputError, match='NaN'):
        plot_excursions(tmp_path / 'x.png', t, bad, meas, 'bad')
    assert not (tmp_path / 'x.png').exists()


def _force(p_pa, k):
    # A made-up, Tondu-like fit: force falls linearly with contraction.
    area = 7e-4  # m²
    return p_pa * area * (1.0 - k / 0.3)


def test_plot_fit_surface_writes_png(tmp_path):
    from airgait_bringup.plots import plot_fit_surface

    rng = np.random.default_rng(3)
    p = rng.uniform(1e5, 6e5, 60)
    k = rng.uniform(0.0, 0.25, 60)
    f = _force(p, k) + rng.normal(0.0, 5.0, 60)
    out = tmp_path / 'fit.png'
    assert plot_fit_surface(out, p, k, f, _force) == str(out)
    assert_png(out, 960, 780)  # 8 × 6.5 in at 120 dpi


def test_plot_fit_surface_checks_force_fn(tmp_path):
    from airgait_bringup.plots import plot_fit_surface

    p = np.linspace(1e5, 5e5, 10)
    k = np.linspace(0.0, 0.2, 10)
    with pytest.raises(InputError, match='force_fn'):
        plot_fit_surface(tmp_path / 'x.png', p, k, _force(p, k), lambda p, k: np.ones(3))
    with pytest.raises(InputError, match='differ in length'):
        plot_fit_surface(tmp_path / 'x.png', p, k[:-1], _force(p, k), _force)


def test_speed_plots_write_png(tmp_path):
    from airgait_bringup.plots import plot_speed_change, plot_speed_sweep

    rows = [
        {
            'controller': c,
            'period_s': p,
            'amplitude_scale': 1.0,
            'hip_rmse_deg': r * p,
            'knee_rmse_deg': 2 * r * p,
            'hip_time_shift_ms': 10.0 * p,
            'knee_time_shift_ms': None if p == 1.0 else 5.0,
        }
        for c, r in (('couple', 1.0), ('mpc', 0.3))
        for p in (5.0, 2.0, 1.0)
    ]
    path = tmp_path / 'sweep.png'
    plot_speed_sweep(str(path), rows, 'sweep')
    assert_png(path, 1200, 840)
    t = np.arange(0.0, 4.0, 0.005)
    q = sample_batch(t / 2.0, 2.0).q
    data = {
        't_s': t,
        'period_s': np.full(t.shape, 2.0),
        'ref_rad': q,
        'meas_rad': q * 0.9,
        'pressure_pa': np.abs(np.sin(t))[:, None] * np.linspace(1e5, 6e5, 6),
    }
    path = tmp_path / 'change.png'
    plot_speed_change(str(path), data, 'change')
    assert_png(path, 1320, 1080)
    with pytest.raises(InputError):
        plot_speed_change(str(path), dict(data, ref_rad=q[:10]), 'change')


def test_fit_surface_draws_a_subset_of_many_points():
    from airgait_bringup.plots import MAX_SURFACE_POINTS, fit_surface_figure

    rng = np.random.default_rng(4)
    n = 200_000
    p = rng.uniform(0.0, 6e5, n)
    k = rng.uniform(0.0, 0.275, n)
    f = _force(p, k) + rng.normal(0.0, 5.0, n)
    fig = fit_surface_figure(p, k, f, _force)
    ax = fig.axes[0]
    (points,) = [c for c in ax.collections if c.get_label().startswith('measured')]
    assert len(points.get_offsets()) == MAX_SURFACE_POINTS
    assert f'{MAX_SURFACE_POINTS:,} of {n:,} shown' in points.get_label()
    # The residual is still over every point: the noise added, 5 N.
    assert 'over 200000 points' in ax.get_title()
    assert float(ax.get_title().split('RMS residual ')[1].split(' N')[0]) == pytest.approx(
        5.0, abs=0.1
    )
    # Few points: all drawn.
    small = fit_surface_figure(p[:50], k[:50], f[:50], _force)
    (points,) = [c for c in small.axes[0].collections if c.get_label() == 'measured']
    assert len(points.get_offsets()) == 50
