"""`airgait experiment --robustness / --vent`: model errors and a vent mid-walk.

Robustness
    Each controller at the 1 s and 2 s cycles on legs the controllers' model gets wrong in
    different ways (:data:`BODIES`), in the loop of ``airgait experiment`` (muscle
    hysteresis, hw_bridge's safety rules): ``robustness.txt`` / ``robustness.json``.

Vent
    Each controller walks, and after :data:`VENT_AFTER_CYCLES` cycles commands nothing for
    80 ms (a stalled graph: the bridge's watchdog vents all six muscles, and the
    controller knows its regulators are empty when it resumes, as couple_controller's
    idle does).  Reported: the steady RMSE (mean of the two cycles before), and the RMSE
    of each of the two cycles after the one the vent falls in.
"""

import json
import os

import numpy as np

#: Bodies of the robustness table: mismatch factors of the simulated leg.
BODIES = {
    'mass and inertia +20 %': {'mass_factor': 1.2, 'inertia_factor': 1.2},
    # The end stops' damping scaled with the mass: the shipped one is too stiff for the
    # 1 ms plant step on a leg 20 % lighter (LegPlant refuses it).
    'mass and inertia -20 %': {
        'mass_factor': 0.8,
        'inertia_factor': 0.8,
        'end_stop_damping_factor': 0.8,
    },
    'muscle force -10 %': {'muscle_force_factor': 0.9},
    'exact body': {'mass_factor': 1.0, 'inertia_factor': 1.0, 'muscle_force_factor': 1.0},
}
ROBUSTNESS_PERIODS_S = (1.0, 2.0)
VENT_S = 0.08
VENT_AFTER_CYCLES = 4
#: Target of the predictive controller: the cycle after the vent's within this of steady.
TARGET_VENT_RECOVERY_DEG = 0.5


class VentingLaw:
    """Wraps a law: from ``start_s`` for ``duration_s`` it commands nothing (vent).

    While venting, the commands are the vent pressure (what the bridge's watchdog writes);
    on resuming, the law is reset and told its regulators were vented, as
    couple_controller does after an idle.
    """

    def __init__(self, law, start_s, duration_s, clock, vent_pa=0.0):
        self.law = law
        self.start_s, self.end_s = start_s, start_s + duration_s
        self._clock = clock
        self._vent = vent_pa
        self._venting = False

    def __getattr__(self, name):
        return getattr(self.law, name)

    def reset(self):
        """Reset the wrapped law."""
        self.law.reset()

    def command(self, dt, reference, measured):
        """The wrapped law's command, or the vent pressure inside the window."""
        t = self._clock()
        if self.start_s <= t < self.end_s:
            self._venting = True
            out = self.law.command(dt, reference, measured)
            return out._replace(pressures=(self._vent,) * 6, clamped=(False,) * 6)
        if self._venting:
            self._venting = False
            if hasattr(self.law, 'reset_regulators'):
                self.law.reset_regulators(self._vent)
            self.law.reset()
        return self.law.command(dt, reference, measured)


def _per_cycle_rmse(trace, period, first, count):
    t = trace.t - trace.t[0]
    out = []
    for c in range(first, first + count):
        sel = (t >= trace.ramp_s + c * period) & (t < trace.ramp_s + (c + 1) * period)
        err = np.degrees(trace.data[sel][:, 1:3] - trace.data[sel][:, 3:5])
        out.append(np.sqrt(np.mean(err**2, axis=0)))
    return np.array(out)


