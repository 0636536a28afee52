"""homatt against RotorPy's SE3Control on RotorPy's Crazyflie: the table and figure of docs/multirotor.md.

    pip install ".[rotorpy]" && python bench/multirotor.py --out docs/multirotor

Every flight is RotorPy 3's own simulation (``Multirotor`` with rotor aerodynamics and motor
dynamics, ``Environment`` at 500 Hz, the true state fed back) of the Crazyflie parameters.  For each
scenario of ``homatt.integrations.rotorpy_runs.SCENARIOS`` (and a yaw scenario for tilt priority)
and each controller: position RMS after 2 s, attitude RMS against the controller's own command,
the thrust-axis error RMS, the time after which the tilt stays below 5 degrees, the share of steps
with a motor command outside the motors' range, and the controller's median cost per call.  Writes ``multirotor.md``,
``multirotor.json`` and ``multirotor.png`` to ``--out`` (or prints the table only).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine  # noqa: E402

import numpy as np  # noqa: E402

from homatt.controllers.rate_setpoint import HomogeneousRateLaw  # noqa: E402
from homatt.integrations.rotorpy import HomogeneousControl  # noqa: E402
from homatt.integrations.rotorpy_runs import SCENARIOS, fly, hover_start, scenario_trajectory  # noqa: E402
from homatt.so3 import exp  # noqa: E402

YAW_SCENARIO = "150 deg yaw error + 1 m step"
#: where "tilt below 5 degrees" measures a recovery (elsewhere the reference itself tilts)
TILT_ROWS = ("hover step", "60 deg upset", YAW_SCENARIO)


def controllers(quad_params, scenario):
    from rotorpy.controllers.quadrotor_control import SE3Control
    out = {"SE3Control (cmd_ctbm)": (lambda: SE3Control(quad_params), "cmd_ctbm"),
           "homatt u_hom (cmd_ctbm)": (lambda: HomogeneousControl(quad_params, "cmd_ctbm"), "cmd_ctbm"),
           "homatt rate law (cmd_ctbr)": (lambda: HomogeneousControl(quad_params, "cmd_ctbr"), "cmd_ctbr")}
    if scenario in ("hover step", "circle"):
        out["SE3Control (cmd_ctbr)"] = (lambda: SE3Control(quad_params), "cmd_ctbr")
    if "wind" in scenario or "gusts" in scenario:
        out["homatt u_hom + position integral (cmd_ctbm)"] = (
            lambda: HomogeneousControl(quad_params, "cmd_ctbm", ki_pos=(4.0, 4.0, 8.0)), "cmd_ctbm")
    if scenario == YAW_SCENARIO:
        out = {k: v for k, v in out.items() if "ctbr)" not in k or "homatt" in k}
        out["homatt u_hom, yaw weight 0.3 (cmd_ctbm)"] = (
            lambda: HomogeneousControl(quad_params, "cmd_ctbm", yaw_weight=0.3), "cmd_ctbm")
        out["homatt rate law, yaw weight 0.3 (cmd_ctbr)"] = (
            lambda: HomogeneousControl(quad_params, "cmd_ctbr", yaw_weight=0.3), "cmd_ctbr")
    return out


def setup(name, quad_params):
    if name == YAW_SCENARIO:
        from rotorpy.trajectories.hover_traj import HoverTraj
        start = hover_start(quad_params, R=exp(np.array([0.0, 0.0, math.radians(150.0)])))
        return HoverTraj(x0=np.array([1.0, 0.0, 0.0])), 5.0, None, start
    return scenario_trajectory(name, quad_params)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="folder for multirotor.md/.json/.png")
    ap.add_argument("--scenarios", nargs="*", default=None, help="a subset of the scenarios")
    ap.add_argument("--rate-law-sweep", action="store_true",
                    help="only the circle with cmd_ctbr for a grid of the rate law's (gain, mu)")
    ap.add_argument("--no-aero", action="store_true",
                    help="only the circle with RotorPy's aerodynamics off, and homatt without its drag feed-forward")
    ap.add_argument("--call-cost", action="store_true",
                    help="only the controllers' cost per call, quiet and beside a CPU-bound neighbour process")
    ap.add_argument("--from-specs", action="store_true",
                    help="only HomogeneousControl.from_specs for a ladder of settling targets")
    args = ap.parse_args(argv)
    from rotorpy.vehicles.crazyflie_params import quad_params
    if args.rate_law_sweep:
        return rate_law_sweep(quad_params)
    if args.no_aero:
        return without_aerodynamics(quad_params)
    if args.from_specs:
        return from_specs_ladder(quad_params)
    if args.call_cost:
        return call_cost(quad_params)
    names = args.scenarios or list(SCENARIOS) + [YAW_SCENARIO]
    rows, flights = [], {}
    t_start = time.perf_counter()
    for name in names:
        for label, (make, abstraction) in controllers(quad_params, name).items():
            traj, T, wind, x0 = setup(name, quad_params)
            t0 = time.perf_counter()
            f = fly(make(), abstraction, quad_params, traj, T, initial_state=x0, wind=wind)
            row = {"scenario": name, "controller": label, "position_rms": f.position_rms(),
                   "attitude_rms_deg": math.degrees(f.attitude_rms()), "tilt_below_5deg_after": f.tilt_settled(),
                   "thrust_axis_rms_deg": math.degrees(f.thrust_axis_rms()),
                   "motor_saturated_share": f.motor_saturation_share(), "us_per_call": f.seconds_per_call * 1e6,
                   "wall_s": time.perf_counter() - t0}
            rows.append(row)
            flights[(name, label)] = f
            print(f"{name:30s} {label:44s} pos {row['position_rms']:.4f} m  att {row['attitude_rms_deg']:.3f} deg  "
                  f"tilt<5 after {row['tilt_below_5deg_after']:.2f} s  sat {row['motor_saturated_share']:.3f}  "
                  f"{row['us_per_call']:.0f} us/call", flush=True)
    total = time.perf_counter() - t_start
    table = ["| scenario | controller | position RMS after 2 s (m) | attitude RMS after 2 s (deg) "
             "| thrust-axis error RMS (deg) | tilt < 5 deg for good after (s) | motor saturated (share of steps) "
             "| cost per call (us) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        tilt = f"{r['tilt_below_5deg_after']:.3g}" if r["scenario"] in TILT_ROWS else "-"
        table.append(f"| {r['scenario']} | {r['controller']} | {r['position_rms']:.4g} | {r['attitude_rms_deg']:.3g} | "
                     f"{r['thrust_axis_rms_deg']:.3g} | {tilt} | {r['motor_saturated_share']:.3g} | "
                     f"{r['us_per_call']:.0f} |")
    print("\n".join(table))
    print(f"{len(rows)} flights in {total:.1f} s on {machine()}")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "multirotor.json").write_text(json.dumps({"machine": machine(), "rows": rows}, indent=1) + "\n")
        (args.out / "multirotor.md").write_text(
            "# RotorPy flights: the measured table\n\n"
            f"Written by `python bench/multirotor.py --out {args.out}` ({len(rows)} flights, {total:.0f} s on "
            f"{machine()}).\n\n" + "\n".join(table) + "\n")
        figure(flights, args.out / "multirotor.png")
    return 0


def rate_law_sweep(quad_params) -> int:
    """Position RMS after 2 s on the 10 s circle with cmd_ctbr for the rate law's (gain, mu), rate limit 10 rad/s."""
    print("| gain k | mu | position RMS after 2 s (m) |\n|---|---|---|")
    for k, mu in [(4, 0.0), (8, 0.0), (12, 0.0), (3, -0.3), (4, -0.2), (6, -0.2), (8, -0.2), (4, -0.1), (6, -0.1),
                  (8, -0.1), (12, -0.1)]:
        traj, T, wind, x0 = scenario_trajectory("circle", quad_params)
        law = HomogeneousRateLaw(k, mu, 10.0)
        f = fly(HomogeneousControl(quad_params, "cmd_ctbr", rate_law=law), "cmd_ctbr", quad_params, traj, T,
                initial_state=x0, wind=wind)
        print(f"| {k} | {mu} | {f.position_rms():.4g} |", flush=True)
    return 0


