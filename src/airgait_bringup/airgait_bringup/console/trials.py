"""Recorded trials on disk: one folder per trial with its bag, notes and report.

``<trials_dir>/<UTC time>-<name>/`` holds ``bag/`` (rosbag2 MCAP, every topic of the
graph, written by :class:`airgait_bringup.bag.BagRecorder`), ``trial.json`` (name,
notes, times, and the report's figures or why there are none) and ``report/`` (what
``airgait report BAG --ramp 0 --settle-cycles 0`` writes: ``metrics.json``,
``excursion.png``, ``trace.csv``).  The whole recording is evaluated: the operator
chose when it starts and stops.
"""

import datetime
import json
import os
import re

from airgait_common.errors import InputError

#: What a trial name may hold (it becomes part of a folder name).
NAME_PATTERN = re.compile(r'^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$')
#: Longest accepted notes (characters).
MAX_NOTES = 4000
#: The report settings: the whole recording (see the module docstring).
REPORT_RAMP_S = 0.0
REPORT_SETTLE_CYCLES = 0.0
META = 'trial.json'


def check_name(name) -> str:
    """The trial name with spaces as ``_``; raise InputError with the rule if it breaks it."""
    if not isinstance(name, str):
        raise InputError('trial name: expected text')
    name = name.strip().replace(' ', '_')
    if not NAME_PATTERN.match(name):
        raise InputError(
            'trial name: 1-64 letters, digits, ".", "_" or "-", starting with '
            f'a letter or digit (got {name!r})'
        )
    return name


def check_notes(notes) -> str:
    """The notes as text; raise InputError if they are not text or too long."""
    if notes is None:
        return ''
    if not isinstance(notes, str):
        raise InputError('notes: expected text')
    if len(notes) > MAX_NOTES:
        raise InputError(f'notes: at most {MAX_NOTES} characters (got {len(notes)})')
    return notes


def new_folder(root: str, name: str, now=None) -> str:
    """Create and return ``<root>/<UTC time>-<name>`` (refuses an existing one)."""
    now = now or datetime.datetime.now(datetime.UTC)
    folder = os.path.join(root, f'{now:%Y%m%d-%H%M%S}-{check_name(name)}')
    os.makedirs(folder, exist_ok=False)
    return folder


def write_meta(folder: str, meta: dict) -> None:
    """Write ``trial.json`` atomically (a reader never sees half a file)."""
    tmp = os.path.join(folder, META + '.tmp')
    with open(tmp, 'w', encoding='utf-8') as handle:
        json.dump(meta, handle, indent=2, sort_keys=True)
    os.replace(tmp, os.path.join(folder, META))


def read_meta(folder: str):
    """``trial.json`` of a folder, or None if it has none or it is unreadable."""
    try:
        with open(os.path.join(folder, META), encoding='utf-8') as handle:
            meta = json.load(handle)
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) else None


def list_trials(root: str) -> list:
    """Every trial under ``root``, newest first, each its ``trial.json`` plus ``id``."""
    try:
        names = sorted(os.listdir(root), reverse=True)
    except OSError:
        return []
    out = []
    for entry in names:
        meta = read_meta(os.path.join(root, entry))
        if meta is not None:
            meta['id'] = entry
            meta['has_figure'] = os.path.isfile(
                os.path.join(root, entry, 'report', 'excursion.png')
            )
            out.append(meta)
    return out


def trial_path(root: str, trial_id: str, *parts: str):
    """A file of a listed trial, or None if the id or the parts leave ``root``."""
    if not isinstance(trial_id, str) or '/' in trial_id or trial_id.startswith('.'):
        return None
    base = os.path.realpath(root)
    path = os.path.realpath(os.path.join(base, trial_id, *parts))
    if not path.startswith(base + os.sep) or not os.path.isfile(path):
        return None
    return path


def make_report(folder: str) -> dict:
    """Evaluate ``<folder>/bag`` as ``airgait report`` does; return the figures.

    Returns
    -------
    dict
        ``{'hip': {'rmse_deg', 'time_shift_ms', 'peak_excursion_error_pct'}, 'knee': ...,
        'period_s', 'cycles_evaluated', 'peak_pressure_pa', 'mode'}``, or ``{'error': why}``
        when the bag cannot be evaluated (too short, nothing commanded, ...).
    """
    from airgait_bringup.report import ReportError, load, summarize_recording, write_report

    bag = os.path.join(folder, 'bag')
    try:
        data, period, info = load(bag)
        metrics = summarize_recording(data, period, REPORT_RAMP_S, REPORT_SETTLE_CYCLES)
    except (ReportError, InputError, ValueError, IndexError, OSError) as exc:
        return {'error': str(exc)}
    except Exception as exc:  # noqa: BLE001 - rosbags raises its own errors for bad bags
        return {'error': f'cannot read the bag: {type(exc).__name__}: {exc}'}
    write_report(os.path.join(folder, 'report'), data, period, info, metrics, folder)
    figures = {
        key: metrics[key]
        for key in ('period_s', 'cycles_evaluated', 'peak_pressure_pa', 'control_steps')
    }
    figures['mode'] = info.get('mode')
    for joint in ('hip', 'knee'):
        figures[joint] = {
            key: metrics[joint][key]
            for key in ('rmse_deg', 'time_shift_ms', 'peak_excursion_error_pct')
        }
    return figures
