"""Every performance figure of homatt, each measured in one run next to its baseline.

    python bench/run.py [--quick] [--skip-verify] [--skip-cold] [--json]

Figures (the targets of the issues in brackets):
  norm        single call from Python; one call inside compiled code; batch on both cores;
              HCS-Toolbox-style expm bisection as the baseline
  tracker     AttitudeTracker call from Python, constant and paper reference [<= 10 us]
  single run  simulate() of the paper's 10 s Case 1 (u_hom, full record) [<= 30 ms]; the same run
              as summaries against one row of a 128-row summary batch, alternated, one thread
              [single <= 4 ms, within 1.2x of the row], and the first run with a new reference
              (its table not yet kept); with the
              Case 2 noise and perturbation [<= 40 ms]; a plain-Python loop of the same model
              [ratio >= 100x]; MuJoCo stepping the same 10 s with the tracker [slower than homatt];
              the same single run while a CPU-bound neighbour process runs [<= 2x unloaded]
  batch       simulate_batch summaries, noise-free and noisy [>= 2.5e6 trajectory-steps/s]
  reproduce   `homatt reproduce` warm [<= 6 s] and with an empty kernel cache [<= 60 s]
  verify      `homatt verify` per 10^4 samples on 2 workers beyond a 2-sample run's fixed cost,
              extrapolated to 10^6 [<= 5 min]

The text output ends with the engine's speed targets, each figure beside its target and whether this run
met it (`homatt design`'s with its default check is `python bench/design.py`'s).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (PlainPythonLoop, best_time, hcs_hnorm, machine, median_call_time,  # noqa: E402
                     paper_design, reference_norm)


def _busy():  # a CPU-bound neighbour
    x = 0
    while True:
        x += 1


def bench_norm(quick: bool) -> dict:
    from numba import njit

    from homatt.homogeneous import norm_solve, norm_work_size

    d = paper_design()
    norm = d.norm
    rng = np.random.default_rng(0)
    n = 200_000 if quick else 1_000_000
    X = rng.normal(size=(n, 6))
    x1 = X[0].copy()
    norm(x1)
    res = {"single_call_us": median_call_time(lambda: norm(x1)) * 1e6}
    norm(X[:10])
    res["batch_norms_per_s"] = n / best_time(lambda: norm(X), 3)

    @njit(cache=False)
    def loop(T, X, work, y, warm):
        acc = 0.0
        for k in range(X.shape[0]):
            if not warm:
                work[0] = np.nan
                work[1] = np.nan
            acc += norm_solve(T, X[k], y, work)[1]
        return acc

    work = np.full(norm_work_size(norm.tables), np.nan)
    y = np.empty(6)
    Xk = X[:200_000]
    t = np.linspace(0.0, 2.0, 200_000)[:, None]
    smooth = np.hstack([np.cos(3 * t + np.arange(3)), np.sin(2 * t + np.arange(3))]) * np.exp(-t)
    loop(norm.tables, Xk[:10], work, y, False)
    res["inside_compiled_cold_ns"] = best_time(lambda: loop(norm.tables, Xk, work, y, False), 3) / len(Xk) * 1e9
    res["inside_compiled_warm_ns"] = best_time(lambda: loop(norm.tables, smooth, work, y, True), 3) / len(Xk) * 1e9
    G, P = d.G_d, d.P
    res["hcs_single_call_us"] = median_call_time(lambda: hcs_hnorm(x1, G, P), calls=300, warmup=5) * 1e6
    m = 500 if quick else 2000
    t0 = time.perf_counter()
    for x in X[:m]:
        hcs_hnorm(x, G, P)
    res["hcs_batch_norms_per_s"] = m / (time.perf_counter() - t0)
    sample = X[:200]
    ref = np.array([reference_norm(x, G, P) for x in sample])
    res["max_relative_error"] = float(np.max(np.abs(norm(sample) - ref) / ref))
    res["hcs_max_relative_error"] = float(np.max(np.abs(np.array([hcs_hnorm(x, G, P) for x in sample]) - ref) / ref))
    return res


def bench_tracker() -> dict:
    from homatt import AttitudeTracker, ConstantAttitude, HomogeneousController, paper_reference, so3
    from homatt.experiments import constants as C

    d = paper_design()
    R = so3.exp(np.array([0.3, -0.2, 0.1]))
    w = np.array([0.1, -0.4, 0.2])
    res = {}
    for name, ref in (("constant_reference", ConstantAttitude()), ("paper_reference", paper_reference(20.0))):
        tr = AttitudeTracker(HomogeneousController(d), C.INERTIA, ref)
        tr(1.0, R, w)
        res[f"{name}_us"] = median_call_time(lambda: tr(1.0, R, w)) * 1e6
    return res


def _single(noisy: bool, reference):
    from homatt import HomogeneousController, MeasurementNoise, RatePerturbation, simulate
    from homatt.experiments import constants as C

    kw = {"sensor": MeasurementNoise(), "disturbances": RatePerturbation(mode="torque"), "seed": 1} if noisy else {}
    ctrl = HomogeneousController(paper_design())
    return lambda: simulate(ctrl, C.INERTIA, reference, C.R0, C.OMEGA0, 10.0, **kw)


def bench_single_against_row(rounds: int = 7) -> dict:
    """The paper's 10 s Case 1 as one summary run against one row of a 128-row summary batch of the
    same run, on one thread, alternated ``rounds`` times (best of each): the cost a single
    trajectory pays over a batch's row, and how much of it is the run's fixed cost (a one-step
    run: validating, composing the parts, the dispatch, assembling the result) rather than its
    steps.  Also the first run with a new reference object (its table on the grid not yet kept by
    the reference)."""
    from homatt import HomogeneousController, SaveAt, get_num_threads, paper_reference, set_num_threads, simulate_batch
    from homatt.experiments import constants as C

    reference = paper_reference(horizon=11.0)
    ctrl = HomogeneousController(paper_design())
    rows = 128
    R0, w0 = C.R0[None], np.asarray(C.OMEGA0, dtype=float)[None]
    R0s, w0s = np.repeat(R0, rows, axis=0), np.repeat(w0, rows, axis=0)

    def single():
        simulate_batch(ctrl, C.INERTIA, reference, R0, w0, 10.0, saveat=SaveAt.summary())

    def one_step():  # what a run costs besides its steps: the Python side and one dispatch
        simulate_batch(ctrl, C.INERTIA, reference, R0, w0, 1e-3, saveat=SaveAt.summary())

    def batch():
        simulate_batch(ctrl, C.INERTIA, reference, R0s, w0s, 10.0, saveat=SaveAt.summary())

    fresh_references = [paper_reference(horizon=11.0) for _ in range(5)]  # built before the clock

    def fresh(ref):  # the first run with a reference object: its table is computed
        t0 = time.perf_counter()
        simulate_batch(ctrl, C.INERTIA, ref, R0, w0, 10.0, saveat=SaveAt.summary())
        return time.perf_counter() - t0

    threads = get_num_threads()
    set_num_threads(1)
    try:
        single(), batch(), one_step()
        t_single = t_row = t_fixed = np.inf
        for _ in range(rounds):
            t_single = min(t_single, best_time(single, 3))
            t_row = min(t_row, best_time(batch, 1) / rows)
            t_fixed = min(t_fixed, best_time(one_step, 5))
        t_fresh = min(fresh(ref) for ref in fresh_references)
    finally:
        set_num_threads(threads)
    return {"single_summary_ms": t_single * 1e3, "batch_row_ms": t_row * 1e3, "single_over_row": t_single / t_row,
            "single_fixed_ms": t_fixed * 1e3, "single_steps_over_row": (t_single - t_fixed) / t_row,
            "single_new_reference_ms": t_fresh * 1e3}


def bench_single(quick: bool) -> dict:
    from homatt import paper_reference
    from homatt.experiments import constants as C

    reference = paper_reference(horizon=11.0)
    run, run_noisy = _single(False, reference), _single(True, reference)
    run(), run_noisy()
    res = {"single_run_ms": best_time(run, 5) * 1e3, "single_run_noisy_ms": best_time(run_noisy, 5) * 1e3}
    # the plain-Python loop of the same model, timed on 0.3 s and scaled to 10 s
    steps = 300
    arrays = reference.tabulate(np.arange(2 * steps + 1) * 0.5e-3)
    loop = PlainPythonLoop(paper_design(), C.INERTIA, arrays)
    t = best_time(lambda: loop.run(C.R0, C.OMEGA0, steps), 1)
    res["plain_python_10s_s"] = t * 10_000 / steps
    res["ratio_vs_plain_python"] = res["plain_python_10s_s"] / (res["single_run_ms"] * 1e-3)
    try:
        from homatt import AttitudeTracker, HomogeneousController
        from homatt.integrations.mujoco import MujocoRigidBody

        body = MujocoRigidBody(C.INERTIA)
        tracker = AttitudeTracker(HomogeneousController(paper_design()), C.INERTIA, reference)
        res["mujoco_10s_s"] = best_time(lambda: body.run(tracker, C.R0, C.OMEGA0, 10.0), 2)
        res["ratio_vs_mujoco"] = res["mujoco_10s_s"] / (res["single_run_ms"] * 1e-3)
    except ImportError as exc:
        res["mujoco"] = f"skipped: {exc}"
    # the same single run with a CPU-bound neighbour process
    neighbour = multiprocessing.get_context("spawn").Process(target=_busy, daemon=True)
    neighbour.start()
    try:
        time.sleep(0.5)
        res["single_run_busy_ms"] = best_time(run, 5) * 1e3
        res["single_run_noisy_busy_ms"] = best_time(run_noisy, 5) * 1e3
    finally:
        neighbour.terminate()
        neighbour.join()
    res["busy_over_quiet"] = res["single_run_busy_ms"] / res["single_run_ms"]
    res.update(bench_single_against_row(3 if quick else 7))
    return res


def bench_batch(quick: bool) -> dict:
    from homatt import HomogeneousController, MeasurementNoise, SaveAt, paper_reference, simulate_batch, so3
    from homatt.experiments import constants as C

    rng = np.random.default_rng(0)
    N = 1000 if quick else 4000
    T = 1.0 if quick else 2.0
    R0 = so3.exp(rng.normal(size=(N, 3)))
    w0 = rng.normal(size=(N, 3))
    reference = paper_reference(horizon=T + 0.1)
    ctrl = HomogeneousController(paper_design())
    res = {"N": N, "t_final": T}
    # noisy rows monitor the Lyapunov function at the true state: a second norm solve per step that
    # the noise-free run shares with the controller's; "noisy_unmonitored" shows the rest
    for label, kw in (("noise_free", {}), ("noisy", {"sensor": MeasurementNoise()}),
                      ("noisy_unmonitored", {"sensor": MeasurementNoise(), "monitor": None})):
        simulate_batch(ctrl, C.INERTIA, reference, R0[:8], w0[:8], 0.01, saveat=SaveAt.summary(), **kw)
        t = best_time(lambda: simulate_batch(ctrl, C.INERTIA, reference, R0, w0, T, saveat=SaveAt.summary(), **kw), 2)
        res[f"{label}_traj_steps_per_s"] = N * round(T / 1e-3) / t
    res.update(bench_verify_loop(quick))
    return res


def bench_verify_loop(quick: bool) -> dict:
    """``homatt verify``'s closed loop on one thread: one chunk of its samples (theta_e in B^3[pi],
    omega_e in B^3[5]), u_hom with its norm monitored, each run to |xi| < 1e-5 -- what one Dask
    worker does (:func:`homatt.studies.verify.verify_chunk`, which sets one thread)."""
    from homatt import get_num_threads, set_num_threads
    from homatt.studies.verify import INCREASE_TOLERANCE, SHELL_FRACTION, TOLERANCE, verify_chunk

    n = 250 if quick else 1000
    settings = {"controller": "u_hom", "samples": 2 * n, "chunk_size": n, "seed": 0, "omega_max": 5.0,
                "t_final": None, "tolerance": TOLERANCE, "increase_tolerance": INCREASE_TOLERANCE,
                "shell_fraction": SHELL_FRACTION}
    threads = get_num_threads()
    try:
        steps = float(np.sum(verify_chunk(settings, 1)["converged_time"])) / 1e-3
        if not np.isfinite(steps):
            raise RuntimeError("a verify sample did not converge within its horizon")
        t = best_time(lambda: verify_chunk(settings, 1), 3)
    finally:
        set_num_threads(threads)
    return {"verify_loop_samples": n, "verify_loop_steps_per_s_one_thread": steps / t,
            "verify_loop_steps_per_sample": steps / n}


def _timed(cmd, env=None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def bench_reproduce(cold: bool) -> dict:
    out = Path(tempfile.mkdtemp(prefix="homatt-bench-repro-"))
    cmd = [sys.executable, "-m", "homatt.cli", "reproduce", "--out", str(out), "--quiet"]
    res = {}
    try:
        _timed(cmd)
        res["warm_s"] = min(_timed(cmd) for _ in range(2))
        if cold:
            cache = Path(tempfile.mkdtemp(prefix="homatt-bench-cache-"))
            try:
                res["cold_s"] = _timed(cmd, dict(os.environ, NUMBA_CACHE_DIR=str(cache)))
            finally:
                shutil.rmtree(cache, ignore_errors=True)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return res


def bench_verify(quick: bool) -> dict:
    """``homatt verify`` on ``n`` samples, and on 2 (its fixed cost: the cluster's start, the workers'
    kernels loaded); the extrapolation to 10^6 scales only the rest (the fixed cost once)."""
    from homatt.studies.verify import run_verification

    def wall(samples: int) -> float:
        out = Path(tempfile.mkdtemp(prefix="homatt-bench-verify-"))
        try:
            return run_verification(samples=samples, out=out, workers=2, chunk_size=1000, progress=False)["wall_time_s"]
        finally:
            shutil.rmtree(out, ignore_errors=True)

    n = 2000 if quick else 10000
    fixed = wall(2)
    t = wall(n)
    per_sample = max(t - fixed, 0.0) / n
    return {"samples": n, "wall_s": t, "fixed_s": fixed, "per_1e4_samples_s": per_sample * 1e4,
            "extrapolated_1e6_min": (fixed + per_sample * 1e6) / 60}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a smoke run)")
    ap.add_argument("--skip-verify", action="store_true")
    ap.add_argument("--skip-cold", action="store_true", help="skip the empty-cache reproduce (compiles everything)")
    args = ap.parse_args()
    res = {"machine": machine(), "norm": bench_norm(args.quick), "tracker": bench_tracker(),
           "single": bench_single(args.quick), "batch": bench_batch(args.quick),
           "reproduce": bench_reproduce(not args.skip_cold)}
    if not args.skip_verify:
        try:
            res["verify"] = bench_verify(args.quick)
        except ImportError as exc:
            res["verify"] = {"skipped": str(exc)}
    if args.json:
        print(json.dumps(res, indent=2))
        return
    n, t, s, b, r = res["norm"], res["tracker"], res["single"], res["batch"], res["reproduce"]
    print(f"homatt benchmarks  ({res['machine']})\n")
    print(f"{'figure':58s}{'homatt':>12s}{'baseline':>12s}{'ratio':>9s}")

    def row(name, value, base=None, ratio=None, fmt="{:12.3g}"):
        b_ = "" if base is None else fmt.format(base)
        r_ = "" if ratio is None else (f"{ratio:8.0f}x" if ratio >= 10 else f"{ratio:8.2f}x")
        print(f"{name:58s}{fmt.format(value)}{b_:>12s}{r_:>9s}")

    row("norm: single call from Python [us]", n["single_call_us"], n["hcs_single_call_us"],
        n["hcs_single_call_us"] / n["single_call_us"])
    row("norm: one call inside compiled code, cold [ns]", n["inside_compiled_cold_ns"])
    row("norm: one call inside compiled code, warm start [ns]", n["inside_compiled_warm_ns"])
    row("norm: batch of 1e6, 2 threads [norms/s]", n["batch_norms_per_s"], n["hcs_batch_norms_per_s"],
        n["batch_norms_per_s"] / n["hcs_batch_norms_per_s"])
    row("norm: max relative error vs 120-step expm bisection", n["max_relative_error"], n["hcs_max_relative_error"])
    row("tracker call, constant reference [us]", t["constant_reference_us"])
    row("tracker call, the paper's reference [us]", t["paper_reference_us"])
    row("simulate(), paper 10 s, u_hom, full record [ms]", s["single_run_ms"], s["plain_python_10s_s"] * 1e3,
        s["ratio_vs_plain_python"])
    if "mujoco_10s_s" in s:
        row("  the same 10 s stepped by MuJoCo with the tracker [ms]", s["mujoco_10s_s"] * 1e3,
            ratio=s["ratio_vs_mujoco"])
    row("simulate_batch, one 10 s run, summaries, 1 thread [ms]", s["single_summary_ms"], s["batch_row_ms"],
        s["single_over_row"])
    row("  its fixed cost (a one-step run) [ms]", s["single_fixed_ms"])
    row("  its steps alone (less that) over the batch row", s["single_steps_over_row"])
    row("  the same, first run with a new reference object [ms]", s["single_new_reference_ms"], s["batch_row_ms"],
        s["single_new_reference_ms"] / s["batch_row_ms"])
    row("simulate(), with Case 2 noise and perturbation [ms]", s["single_run_noisy_ms"])
    row("simulate(), with a CPU-bound neighbour [ms]", s["single_run_busy_ms"], s["single_run_ms"],
        s["busy_over_quiet"])
    row("simulate(), noisy, with a CPU-bound neighbour [ms]", s["single_run_noisy_busy_ms"], s["single_run_noisy_ms"])
    row(f"simulate_batch summaries, noise-free, N={b['N']} [traj-steps/s]", b["noise_free_traj_steps_per_s"])
    free = b["noise_free_traj_steps_per_s"]
    row(f"simulate_batch summaries, noisy, N={b['N']} [traj-steps/s]", b["noisy_traj_steps_per_s"], free,
        b["noisy_traj_steps_per_s"] / free)
    row("  the same, monitor=None [traj-steps/s]", b["noisy_unmonitored_traj_steps_per_s"], free,
        b["noisy_unmonitored_traj_steps_per_s"] / free)
    row(f"verify's loop, {b['verify_loop_samples']} samples to |xi| < 1e-5, 1 thread [steps/s]",
        b["verify_loop_steps_per_s_one_thread"])
    row("homatt reproduce, warm [s]", r["warm_s"])
    if "cold_s" in r:
        row("homatt reproduce, empty kernel cache (compiles) [s]", r["cold_s"])
    v = res.get("verify", {})
    if "wall_s" in v:
        row("homatt verify, fixed cost (a 2-sample run) [s]", v["fixed_s"])
        row("homatt verify, s per 1e4 samples beyond it, 2 workers", v["per_1e4_samples_s"])
        row("homatt verify, 1e6 samples extrapolated [min]", v["extrapolated_1e6_min"])
    print("\nissue 32's targets (this run):")
    targets = [("single 10 s run, summaries, one thread [ms]", s["single_summary_ms"], "<=", 4.0),
               ("  the same over one row of a 128-row batch", s["single_over_row"], "<=", 1.2),
               ("noisy batch over the noise-free one, monitor on", b["noisy_traj_steps_per_s"] / free, ">=", 0.7)]
    if "wall_s" in v:
        targets.append(("homatt verify, 1e6 samples, 2 workers [min]", v["extrapolated_1e6_min"], "<=", 5.0))
    for name, value, op, goal in targets:
        met = value <= goal if op == "<=" else value >= goal
        print(f"  {name:56s}{value:10.3g}  target {op} {goal:g}: {'met' if met else 'NOT met'}")
    # what bounds the two unmet targets, from this run's own figures: a noisy step's time is the
    # unmonitored one plus the monitor's exact solve (its set-up and ~2 evaluations; it cannot cost
    # less than its set-up and one, i.e. half of what it costs now)
    t_free, t_noisy = 1.0 / free, 1.0 / b["noisy_traj_steps_per_s"]
    t_unmonitored = 1.0 / b["noisy_unmonitored_traj_steps_per_s"]
    print(f"  the noisy ratio with no monitor at all: {t_free / t_unmonitored:.3g}; with the monitor at half "
          f"its cost: {t_free / (t_unmonitored + 0.5 * (t_noisy - t_unmonitored)):.3g}")
    if "wall_s" in v:
        need = 100.0 * v["per_1e4_samples_s"] / (5.0 * 60.0 - v["fixed_s"])
        print(f"  verify's 5 min needs its samples run {need:.2f}x as fast as in this run "
              f"({b['verify_loop_steps_per_sample']:.0f} steps per sample)")
    print("  homatt design with its default check: python bench/design.py (target < 30 s per vehicle)")
    print("\nbaselines: norm = HCS-Toolbox-style bisection with scipy.linalg.expm (tol 1e-6, <= 20 it.);"
          "\n           single run = plain-Python loop of the same model (NumPy/SciPy per call, one step"
          "\n           at a time), and MuJoCo's own RK4 stepping with homatt's tracker; the neighbour row"
          "\n           divides by the quiet run; the one-run summaries by one row of a 128-row batch.")
    print("\nJSON:")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
