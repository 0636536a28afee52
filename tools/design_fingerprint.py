"""Fingerprint the design search: design seven vehicles and save each design's gains, level, settling
and torque bounds, so that two checkouts can be compared (bit for bit, and where they differ, by how
much), with the search's time per vehicle.

    PYTHONPATH=src python tools/design_fingerprint.py new.json
    PYTHONPATH=/path/to/other/checkout/src python tools/design_fingerprint.py old.json
    python tools/design_fingerprint.py --compare old.json new.json

The vehicles: the four of ``bench/design.py`` (3U cubesat, microsatellite, the paper's body, the 6U
cubesat at 10 Hz), the 3U cubesat with a 120 s settling target, with Corollary 2 (u_fxt) and
tracking a bounded reference (0.02 rad/s, 0.001 rad/s^2).
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

VEHICLES = {
    # name: inertia, limit, angle [deg], rate, keywords of design_for_vehicle
    "3U cubesat": ([0.02, 0.025, 0.03], 0.01, 90.0, 0.05, {}),
    "microsatellite": ([1.5, 1.8, 1.2], 0.05, 180.0, 0.02, {}),
    "paper's body": (np.diag([0.01, 0.0082, 0.0148]), 0.5, 180.0, 1.0, {}),
    "6U cubesat, 10 Hz": ([[0.12, 0.002, -0.001], [0.002, 0.14, 0.003], [-0.001, 0.003, 0.06]], 0.003, 120.0, 0.02,
                          {"control_period": 0.1}),
    "3U cubesat, 120 s target": ([0.02, 0.025, 0.03], 0.01, 90.0, 0.05, {"settling_time": 120.0}),
    "3U cubesat, u_fxt": ([0.02, 0.025, 0.03], 0.01, 90.0, 0.05, {"fixed_time": True}),
    "3U cubesat, tracking": ([0.02, 0.025, 0.03], 0.05, 30.0, 0.05,
                             {"reference_rate": 0.02, "reference_acceleration": 0.001}),
}


def compare(old_path: str, new_path: str) -> int:
    a, b = json.loads(open(old_path).read()), json.loads(open(new_path).read())
    differ = 0
    for name in a:
        for field in a[name]:
            if field == "seconds":
                continue
            x, y = np.asarray(a[name][field], float), np.asarray(b[name][field], float)
            if not np.array_equal(x, y):
                differ += 1
                rel = np.max(np.abs(x - y) / np.maximum(np.abs(x), 1e-300))
                print(f"{name}: {field} differs, largest relative difference {rel:.2g}")
    print(f"{differ} of {sum(len(v) - 1 for v in a.values())} fields differ")
    return 1 if differ else 0


def main() -> int:
    if len(sys.argv) == 4 and sys.argv[1] == "--compare":
        return compare(sys.argv[2], sys.argv[3])
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    from homatt.design.vehicle_design import design_for_vehicle

    out = {}
    for name, (J, limit, angle, rate, keywords) in VEHICLES.items():
        start = time.perf_counter()
        vd = design_for_vehicle(J, limit, math.radians(angle), rate, certify=False, **keywords)
        seconds = time.perf_counter() - start
        g = vd.guarantee
        out[name] = {"K": np.asarray(vd.design.K).tolist(), "level": g.level, "settling": g.settling_time_bound,
                     "torque": [float(v) for v in g.torque_bound], "seconds": seconds}
        print(f"{name}: design search {seconds:.2f} s, settling bound {g.settling_time_bound:.6g} s")
    with open(sys.argv[1], "w") as fh:
        json.dump(out, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
