"""Timing helpers of `airgait bench`: per-call timings and their statistics."""

import time

import numpy as np


def stats(values):
    """Median, p99, min, max and count of ``values`` (NaN when empty)."""
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        nan = float('nan')
        return {'median': nan, 'p99': nan, 'min': nan, 'max': nan, 'n': 0}
    return {
        'median': float(np.median(a)),
        'p99': float(np.percentile(a, 99)),
        'min': float(a.min()),
        'max': float(a.max()),
        'n': int(a.size),
    }


def per_call_us(fn, args_list, calls):
    """Time ``fn(*args)`` call by call (cycling through ``args_list``); µs per call."""
    clock = time.perf_counter_ns
    out = np.empty(calls)
    k = len(args_list)
    for i in range(min(calls, 200)):  # warm caches and branch predictors
        fn(*args_list[i % k])
    for i in range(calls):
        args = args_list[i % k]
        t0 = clock()
        fn(*args)
        out[i] = clock() - t0
    return out * 1e-3