def _busy():  # a CPU-bound neighbour
    x = 0
    while True:
        x += 1


def call_cost(quad_params) -> int:
    """Median cost of one ``update`` (5000 calls on the circle's states) of SE3Control and homatt's
    two abstractions, quiet and with a CPU-bound neighbour process; the ratios are of the same run."""
    import multiprocessing
    import statistics
    from rotorpy.controllers.quadrotor_control import SE3Control
    traj, _, _, _ = scenario_trajectory("circle", quad_params)
    rng = np.random.default_rng(0)
    samples = []
    for t in np.linspace(0, 5, 50):
        f = traj.update(t)
        q = np.array([*(0.05 * rng.normal(size=3)), 1.0])
        samples.append((t, {"x": f["x"] + 0.01 * rng.normal(size=3), "v": f["x_dot"], "q": q / np.linalg.norm(q),
                            "w": 0.1 * rng.normal(size=3)}, f))
    makers = {"SE3Control": lambda: SE3Control(quad_params),
              "homatt cmd_ctbm": lambda: HomogeneousControl(quad_params, "cmd_ctbm"),
              "homatt cmd_ctbr": lambda: HomogeneousControl(quad_params, "cmd_ctbr")}

    def measure():
        out = {}
        for name, make in makers.items():
            c = make()
            for t, st, f in samples:  # warm up (first calls compile or load kernels)
                c.update(t, st, f)
            times = []
            for k in range(5000):
                t, st, f = samples[k % len(samples)]
                t0 = time.perf_counter()
                c.update(t, st, f)
                times.append(time.perf_counter() - t0)
            out[name] = statistics.median(times) * 1e6
        return out

    quiet = measure()
    neighbour = multiprocessing.get_context("spawn").Process(target=_busy, daemon=True)
    neighbour.start()
    try:
        time.sleep(0.5)
        busy = measure()
    finally:
        neighbour.terminate()
        neighbour.join()
    print(f"machine: {machine()}")
    print("| controller | us per call, quiet | / SE3Control | us per call, busy neighbour | / SE3Control |\n|---|---|---|---|---|")
    for name in makers:
        print(f"| {name} | {quiet[name]:.1f} | {quiet[name] / quiet['SE3Control']:.2f} | {busy[name]:.1f} | "
              f"{busy[name] / busy['SE3Control']:.2f} |")
    return 0


