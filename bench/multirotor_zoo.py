"""The zoo's multirotors in RotorPy (docs/multirotor.md, "The zoo's three vehicles").

    python bench/multirotor_zoo.py [--yaw-weight W] [--vehicles a,b] [--scenarios "roll 150|..."]

Each of homatt.vehicles' multirotors (RotorPy's Crazyflie and Hummingbird, PX4's x500) flown by
RotorPy's SE3Control (cmd_ctbm) and by HomogeneousControl with its defaults sized from the
vehicle's quad_params, in both abstractions, on: RotorPy's circle (1 m, 0.2 Hz, 10 s), the same in
a constant wind (1.5, -1, 0) m/s, and from upsets at hover (roll 60, roll 150, roll 90 with yaw
179.9 degrees; 6 s).  Printed: position RMS after 2 s, the largest distance from the reference,
the time after which the tilt stays below 5 degrees (upsets), RotorPy's exit (a crash says so).
"""

from __future__ import annotations

import importlib
import math

import numpy as np

from homatt.integrations.rotorpy import HomogeneousControl
from homatt.integrations.rotorpy_runs import fly, hover_start, scenario_trajectory
from homatt.so3 import exp
from homatt.vehicles import MULTIROTORS, multirotor

UPSETS = {"roll 60": (60.0, 0.0), "roll 150": (150.0, 0.0), "roll 90, yaw 180": (90.0, 179.9)}


def _flight(name, scenario, controller, yaw_weight=1.0):
    p = multirotor(name).quad_params
    se3 = importlib.import_module("rotorpy.controllers.quadrotor_control")
    hover = importlib.import_module("rotorpy.trajectories.hover_traj")
    if scenario in UPSETS:
        roll, yaw = UPSETS[scenario]
        R = exp(np.array([0.0, 0.0, math.radians(yaw)])) @ exp(np.array([math.radians(roll), 0.0, 0.0]))
        traj, T, wind, x0 = hover.HoverTraj(x0=np.zeros(3)), 6.0, None, hover_start(p, R=R)
    else:
        traj, T, wind, x0 = scenario_trajectory(scenario, p)
    if controller == "SE3Control":
        ctl, abstraction = se3.SE3Control(p), "cmd_ctbm"
    else:
        abstraction = controller
        ctl = HomogeneousControl(p, abstraction, yaw_weight=yaw_weight)
    f = fly(ctl, abstraction, p, traj, T, initial_state=x0, wind=wind)
    crashed = not f.exit.startswith("Timeout")
    err = np.linalg.norm(f.position - f.reference, axis=1)
    mode = "" if controller == "SE3Control" else f" ({ctl.rate_mode})" if abstraction == "cmd_ctbr" else ""
    tilt = f.tilt_settled(5.0) if scenario in UPSETS else math.nan
    return (f"| {name} | {scenario} | {controller if controller == 'SE3Control' else 'homatt ' + controller}{mode} | "
            f"{'crashed' if crashed else f'{f.position_rms(2.0):.4g}'} | {'-' if crashed else f'{err.max():.3g}'} | "
            f"{'-' if math.isnan(tilt) else ('never' if not math.isfinite(tilt) or crashed else f'{tilt:.3g}')} |")


def main():
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("--yaw-weight", type=float, default=1.0, help="HomogeneousControl's yaw_weight (default 1)")
    ap.add_argument("--vehicles", default=",".join(MULTIROTORS))
    ap.add_argument("--scenarios", default="|".join(("circle", "circle, constant wind", *UPSETS)),
                    help="scenario names separated by '|'")
    args = ap.parse_args()
    scenarios = [x.strip() for x in args.scenarios.split("|")]
    print(f"yaw weight {args.yaw_weight:g}")
    print("| vehicle | scenario | controller | position RMS after 2 s (m) | largest error (m) | "
          "tilt < 5 deg for good after (s) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in args.vehicles.split(","):
        for scenario in scenarios:
            for controller in ("SE3Control", "cmd_ctbm", "cmd_ctbr"):
                print(_flight(name, scenario, controller, args.yaw_weight), flush=True)


if __name__ == "__main__":
    main()
