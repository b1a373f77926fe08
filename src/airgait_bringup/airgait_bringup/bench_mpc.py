"""`airgait bench`: what mode mpc's control step costs along a walk (ROS-free)."""

import time

import numpy as np

from airgait_bringup.bench_timing import stats


def mpc_costs(config, plan):
    """Wall and CPU time of mode mpc's command() along a 1 s-cycle walk (µs).

    The states are those of a real walk (the harness with the bridge's rules and the live
    graph's timing, 5 % muscle hysteresis), so the solver meets the active sets it meets
    in use; the first cycle (start ramp) warms up and is left out.
    """
    from airgait_bringup.experiment import loop_options, make_law
    from airgait_sim.harness import run_closed_loop

    law, plant, params = make_law(
        config, 'mpc', seed=1, sim_overrides={'hysteresis_fraction': 0.05}
    )
    dt = 1.0 / float(params['rate_hz'])
    warm = int(round(1.0 / dt))
    wall, cpu, solve, iters = [], [], [], []
    command = law.command

    def timed(*args):
        t0, c0 = time.perf_counter(), time.thread_time()
        out = command(*args)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        solve.append(law.last.solve_time_s)
        iters.append(law.last.iterations)
        return out

    law.command = timed
    run_closed_loop(
        law,
        plant,
        (warm + plan.mpc_calls) * dt,
        period_s=1.0,
        control_rate_hz=float(params['rate_hz']),
        **loop_options({'config_dir': config}),
    )
    us = 1e6
    return {
        'step_us': stats(np.array(wall[warm:]) * us),
        'step_cpu_us': stats(np.array(cpu[warm:]) * us),
        'solve_us': stats(np.array(solve[warm:]) * us),
        'iterations': stats(iters[warm:]),
        'fallbacks': int(law.fallbacks),
        'steps': len(wall[warm:]),
    }
