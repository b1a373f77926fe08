"""Virtual characterization bench: the paper's static PAM test, run on the simulated muscle.

Procedure (paper §I): the muscle is held at fixed contraction steps, from 0 to its
maximum, and at each step the supply pressure is swept while the force is recorded.
Here the "muscle" is :class:`~airgait_sim.plant.pam.MusclePhysics` (Tondu–Lopez), the
load cell adds Gaussian noise of σ = ``noise_n`` from a seeded generator, and every
reading is taken once the pressure has settled (a static test: the regulator dynamics
and the rate-dependent hysteresis play no part).  Readings are kept as the load cell
gives them, so at zero force they scatter around 0 N, negative values included.

The output is the CSV that the controller's characterization tool (``airgait
characterize FILE.csv``, eq. 1 fit and Table 1 sensitivity) reads: header
``pressure_pa,contraction,force_n`` after ``#`` comment lines saying where the data
came from.  The shipped ``config/pam_characterization.csv`` is regenerated with::

    python -m airgait_sim.plant.characterization --out config/pam_characterization.csv
"""

import argparse
import math
import os
import sys

import numpy as np

from airgait_common.conventions import MUSCLES
from airgait_common.errors import ConfigError, InputError

from .pam import MusclePhysics

__all__ = [
    'DEFAULT_CONTRACTIONS',
    'DEFAULT_NOISE_N',
    'DEFAULT_PRESSURES_PA',
    'DEFAULT_SEED',
    'main',
    'provenance',
    'run_bench',
    'write_csv',
]

#: Contraction steps 0, 2.5 %, …, 27.5 % (the default muscle's maximum is 29.8 %).
DEFAULT_CONTRACTIONS = tuple(round(0.025 * i, 6) for i in range(12))
#: Supply pressures 0, 0.05, …, 0.6 MPa (Pa).
DEFAULT_PRESSURES_PA = tuple(50_000.0 * i for i in range(13))
#: Load-cell noise, 1 σ (N).
DEFAULT_NOISE_N = 5.0
#: Seed of the shipped dataset.
DEFAULT_SEED = 20240604
#: Default muscle: the plant's hip flexor (all six are the same muscle by default).
DEFAULT_MUSCLE = 'hip_flexor'
HEADER = 'pressure_pa,contraction,force_n'


def run_bench(
    physics,
    rest_length_m,
    contraction_steps=DEFAULT_CONTRACTIONS,
    pressure_steps_pa=DEFAULT_PRESSURES_PA,
    noise_n=DEFAULT_NOISE_N,
    seed=DEFAULT_SEED,
):
    """Run the static bench: every pressure at every held contraction.

    Parameters
    ----------
    physics : MusclePhysics
        The muscle under test (its ``force_factor`` applies, normally 1).
    rest_length_m : float
        Rest length l_m (m); the muscle is clamped at ``l = l_m (1 − ε)`` for each step.
    contraction_steps : sequence of float
        Held contractions ε (dimensionless), each in ``[0, ε_max)``.
    pressure_steps_pa : sequence of float
        Supply pressures swept at each contraction (Pa), ≥ 0.
    noise_n : float
        Load-cell noise σ (N), ≥ 0.
    seed : int
        Seed of the noise generator (same seed, same data).

    Returns
    -------
    dict of numpy.ndarray
        ``pressure_pa``, ``contraction``, ``force_n`` (the noisy readings), ``force_true_n``
        (noise-free) and ``length_m``, one entry per reading, ordered contraction-major
        (the pressure sweeps at each held length, as on the real bench).

    Raises
    ------
    InputError
        For an empty, non-finite or out-of-range step list or a bad noise level.
    """
    if not isinstance(physics, MusclePhysics):
        raise InputError('run_bench: physics must be a MusclePhysics')
    if not (math.isfinite(rest_length_m) and rest_length_m > 0.0):
        raise InputError(f'run_bench: rest_length_m must be > 0, got {rest_length_m!r}')
    eps = np.asarray(contraction_steps, dtype=float)
    p = np.asarray(pressure_steps_pa, dtype=float)
    if eps.ndim != 1 or eps.size == 0 or not np.all(np.isfinite(eps)):
        raise InputError('run_bench: contraction_steps must be a non-empty list of numbers')
    if p.ndim != 1 or p.size == 0 or not np.all(np.isfinite(p)):
        raise InputError('run_bench: pressure_steps_pa must be a non-empty list of numbers')
    if np.any(eps < 0.0) or np.any(eps >= physics.max_contraction):
        raise InputError(
            f'run_bench: contractions must lie in [0, '
            f"{physics.max_contraction:.4f}) (the muscle's maximum), got "
            f'{eps.min():.4f}..{eps.max():.4f}'
        )
    if np.any(p < 0.0):
        raise InputError('run_bench: pressures must be >= 0')
    if not (math.isfinite(noise_n) and noise_n >= 0.0):
        raise InputError(f'run_bench: noise_n must be finite >= 0, got {noise_n!r}')
    ee, pp = np.meshgrid(eps, p, indexing='ij')
    ee, pp = ee.ravel(), pp.ravel()
    true = physics.force_batch(pp, ee)
    rng = np.random.default_rng(seed)
    measured = true + noise_n * rng.standard_normal(true.size)
    return {
        'pressure_pa': pp,
        'contraction': ee,
        'force_n': measured,
        'force_true_n': true,
        'length_m': rest_length_m * (1.0 - ee),
    }


