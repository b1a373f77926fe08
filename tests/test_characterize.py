"""`airgait characterize` on the shipped virtual-bench data reproduces the shipped fit."""

import os

import numpy as np
import pytest
import yaml
from conftest import CONFIG_DIR

from airgait_bringup.characterize import characterize
from airgait_bringup.cli import main
from airgait_common.errors import InputError
from airgait_control.model.characterization_csv import load_characterization_csv
from airgait_control.model.muscle_fit import PamFit


def test_shipped_fit_is_reproducible_from_the_shipped_csv(tmp_path):
    rows, fit, paths, gaps, skipped = characterize(
        os.path.join(CONFIG_DIR, 'pam_characterization.csv'), str(tmp_path)
    )
    assert gaps == [] and skipped == []
    rmse = {(r.deg_x, r.deg_y): r.rmse_n for r in rows}
    # Table 1's shape: a great reduction from first to second degree in pressure...
    assert rmse[(1, 1)] > 5 * rmse[(2, 1)]
    # ...and little gain past third degree in contraction, so poly23 (eq. 1) is chosen.
    assert rmse[(2, 3)] < 0.5 * rmse[(2, 2)]
    assert rmse[(2, 4)] > 0.9 * rmse[(2, 3)]
    assert (fit.deg_x, fit.deg_y) == (2, 3)
    # The bench's force noise is sigma = 5 N: a good fit leaves about that.
    assert 3.5 < fit.rmse_n < 6.0
    with open(paths['yaml'], encoding='utf-8') as handle:
        written = PamFit.from_dict(yaml.safe_load(handle)['pam_fit'])
    with open(os.path.join(CONFIG_DIR, 'pam_fit.yaml'), encoding='utf-8') as handle:
        shipped = PamFit.from_dict(yaml.safe_load(handle)['pam_fit'])
    for a, b in zip(written.coefficients, shipped.coefficients, strict=True):
        assert abs(a - b) <= 1e-9 * max(abs(b), 1e-300)
    assert open(paths['png'], 'rb').read(8) == b'\x89PNG\r\n\x1a\n'


def test_malformed_csv_is_reported_not_raised(tmp_path, capsys):
    bad = tmp_path / 'bad.csv'
    bad.write_text('pressure_pa,force_n\n1,2\n')
    assert main(['characterize', str(bad), '--out-dir', str(tmp_path / 'out')]) == 1
    out = capsys.readouterr().out
    assert 'contraction' in out


def _shipped_rows():
    """The shipped bench CSV as (header, data lines)."""
    lines = (
        open(os.path.join(CONFIG_DIR, 'pam_characterization.csv'), encoding='utf-8')
        .read()
        .splitlines()
    )
    data = [line for line in lines if line and not line.startswith('#')]
    return data[0], data[1:]


def test_negative_gauge_pressures_are_refused_with_the_line(tmp_path):
    header, rows = _shipped_rows()
    shifted = []
    for row in rows:
        p, k, f = row.split(',')
        shifted.append(f'{float(p) - 3.0e5!r},{k},{f}')
    path = tmp_path / 'absolute_minus_offset.csv'
    path.write_text('\n'.join([header, *shifted]) + '\n')
    with pytest.raises(InputError, match=r'line 2, .*pressure -300000.0 is below 0.*gauge'):
        characterize(str(path), str(tmp_path / 'out'))
    assert not (tmp_path / 'out' / 'pam_fit.yaml').exists()


def test_rows_needed_follow_the_sweep_and_the_degree(tmp_path, capsys):
    header, rows = _shipped_rows()
    # 11 rows spread over the grid: enough for poly23 (9 terms), not for poly24 (12).
    path = tmp_path / 'few.csv'
    pick = np.sort(np.random.default_rng(2).choice(len(rows), 11, replace=False))
    path.write_text('\n'.join([header, *(rows[i] for i in pick)]) + '\n')
    with pytest.raises(InputError) as info:
        characterize(str(path), str(tmp_path / 'a'))
    text = str(info.value)
    assert str(path) in text and 'at least 13 data rows' in text and '--degree' in text
    result = characterize(
        str(path), str(tmp_path / 'b'), degree=(2, 3), allow_partial_coverage=True
    )
    assert (result.fit.deg_x, result.fit.deg_y) == (2, 3)
    assert result.skipped_pairs == [(2, 4)]
    assert all(r.n_terms + 1 <= 11 for r in result.rows)
    assert (
        main(
            [
                'characterize',
                str(path),
                '--degree',
                '2',
                '3',
                '--allow-partial-coverage',
                '--out-dir',
                str(tmp_path / 'c'),
            ]
        )
        == 0
    )
    assert 'not fitted' in capsys.readouterr().out
    with pytest.raises(
        InputError,
        match=r'few\.csv: need at least 16 data rows for the '
        r'poly25 fit',
    ):
        characterize(str(path), str(tmp_path / 'd'), degree=(2, 5))


