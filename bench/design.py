"""What `homatt design` costs: the certified design search and the practical guarantee's check,
per vehicle, with the check's cost per simulated run (docs/performance.md).

    python bench/design.py

For each vehicle of docs/design.md and the 6U cubesat of docs/real-loop.md: the wall time of
design_for_vehicle (the search over shapes, certify=False), of the check behind the practical
guarantee (DEFAULT_CHECK_RUNS runs in one batch), the integrator steps it took and its rate.
Run it alone: the machine has two cores.
"""

from __future__ import annotations

import math
import time

import numpy as np

from homatt.design.real_loop import LoopSpecs
from homatt.design.vehicle_design import design_for_vehicle
from homatt.studies.real_loop import DEFAULT_CHECK_RUNS, check_real_loop

VEHICLES = {
    # name: inertia, limit, angle [deg], rate, loop
    "3U cubesat": ([0.02, 0.025, 0.03], 0.01, 90.0, 0.05, LoopSpecs(1e-3)),
    "microsatellite": ([1.5, 1.8, 1.2], 0.05, 180.0, 0.02, LoopSpecs(1e-3)),
    "paper's body": (np.diag([0.01, 0.0082, 0.0148]), 0.5, 180.0, 1.0, LoopSpecs(1e-3)),
    "6U cubesat, 10 Hz, noise": ([[0.12, 0.002, -0.001], [0.002, 0.14, 0.003], [-0.001, 0.003, 0.06]], 0.003, 120.0,
                                 0.02, LoopSpecs(0.1, 0, "zoh", 5e-5, 1e-5, 0.1, 1e-6)),
}


def main():
    print("| vehicle | design search | check (runs) | both (target: < 30 s) | steps | check rate | per run |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, (J, limit, angle, rate, loop) in VEHICLES.items():
        t0 = time.perf_counter()
        vd = design_for_vehicle(J, limit, math.radians(angle), rate, control_period=loop.control_period,
                                certify=False)
        t1 = time.perf_counter()
        c = check_real_loop(vd, loop, DEFAULT_CHECK_RUNS)
        t2 = time.perf_counter()
        steps = c["runs"] * round(c["horizon"] / c["dt"])
        print(f"| {name} | {t1 - t0:.2f} s | {t2 - t1:.2f} s ({c['runs']}) | {t2 - t0:.2f} s | {steps:.3g} | "
              f"{steps / (t2 - t1):.3g} "
              f"steps/s | {(t2 - t1) / c['runs'] * 1e3:.1f} ms |")


if __name__ == "__main__":
    main()