def from_specs_ladder(quad_params) -> int:
    """HomogeneousControl.from_specs (60 deg, 2 rad/s) for a ladder of settling targets: the
    design's certified settling bound and gains, and the upset and circle flown."""
    print("| settling target (s) | certified bound (s) | mu | K1 | k2 | 60 deg upset: tilt < 5 deg after (s) "
          "| circle: position RMS after 2 s (m) | circle: attitude RMS (deg) |\n|---|---|---|---|---|---|---|---|")
    for target in (None, 0.6, 0.8, 0.864, 1.0, 1.5, 2.0):
        make = (lambda t=target: HomogeneousControl.from_specs(quad_params, settling_time=t)) if target else \
            (lambda: _fastest(quad_params))
        d = make().design
        cells = []
        for name in ("60 deg upset", "circle"):
            traj, T, wind, x0 = scenario_trajectory(name, quad_params)
            f = fly(make(), "cmd_ctbm", quad_params, traj, T, initial_state=x0, wind=wind)
            cells.append(f)
        label = "fastest" if target is None else f"{target:g}"
        print(f"| {label} | {d.guarantee.settling_time_bound:.3g} | {d.design.mu:.3g} | {d.design.K1[0, 0]:.4g} | "
              f"{d.design.k2:.4g} | {cells[0].tilt_settled():.3g} | {cells[1].position_rms():.3g} | "
              f"{math.degrees(cells[1].attitude_rms()):.3g} |", flush=True)
    return 0


def _fastest(quad_params):
    """from_specs without a settling target: the fastest certified design."""
    from homatt.design.vehicle_design import design_for_vehicle
    from homatt.integrations.rotorpy import vehicle_inertia, vehicle_moment_limits
    vd = design_for_vehicle(vehicle_inertia(quad_params), vehicle_moment_limits(quad_params), math.pi / 3, 2.0,
                            control_period=1 / 500, certify=False)
    c = HomogeneousControl(quad_params, "cmd_ctbm", controller=vd.controller())
    c.design = vd
    return c


def without_aerodynamics(quad_params) -> int:
    """The circle with RotorPy's aerodynamics off (no rotor drag): SE3Control and homatt (without
    its drag feed-forward, since the vehicle then has no drag); and with them on, homatt without the
    drag feed-forward."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    for label, make, aero in [
            ("SE3Control (cmd_ctbm)", lambda: SE3Control(quad_params), False),
            ("homatt u_hom (cmd_ctbm), no drag feed-forward",
             lambda: HomogeneousControl(quad_params, "cmd_ctbm", drag_compensation=False), False),
            ("homatt u_hom (cmd_ctbm), no drag feed-forward",
             lambda: HomogeneousControl(quad_params, "cmd_ctbm", drag_compensation=False), True)]:
        traj, T, wind, x0 = scenario_trajectory("circle", quad_params)
        f = fly(make(), "cmd_ctbm", quad_params, traj, T, initial_state=x0, aero=aero)
        print(f"circle {'with' if aero else 'without'} aerodynamics, {label}: position RMS after 2 s "
              f"{f.position_rms():.4g} m", flush=True)
    return 0


def figure(flights, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    for (name, label), f in flights.items():
        if name == "circle, constant wind":
            axes[0].plot(f.position[:, 0], f.position[:, 1], label=label, lw=1)
            e = np.linalg.norm(f.position - f.reference, axis=1)
            axes[1].semilogy(f.time, np.maximum(e, 1e-5), label=label, lw=1)
        if name == "60 deg upset":
            axes[2].plot(f.time, np.degrees(f.tilt), label=label, lw=1)
    ref = next((f for (n, _), f in flights.items() if n == "circle, constant wind"), None)
    if ref is not None:
        axes[0].plot(ref.reference[:, 0], ref.reference[:, 1], "k:", lw=1, label="reference")
    axes[0].set(title="circle in a constant wind (1.5, -1, 0) m/s", xlabel="x (m)", ylabel="y (m)", aspect="equal")
    axes[1].set(title="position error, same flights", xlabel="t (s)", ylabel="|x - x_ref| (m)")
    axes[2].axhline(5.0, color="k", lw=0.5)
    axes[2].set(title="hover after a 60 deg roll upset", xlabel="t (s)", ylabel="tilt (deg)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[2].legend(fontsize=7)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
