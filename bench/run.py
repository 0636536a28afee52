"""All performance figures of homatt, each measured in one run next to its baseline.

    python bench/run.py [--json] [--quick]

Figures (2-core machine targets from the issues in brackets):
  norm      single call from Python (NumPy path, compiled path), per call inside compiled code
            [<= 1 us], batch norms/s on both cores [>= 5e6], HCS-style expm bisection baseline
  tracker   AttitudeTracker call from Python [<= 20 us] (constant and the paper's reference)
  simulate  simulate_batch trajectory-steps/s (1 ms ZOH, RKMK4, u_hom) [>= 2e6], and a
            plain-Python loop of the same model (one trajectory at a time, one step at a time,
            NumPy per call) [ratio >= 150x]
  verify    homatt verify wall time per 10^4 samples with 1 and 2 Dask workers
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_time, hcs_hnorm, machine, median_call_time, paper_design  # noqa: E402


def bench_norm(quick: bool) -> dict:
    from homatt import _kernels

    d = paper_design()
    norm = d.norm
    rng = np.random.default_rng(0)
    n = 200_000 if quick else 1_000_000
    X = rng.normal(size=(n, 6))
    x1 = X[0].copy()
    res = {}
    saved = _kernels.AVAILABLE
    try:
        _kernels.AVAILABLE = False
        res["numpy_single_call_us"] = median_call_time(lambda: norm(x1)) * 1e6
        res["numpy_batch_norms_per_s"] = n / best_time(lambda: norm(X), 3)
    finally:
        _kernels.AVAILABLE = saved
    if _kernels.AVAILABLE:
        norm(x1)
        norm(X[:10])
        res["compiled_single_call_us"] = median_call_time(lambda: norm(x1)) * 1e6
        # the compiled kernel itself (solve() hands batches above 2^15 vectors to the NumPy kernel)
        res["compiled_batch_norms_per_s"] = n / best_time(lambda: norm._solve_compiled(X, False), 3)
        res["default_batch_norms_per_s"] = n / best_time(lambda: norm(X), 3)
        res["compiled_inside_kernel_ns"] = _inside_kernel_ns(norm)
    G, P = d.G_d, d.P
    res["hcs_single_call_us"] = median_call_time(lambda: hcs_hnorm(x1, G, P), calls=300, warmup=5) * 1e6
    m = 500 if quick else 2000
    t0 = time.perf_counter()
    for x in X[:m]:
        hcs_hnorm(x, G, P)
    res["hcs_batch_norms_per_s"] = m / (time.perf_counter() - t0)
    best = res.get("default_batch_norms_per_s", res["numpy_batch_norms_per_s"])
    res["batch_ratio_vs_hcs"] = best / res["hcs_batch_norms_per_s"]
    res["single_ratio_vs_hcs"] = res["hcs_single_call_us"] / res.get("compiled_single_call_us", res["numpy_single_call_us"])
    return res


def _inside_kernel_ns(norm) -> float:
    """Time of one norm evaluation inside compiled code (a jitted loop over distinct vectors)."""
    from numba import njit

    from homatt import _kernels

    @njit(cache=False)
    def loop(X, block_of, g, P, lo, hi):
        y = np.empty(6)
        work = np.empty(64)
        acc = 0.0
        for k in range(X.shape[0]):
            acc += _kernels.norm_solve_work(X[k], block_of, g, P, lo, hi, y, work, work[0:0])[1]
        return acc

    block_of, g, P, sl = norm.numba_tables
    X = np.random.default_rng(1).normal(size=(200_000, 6))
    loop(X[:10], block_of, g, P, sl[0], sl[1])
    t = best_time(lambda: loop(X, block_of, g, P, sl[0], sl[1]), 3)
    return t / len(X) * 1e9


def bench_tracker() -> dict:
    from homatt import _kernels, so3
    from homatt.controllers import HomogeneousController
    from homatt.experiments import constants as C
    from homatt.tracker import AttitudeTracker
    from homatt.trajectories import ConstantAttitude, paper_reference

    d = paper_design()
    R = so3.exp(np.array([0.3, -0.2, 0.1]))
    w = np.array([0.1, -0.4, 0.2])
    res = {}
    for name, ref in (("constant_reference", ConstantAttitude()), ("paper_reference", paper_reference(20.0))):
        tr = AttitudeTracker(HomogeneousController(d), C.INERTIA, ref)
        tr(1.0, R, w)
        res[f"{name}_us"] = median_call_time(lambda: tr(1.0, R, w)) * 1e6
    saved = _kernels.AVAILABLE
    try:
        _kernels.AVAILABLE = False
        tr = AttitudeTracker(HomogeneousController(d), C.INERTIA, ConstantAttitude())
        res["numpy_constant_reference_us"] = median_call_time(lambda: tr(1.0, R, w)) * 1e6
    finally:
        _kernels.AVAILABLE = saved
    res["compiled"] = bool(_kernels.AVAILABLE)
    return res


def _plain_python_loop(design, ref_arrays, R0, w0, steps):
    """Baseline: one trajectory at a time, one step at a time, NumPy per call (homatt's NumPy
    functions on single states: error map, u_hom, torque law, RKMK4 step)."""
    from homatt import _kernels
    from homatt.controllers import HomogeneousController
    from homatt.experiments import constants as C
    from homatt.plant import RigidBody, rkmk4_step
    from homatt.tracker import torque_law
    from homatt.tracking_error import tracking_error_unchecked

    saved = _kernels.AVAILABLE
    _kernels.AVAILABLE = False
    try:
        u = HomogeneousController(design)
        body = RigidBody(C.INERTIA)
        R_d, w_d, dw_d = ref_arrays
        for i in range(len(R0)):
            R, w = R0[i], w0[i]
            for k in range(steps):
                xi = tracking_error_unchecked(R, w, R_d[2 * k], w_d[2 * k])
                M = torque_law(u.evaluate(xi), R_d[2 * k], w, w_d[2 * k], dw_d[2 * k], C.INERTIA)
                R, w, _ = rkmk4_step(R, w, k * 1e-3, 1e-3,
                                     lambda t, Rs, ws, st, M=M: (body.angular_acceleration(ws, M), None), False)
    finally:
        _kernels.AVAILABLE = saved


def bench_simulate(quick: bool) -> dict:
    from homatt import _kernels, so3
    from homatt.controllers import HomogeneousController
    from homatt.experiments import constants as C
    from homatt.simulate import simulate_batch
    from homatt.trajectories import paper_reference

    d = paper_design()
    rng = np.random.default_rng(0)
    N = 2000 if quick else 8000
    T = 1.0 if quick else 2.0
    R0 = so3.exp(rng.normal(size=(N, 3)))
    w0 = rng.normal(size=(N, 3))
    ref = paper_reference(horizon=T + 0.1)
    ctrl = HomogeneousController(d)
    simulate_batch(ctrl, C.INERTIA, ref, R0[:4], w0[:4], 0.01, store="summary")  # compile / warm up
    t = best_time(lambda: simulate_batch(ctrl, C.INERTIA, ref, R0, w0, T, store="summary"), 1 if not quick else 1)
    steps = int(round(T / 1e-3))
    res = {"batch_engine": "numba" if _kernels.AVAILABLE else "numpy", "batch_N": N,
           "batch_traj_steps_per_s": N * steps / t}
    saved = _kernels.AVAILABLE
    try:
        _kernels.AVAILABLE = False
        Nn = 500
        tn = best_time(lambda: simulate_batch(ctrl, C.INERTIA, ref, R0[:Nn], w0[:Nn], 0.5, store="summary"), 1)
        res["numpy_batch_traj_steps_per_s"] = Nn * 500 / tn
    finally:
        _kernels.AVAILABLE = saved
    ref_arrays = ref.evaluate(np.arange(2 * 400 + 1) * 0.5e-3)
    m, k = 3, 400
    t0 = time.perf_counter()
    _plain_python_loop(d, ref_arrays, R0[:m], w0[:m], k)
    res["plain_python_traj_steps_per_s"] = m * k / (time.perf_counter() - t0)
    res["ratio_vs_plain_python"] = res["batch_traj_steps_per_s"] / res["plain_python_traj_steps_per_s"]
    return res


def bench_verify(quick: bool) -> dict:
    from homatt.verify import run_verification

    n = 2000 if quick else 10000
    res = {"samples": n}
    for workers in (1, 2):
        out = Path(tempfile.mkdtemp(prefix="homatt-bench-verify-"))
        try:
            s = run_verification(samples=n, out=out, workers=workers, chunk_size=500, progress=False)
            res[f"wall_s_{workers}_workers"] = s["wall_time_s"]
            res[f"per_1e4_samples_s_{workers}_workers"] = s["wall_time_s"] * 1e4 / n
        finally:
            shutil.rmtree(out, ignore_errors=True)
    res["scaling_2_over_1"] = res["wall_s_1_workers"] / res["wall_s_2_workers"]
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="smaller sizes (for a smoke run)")
    ap.add_argument("--skip-verify", action="store_true")
    args = ap.parse_args()
    res = {"machine": machine(), "norm": bench_norm(args.quick), "tracker": bench_tracker(),
           "simulate": bench_simulate(args.quick)}
    if not args.skip_verify:
        try:
            res["verify"] = bench_verify(args.quick)
        except ImportError as exc:
            res["verify"] = {"skipped": str(exc)}
    if args.json:
        print(json.dumps(res, indent=2))
        return
    n, t, s = res["norm"], res["tracker"], res["simulate"]
    print(f"homatt benchmarks  ({res['machine']})\n")
    print(f"{'figure':46s}{'homatt':>14s}{'baseline':>14s}{'ratio':>9s}")

    def row(name, value, base=None, ratio=None, fmt="{:14.3g}"):
        b = "" if base is None else fmt.format(base)
        r = "" if ratio is None else (f"{ratio:8.0f}x" if ratio >= 10 else f"{ratio:8.2f}x")
        print(f"{name:46s}{fmt.format(value)}{b:>14s}{r:>9s}")

    row("norm: single call, NumPy path [us]", n["numpy_single_call_us"], n["hcs_single_call_us"],
        n["hcs_single_call_us"] / n["numpy_single_call_us"])
    if "compiled_single_call_us" in n:
        row("norm: single call, compiled path [us]", n["compiled_single_call_us"], n["hcs_single_call_us"],
            n["single_ratio_vs_hcs"])
        row("norm: one call inside compiled code [ns]", n["compiled_inside_kernel_ns"])
        row("norm: batch, compiled kernel, 2 cores [norms/s]", n["compiled_batch_norms_per_s"],
            n["hcs_batch_norms_per_s"], n["compiled_batch_norms_per_s"] / n["hcs_batch_norms_per_s"])
        row("norm: batch, default dispatch [norms/s]", n["default_batch_norms_per_s"], n["hcs_batch_norms_per_s"],
            n["batch_ratio_vs_hcs"])
    row("norm: batch, NumPy path, 2 threads [norms/s]", n["numpy_batch_norms_per_s"], n["hcs_batch_norms_per_s"],
        n["numpy_batch_norms_per_s"] / n["hcs_batch_norms_per_s"])
    row("tracker call, constant reference [us]", t["constant_reference_us"], t["numpy_constant_reference_us"])
    row("tracker call, paper reference [us]", t["paper_reference_us"])
    row(f"simulate_batch ({s['batch_engine']}) [traj-steps/s]", s["batch_traj_steps_per_s"],
        s["plain_python_traj_steps_per_s"], s["ratio_vs_plain_python"])
    row("simulate_batch (NumPy path) [traj-steps/s]", s["numpy_batch_traj_steps_per_s"],
        s["plain_python_traj_steps_per_s"], s["numpy_batch_traj_steps_per_s"] / s["plain_python_traj_steps_per_s"])
    v = res.get("verify", {})
    if "wall_s_1_workers" in v:
        row("verify: s per 1e4 samples, 1 worker", v["per_1e4_samples_s_1_workers"])
        row("verify: s per 1e4 samples, 2 workers", v["per_1e4_samples_s_2_workers"], ratio=v["scaling_2_over_1"],
            fmt="{:14.3g}")
    print("\nbaselines: norm = HCS-Toolbox-style bisection with scipy.linalg.expm (tol 1e-6, <= 20 it.);"
          "\n           tracker = the NumPy path; simulation = plain-Python loop (one trajectory and one step"
          "\n           at a time, NumPy per call); verify ratio = speed-up of 2 workers over 1.")
    print("\nJSON:")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
