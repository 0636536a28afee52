"""A reaction-wheel slew in Basilisk
=================================

A 150-degree slew of a small satellite with reaction wheels in Basilisk: homatt's u_hom against
Basilisk's mrpFeedback.

    pip install ".[basilisk]" && python examples/basilisk_slew.py --out basilisk_slew

The satellite: hub inertia J = diag(0.02, 0.025, 0.03) kg m^2 (wheels included, as Basilisk's
IHubPntBc_B), three Blue Canyon RWP015 wheels from Basilisk's rwFactory on the body axes
(4 mN m, 15 mN m s, 6000 rpm each; Basilisk clips each motor torque at 4 mN m), at rest, to a
target 150 degrees away about (1, 2, 2)/3.  u_hom is designed for this body and the wheels' torque
limit by homatt's specs design (certified over ``|theta_e(0)|`` <= 150 deg at rest); mrpFeedback gets
the gains of the same linearization (the PD equal to u_hom on its unit level set: K = 4 k1 j,
P = k2 j, j = trace(J)/3).  Both see the same flight-software inertia and wheel states.

Writes ``table.md`` and ``slew.png`` into ``--out``; ``--quick`` runs a shorter horizon and fewer
cases (for a smoke test).  The committed ``docs/basilisk/`` was written by
``python examples/basilisk_slew.py --out docs/basilisk``.

The figure as committed (``docs/basilisk``):

.. image:: /basilisk/slew.png
   :alt: the figure this example writes
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from homatt import so3
from homatt.controllers import ImplicitHomogeneousController
from homatt.integrations.basilisk_runs import Wheels, fly, mrp_feedback_gains
from homatt.loop.trajectories import ConstantAttitude
from homatt.design.vehicle_design import design_for_vehicle

HUB_INERTIA = np.diag([0.02, 0.025, 0.03])
WHEELS = Wheels("BCT_RWP015")
WHEEL_TORQUE = 0.004  # N m, RWP015
WHEEL_MOMENTUM = 0.015  # N m s
WHEEL_SPEED = 6000 * 2 * math.pi / 60  # rad/s
WHEEL_SPIN_INERTIA = WHEEL_MOMENTUM / WHEEL_SPEED  # rwFactory's Js = maxMomentum / Omega_max
SLEW = math.radians(150.0)
AXIS = np.array([1.0, 2.0, 2.0]) / 3.0
NAV_NOISE = (math.radians(0.005), math.radians(0.002))  # simpleNav white noise, rad and rad/s


def flight_inertia():
    """The flight software's I_s: Basilisk's hub inertia counts the wheels' spin inertia, the
    body equation does not (its wheel momentum is J_s (Omega + g . omega)): I_s = J - sum J_s g g^T."""
    G = np.array(WHEELS.axes)
    return HUB_INERTIA - WHEEL_SPIN_INERTIA * G.T @ G


def cases(design, quick: bool):
    hom = design.controller()
    k1, k2 = float(-design.design.K[0, 0]), float(-design.design.K[0, 3])
    pd = mrp_feedback_gains(k1, k2, HUB_INERTIA)
    out = [("u_hom", hom, 1e-3, None), ("mrpFeedback", pd, 1e-3, None),
           ("u_hom, nav noise", hom, 1e-3, NAV_NOISE), ("mrpFeedback, nav noise", pd, 1e-3, NAV_NOISE)]
    for h in ((0.05,) if quick else (0.01, 0.05)):
        out += [(f"u_hom, control {h * 1e3:.0f} ms", hom, h, None),
                (f"implicit u_hom, {h * 1e3:.0f} ms", ImplicitHomogeneousController(design.design, h), h, None),
                (f"mrpFeedback, control {h * 1e3:.0f} ms", pd, h, None)]
    return out, (k1, k2, pd)


def metrics(run, horizon):
    final = run.time >= run.time[-1] - 10.0
    return dict(settle=run.time_to(math.radians(0.01)), peak_torque=float(np.abs(run.wheel_torques).max()),
                peak_speed=float(np.abs(run.wheel_speeds).max()),
                momentum=float(np.abs(run.wheel_speeds).max()) * WHEEL_SPIN_INERTIA, energy=run.energy(),
                final=float(np.degrees(run.error_angle[final].mean())), wall=run.wall_time)


def write_table(out: Path, rows, design, gains, horizon, total):
    k1, k2, pd = gains
    g = design.guarantee
    lines = [
        "# 150-degree slew with three BCT RWP015 wheels (Basilisk)",
        "",
        "J = diag(0.02, 0.025, 0.03) kg m^2, wheels 4 mN m / 15 mN m s / 6000 rpm on the body axes, at rest;",
        f"dynamics at 1 ms, {horizon:g} s. u_hom: specs design for 4 mN m over |theta_e(0)| <= 150 deg "
        f"(mu = {design.design.mu:.4g}, K1 = {k1:.4g} I, k2 = {k2:.4g}; certified settling bound "
        f"{g.settling_time_bound:.2f} s, torque bound {np.abs(g.torque_bound).max() * 1e3:.2f} mN m). "
        f"mrpFeedback: K = {pd.K:.4g}, P = {pd.P:.4g} (same linearization).",
        "",
        "| case | time to 0.01 deg (s) | peak wheel torque (mN m) | peak wheel speed (rpm) | peak wheel momentum (mN m s) | "
        "energy int M^2 dt (N^2 m^2 s) | mean error, last 10 s (deg) | Basilisk wall time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, m in rows:
        settle = "not reached" if not math.isfinite(m["settle"]) else f"{m['settle']:.2f}"
        lines.append(f"| {name} | {settle} | {m['peak_torque'] * 1e3:.3f} | {m['peak_speed'] * 60 / (2 * math.pi):.0f} | "
                     f"{m['momentum'] * 1e3:.2f} | {m['energy']:.3e} | {m['final']:.2e} | {m['wall']:.2f} |")
    lines += ["", f"Nav noise: simpleNav white noise {math.degrees(NAV_NOISE[0]):g} deg, "
              f"{math.degrees(NAV_NOISE[1]):g} deg/s (1 sigma), random walk bounded at 3 sigma. "
              "Under noise the settling bound does not apply (Theorem 3 assumes exact measurements); "
              "with a control period above 1 ms the design's sampled-loop margin is what is tested.",
              f"Produced by `python examples/basilisk_slew.py --out {out}` in {total:.0f} s.", ""]
    (out / "table.md").write_text("\n".join(lines))


def plot(out: Path, runs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    for name, run in runs:
        line, = ax[0].semilogy(run.time, np.degrees(np.maximum(run.error_angle, 1e-12)), label=name)
        for i in range(run.wheel_torques.shape[1]):
            ax[1].plot(run.time, run.wheel_torques[:, i] * 1e3, color=line.get_color(),
                       label=name if i == 0 else None, lw=1)
            ax[2].plot(run.time, run.wheel_speeds[:, i] * 60 / (2 * math.pi), color=line.get_color(),
                       label=name if i == 0 else None, lw=1)
    ax[0].axhline(0.01, color="k", ls=":", lw=1, label="0.01 deg")
    ax[0].set_ylabel("|theta_e| (deg)")
    ax[0].set_ylim(1e-8, 300)
    for s in (1, -1):
        ax[1].axhline(s * WHEEL_TORQUE * 1e3, color="r", ls="--", lw=1, label="wheel torque limit" if s > 0 else None)
        ax[2].axhline(s * 6000, color="r", ls="--", lw=1, label="wheel speed limit" if s > 0 else None)
    ax[1].set_ylabel("wheel motor torque (mN m)")
    ax[2].set_ylabel("wheel speed (rpm)")
    ax[2].set_xlabel("t (s)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="upper right")
    fig.suptitle("150 deg slew, three RWP015 wheels, Basilisk: u_hom (specs design) and mrpFeedback")
    fig.tight_layout()
    fig.savefig(out / "slew.png", dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="basilisk_slew", help="output folder (created)")
    parser.add_argument("--quick", action="store_true", help="shorter horizon, fewer cases")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    horizon = 30.0 if args.quick else 100.0
    design = design_for_vehicle(HUB_INERTIA, WHEEL_TORQUE, SLEW, 0.0)
    target = ConstantAttitude(so3.exp(AXIS * SLEW))
    todo, gains = cases(design, args.quick)
    rows, runs = [], []
    for name, controller, period, noise in todo:
        run = fly(controller, HUB_INERTIA, target, None, None, horizon, control_period=period, wheels=WHEELS,
                  nav_noise=noise, flight_inertia=flight_inertia())
        m = metrics(run, horizon)
        rows.append((name, m))
        if noise is None and period == 1e-3:
            runs.append((name, run))
        print(f"{name}: 0.01 deg at {m['settle']:.2f} s, peak wheel torque {m['peak_torque'] * 1e3:.3f} mN m, "
              f"peak speed {m['peak_speed'] * 60 / (2 * math.pi):.0f} rpm, final {m['final']:.2e} deg", flush=True)
    total = time.perf_counter() - start
    write_table(out, rows, design, gains, horizon, total)
    plot(out, runs)
    print(f"wrote {out / 'table.md'} and {out / 'slew.png'} ({total:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
