"""`airgait characterize` on the shipped virtual-bench data reproduces the shipped fit."""

import os

import yaml
from conftest import CONFIG_DIR

from airgait_bringup.characterize import characterize
from airgait_bringup.cli import main
from airgait_control.model.muscle_fit import PamFit


def test_shipped_fit_is_reproducible_from_the_shipped_csv(tmp_path):
    rows, fit, paths = characterize(os.path.join(CONFIG_DIR, 'pam_characterization.csv'),
                                    str(tmp_path))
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
