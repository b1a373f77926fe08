"""`airgait experiment --compare-live`: whether the harness predicts the live graph.

Each condition (controller × gait cycle) walks ``--runs`` times on the offline harness
(the bridge's rules and the live timing profile, one timing seed per run) and ``--runs``
times on the live ROS graph (gait_reference, couple_controller and sim_plant as
processes, as ``airgait demo`` runs them), with the same ramp, settling cycle and
evaluated cycles.  The table gives the median RMSE per joint of each loop and their
difference; the harness predicts the live graph where the difference is within
:data:`AGREEMENT_DEG`.
"""

import json
import os
import statistics

#: Conditions compared when none are named.
DEFAULT_CONDITIONS = (('couple', 2.0), ('couple', 1.0), ('couple_plan', 1.0))
#: Largest difference of the median RMSE (deg) taken as agreement.
AGREEMENT_DEG = 0.5


def parse_conditions(items):
    """``['couple:2', ...]`` -> ``[('couple', 2.0), ...]`` (default :data:`DEFAULT_CONDITIONS`)."""
    from airgait_bringup.experiment import CONTROLLERS
    from airgait_bringup.results import ToolError

    if not items:
        return list(DEFAULT_CONDITIONS)
    out = []
    for item in items:
        name, _, cycle = item.partition(':')
        if name not in CONTROLLERS:
            raise ToolError(
                f'--compare-live {item!r}: controller must be one of {", ".join(CONTROLLERS)}'
            )
        try:
            period = float(cycle)
        except ValueError:
            raise ToolError(
                f'--compare-live {item!r}: write CONTROLLER:CYCLE_S, e.g. couple:2'
            ) from None
        if not 0.5 <= period <= 10.0:
            raise ToolError(f'--compare-live {item!r}: the cycle must lie in 0.5..10 s')
        out.append((name, period))
    return out


def _ramp_s(config):
    from airgait_common.param_spec import node_parameters

    return node_parameters(config, 'gait_reference')['ramp_time_s']


def harness_rmse(config, controller, period, runs, cycles, timing=None):
    """Hip and knee RMSE (deg) of ``runs`` harness walks, one timing seed each."""
    from airgait_bringup.experiment import loop_options, make_law
    from airgait_sim.harness import run_closed_loop

    ramp = _ramp_s(config)
    results = []
    for run in range(runs):
        law, plant, params = make_law(config, controller, seed=1)
        spec = {'config_dir': config, 'timing': timing, 'timing_seed': run}
        trace = run_closed_loop(
            law,
            plant,
            ramp + (1 + cycles) * period,
            period_s=period,
            ramp_time_s=ramp,
            control_rate_hz=params['rate_hz'],
            **loop_options(spec),
        )
        m = trace.metrics(settle_cycles=1)
        results.append((m['hip']['rmse_deg'], m['knee']['rmse_deg']))
    return results


def live_rmse(out_dir, controller, period, runs, cycles, log=print):
    """Hip and knee RMSE (deg) of ``runs`` walks on the live graph."""
    from airgait_bringup.demo import run_live, summarize
    from airgait_bringup.experiment import CONTROLLERS

    results = []
    for run in range(runs):
        folder = os.path.join(out_dir, f'{controller}_{period:g}s_live{run}')
        os.makedirs(folder, exist_ok=True)
        overrides = {
            'couple_controller': dict(CONTROLLERS[controller]),
            'gait_reference': {'period_s': period},
        }
        data, per, ramp = run_live(folder, cycles=cycles, overrides=overrides, log=lambda *_: None)
        m = summarize(data, per, ramp)
        results.append((m['hip']['rmse_deg'], m['knee']['rmse_deg']))
        log(
            f'  live {controller} {period:g} s run {run + 1}/{runs}: hip '
            f'{results[-1][0]:.2f}, knee {results[-1][1]:.2f} deg'
        )
    return results


def compare(config, conditions, runs, cycles, out_dir, timing=None, log=print):
    """Rows ``{controller, period_s, harness, live, median_*, diff_*, agree}``."""
    rows = []
    for controller, period in conditions:
        log(f'{controller} at {period:g} s: {runs} harness runs')
        harness = harness_rmse(config, controller, period, runs, cycles, timing)
        log(f'{controller} at {period:g} s: {runs} live runs')
        live = live_rmse(out_dir, controller, period, runs, cycles, log)
        row = {'controller': controller, 'period_s': period, 'harness': harness, 'live': live}
        for i, joint in enumerate(('hip', 'knee')):
            h = statistics.median(r[i] for r in harness)
            v = statistics.median(r[i] for r in live)
            row[f'harness_{joint}_deg'], row[f'live_{joint}_deg'] = h, v
            row[f'diff_{joint}_deg'] = h - v
        row['agree'] = all(abs(row[f'diff_{j}_deg']) <= AGREEMENT_DEG for j in ('hip', 'knee'))
        rows.append(row)
    return rows


def format_rows(rows):
    """The comparison as a text table."""
    lines = [
        f'{"condition":<18} | {"harness hip/knee":>17} | {"live hip/knee":>15} | '
        f'{"diff hip/knee":>15} | agree (<= {AGREEMENT_DEG:g} deg)'
    ]
    for r in rows:
        lines.append(
            f'{r["controller"] + " " + format(r["period_s"], "g") + " s":<18} | '
            f'{r["harness_hip_deg"]:7.2f} / {r["harness_knee_deg"]:6.2f} | '
            f'{r["live_hip_deg"]:6.2f} / {r["live_knee_deg"]:6.2f} | '
            f'{r["diff_hip_deg"]:+6.2f} / {r["diff_knee_deg"]:+6.2f} | '
            f'{"yes" if r["agree"] else "NO"}'
        )
    return '\n'.join(lines)


def main(args, out_dir):
    """Entry point of ``airgait experiment --compare-live``."""
    from airgait_bringup.experiment import describe_loop
    from airgait_common.config_files import config_dir

    config = config_dir()
    conditions = parse_conditions(args.compare_live)
    loop = describe_loop(config, args.timing)
    print(
        f'harness loop: {loop}\nlive loop: gait_reference, couple_controller, sim_plant '
        f'as processes (the same safety.yaml)'
    )
    rows = compare(config, conditions, args.runs, args.cycles, out_dir, args.timing)
    text = format_rows(rows)
    print(f'median RMSE over {args.runs} runs per loop (deg):\n{text}')
    with open(os.path.join(out_dir, 'compare_live.json'), 'w', encoding='utf-8') as f:
        json.dump(
            {'loop': loop, 'runs': args.runs, 'cycles': args.cycles, 'rows': rows}, f, indent=2
        )
    with open(os.path.join(out_dir, 'compare_live.txt'), 'w', encoding='utf-8') as f:
        f.write(f'harness loop: {loop}\n{text}\n')
    print(f'wrote {out_dir}')
    return 0
