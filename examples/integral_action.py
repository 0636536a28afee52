"""Integral action against a constant torque
==========================================

The README satellite (J = diag(0.02, 0.025, 0.03) kg m^2, 0.01 N m per axis, 10 ms zero-order hold)
pointing after a 30-degree error under constant body torques of 1e-6, 1e-5 and 1e-4 N m in three
directions: homatt's certified u_hom for this vehicle (``design_for_vehicle``) against the
homogeneous PID ``u_hom_pi`` of the same degree whose PID is u_hom's linear part time-scaled by
``LAMBDA`` = 3 (kp = 9 K1, kd = 3 k2, ki = kp kd / 4: with lambda = 1 the loop uses 6 % of the
limit and takes 50 s; 3 brings its peak torque near u_hom's), anti-windup set to what the
wheels deliver and an integral limit of 0.01 rad s (3x the integral that cancels the largest
torque, 1e-4 N m on the 0.02 kg m^2 axis: ``|J^-1 tau| / ki`` = 3.6e-3); noise-free and with
measurement noise; and the same loop without the integral limit, to show the windup it removes.

    pip install ".[lmi,basilisk]" && python examples/integral_action.py --basilisk --out docs/integral

writes ``integral.png``, ``integral.json`` and ``integral.md`` (the tables of docs/integral.md);
``--basilisk`` also flies u_hom, u_hom_pi and Basilisk's mrpFeedback (without and with its
integral term, Ki matched to u_hom_pi's k_i) in Basilisk under the same torques.

The figure as committed (``docs/integral``):

.. image:: /integral/integral.png
   :alt: the figure this example writes
"""

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import homatt
from homatt.controllers import build_controller
from homatt.loop.results import stays_below_from

J = [0.02, 0.025, 0.03]
LIMIT = 0.01
H = 0.01
T_FINAL = 120.0
LATE = 100.0  # steady window [LATE, T_FINAL]
ACCURACY = math.radians(0.01)
INTEGRAL_LIMIT = 0.01  # rad s
LAMBDA = 3.0  # time scale of the PID against u_hom's linear part (poles x LAMBDA)
DIRECTIONS = {"x": [1.0, 0.0, 0.0], "(0, 1, 1)": [0.0, 1.0, 1.0], "(1, -2, 0.5)": [1.0, -2.0, 0.5]}
MAGNITUDES = [1e-6, 1e-5, 1e-4]


def controllers(integral_limit=INTEGRAL_LIMIT):
    vd = homatt.design_for_vehicle(J, LIMIT, math.radians(30.0), 0.0, control_period=H, certify=False)
    hom = vd.controller()
    k1 = float(np.max(np.linalg.eigvalsh(np.atleast_2d(vd.design.K1))))
    k2 = float(vd.design.k2)
    wind = LIMIT / max(J)  # the virtual control the weakest axis can deliver, rad/s^2
    kp, kd = k1 * LAMBDA ** 2, k2 * LAMBDA
    pi, _ = build_controller("u_hom_pi", {"mu": vd.design.mu, "kp": kp, "kd": kd, "ki": kp * kd / 4,
                                          "windup_limit": wind, "integral_limit": integral_limit}, np.diag(J), H)
    return vd, {"u_hom": hom, "u_hom_pi": pi}


def basilisk_rows(vd, ctrls, R0, ref):
    """u_hom, u_hom_pi and mrpFeedback flown in Basilisk under the torques along (1, -2, 0.5):
    mrpFeedback with the linear part of u_hom_pi (K = 4 kp j, P = kd j, j = trace(J)/3: sigma ~
    theta/4) and Ki = ki j / (P K / 4), its integral torque -P Ki K int(sigma) then matching
    -ki j int(theta); its integralLimit 1e-3 N m."""
    from homatt.integrations.basilisk_runs import MrpFeedbackGains, fly

    d = ctrls["u_hom_pi"].design
    j = sum(J) / 3.0
    K, P = 4.0 * d.kp * j, d.kd * j
    flown = {"u_hom": ctrls["u_hom"], "u_hom_pi": ctrls["u_hom_pi"], "mrpFeedback (no Ki)": MrpFeedbackGains(K, P),
             "mrpFeedback (Ki)": MrpFeedbackGains(K, P, d.ki * j / (P * K / 4.0), 1e-3)}
    direction = np.asarray(DIRECTIONS["(1, -2, 0.5)"]) / np.linalg.norm(DIRECTIONS["(1, -2, 0.5)"])
    rows = []
    for mag in MAGNITUDES[1:]:
        for name, c in flown.items():
            limit = None if isinstance(c, MrpFeedbackGains) else LIMIT
            r = fly(c, np.diag(J), ref, R0, np.zeros(3), T_FINAL, dt=H, control_period=H, torque_limit=limit,
                    disturbance_torque=mag * direction)
            rows.append({"torque": mag, "controller": name, "time_to_0.01deg": r.time_to(ACCURACY),
                         "steady_attitude_deg": math.degrees(float(r.error_angle[r.time >= LATE].max())),
                         "peak_torque": float(np.abs(r.torque).max())})
    return rows