def write_csv(path, data, comments=()):
    """Write bench readings as ``pressure_pa,contraction,force_n`` with ``#`` comments.

    Parameters
    ----------
    path : str or os.PathLike
        Output file (overwritten).
    data : Mapping
        At least ``pressure_pa``, ``contraction``, ``force_n`` arrays of equal length.
    comments : sequence of str
        Lines written first, each prefixed by ``# ``.
    """
    cols = [np.asarray(data[k], dtype=float) for k in ('pressure_pa', 'contraction', 'force_n')]
    if len({c.size for c in cols}) != 1:
        raise InputError('write_csv: columns differ in length')
    with open(path, 'w', encoding='utf-8', newline='\n') as fh:
        for line in comments:
            fh.write(f'# {line}\n')
        fh.write(HEADER + '\n')
        for p, e, f in zip(*cols, strict=True):
            fh.write(f'{p:.1f},{e:.6g},{f:.3f}\n')


def provenance(physics, rest_length_m, muscle_name, noise_n, seed, n_contr, n_press):
    """Return the ``#`` comment lines that say where a bench CSV came from."""
    return (
        'AIRGAIT virtual characterization bench (airgait_sim.plant.characterization):',
        'SIMULATED data, not a measurement. Static test as in the paper (section I): the',
        'muscle is held at each contraction step and the supply pressure is swept.',
        f'muscle: {muscle_name} of config/sim_plant_model.yaml (nominal, no mismatch '
        'factor), Tondu-Lopez law',
        'F = pi r0^2 P [a (1 - k eps)^2 - b], a = 3/tan^2(alpha0), b = 1/sin^2(alpha0)',
        f'r0_m={physics.r0_m:g} braid_angle_rad={physics.braid_angle_rad:g} '
        f'({math.degrees(physics.braid_angle_rad):.2f} deg) tondu_k={physics.tondu_k:g} '
        f'max_contraction={physics.max_contraction:.4f}',
        f'rest_length_m={rest_length_m:g} (held at l = l_m (1 - contraction)); the force '
        'depends on the contraction only',
        f'{n_contr} contraction steps x {n_press} pressures; load-cell noise sigma '
        f'{noise_n:g} N, seed {seed}',
        'regenerate: python -m airgait_sim.plant.characterization --out '
        'config/pam_characterization.csv',
        'units: pressure_pa in Pa (gauge), contraction dimensionless (0.1 = 10 %), force_n in N',
    )


def _rest_length(config_dir, muscle, override):
    """Rest length (m) of ``muscle`` from the geometry of ``airgait_model.yaml``, if any."""
    if override is not None:
        return float(override), 'given on the command line'
    model_path = os.path.join(config_dir, 'airgait_model.yaml')
    if not os.path.isfile(model_path):
        return 0.30, 'ASSUMED (no airgait_model.yaml found)'
    from airgait_common.config_files import read_yaml
    from airgait_control.model.geometry import LegGeometry

    geom = LegGeometry.from_dict(read_yaml(model_path))
    lengths, eps, _, _ = geom.evaluate(0.0, 0.0)
    i = MUSCLES.index(muscle)
    return float(lengths[i]) / (1.0 - float(eps[i])), 'from airgait_model.yaml geometry'


def main(argv=None):
    """Command line: generate the bench CSV for one muscle of ``sim_plant_model.yaml``."""
    from airgait_common.config_files import config_dir as shipped_config_dir

    from .config import SIM_CONFIG_FILE, load_sim_config

    ap = argparse.ArgumentParser(
        prog='python -m airgait_sim.plant.characterization',
        description='Run the virtual PAM characterization bench and write its CSV.',
    )
    ap.add_argument('--out', required=True, help='output CSV path')
    ap.add_argument(
        '--config-dir',
        default=None,
        help='directory holding sim_plant_model.yaml (default: the repo config/)',
    )
    ap.add_argument('--muscle', default=DEFAULT_MUSCLE, choices=MUSCLES)
    ap.add_argument('--seed', type=int, default=DEFAULT_SEED)
    ap.add_argument(
        '--noise-n', type=float, default=DEFAULT_NOISE_N, help='load-cell noise sigma (N)'
    )
    ap.add_argument(
        '--rest-length-m',
        type=float,
        default=None,
        help='rest length (m); default from the airgait_model.yaml geometry',
    )
    args = ap.parse_args(argv)
    try:
        config_dir = args.config_dir or shipped_config_dir()
        sim = load_sim_config(os.path.join(config_dir, SIM_CONFIG_FILE))
        physics = sim.muscles[MUSCLES.index(args.muscle)]
        rest, rest_note = _rest_length(config_dir, args.muscle, args.rest_length_m)
        data = run_bench(
            physics, rest, DEFAULT_CONTRACTIONS, DEFAULT_PRESSURES_PA, args.noise_n, args.seed
        )
        lines = list(
            provenance(
                physics,
                rest,
                args.muscle,
                args.noise_n,
                args.seed,
                len(DEFAULT_CONTRACTIONS),
                len(DEFAULT_PRESSURES_PA),
            )
        )
        lines.insert(7, f'rest length {rest_note}')
        write_csv(args.out, data, lines)
    except (ConfigError, InputError, OSError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print(f'wrote {data["force_n"].size} readings to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
