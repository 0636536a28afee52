"""Slews near the actuator's limit: homatt's certified design against the eigenaxis bang-bang
time, a PD sized to the same torque budget, a saturated PD and Lee's controller, on the same
slews (homatt.studies.slews; docs/slews.md).

    python bench/slews.py [--out docs/slews] [--json] [--basilisk]
    python bench/slews.py --real-loop

prints one markdown table per vehicle (and writes them, with the rows as JSON, to --out);
``--real-loop``: only the README cubesat's planned slews about its worst axis flown as the loop
is flown (noise, inertia error, a one-period delay), verified on seeded runs.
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
    ap.add_argument("--real-loop", action="store_true", help="only the planned slews in the loop as flown")
    ap.add_argument("--hold-sweep", action="store_true",
                    help="only the peak torque over the certified bound against the hold's period")
    args = ap.parse_args(argv)
    if args.real_loop:
        return real_loop()
    if args.hold_sweep:
        return hold_sweep()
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


def hold_sweep() -> int:
    """The README cubesat's planned 90 deg slew about (1, 1, 1) from rest, flown with holds of 1 ms,
    0.2 ms and 0.1 ms: the largest ratio of the peak torque to the certified per-axis bound (the hold
    through the profile's switch; docs/slews.md)."""
    from homatt.so3 import exp
    from homatt.studies.slew_plan import plan_slew
    J, limit, angle, _, _ = VEHICLES["README 3U cubesat"]
    J = np.diag(J)
    e = np.ones(3) / math.sqrt(3)
    plan = plan_slew(J, limit, exp(-math.radians(angle) * e), np.eye(3), control_period=0.01, certify=False)
    bound = plan.design.guarantee.torque_bound
    print("| hold [s] | largest peak torque / certified bound |\n|---|---|")
    for h in (1e-3, 2e-4, 1e-4):
        T = math.ceil(1.2 * plan.completion_bound / h) * h
        res = homatt.simulate(plan.controller(), J, plan.reference, plan.reference.R_start, np.zeros(3), T, dt=h,
                              control_period=h, monitor=None)
        print(f"| {h:g} | {(np.abs(res.torque).max(axis=0) / bound).max():.5f} |", flush=True)
    return 0


def real_loop(seeds: int = 20) -> int:
    """The README cubesat's planned slew about its worst axis (rest, and 0.05 rad/s away), 10 ms hold,
    flown with attitude noise 1e-4 rad and rate noise 1e-5 rad/s (uniform, per component; ``seeds``
    runs), with the controller's inertia 10 % off either way, with one period of computation delay,
    and with all three: time until |theta_e| to the target stays below 0.01 deg, the largest
    |theta_e| over the last second, the peak torque share (the limit saturates the torque)."""
    from homatt.loop.results import stays_below_from
    from homatt.loop.sensors import ComputationDelay, MeasurementNoise
    from homatt.so3 import exp, log, rotation_angle
    from homatt.studies.slew_plan import plan_slew
    from homatt.studies.slews import slew_axes
    J, limit, angle, rate, h = VEHICLES["README 3U cubesat"]
    J = np.diag(J)
    e = slew_axes(J, limit, math.radians(angle))["worst"]
    noise = MeasurementNoise(1e-4, 1e-5)
    cases = {"nominal": {}, "noise": {"sensor": noise}, "inertia -10 %": {"controller_inertia": 0.9 * J},
             "inertia +10 %": {"controller_inertia": 1.1 * J}, "one-period delay": {"sensor": ComputationDelay()},
             "all (noise, +10 %, delay)": {"sensor": (noise, ComputationDelay()), "controller_inertia": 1.1 * J}}
    print("| start | loop | runs | time to 0.01 deg [s]: worst | largest abs(theta_e) over the last second [deg] "
          "| peak torque / limit |\n|---|---|---|---|---|---|")
    for start, w in (("rest", 0.0), ("0.05 rad/s away", rate)):
        R0 = exp(-math.radians(angle) * e)
        plan = plan_slew(J, limit, R0, np.eye(3), start_rate=-w, control_period=h, certify=False)
        T = math.ceil((plan.completion_bound + 3.0) / h) * h
        for name, kw in cases.items():
            n = seeds if "sensor" in kw and kw["sensor"] is not None and name != "one-period delay" else 1
            times, tails, peaks = [], [], []
            for seed in range(n):
                res = homatt.simulate(plan.controller(), J, plan.reference, R0, -w * e, T, dt=h, control_period=h,
                                      torque_limit=limit, seed=seed, monitor=None, **kw)
                err = rotation_angle(log(res.R))
                times.append(stays_below_from(res.time, err, math.radians(0.01)))
                tails.append(float(np.degrees(err[res.time >= T - 1.0].max())))
                peaks.append(float((np.abs(res.torque).max(axis=0) / limit).max()))
            worst = max(times)
            print(f"| {start} | {name} | {n} | {worst:.3f} | {max(tails):.2e} | {max(peaks):.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    main()
