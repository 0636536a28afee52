"""Shared helpers for the benchmark: timing, the paper's system, and baselines written without homatt.

The baselines are independent implementations (NumPy/SciPy, one call at a time), so a ratio
against them measures what homatt's compiled engine buys, not homatt against itself.
"""

from __future__ import annotations

import os
import platform
import statistics
import time

import numpy as np
import scipy.linalg
import scipy.optimize
from scipy.spatial.transform import Rotation


def machine() -> str:
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
            f"{platform.python_version()}, NumPy {np.__version__}")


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
    """Tight expm bisection (independent of homatt) used to measure the solvers' errors."""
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


class PlainPythonLoop:
    """The paper's closed loop (u_hom, torque law, RKMK4, 1 ms hold) written as a user would
    without homatt: one state, one step at a time, NumPy and SciPy per call (Rotation for Exp
    and Log, brentq for the homogeneous norm of the diagonal generator)."""

    def __init__(self, design, inertia, reference_arrays, dt=1e-3):
        self.g = np.diag(design.G_d).copy()
        self.P = np.array(design.P)
        self.K = np.array(design.K)
        self.mu = design.mu
        self.J = np.array(inertia)
        self.Ji = np.linalg.inv(self.J)
        self.R_d, self.w_d, self.dw_d = reference_arrays  # on the half-step grid
        self.dt = dt

    def norm(self, xi):
        def f(s):
            y = np.exp(-s * self.g) * xi
            return y @ self.P @ y - 1.0

        if not xi.any():
            return 0.0, np.zeros(6)
        s = scipy.optimize.brentq(f, -50.0, 50.0, xtol=1e-14)
        return np.exp(s), np.exp(-s * self.g) * xi

    def torque(self, R, w, k):
        Rd, wd, dwd = self.R_d[2 * k], self.w_d[2 * k], self.dw_d[2 * k]
        theta = Rotation.from_matrix(R @ Rd.T).as_rotvec()
        xi = np.concatenate([theta, Rd @ (w - wd)])
        r, y = self.norm(xi)
        u = r ** (1 + self.mu) * (self.K @ y)
        return self.J @ (Rd.T @ u - np.cross(wd, w) + dwd) + np.cross(w, self.J @ w)

    @staticmethod
    def jr_inv(s, v):
        t = np.linalg.norm(s)
        c = 1 / 12 if t < 1e-4 else (1 - 0.5 * t / np.tan(0.5 * t)) / t**2
        return v + 0.5 * np.cross(s, v) + c * np.cross(s, np.cross(s, v))

    def run(self, R, w, steps):
        h = self.dt
        for k in range(steps):
            M = self.torque(R, w, k)
            acc = lambda v: self.Ji @ (M - np.cross(v, self.J @ v))  # noqa: E731
            k1 = acc(w)
            w2 = w + 0.5 * h * k1
            s2 = self.jr_inv(0.5 * h * w, w2)
            k2 = acc(w2)
            w3 = w + 0.5 * h * k2
            s3 = self.jr_inv(0.5 * h * s2, w3)
            k3 = acc(w3)
            w4 = w + h * k3
            s4 = self.jr_inv(h * s3, w4)
            k4 = acc(w4)
            R = R @ Rotation.from_rotvec(h / 6 * (w + 2 * s2 + 2 * s3 + s4)).as_matrix()
            w = w + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return R, w


def _spin(stop):
    x = 0.0
    while not stop.is_set():
        for i in range(100000):
            x += i ** 0.5


class busy_neighbour:
    """``with busy_neighbour(on):`` a CPU-bound process beside the block when ``on`` (the figures of a
    shared machine); prints which."""

    def __init__(self, on: bool):
        import multiprocessing
        self.stop = multiprocessing.Event()
        self.process = multiprocessing.Process(target=_spin, args=(self.stop,), daemon=True) if on else None

    def __enter__(self):
        if self.process:
            self.process.start()
        print(f"neighbour process: {'busy' if self.process else 'none'}")
        return self

    def __exit__(self, *exc):
        if self.process:
            self.stop.set()
            self.process.join()
        return False
