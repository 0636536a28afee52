"""How many evaluations the norm solver takes, and how far its warm start is, in a noisy run.

    NUMBA_DISABLE_JIT=1 python tools/count_norm_evaluations.py [T_FINAL]

Runs the paper's Case 1 with the Case 2 measurement noise (u_hom, its norm monitored) as plain
Python and wraps ``homatt.homogeneous._evaluate`` / ``_iterate`` to count, per solve, the
evaluations and the distance from the first guess to the root; a noisy step solves twice (the
controller on the measured error, then the monitor at the true one), so the solves alternate.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))


def main() -> None:
    if not numba.config.DISABLE_JIT:
        raise SystemExit("run with NUMBA_DISABLE_JIT=1 (the counters wrap the plain-Python solver)")
    import homatt.homogeneous as H
    from _common import paper_design
    from homatt import HomogeneousController, MeasurementNoise, paper_reference, simulate
    from homatt.experiments import constants as C

    t_final = float(sys.argv[1]) if len(sys.argv) > 1 else 0.3
    solves, count = [], [0]
    evaluate, iterate = H._evaluate, H._iterate

    def counting_evaluate(*args):
        count[0] += 1
        return evaluate(*args)

    def counting_iterate(T, delta, *args):
        count[0] = 0
        root = iterate(T, delta, *args)
        solves.append((count[0], abs(root[0] - delta)))
        return root

    H._evaluate, H._iterate = counting_evaluate, counting_iterate
    simulate(HomogeneousController(paper_design()), C.INERTIA, paper_reference(horizon=t_final + 1.0), C.R0,
             C.OMEGA0, t_final, sensor=MeasurementNoise(), seed=1)
    table = np.array(solves)
    for name, rows in (("controller (measured xi)", table[0::2]), ("monitor (true xi)", table[1::2])):
        q = np.quantile(rows[:, 1], [0.1, 0.5, 0.9])
        print(f"{name:26s} evaluations per solve {rows[:, 0].mean():.2f}; guess off by "
              f"{q[0]:.2g} / {q[1]:.2g} / {q[2]:.2g} (10/50/90 %); below 1e-6 {np.mean(rows[:, 1] < 1e-6):.0%}, "
              f"below 2e-5 {np.mean(rows[:, 1] < 2e-5):.0%}")


if __name__ == "__main__":
    main()
