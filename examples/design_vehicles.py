"""Designs from specs for three vehicles
=====================================

Designs from specs for a few vehicles: certified settling bound and torque bound against the
torque limit, and the sampled loop simulated over each initial set (docs/design.md).

    python examples/design_vehicles.py --out design-out

writes ``design-out/design_vehicles.png`` and ``design-out/design_vehicles.json`` (the numbers of
docs/design.md's table) and prints the table.

The figure as committed (``docs/design``):

.. image:: /design/design_vehicles.png
   :alt: the figure this example writes
"""

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import homatt
from homatt.experiments import constants as C
from homatt.design.set_bounds import set_guarantee
from homatt.design.vehicle_design import VehicleDesign, design_for_vehicle
from homatt.studies.design_check import check_by_simulation

VEHICLES = {
    # name: inertia [kg m^2], max angle [deg], max rate [rad/s]
    "3U cubesat": ([0.02, 0.025, 0.03], 90.0, 0.05),
    "microsatellite": ([1.5, 1.8, 1.2], 180.0, 0.02),
    "paper's body": (np.diag(C.INERTIA), 180.0, 1.0),
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="design-out", help="output folder")
    ap.add_argument("--samples", type=int, default=300, help="random initial errors per design (plus corners)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    limits = {"3U cubesat": [0.002, 0.005, 0.01, 0.02], "microsatellite": [0.01, 0.02, 0.05, 0.1],
              "paper's body": [0.1, 0.2, 0.5, 1.0]}
    rows = []
    for name, (J, angle, rate) in VEHICLES.items():
        for limit in limits[name]:
            t0 = time.perf_counter()
            vd = design_for_vehicle(J, limit, math.radians(angle), rate)
            wall = time.perf_counter() - t0
            chk = check_by_simulation(vd, samples=args.samples, seed=0)
            rows.append({"vehicle": name, "torque_limit": limit, "mu": vd.design.mu, "k1": vd.design.K1[0, 0],
                         "k2": vd.design.k2, "epsilon": vd.design.epsilon,
                         "settling_time_bound": vd.guarantee.settling_time_bound,
                         "torque_bound": float(vd.guarantee.torque_bound.max()),
                         "simulated_worst_time": chk["worst_time"], "simulated_peak_torque": max(chk["peak_torque"]),
                         "runs": chk["runs"], "certified": vd.certified, "design_seconds": wall,
                         "holds": chk["torque_within_bound"] and chk["settled_within_bound"]})
            print(f"{name:15s} limit {limit:6g} N m: mu {vd.design.mu:.3g}, bound {rows[-1]['settling_time_bound']:.3g} s"
                  f" (simulated worst {chk['worst_time']:.3g} s), torque bound {rows[-1]['torque_bound']:.3g} N m "
                  f"(simulated peak {rows[-1]['simulated_peak_torque']:.3g}), certified {vd.certified}, "
                  f"{chk['runs']} runs, holds {rows[-1]['holds']}")
    # the paper's body with its own reference, against the paper's gains over the same set
    ref = homatt.paper_reference(horizon=30.0)
    vd = design_for_vehicle(C.INERTIA, 0.5, math.pi, 1.0, reference=ref, reference_horizon=10.0)
    chk = check_by_simulation(vd, reference=ref, samples=args.samples, seed=0)
    paper_design = homatt.design_attitude(C.MU, C.K1, C.K2, C.EPSILON)
    paper = set_guarantee(paper_design, vd.specs)
    paper_chk = check_by_simulation(VehicleDesign(paper_design, vd.specs, paper), reference=ref, samples=args.samples,
                                    seed=0)
    tracking = {"design": {"mu": vd.design.mu, "k1": vd.design.K1[0, 0], "k2": vd.design.k2,
                           "epsilon": vd.design.epsilon, "settling_time_bound": vd.guarantee.settling_time_bound,
                           "torque_bound": vd.guarantee.torque_bound.tolist(), "simulated_worst_time": chk["worst_time"],
                           "simulated_peak_torque": chk["peak_torque"], "runs": chk["runs"]},
                "paper_gains": {"settling_time_bound": paper.settling_time_bound,
                                "torque_bound": paper.torque_bound.tolist(), "within_limit": paper.within_limit,
                                "simulated_worst_time": paper_chk["worst_time"],
                                "simulated_peak_torque": paper_chk["peak_torque"],
                                "simulated_within_limit": paper_chk["torque_within_limit"]}}
    print("paper's body tracking its reference, 0.5 N m, |theta_e| <= 180 deg, |omega_e| <= 1 rad/s:")
    print("  designed:", json.dumps(tracking["design"]))
    print("  paper's gains:", json.dumps(tracking["paper_gains"]))
    (out / "design_vehicles.json").write_text(json.dumps({"vehicles": rows, "paper_tracking": tracking}, indent=2))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    for k, name in enumerate(VEHICLES):
        r = [x for x in rows if x["vehicle"] == name]
        lim = np.array([x["torque_limit"] for x in r])
        axes[0].loglog(lim, [x["settling_time_bound"] for x in r], "o-", color=f"C{k}", label=f"{name}: bound")
        axes[0].loglog(lim, [x["simulated_worst_time"] for x in r], "s--", color=f"C{k}", mfc="none",
                       label=f"{name}: simulated worst")
        axes[1].loglog(lim, [x["torque_bound"] for x in r], "o-", color=f"C{k}", label=f"{name}: bound")
        axes[1].loglog(lim, [x["simulated_peak_torque"] for x in r], "s--", color=f"C{k}", mfc="none",
                       label=f"{name}: simulated peak")
    lo, hi = min(min(v) for v in limits.values()), max(max(v) for v in limits.values())
    axes[1].loglog([lo, hi], [lo, hi], "k:", lw=1, label="the limit")
    axes[0].set_xlabel("torque limit [N m]")
    axes[0].set_ylabel("time to |xi| < 1e-5 [s]")
    axes[1].set_xlabel("torque limit [N m]")
    axes[1].set_ylabel("max |M_i| [N m]")
    axes[0].set_title("settling: certified bound vs simulated worst")
    axes[1].set_title("torque: certified bound vs simulated peak")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.savefig(out / "design_vehicles.png", dpi=120)
    print(f"wrote {out / 'design_vehicles.png'} and {out / 'design_vehicles.json'}")


if __name__ == "__main__":
    main()
