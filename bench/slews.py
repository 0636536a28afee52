"""Slews near the actuator's limit: homatt's certified design against the eigenaxis bang-bang
time, a PD sized to the same torque budget, a saturated PD and Lee's controller, on the same
slews (homatt.studies.slews; docs/slews.md).

    python bench/slews.py [--out docs/slews] [--json] [--basilisk]

prints one markdown table per vehicle (and writes them, with the rows as JSON, to --out).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import homatt
from homatt.studies.slews import compare_slews, table_lines

VEHICLES = {
    # name: inertia, torque limit [N m], slew angle [deg], largest initial rate [rad/s], control period [s]
    "README 3U cubesat": ([0.02, 0.025, 0.03], 0.01, 90.0, 0.05, 0.01),
    "6U cubesat": ([[0.12, 0.002, -0.001], [0.002, 0.14, 0.003], [-0.001, 0.003, 0.06]], 0.003, 120.0, 0.02, 0.01),
    "paper's body": (np.diag([0.01, 0.0082, 0.0148]), 0.5, 90.0, 1.0, 0.001),
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="write slews.md and slews.json there")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON instead of tables")
    ap.add_argument("--basilisk", action="store_true", help="also mrpFeedback flown in Basilisk (basilisk extra)")
    args = ap.parse_args(argv)
    out_rows, text = {}, ["# Slews of docs/slews.md, every axis (`python bench/slews.py --basilisk --out docs/slews`)", ""]
    for name, (J, limit, angle, rate, h) in VEHICLES.items():
        t0 = time.perf_counter()
        vd = homatt.design_for_vehicle(J, limit, math.radians(angle), rate, control_period=h, certify=False)
        rows = compare_slews(vd, control_period=h, basilisk=args.basilisk)
        seconds = time.perf_counter() - t0
        out_rows[name] = {"rows": rows, "seconds": seconds, "proven_lower_bound": vd.specs.time_optimal_bound,
                          "settling_time_bound": vd.guarantee.settling_time_bound}
        text += [f"## {name}: J = {np.asarray(J).tolist()}, limit {limit} N m, {angle:g} deg, "
                 f"initial rate up to {rate} rad/s, control period {h:g} s", ""]
        text += table_lines(rows, vd.specs.time_optimal_bound)
        text += ["", f"(homatt's certified settling-time bound over the set: {vd.guarantee.settling_time_bound:.4g} s; "
                 f"measured in {seconds:.1f} s)", ""]
    if args.json:
        print(json.dumps(out_rows, indent=1, default=float))
    else:
        print("\n".join(text))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "slews.md").write_text("\n".join(text) + "\n")
        (out / "slews.json").write_text(json.dumps(out_rows, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
