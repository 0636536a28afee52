"""The real loop against its control period
========================================

The real loop against its control period: for three vehicles and the three digital laws, the
verified practical guarantee (pointing accuracy, rate stability, time to both) and the worst of
new simulated runs, from 1 ms up to the largest period at which the design search still finds a
loop that settles (docs/real-loop.md).

    python examples/real_loop_periods.py --out docs/real-loop

writes ``real_loop_periods.png`` (one column per vehicle) and ``real_loop_periods.json`` and
prints the table.  Each point: ``design_for_real_loop`` (check on ``--check`` runs, an adversary of
``--adversary`` runs, none by default), then
``verify_guarantee`` on ``--verify`` runs of another seed.

The figure as committed (``docs/real-loop``):

.. image:: /real-loop/real_loop_periods.png
   :alt: the figure this example writes
"""

import argparse
import json
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import homatt  # noqa: E402
from homatt.design.real_loop import LoopSpecs  # noqa: E402
from homatt.studies.real_loop import design_for_real_loop, verify_guarantee  # noqa: E402

#: name: inertia, torque limit, max angle [deg], max rate, noise (rad, rad/s), inertia uncertainty,
#: disturbance torque [N m]
VEHICLES = {
    "3U cubesat (README)": ([0.02, 0.025, 0.03], 0.01, 90.0, 0.05, (5e-5, 1e-5), 0.1, 1e-6),
    "6U cubesat": ([[0.12, 0.002, -0.001], [0.002, 0.14, 0.003], [-0.001, 0.003, 0.06]], 0.003, 120.0,
                              0.02, (5e-5, 1e-5), 0.1, 1e-6),
    "paper's body": (np.diag([0.01, 0.0082, 0.0148]), 0.5, 90.0, 1.0, (1e-3, 1e-3), 0.1, 1e-3),
}
LAWS = ("zoh", "semi-implicit", "implicit")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="real-loop-out", help="output folder")
    ap.add_argument("--check", type=int, default=100, help="runs behind each guarantee")
    ap.add_argument("--verify", type=int, default=200, help="new runs that recheck each guarantee")
    ap.add_argument("--periods", type=int, default=7, help="periods per vehicle: 1 ms times 4^k")
    ap.add_argument("--adversary", type=int, default=0, help="runs of the adversary behind each guarantee (0: the "
                    "sampled check alone, as the committed table; its runs are as long as the check's, so short periods cost most)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    t0 = time.time()
    for name, (J, limit, angle, rate, noise, D, tau) in VEHICLES.items():
        start = homatt.design_for_vehicle(J, limit, math.radians(angle), rate, certify=False)
        for law in LAWS:
            for k in range(args.periods):
                h = 1e-3 * 4.0 ** k
                loop = LoopSpecs(h, 0, law, noise[0], noise[1], D, tau)
                try:
                    vd = design_for_real_loop(J, limit, math.radians(angle), rate, loop=loop, certify=False,
                                              check_runs=args.check, start=start, adversary=args.adversary)
                except homatt.DesignInfeasibleError as exc:
                    rows.append({"vehicle": name, "law": law, "h": h, "feasible": False, "why": str(exc)})
                    print(f"{name:24s} {law:14s} h = {h:8.4g} s: {exc}")
                    break
                g = vd.practical
                v = verify_guarantee(vd, runs=args.verify, seed=1000 + k)
                rows.append({"vehicle": name, "law": law, "h": h, "feasible": True,
                             "time_scaled_by": vd.notes.get("time_scaled_by", 1.0),
                             "attitude_accuracy": g.attitude_accuracy, "rate_accuracy": g.rate_accuracy,
                             "time_to_accuracy": g.time_to_accuracy, "torque_bound": g.torque_bound.tolist(),
                             "verify": v})
                print(f"{name:24s} {law:14s} h = {h:8.4g} s: |theta_e| <= {math.degrees(g.attitude_accuracy):9.3g} "
                      f"deg (worst of {v['runs']} new runs {math.degrees(v['worst_attitude_error']):9.3g}), "
                      f"|omega_e| <= {g.rate_accuracy:9.3g} ({v['worst_rate_error']:9.3g}) rad/s, "
                      f"T = {g.time_to_accuracy:8.4g} s ({v['worst_time']:8.4g}); violations "
                      f"{v['time_violations'] + v['torque_violations']}; design slowed x"
                      f"{vd.notes.get('time_scaled_by', 1.0):.3g}")
    (out / "real_loop_periods.json").write_text(json.dumps({"rows": rows, "seconds": time.time() - t0,
                                                            "check_runs": args.check, "verify_runs": args.verify},
                                                           indent=1))
    figure(rows, out / "real_loop_periods.png")
    print(f"{len(rows)} points in {time.time() - t0:.0f} s -> {out}")


def figure(rows, path):
    names = list(VEHICLES)
    fig, axes = plt.subplots(3, len(names), figsize=(4.2 * len(names), 8.5), layout="constrained", squeeze=False)
    style = {"zoh": ("C3", "o"), "semi-implicit": ("C1", "v"), "implicit": ("C0", "s")}
    for col, name in enumerate(names):
        for law in LAWS:
            pts = [r for r in rows if r["vehicle"] == name and r["law"] == law and r["feasible"]]
            if not pts:
                continue
            h = np.array([r["h"] for r in pts])
            c, m = style[law]
            for row, (key, worst, scale) in enumerate((("attitude_accuracy", "worst_attitude_error", 180 / math.pi),
                                                      ("rate_accuracy", "worst_rate_error", 1.0),
                                                      ("time_to_accuracy", "worst_time", 1.0))):
                ax = axes[row, col]
                ax.loglog(h, scale * np.array([r[key] for r in pts]), color=c, marker=m, label=f"{law}: guarantee")
                ax.loglog(h, scale * np.array([r["verify"][worst] for r in pts]), color=c, marker=m, ls=":",
                          mfc="none", label=f"{law}: worst of new runs")
        axes[0, col].set_title(name, fontsize=10)
        axes[0, col].set_ylabel("pointing accuracy [deg]")
        axes[1, col].set_ylabel("rate stability [rad/s]")
        axes[2, col].set_ylabel("time to both [s]")
        axes[2, col].set_xlabel("control period h [s]")
        for ax in axes[:, col]:
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("The real loop's verified guarantee against the control period (noise, inertia +-10 %, "
                 "disturbance, saturation)", fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
