"""Characterization files: the CSV of (pressure, contraction, force) points, in SI.

Columns carry their unit (``pressure_kpa``, ``contraction_pct``...); the loader converts
to Pa and fractions and says where a file is wrong (line, column).
"""

import csv
import dataclasses
import math

import numpy as np

from airgait_common.errors import InputError

from .muscle_fit import as_samples

__all__ = [
    'CONTRACTION_COLUMNS',
    'FORCE_COLUMNS',
    'PRESSURE_COLUMNS',
    'Characterization',
    'CharacterizationError',
    'load_characterization_csv',
    'write_characterization_csv',
]


class CharacterizationError(InputError):
    """A characterization CSV file is missing or malformed (the message says where)."""


@dataclasses.dataclass(frozen=True, eq=False)
class Characterization:
    """Static characterization samples in SI units.

    Attributes
    ----------
    pressure_pa : ndarray
        Supply pressures (Pa).
    contraction : ndarray
        Contractions (fraction).
    force_n : ndarray
        Forces (N).
    source : str
        Where the samples came from (the file path for loaded files).
    """

    pressure_pa: np.ndarray
    contraction: np.ndarray
    force_n: np.ndarray
    source: str = ''

    def __len__(self):
        return int(self.force_n.size)


#: Accepted column names and their factor to SI.
PRESSURE_COLUMNS = {'pressure_pa': 1.0, 'pressure_kpa': 1.0e3, 'pressure_mpa': 1.0e6}
CONTRACTION_COLUMNS = {'contraction': 1.0, 'contraction_pct': 1.0e-2}
FORCE_COLUMNS = {'force_n': 1.0}


def load_characterization_csv(path, *, min_rows=10, rows_for=''):
    """Read a characterization CSV file and convert it to SI.

    The first line that is neither blank nor a ``#`` comment is the header.  It must name
    one pressure column (``pressure_pa``, ``pressure_kpa`` or ``pressure_mpa``), one
    contraction column (``contraction`` as a fraction or ``contraction_pct`` in percent)
    and ``force_n``; other columns are ignored.  Lines starting with ``#`` are comments.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    min_rows : int
        Minimum number of data rows (10 = the terms of poly23 plus one).
    rows_for : str
        What needs ``min_rows`` rows, said in the message (e.g. ``'the poly24 fit'``).

    Notes
    -----
    A UTF-8 byte-order mark (what spreadsheet programs write for "CSV UTF-8") is skipped.
    Pressures are gauge pressures: a negative one is refused with its line number.

    Returns
    -------
    Characterization

    Raises
    ------
    CharacterizationError
        Missing file, missing/duplicate columns (the message lists the columns found and
        expected), wrong cell count, empty, non-numeric or non-finite cell, negative
        pressure, contraction not a fraction (the message gives the line number), too few
        rows.
    """
    where = str(path)
    try:
        with open(path, encoding='utf-8-sig', newline='') as fh:
            lines = fh.read().splitlines()
    except FileNotFoundError:
        raise CharacterizationError(f'{where}: characterization file not found') from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CharacterizationError(f'{where}: cannot read the file ({exc})') from None

    header = None
    samples = []
    for lineno, line in enumerate(lines, start=1):
        text = line.strip()
        if not text or text.startswith('#'):
            continue
        cells = [c.strip() for c in next(csv.reader([text]))]
        if header is None:
            header = [c.lower() for c in cells]
            columns = _header_columns(header, where, lineno)
            continue
        if len(cells) != len(header):
            raise CharacterizationError(
                f'{where}: line {lineno}: expected {len(header)} '
                f'cells ({",".join(header)}), got {len(cells)}'
            )
        row = []
        for name, index, scale in columns:
            cell = cells[index]
            if not cell:
                raise CharacterizationError(f'{where}: line {lineno}, column {name!r}: empty cell')
            try:
                value = float(cell)
            except ValueError:
                raise CharacterizationError(
                    f'{where}: line {lineno}, column {name!r}: {cell!r} is not a number'
                ) from None
            if not math.isfinite(value):
                raise CharacterizationError(
                    f'{where}: line {lineno}, column {name!r}: non-finite value {cell!r}'
                )
            row.append(value * scale)
        if row[0] < 0.0:
            raise CharacterizationError(
                f'{where}: line {lineno}, column {columns[0][0]!r}: pressure '
                f'{cells[columns[0][1]]} is below 0; the file must hold gauge pressures '
                '(0 = vented), so subtract the atmospheric pressure from absolute readings'
            )
        if abs(row[1]) > 1.0:
            raise CharacterizationError(
                f'{where}: line {lineno}, column {columns[1][0]!r}: contraction {row[1]!r} is '
                'not a fraction in [-1, 1]; name the column contraction_pct for percent'
            )
        samples.append(row)
    if header is None:
        raise CharacterizationError(
            f'{where}: no header line; expected a header such as '
            'pressure_kpa,contraction_pct,force_n'
        )
    if len(samples) < min_rows:
        purpose = f' for {rows_for}' if rows_for else ''
        raise CharacterizationError(
            f'{where}: need at least {min_rows} data rows{purpose}, got {len(samples)}'
        )
    data = np.array(samples, dtype=float)
    return Characterization(
        pressure_pa=data[:, 0], contraction=data[:, 1], force_n=data[:, 2], source=where
    )


def _header_columns(header, where, lineno):
    """Return ``[(name, index, scale)]`` for pressure, contraction, force."""
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise CharacterizationError(
            f'{where}: line {lineno}: duplicate column(s) {", ".join(dup)}'
        )
    columns = []
    for quantity, accepted in (
        ('pressure', PRESSURE_COLUMNS),
        ('contraction', CONTRACTION_COLUMNS),
        ('force', FORCE_COLUMNS),
    ):
        present = [h for h in header if h in accepted]
        if len(present) != 1:
            problem = (
                'no ' + quantity + ' column'
                if not present
                else 'more than one ' + quantity + ' column (' + ', '.join(present) + ')'
            )
            hint = ''
            if len(header) == 1 and any(sep in header[0] for sep in ';\t'):
                hint = '; the file must be comma-separated'
            raise CharacterizationError(
                f'{where}: line {lineno}: {problem}; expected exactly one of '
                f'{", ".join(accepted)}; found columns: {", ".join(header)}{hint}'
            )
        columns.append((present[0], header.index(present[0]), accepted[present[0]]))
    return columns


def write_characterization_csv(path, pressure_pa, contraction, force_n, comment=None):
    """Write samples (Pa, fraction, N) as a CSV file readable by the loader.

    Parameters
    ----------
    path : str or os.PathLike
        Output file (overwritten).
    pressure_pa, contraction, force_n : array_like, shape (n,)
        Samples in SI units; written with full precision (``repr``).
    comment : str, optional
        Written first, each line prefixed with ``# ``.

    Raises
    ------
    InputError
        If the arrays are not equal-length 1-D finite.
    """
    x, y, f = as_samples(pressure_pa, contraction, force_n)
    with open(path, 'w', encoding='utf-8', newline='') as fh:
        if comment:
            for line in str(comment).splitlines():
                fh.write(f'# {line}'.rstrip() + '\n')
        fh.write('pressure_pa,contraction,force_n\n')
        for row in zip(x.tolist(), y.tolist(), f.tolist(), strict=True):
            fh.write(','.join(repr(v) for v in row) + '\n')