def time_to(res, level):
    """First time after which ``|theta_e| < level`` holds to the end (inf if never)."""
    return stays_below_from(res.time, np.linalg.norm(res.theta_e, axis=1), level)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="integral-out")
    ap.add_argument("--basilisk", action="store_true", help="also fly them, and mrpFeedback, in Basilisk")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    vd, ctrls = controllers()
    Jm = np.diag(J)
    R0 = homatt.so3.exp(np.radians(30.0) * np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0))
    ref = homatt.ConstantAttitude(np.eye(3))
    rows, traces = [], {}
    t0 = time.perf_counter()
    for noise in (None, homatt.MeasurementNoise(1e-5, 1e-6)):
        for dname, direction in DIRECTIONS.items():
            for mag in MAGNITUDES:
                tau = mag * np.asarray(direction) / np.linalg.norm(direction)
                for name, c in ctrls.items():
                    res = homatt.simulate(c, Jm, ref, R0, np.zeros(3), T_FINAL, dt=H, torque_limit=LIMIT,
                                          sensor=noise, disturbances=homatt.ConstantTorque(tau), seed=1)
                    late = res.time >= LATE
                    row = {"noise": noise is not None, "direction": dname, "torque": mag, "controller": name,
                           "steady_attitude_deg": math.degrees(float(np.linalg.norm(res.theta_e[late], axis=1).max())),
                           "time_to_0.01deg": time_to(res, ACCURACY),
                           "peak_torque_share": float(np.abs(res.torque).max() / LIMIT)}
                    rows.append(row)
                    if noise is None and dname == "(1, -2, 0.5)" and mag == 1e-4:
                        traces[name] = (res.time, np.degrees(np.linalg.norm(res.theta_e, axis=1)))
    # the windup the integral limit removes: the largest torque, with and without the limit
    tau = 1e-4 * np.array(DIRECTIONS["(1, -2, 0.5)"]) / np.linalg.norm(DIRECTIONS["(1, -2, 0.5)"])
    windup = []
    for lim in (math.inf, 0.05, INTEGRAL_LIMIT):
        c = controllers(lim)[1]["u_hom_pi"]
        res = homatt.simulate(c, Jm, ref, R0, np.zeros(3), T_FINAL, dt=H, torque_limit=LIMIT,
                              disturbances=homatt.ConstantTorque(tau))
        e = np.degrees(np.linalg.norm(res.theta_e, axis=1))
        first = int(np.argmax(e < 1.0))
        windup.append({"integral_limit": lim, "time_to_0.01deg": time_to(res, ACCURACY),
                       "overshoot_deg": float(e[first:].max()), "steady_attitude_deg": float(e[res.time >= LATE].max())})
        if lim == math.inf:
            traces["u_hom_pi, no integral limit"] = (res.time, e)
    basilisk = basilisk_rows(vd, ctrls, R0, ref) if args.basilisk else []
    seconds = time.perf_counter() - t0
    lines = ["# Integral action: every run (`python examples/integral_action.py --out docs/integral`)", "",
             "| noise | torque direction | torque [N m] | controller | steady max \\|theta_e\\| [deg] | "
             "time to 0.01 deg [s] | peak torque / limit |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        t = r["time_to_0.01deg"]
        lines.append(f"| {'yes' if r['noise'] else 'no'} | {r['direction']} | {r['torque']:g} | {r['controller']} | "
                     f"{r['steady_attitude_deg']:.3g} | {'never' if not math.isfinite(t) else f'{t:.1f}'} | "
                     f"{r['peak_torque_share']:.2f} |")
    lines += ["", "| integral limit [rad s] | time to 0.01 deg [s] | largest \\|theta_e\\| after first below 1 deg [deg] | "
              "steady [deg] |", "|---|---|---|---|"]
    lines += [f"| {w['integral_limit']:g} | {w['time_to_0.01deg']:.1f} | {w['overshoot_deg']:.2f} | "
              f"{w['steady_attitude_deg']:.2g} |" for w in windup]
    if basilisk:
        lines += ["", "In Basilisk (external torque, 10 ms flight software, 10 ms dynamics step; mrpFeedback has no torque "
                  "limit):", "", "| torque [N m] | controller | steady max \\|theta_e\\| [deg] | time to 0.01 deg [s] | "
                  "peak torque [N m] |", "|---|---|---|---|---|"]
        for r in basilisk:
            t = r["time_to_0.01deg"]
            lines.append(f"| {r['torque']:g} | {r['controller']} | {r['steady_attitude_deg']:.3g} | "
                         f"{'never' if not math.isfinite(t) else f'{t:.1f}'} | {r['peak_torque']:.3g} |")
    (out / "integral.md").write_text("\n".join(lines) + "\n")
    (out / "integral.json").write_text(json.dumps({"rows": rows, "windup": windup, "basilisk": basilisk, "seconds": seconds, "u_hom": {
        "mu": vd.design.mu, "K1": float(np.max(np.linalg.eigvalsh(np.atleast_2d(vd.design.K1)))), "k2": vd.design.k2},
        "u_hom_pi": ctrls["u_hom_pi"].design.summary()}, indent=1, default=float) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    for name, (t, e) in traces.items():
        ax.semilogy(t, np.maximum(e, 1e-12), label=name, ls="--" if "no integral" in name else "-")
    ax.axhline(0.01, color="k", ls=":", lw=0.8, label="0.01 deg")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|theta_e| [deg] (floored at 1e-12)")
    ax.set_title("1e-4 N m along (1, -2, 0.5), 0.01 N m limit, 10 ms hold", fontsize=9)
    ax.legend()
    fig.savefig(out / "integral.png", dpi=130)
    print("\n".join(lines))
    print(f"wrote {out}/integral.md, integral.json, integral.png ({seconds:.0f} s)")


if __name__ == "__main__":
    main()
