"""`airgait stalls --harness`: the controller silent on purpose, on the offline harness.

The harness (shipped safety rules and live timing) walks the shipped controller at the
2 s cycle: one gait period of start ramp, then :data:`CYCLES` cycles.  In each run the
controller neither samples nor commands for one silence (``--silences``, ms) starting at
one walk time (``--at``, s from the start of the ramp): the bridge holds, then ramps the
muscles towards safe, and the law commands again on the next sample.  For every silence
and start the table gives the range of the per-cycle RMSE (deg, hip / knee) from the
silence's cycle to the last, the worst of the last two cycles, and any e-stop; the first
row is the walk without a silence.  ``--law key=value`` replaces a couple_controller
parameter (``saturation_min_gain=1`` runs the law with its feedback gain fixed).
Deterministic for a seed: the figures are the loop's, not this machine's.
"""

import argparse
import math

CYCLES = 8
SILENCES_MS = (60.0, 100.0, 150.0, 200.0)
STARTS_S = (7.0, 7.5, 8.0, 8.5)


def walk(silence_s, at_s, *, period_s=2.0, seed=1, law_overrides=None, config_dir=None):
    """One walk; per-cycle RMSE (deg) of the cycles after the ramp, and the e-stop reason.

    Returns
    -------
    dict
        ``hip``, ``knee`` (lists, one value per cycle), ``estop`` (str or None),
        ``watchdog_trips`` (int).
    """
    from airgait_bringup.demo import cycle_rmse_deg
    from airgait_common.config_files import config_dir as shipped_config_dir
    from airgait_sim.harness import build, run_closed_loop

    cfg = config_dir or shipped_config_dir()
    law, plant, params = build(cfg, seed=seed, law_overrides=dict(law_overrides or {}))
    stalls = [(at_s, at_s + silence_s)] if silence_s > 0.0 else []
    trace = run_closed_loop(
        law,
        plant,
        period_s * (CYCLES + 1),
        period_s=period_s,
        ramp_time_s=period_s,
        control_rate_hz=params['rate_hz'],
        timing_seed=0,
        stalls=stalls,
    )
    d = trace.data
    keep = d[:, 0] - d[0, 0] >= period_s
    cycles = cycle_rmse_deg(d[keep, 0], d[keep, 1:3], d[keep, 3:5], period_s)
    return {
        'hip': cycles['hip'],
        'knee': cycles['knee'],
        'estop': trace.loop['estop'],
        'watchdog_trips': trace.loop['watchdog_trips'],
    }


def sweep(silences_ms=SILENCES_MS, starts_s=STARTS_S, *, log=None, **walk_options):
    """Every silence at every start, and the walk without one (``(0, None)``).

    Returns
    -------
    dict
        ``{(silence_ms, start_s): walk result}``.
    """
    period_s = walk_options.get('period_s', 2.0)
    for at in starts_s:
        if not (math.isfinite(at) and period_s <= at < period_s * (CYCLES + 1)):
            raise ValueError(
                f'--at {at} s: must fall in the walk after the ramp '
                f'({period_s:g}-{period_s * (CYCLES + 1):g} s)'
            )
    results = {(0.0, None): walk(0.0, 0.0, **walk_options)}
    for silence in silences_ms:
        for at in starts_s:
            results[(silence, at)] = walk(silence * 1e-3, at, **walk_options)
            if log:
                log(f'silent {silence:.0f} ms at {at:.2f} s: done')
    return results


def _cell(result, period_s, at_s):
    if result['estop']:
        return 'e-stop'
    first = 0 if at_s is None else int((at_s - period_s) // period_s)
    hip, knee = result['hip'][first:], result['knee'][first:]
    return (
        f'{min(hip):.1f}-{max(hip):.1f} / {min(knee):.1f}-{max(knee):.1f}'
        f' [{max(hip[-2:]):.1f}/{max(knee[-2:]):.1f}]'
    )


def table(results, period_s=2.0):
    """The results as text: a row per silence, a column per start."""
    starts = sorted({at for _, at in results if at is not None})
    width = 27
    head = 'silent | ' + ' '.join(f'at {at:.2f} s'.ljust(width) for at in starts)
    lines = [head.rstrip()]
    base = results[(0.0, None)]
    lines.append(f'  none | {_cell(base, period_s, None)}')
    for silence in sorted({s for s, at in results if at is not None}):
        cells = [_cell(results[(silence, at)], period_s, at).ljust(width) for at in starts]
        lines.append(f'{silence:3.0f} ms | ' + ' '.join(cells).rstrip())
    lines.append(
        'per-cycle RMSE, deg, hip / knee: range from the silent cycle to the last '
        f'[worst of the last two]; {CYCLES} cycles after a {period_s:g} s ramp'
    )
    for (silence, at), result in sorted(results.items(), key=lambda kv: (kv[0][0], kv[0][1] or 0)):
        if result['estop'] and at is not None:
            lines.append(f'e-stop, silent {silence:.0f} ms at {at:.2f} s: {result["estop"]}')
    return '\n'.join(lines)


def positive_numbers(text, name):
    """Comma-separated positive finite numbers (an option's value), or an argparse error."""
    try:
        values = [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{name}: expected numbers separated by commas') from None
    if not values or not all(math.isfinite(v) and v > 0.0 for v in values):
        raise argparse.ArgumentTypeError(f'{name}: expected positive numbers, got {text!r}')
    return values


def law_overrides(pairs):
    """``key=value`` strings to couple_controller parameter overrides (numbers as float)."""
    out = {}
    for pair in pairs or ():
        key, sep, value = pair.partition('=')
        if not sep or not key.strip():
            raise ValueError(f'--law {pair!r}: expected key=value')
        try:
            out[key.strip()] = float(value)
        except ValueError:
            out[key.strip()] = value.strip()
    return out


def add_arguments(parser):
    """The options of ``airgait stalls --harness``."""
    parser.add_argument(
        '--silences',
        type=lambda s: positive_numbers(s, '--silences'),
        default=list(SILENCES_MS),
        help='--harness: silences of the controller, ms, comma-separated',
    )
    parser.add_argument(
        '--at',
        type=lambda s: positive_numbers(s, '--at'),
        default=list(STARTS_S),
        help='--harness: walk times at which a silence begins, s, comma-separated',
    )
    parser.add_argument('--seed', type=int, default=1, help='--harness: plant noise seed')
    parser.add_argument(
        '--law',
        action='append',
        metavar='KEY=VALUE',
        help='--harness: a couple_controller parameter for the run (repeatable)',
    )


def main(args):
    """Run the sweep and print the table; 2 on a bad option."""
    from airgait_common.errors import ConfigError

    try:
        overrides = law_overrides(args.law)
        results = sweep(args.silences, args.at, seed=args.seed, law_overrides=overrides, log=print)
    except (ValueError, ConfigError) as exc:
        print(f'airgait stalls --harness: {exc}')
        return 2
    print(table(results))
    return 0
