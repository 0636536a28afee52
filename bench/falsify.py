"""What the adversary costs and what it finds (docs/real-loop.md, "The adversary").

    python bench/falsify.py [--busy]

For each vehicle of tests/test_falsify.py: the wall time of the design for the real loop (the
search, the 200-run check and the default adversary, what `homatt design ... --control-period
...` runs), then an adversary of another seed (1024 runs) against the printed bounds, and the
slow square waves of noise that broke homatt 0.3's bounds: the largest ratio measured / printed
per bound (<= 1: the bound holds against it).  ``--busy`` runs a CPU-bound neighbour process
beside it (the figures of a shared machine).  Run it alone otherwise: the machine has two cores.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import busy_neighbour  # noqa: E402

from homatt.design.real_loop import LoopSpecs
from homatt.studies.falsify import evaluate_inputs, square_wave_inputs
from homatt.studies.real_loop import adversary_setting, design_for_real_loop, falsify_guarantee

CUBESAT_6U = [[0.12, 0.002, -0.001], [0.002, 0.14, 0.003], [-0.001, 0.003, 0.06]]
VEHICLES = {
    # name: inertia, limit, angle [deg], rate, loop
    "6U cubesat, 10 Hz": (CUBESAT_6U, 0.003, 120, 0.02, LoopSpecs(0.1, 0, "zoh", 5e-5, 1e-5, 0.1, 1e-6)),
    "6U cubesat, 10 Hz, delay 1": (CUBESAT_6U, 0.003, 120, 0.02, LoopSpecs(0.1, 1, "zoh", 5e-5, 1e-5, 0.1, 1e-6)),
    "3U cubesat (README), 100 Hz": ([0.02, 0.025, 0.03], 0.01, 90, 0.05,
                                    LoopSpecs(0.01, 0, "zoh", 5e-5, 1e-5, 0.1, 1e-6)),
    "12U cubesat, 5 Hz, delay 1": ([[0.35, 0.004, -0.002], [0.004, 0.42, 0.006], [-0.002, 0.006, 0.21]], 0.004, 120,
                                   0.02, LoopSpecs(0.2, 1, "zoh", 5e-5, 1e-5, 0.08, 5e-6)),
    "microsat, 1 Hz": ([[4.2, 0.12, -0.08], [0.12, 5.1, 0.15], [-0.08, 0.15, 3.3]], 0.02, 90, 0.01,
                       LoopSpecs(1.0, 0, "zoh", 2e-5, 5e-6, 0.15, 2e-5)),
}


def square_wave_ratios(vd) -> dict:
    g = vd.practical
    st = adversary_setting(vd, g.loop, horizon=g.checked["horizon"])
    h, D = g.loop.control_period, g.loop.inertia_uncertainty
    cases = [square_wave_inputs(st, k * h, inertia_factor=f, corner=c) for k in (30, 40, 50, 60, 80)
             for f in (1 - D, 0.9 if D >= 0.1 else 1.0) for c in ((1, 1, 1, 1, 1, 1), (1, 1, 1, -1, -1, -1))]
    m = evaluate_inputs(st, cases, levels=(g.attitude_accuracy, g.rate_accuracy))
    return {"attitude": m["steady_attitude"].max() / g.attitude_accuracy,
            "rate": m["steady_rate"].max() / g.rate_accuracy,
            "time": m["exits"].max() / g.time_to_accuracy, "torque": float((m["peak"] / g.torque_bound).max())}


def main():
    with busy_neighbour("--busy" in sys.argv):
        _table()


def _table():
    print("| vehicle | design + check + adversary | adversary's runs | another adversary (1024 runs, seed 7): "
          "worst / bound, attitude, rate, time, torque | its time | slow square waves: worst / bound |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, (J, limit, angle, rate, loop) in VEHICLES.items():
        t0 = time.perf_counter()
        vd = design_for_real_loop(np.asarray(J), limit, math.radians(angle), rate, loop=loop, certify=False)
        t1 = time.perf_counter()
        f = falsify_guarantee(vd, runs=1024, seed=7)
        t2 = time.perf_counter()
        sq = square_wave_ratios(vd)
        r = f["ratios"]
        print(f"| {name} | {t1 - t0:.1f} s | {vd.practical.checked['adversary']['runs']} | "
              f"{r['attitude']:.3f}, {r['rate']:.3f}, {r['time']:.3f}, {r['torque']:.3f} | {t2 - t1:.1f} s | "
              f"{sq['attitude']:.3f}, {sq['rate']:.3f}, {sq['time']:.3f}, {sq['torque']:.3f} |")


if __name__ == "__main__":
    main()