def run_vent(config_dir, controller, period_s, *, seed=1, sim_overrides=None, loop=None):
    """One controller through an 80 ms vent mid-walk; return its summary.

    ``loop``: as for :func:`airgait_bringup.speed.run_speed_change`.
    """
    from airgait_bringup.experiment import loop_options, make_law
    from airgait_sim.harness import run_closed_loop

    law, plant, params = make_law(config_dir, controller, seed, sim_overrides=sim_overrides)
    ramp = period_s
    # Mid-swing of the cycle after VENT_AFTER_CYCLES steady ones.
    start = ramp + (VENT_AFTER_CYCLES + 0.6) * period_s
    vented = VentingLaw(law, start, VENT_S, lambda: plant.t)
    duration = ramp + (VENT_AFTER_CYCLES + 3) * period_s
    trace = run_closed_loop(
        vented,
        plant,
        duration,
        period_s=period_s,
        ramp_time_s=ramp,
        control_rate_hz=params['rate_hz'],
        **loop_options({'config_dir': config_dir, **(loop or {})}),
    )
    cycles = _per_cycle_rmse(trace, period_s, 0, VENT_AFTER_CYCLES + 3)
    steady = cycles[VENT_AFTER_CYCLES - 2 : VENT_AFTER_CYCLES].mean(axis=0)
    after = cycles[VENT_AFTER_CYCLES + 1 : VENT_AFTER_CYCLES + 3]
    return {
        'controller': controller,
        'period_s': period_s,
        'steady_rmse_deg': steady.tolist(),
        'vent_cycle_rmse_deg': cycles[VENT_AFTER_CYCLES].tolist(),
        'next_cycles_rmse_deg': after.tolist(),
        'recovered_within_one_cycle': bool(np.all(after[0] <= steady + TARGET_VENT_RECOVERY_DEG)),
    }


def main(args, out_dir, controllers, sim_overrides, settings):
    """The robustness table and/or the vent runs; write and print."""
    from airgait_bringup.experiment import run_sweep
    from airgait_common.config_files import config_dir as shipped_config_dir

    config = shipped_config_dir()
    result = {'settings': settings}
    lines = []
    if args.robustness:
        table = []
        for body, factors in BODIES.items():
            over = dict(sim_overrides or {}, **factors)
            rows = run_sweep(
                controllers,
                ROBUSTNESS_PERIODS_S,
                cycles=args.cycles,
                seed=args.seed,
                plot=False,
                progress=not args.quiet,
                sim_overrides=over,
                jobs=args.jobs,
                timing=args.timing,
                timing_seed=args.timing_seed,
                ideal=args.ideal_loop,
            )
            for r in rows:
                r['body'] = body
            table.extend(rows)
        head = f'{"body":<34} {"controller":<12} {"cycle":>5} | {"hip":>6} {"knee":>6} deg'
        lines += ['robustness (RMSE):', head, '-' * len(head)]
        for r in table:
            lines.append(
                f'{r["body"]:<34} {r["controller"]:<12} {r["period_s"]:>5g} | '
                f'{r["hip_rmse_deg"]:6.2f} {r["knee_rmse_deg"]:6.2f}'
            )
        result['robustness'] = table
    if args.vent:
        vents = []
        lines.append(f'80 ms vent after {VENT_AFTER_CYCLES} cycles (RMSE hip / knee, deg):')
        for period in tuple(args.periods or (1.0, 2.0)):
            for controller in controllers:
                v = run_vent(
                    config,
                    controller,
                    period,
                    seed=args.seed,
                    sim_overrides=sim_overrides,
                    loop={
                        'timing': args.timing,
                        'timing_seed': args.timing_seed,
                        'ideal': args.ideal_loop,
                    },
                )
                vents.append(v)
                s, n = v['steady_rmse_deg'], v['next_cycles_rmse_deg']
                lines.append(
                    f'  {controller:<12} {period:g} s: steady {s[0]:.2f} / {s[1]:.2f}, vent '
                    f'cycle {v["vent_cycle_rmse_deg"][0]:.2f} / {v["vent_cycle_rmse_deg"][1]:.2f}'
                    f', next {n[0][0]:.2f} / {n[0][1]:.2f}, then {n[1][0]:.2f} / '
                    f'{n[1][1]:.2f}  [{"met " if v["recovered_within_one_cycle"] else "MISS"}]'
                )
        result['vent'] = vents
    text = '\n'.join(lines)
    print(text)
    with open(os.path.join(out_dir, 'robustness.txt'), 'w', encoding='utf-8') as f:
        f.write(text + '\n')
    with open(os.path.join(out_dir, 'robustness.json'), 'w', encoding='utf-8') as f:
        json.dump(result, f, indent=2)
    print(f'wrote {out_dir}')
    return 0
