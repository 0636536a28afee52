"""The paper's Case 1 in MuJoCo
============================

The paper's Case 1 in MuJoCo next to homatt's own simulator (u_hom, u_1, u_2).

    pip install ".[mujoco]" && python examples/mujoco_tracking.py [--out docs/mujoco]

Writes OUT/mujoco_vs_homatt.png (``|xi|`` of both engines and their difference) and OUT/agreement.json,
and prints the agreement and the run times.

The figure as committed (``docs/mujoco``):

.. image:: /mujoco/mujoco_vs_homatt.png
   :alt: the figure this example writes
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from homatt.experiments import constants as C  # noqa: E402
from homatt.experiments.paper import paper_controllers  # noqa: E402
from homatt.integrations.mujoco import MujocoRigidBody  # noqa: E402
from homatt.loop.simulate import simulate  # noqa: E402
from homatt.loop.tracker import AttitudeTracker  # noqa: E402
from homatt.experiments.constants import paper_reference  # noqa: E402


def compare(t_final: float = 10.0) -> dict:
    ctrls, design, _ = paper_controllers()
    reference = paper_reference(horizon=t_final + 1.0)
    body = MujocoRigidBody(C.INERTIA, timestep=1e-3, integrator="RK4")
    out = {}
    for name in ("u_hom", "u_1", "u_2"):
        tracker = AttitudeTracker(ctrls[name], C.INERTIA, reference)
        t0 = time.perf_counter()
        mj = body.run(tracker, C.R0, C.OMEGA0, t_final, control_period=1e-3, norm=design.norm)
        t_mj = time.perf_counter() - t0
        t0 = time.perf_counter()
        hm = simulate(ctrls[name], C.INERTIA, reference, C.R0, C.OMEGA0, t_final, monitor=design.norm)
        t_hm = time.perf_counter() - t0
        until = int(np.flatnonzero(hm.xi_norm < 1e-3)[0]) if np.any(hm.xi_norm < 1e-3) else len(hm.time)
        diff = np.abs(mj.xi_norm - hm.xi_norm)
        out[name] = {
            "mujoco": mj, "homatt": hm,
            "max_abs_diff_until_1e-3": float(diff[:until].max()),
            "max_rel_diff_until_1e-3": float((diff / hm.xi_norm)[:until].max()),
            "max_abs_diff_whole_run": float(diff.max()),
            "mujoco_time_below_1e-3": mj.first_time_below(1e-3),
            "homatt_time_below_1e-3": hm.first_time_below(1e-3),
            "mujoco_jumps": [j.time for j in mj.jumps],
            "homatt_jumps": [j.time for j in hm.jumps],
            "mujoco_energy_4s": mj.control_energy(4.0),
            "homatt_energy_4s": hm.control_energy(4.0),
            "mujoco_runtime_s": t_mj,
            "homatt_runtime_s": t_hm,
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/mujoco")
    ap.add_argument("--t-final", type=float, default=10.0)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res = compare(args.t_final)
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True, layout="constrained")
    for name, color in (("u_hom", "C3"), ("u_1", "C0"), ("u_2", "C2")):
        r = res[name]
        ax.semilogy(r["homatt"].time, r["homatt"].xi_norm, color=color, lw=2.2, alpha=0.5, label=f"{name}, homatt")
        ax.semilogy(r["mujoco"].time, r["mujoco"].xi_norm, color=color, lw=0.9, ls="--", label=f"{name}, MuJoCo")
        ax2.semilogy(r["homatt"].time, np.abs(r["mujoco"].xi_norm - r["homatt"].xi_norm) + 1e-18, color=color, label=name)
    ax.set_ylabel(r"$|\xi|$")
    fig.suptitle("Case 1, same tracker: MuJoCo (RK4, 1 ms) vs homatt (RKMK4, 1 ms)", fontsize=10)
    ax.legend(fontsize=7, ncol=3)
    ax2.set_ylabel(r"$|\,|\xi|_{MuJoCo} - |\xi|_{homatt}\,|$")
    ax2.set_xlabel("t [s]")
    ax2.legend(fontsize=7)
    for a in (ax, ax2):
        a.grid(True, which="both", alpha=0.3)
    fig.savefig(out / "mujoco_vs_homatt.png", dpi=140, bbox_inches="tight")
    table = {n: {k: v for k, v in r.items() if k not in ("mujoco", "homatt")} for n, r in res.items()}
    (out / "agreement.json").write_text(json.dumps(table, indent=2))
    for n, r in table.items():
        print(f"{n}: max |xi| difference until |xi| < 1e-3: {r['max_abs_diff_until_1e-3']:.2e} "
              f"(relative {r['max_rel_diff_until_1e-3']:.2e}); |xi| < 1e-3 at {r['mujoco_time_below_1e-3']:.3f} s "
              f"(MuJoCo) / {r['homatt_time_below_1e-3']:.3f} s (homatt); runtime {r['mujoco_runtime_s']:.2f} s "
              f"(MuJoCo) / {r['homatt_runtime_s']:.2f} s (homatt)")
    print(f"wrote {out / 'mujoco_vs_homatt.png'}")


if __name__ == "__main__":
    main()
