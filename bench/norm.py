"""Benchmark of the canonical homogeneous norm (issue: core math).

    python bench/norm.py [--n 1000000] [--json]

Prints the single-call latency of ``HomogeneousNorm`` (median of 2000 calls), batched throughput
at N = 1e6, and, in the same run, the same for the HCS-Toolbox-style baseline (bisection on s,
one scipy.linalg.expm per iteration, tol 1e-6, <= 20 iterations), with the speed ratios and the
max relative error of both against a tight independent expm bisection.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_time, hcs_hnorm, machine, median_call_time, paper_design, reference_norm  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--baseline-n", type=int, default=2000, help="vectors for the baseline's rate")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    d = paper_design()
    norm = d.norm
    G, P = d.G_d, d.P
    rng = np.random.default_rng(0)
    X = rng.normal(size=(args.n, 6))
    x1 = X[0].copy()

    single = median_call_time(lambda: norm(x1), calls=2000)
    base_single = median_call_time(lambda: hcs_hnorm(x1, G, P), calls=300, warmup=5)
    batch_t = best_time(lambda: norm(X), repeat=3)
    Xb = X[: args.baseline_n]
    t0 = time.perf_counter()
    for x in Xb:
        hcs_hnorm(x, G, P)
    base_batch_t = time.perf_counter() - t0

    sub = X[:200]
    ref = np.array([reference_norm(x, G, P) for x in sub])
    err_homatt = float(np.max(np.abs(norm(sub) / ref - 1)))
    err_base = float(np.max(np.abs(np.array([hcs_hnorm(x, G, P) for x in sub]) / ref - 1)))

    res = {
        "machine": machine(),
        "homatt_single_call_us": single * 1e6,
        "baseline_single_call_us": base_single * 1e6,
        "single_call_speedup": base_single / single,
        "homatt_batch_norms_per_s": args.n / batch_t,
        "homatt_batch_n": args.n,
        "baseline_batch_norms_per_s": len(Xb) / base_batch_t,
        "baseline_batch_n": len(Xb),
        "batch_speedup": (args.n / batch_t) / (len(Xb) / base_batch_t),
        "homatt_max_rel_error": err_homatt,
        "baseline_max_rel_error": err_base,
        "error_sample": len(sub),
    }
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"homogeneous norm benchmark  ({res['machine']})")
    print(f"{'':28s}{'homatt':>14s}{'HCS-style':>14s}{'ratio':>10s}")
    print(f"{'single call [us]':28s}{res['homatt_single_call_us']:14.2f}{res['baseline_single_call_us']:14.1f}{res['single_call_speedup']:9.0f}x")
    print(f"{'batch [norms/s]':28s}{res['homatt_batch_norms_per_s']:14.3e}{res['baseline_batch_norms_per_s']:14.3e}{res['batch_speedup']:9.0f}x")
    print(f"{'max relative error':28s}{err_homatt:14.1e}{err_base:14.1e}")
    print(f"(batch: homatt on N = {args.n}, baseline rate on N = {len(Xb)}; errors on {len(sub)} vectors"
          " against a 120-step expm bisection)")


if __name__ == "__main__":
    main()