def test_a_utf8_byte_order_mark_is_skipped(tmp_path):
    source = os.path.join(CONFIG_DIR, 'pam_characterization.csv')
    path = tmp_path / 'excel.csv'
    path.write_bytes(b'\xef\xbb\xbf' + open(source, 'rb').read())
    result = characterize(str(path), str(tmp_path / 'out'))
    assert (result.fit.deg_x, result.fit.deg_y) == (2, 3)
    # The BOM can also come right before the header (no comment lines).
    header, rows = _shipped_rows()
    path.write_bytes(b'\xef\xbb\xbf' + '\n'.join([header, *rows]).encode())
    assert len(load_characterization_csv(str(path))) == len(rows)


def test_data_short_of_a_muscles_range_is_refused_naming_the_muscle(tmp_path, capsys):
    header, rows = _shipped_rows()
    short = [row for row in rows if float(row.split(',')[1]) <= 0.225 + 1e-9]
    path = tmp_path / 'short.csv'
    path.write_text('\n'.join([header, *short]) + '\n')
    with pytest.raises(InputError) as info:
        characterize(str(path), str(tmp_path / 'out'))
    text = str(info.value)
    # Over the shipped joint range the bi-articular pair reaches 24.9 %, the knee 21.5 %.
    assert 'rectus_femoris contracts 1.3-24.9 %' in text and 'hamstring' in text
    assert 'beyond the data (0.0-22.5 %)' in text and '--allow-partial-coverage' in text
    assert 'knee_extensor' not in text and 'hip_flexor' not in text
    assert not (tmp_path / 'out' / 'pam_fit.yaml').exists()
    assert main(['characterize', str(path), '--out-dir', str(tmp_path / 'cli')]) == 1
    assert 'rectus_femoris' in capsys.readouterr().out
    result = characterize(str(path), str(tmp_path / 'out'), allow_partial_coverage=True)
    assert [gap.split()[0] for gap in result.coverage_gaps] == ['rectus_femoris', 'hamstring']
    assert os.path.isfile(result.paths['yaml'])
    assert (
        main(
            [
                'characterize',
                str(path),
                '--allow-partial-coverage',
                '--out-dir',
                str(tmp_path / 'cli2'),
            ]
        )
        == 0
    )
    assert 'warning: rectus_femoris' in capsys.readouterr().out


def test_many_rows_pick_the_fit_that_reaches_the_noise_floor(tmp_path):
    """200,000 bench readings (5 N noise): poly23 reaches the floor, poly22 does not."""
    from airgait_sim.plant.characterization import run_bench, write_csv
    from airgait_sim.plant.config import SIM_CONFIG_FILE, load_sim_config

    sim = load_sim_config(os.path.join(CONFIG_DIR, SIM_CONFIG_FILE))
    data = run_bench(
        sim.muscles[0],
        0.3,
        np.linspace(0.0, 0.275, 400),
        np.linspace(0.0, 6.0e5, 500),
        noise_n=5.0,
        seed=11,
    )
    path = tmp_path / 'dense.csv'
    write_csv(str(path), data)
    result = characterize(str(path), str(tmp_path / 'out'))
    rmse = {(r.deg_x, r.deg_y): r.rmse_n for r in result.rows}
    # The independent reference: the noise the bench added, and poly22 well above it.
    assert abs(rmse[(2, 3)] - 5.0) < 0.1 and rmse[(2, 2)] > 1.5 * 5.0
    assert (result.fit.deg_x, result.fit.deg_y) == (2, 3)
