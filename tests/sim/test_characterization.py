"""Virtual characterization bench (airgait_sim.plant.characterization)."""

import csv
import math
import os

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_common.errors import InputError
from airgait_sim.plant import characterization as bench
from airgait_sim.plant.config import load_sim_config
from airgait_sim.plant.pam import MusclePhysics

ALPHA = math.radians(23.0)
MUSCLE = MusclePhysics(r0_m=0.010, braid_angle_rad=ALPHA, tondu_k=1.25)


def read_csv(path):
    with open(path, encoding='utf-8') as fh:
        lines = fh.read().splitlines()
    comments = [ln for ln in lines if ln.startswith('#')]
    body = [ln for ln in lines if not ln.startswith('#')]
    rows = list(csv.DictReader(body))
    return comments, body[0], rows


def test_bench_grid_and_noise_free_values():
    eps = [0.0, 0.1, 0.2]
    p = [0.0, 2e5, 4e5]
    data = bench.run_bench(MUSCLE, 0.34, eps, p, noise_n=0.0, seed=1)
    assert data['force_n'].size == 9
    # Contraction-major: each held length sees the whole pressure sweep.
    assert list(data['contraction'][:3]) == [0.0, 0.0, 0.0]
    assert list(data['pressure_pa'][:3]) == p
    assert np.allclose(data['length_m'], 0.34 * (1.0 - data['contraction']))
    # Hand value (r0 10 mm, 23 deg, k 1.25, 0.4 MPa, 10 %): a = 16.650121, b = 6.550040,
    # (1 - 0.125)² = 0.765625 -> 12.747749 - 6.550040 = 6.197709; x 125.66371 N = 778.83 N
    i = 1 * 3 + 2
    assert data['force_n'][i] == pytest.approx(778.83, abs=0.01)
    assert np.all(data['force_n'][data['pressure_pa'] == 0.0] == 0.0)


def test_bench_noise_is_seeded_and_has_the_stated_sigma():
    a = bench.run_bench(MUSCLE, 0.34, seed=3)
    b = bench.run_bench(MUSCLE, 0.34, seed=3)
    c = bench.run_bench(MUSCLE, 0.34, seed=4)
    assert np.array_equal(a['force_n'], b['force_n'])
    assert not np.array_equal(a['force_n'], c['force_n'])
    big = bench.run_bench(
        MUSCLE, 0.34, np.linspace(0, 0.25, 60), np.linspace(0, 6e5, 60), noise_n=5.0, seed=9
    )
    resid = big['force_n'] - big['force_true_n']
    assert np.std(resid) == pytest.approx(5.0, rel=0.05)
    assert abs(np.mean(resid)) < 0.3


def test_default_grid_covers_the_muscle():
    data = bench.run_bench(MUSCLE, 0.34)
    assert data['force_n'].size == 12 * 13
    assert max(bench.DEFAULT_CONTRACTIONS) < MUSCLE.max_contraction
    assert max(bench.DEFAULT_CONTRACTIONS) >= 0.25
    assert max(bench.DEFAULT_PRESSURES_PA) == 6e5
    # Forces up to ~1.9 kN at 0.6 MPa, eps 0 (pi r0² P (a - b) = 188.5 N x 10.100 = 1904 N).
    assert data['force_true_n'].max() == pytest.approx(1904.0, rel=1e-3)


@pytest.mark.parametrize(
    'kwargs',
    [
        {'contraction_steps': [0.0, 0.35]},  # beyond the muscle's maximum (29.8 %)
        {'contraction_steps': [-0.01, 0.1]},
        {'contraction_steps': []},
        {'pressure_steps_pa': [math.nan]},
        {'pressure_steps_pa': [-1.0, 1e5]},
        {'noise_n': -1.0},
    ],
)
def test_bench_rejects_bad_input(kwargs):
    with pytest.raises(InputError):
        bench.run_bench(MUSCLE, 0.34, **kwargs)


def test_write_csv_roundtrip(tmp_path):
    data = bench.run_bench(MUSCLE, 0.34, seed=5)
    path = tmp_path / 'bench.csv'
    bench.write_csv(path, data, ['made by a test'])
    comments, header, rows = read_csv(path)
    assert comments == ['# made by a test']
    assert header == 'pressure_pa,contraction,force_n'
    assert len(rows) == data['force_n'].size
    got = np.array(
        [[float(r['pressure_pa']), float(r['contraction']), float(r['force_n'])] for r in rows]
    )
    assert np.allclose(got[:, 0], data['pressure_pa'])
    assert np.allclose(got[:, 1], data['contraction'])
    assert np.allclose(got[:, 2], data['force_n'], atol=5e-4)


def test_cli_regenerates_the_shipped_dataset(tmp_path):
    out = tmp_path / 'pam_characterization.csv'
    assert bench.main(['--out', str(out), '--config-dir', CONFIG_DIR]) == 0
    shipped = os.path.join(CONFIG_DIR, 'pam_characterization.csv')
    with open(shipped, encoding='utf-8') as fh:
        assert fh.read() == out.read_text(encoding='utf-8')


def test_shipped_dataset_is_the_default_muscle():
    comments, header, rows = read_csv(os.path.join(CONFIG_DIR, 'pam_characterization.csv'))
    assert header == 'pressure_pa,contraction,force_n'
    assert any('SIMULATED' in c for c in comments)
    assert any('seed' in c for c in comments)
    muscle = load_sim_config(os.path.join(CONFIG_DIR, 'sim_plant_model.yaml')).muscles[0]
    resid = [
        float(r['force_n']) - muscle.force(float(r['pressure_pa']), float(r['contraction']))
        for r in rows
    ]
    assert len(rows) == 156
    assert np.std(resid) == pytest.approx(bench.DEFAULT_NOISE_N, rel=0.25)
    assert max(abs(x) for x in resid) < 5 * bench.DEFAULT_NOISE_N


def test_cli_reports_errors(tmp_path, capsys):
    assert bench.main(['--out', str(tmp_path / 'x.csv'), '--config-dir', str(tmp_path)]) == 2
    assert 'error' in capsys.readouterr().err


def test_shipped_dataset_loads_in_the_controllers_fit_tool():
    from airgait_control.model.characterization_csv import load_characterization_csv

    data = load_characterization_csv(os.path.join(CONFIG_DIR, 'pam_characterization.csv'))
    assert len(data) == 156
    assert data.pressure_pa.max() == 6e5 and data.contraction.max() == pytest.approx(0.275)
