"""Shared helpers for the benchmark scripts (timing, the paper's system, baselines)."""

from __future__ import annotations

import os
import platform
import statistics
import time

import numpy as np
import scipy.linalg


def machine() -> str:
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, NumPy {np.__version__}"


def median_call_time(fn, calls: int = 2000, warmup: int = 50) -> float:
    """Median wall time of one call, in seconds (each call timed on its own)."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def best_time(fn, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def hcs_hnorm(x, G, P, tol=1e-6, max_iter=20):
    """Baseline: what the HCS Toolbox's ``hnorm`` does -- bisection on s with one
    ``scipy.linalg.expm`` per iteration, tolerance ``tol`` on s, at most ``max_iter`` iterations
    (the bracket search counts towards them)."""
    def f(s):
        y = scipy.linalg.expm(-s * G) @ x
        return float(y @ P @ y) - 1.0

    f0 = f(0.0)
    if f0 == -1.0:
        return 0.0
    lo, hi = (0.0, 1.0) if f0 > 0 else (-1.0, 0.0)
    it = 0
    while f(hi if f0 > 0 else lo) * (1 if f0 > 0 else -1) > 0 and it < max_iter:
        if f0 > 0:
            lo, hi = hi, 2 * hi
        else:
            lo, hi = 2 * lo, lo
        it += 1
    while hi - lo > tol and it < max_iter:
        mid = 0.5 * (lo + hi)
        if f(mid) > 0:
            lo = mid
        else:
            hi = mid
        it += 1
    return float(np.exp(0.5 * (lo + hi)))


def reference_norm(x, G, P, iters=120):
    """Tight expm bisection (independent of homatt) used to measure both solvers' errors."""
    def f(s):
        y = scipy.linalg.expm(-s * G) @ x
        return float(y @ P @ y) - 1.0

    lo, hi = -60.0, 60.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if f(mid) > 0:
            lo = mid
        else:
            hi = mid
    return float(np.exp(0.5 * (lo + hi)))


def paper_design():
    from homatt import design_attitude
    from homatt.experiments import constants as paper

    return design_attitude(paper.MU, paper.K1, paper.K2, paper.EPSILON)
