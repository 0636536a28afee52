"""The paper's Section 5, end to end: ``homatt reproduce --out DIR``.

Runs Case 1 (no noise) and Case 2 (measurement noise of interpretation item 9 over several seeds,
perturbation delta_2 under both readings of item 10) for u_hom, u_1, u_2 and, as an extra column,
u_fxt (Corollary 2 with mu1 = 1/3, mu2 = -1/3, the paper's K1, k2 and epsilon).  All
4 x (1 + 2 x seeds) closed loops run as one batch (:func:`homatt.loop.simulate.simulate_batch`).

Writes ``table1.md``/``table1.csv`` (E next to the paper's Table 1), ``fig1``-``fig3`` (PNG and
PDF), ``claims.md`` (the paper's qualitative claims, each checked with a measured figure) and
``summary.json``.
"""

from __future__ import annotations

import csv
import math
import numbers
import sys
import time
from pathlib import Path

import numpy as np

from ..controllers import build_controller
from ..design.theorem3 import design_attitude, design_fixed_time
from ..files import atomic_write_text, output_dir, strict_json
from ..loop.disturbances import MeasurementNoise, RatePerturbation
from ..loop.simulate import simulate_batch
from ..plotting import figure_case2, figure_jump, figure_xi_norm, save_figure
from ..progress import as_callback
from . import constants as C
from .constants import paper_reference

__all__ = ["reproduce", "paper_controllers", "paper_parameters", "CONTROLLERS", "MODES"]

CONTROLLERS = ("u_hom", "u_1", "u_2", "u_fxt", "lee")
MODES = ("acceleration", "torque")
ENERGY_HORIZON = 4.0
#: the paper chooses its gains so that every torque component stays in [-0.5, 0.5] N m
TORQUE_BOUND = 0.5


def paper_controllers(jacobian: str = "inv_transpose") -> dict:
    """The controllers with the paper's gains (K1 = kp = 12 I, K2 = kd = 6 I, alpha = 1/2), and Lee's
    geometric controller with kR = 12 J, kOmega = 6 J (the same linearization as u_2)."""
    built = {name: build_controller(name, paper_parameters(name, jacobian), C.INERTIA) for name in CONTROLLERS}
    return {name: c for name, (c, _) in built.items()}, built["u_hom"][1], built["u_fxt"][1]


def paper_parameters(name: str, jacobian: str = "inv_transpose") -> dict:
    """The parameters of controller kind ``name`` (:data:`homatt.controllers.CONTROLLER_KINDS`) in
    the paper's Section 5: its gains (K1 = kp = 12, k2 = kd = 6, mu = -1/3, alpha = 1/2), epsilon =
    0.05 and u_1's Jacobian reading; Lee's controller takes the gains of u_2's linearization
    (kR = 12 J, kOmega = 6 J, its kind's default)."""
    return {"u_hom": {"mu": C.MU, "K1": C.K1, "k2": C.K2, "epsilon": C.EPSILON},
            "u_fxt": {"mu": C.MU, "K1": C.K1, "k2": C.K2, "epsilon": C.EPSILON},
            "u_1": {"kp": C.K1, "kd": C.K2, "alpha": C.ALPHA, "jacobian": jacobian},
            "u_2": {"kp": C.K1, "kd": C.K2}}.get(name, {})


def _mean_over(res, t0: float, t1: float) -> float:
    sel = (res.time >= t0) & (res.time <= t1)
    return float(res.xi_norm[sel].mean())


def _verdict(ok: bool) -> str:
    return "holds" if ok else "does not hold"


def reproduce(out_dir="results", seeds: int = 8, t_final: float = 10.0, progress: bool = True,
              sampling: str = "zoh", jacobian: str = "inv_transpose") -> dict:
    """Run Section 5 and write every artefact to ``out_dir``; returns the summary dict."""
    if isinstance(seeds, bool) or not isinstance(seeds, numbers.Integral) or seeds < 1:
        raise ValueError(f"seeds must be an integer >= 1, got {seeds!r}")
    if isinstance(t_final, bool) or not isinstance(t_final, numbers.Real) or not (6.0 <= t_final < math.inf):
        raise ValueError(f"t_final must be a number >= 6 s (Case 2 accuracy is measured over [6, t_final]), "
                         f"got {t_final!r}")
    out = output_dir(out_dir, "reproduction folder")
    wall0 = time.perf_counter()
    ctrls, design, fx = paper_controllers(jacobian)
    reference = paper_reference(horizon=t_final + 1.0)

    # one batch: for each controller, Case 1, then Case 2 (acceleration) x seeds, (torque) x seeds
    layout, controllers, noises, perts, seed_list = [], [], [], [], []
    for name in CONTROLLERS:
        layout.append((name, "case1", None))
        controllers.append(ctrls[name]); noises.append(None); perts.append(None); seed_list.append(0)
        for mode in MODES:
            for s in range(1, seeds + 1):
                layout.append((name, f"case2_{mode}", s))
                controllers.append(ctrls[name])
                noises.append(MeasurementNoise(0.05, 0.05))
                perts.append(RatePerturbation(mode=mode))
                seed_list.append(s)
    N = len(layout)

    def run_all(limit, label):
        def run(t_end, bar=None):
            return simulate_batch(
                controllers, C.INERTIA, reference, np.broadcast_to(C.R0, (N, 3, 3)),
                np.broadcast_to(C.OMEGA0, (N, 3)), t_end, dt=1e-3, control_period=1e-3, sampling=sampling,
                sensor=noises, disturbances=perts, seeds=seed_list, monitor=design.norm, progress=bar,
                torque_limit=limit)

        # one step of the same batch first: any compiling happens before the bar starts, so its
        # first rate (and ETA) is the run's, not the compiler's
        run(1e-3)
        bar = progress
        if progress is True:  # labelled bars: the two batches of reproduce, not "homatt simulate"

            bar, close = as_callback(True, f"homatt reproduce: {label}", "chunks")
        batch = run(t_final, bar)
        if progress is True:
            close()
        grouped: dict = {}
        for (name, case, seed), res in zip(layout, batch.trajectories):
            grouped.setdefault(case, {}).setdefault(name, []).append(res)
        return batch, grouped

    batch, runs = run_all(None, f"{N} closed loops")
    # Table 1 again with the paper's torque bound enforced (per-axis saturation at 0.5 N m)
    _, saturated_runs = run_all(TORQUE_BOUND, f"{N} more, saturated at {TORQUE_BOUND:g} N m")
    case1 = {name: runs["case1"][name][0] for name in CONTROLLERS}

    # ---- energies (Table 1)
    energy = {"case1": {n: case1[n].control_energy(ENERGY_HORIZON) for n in CONTROLLERS}}
    energy_std = {}
    for mode in MODES:
        key = f"case2_{mode}"
        vals = {n: np.array([r.control_energy(ENERGY_HORIZON) for r in runs[key][n]]) for n in CONTROLLERS}
        energy[key] = {n: float(v.mean()) for n, v in vals.items()}
        energy_std[key] = {n: float(v.std(ddof=1)) if len(v) > 1 else 0.0 for n, v in vals.items()}
    xi0 = C.initial_error()
    rho = design.rho
    settling = float(design.settling_time_bound(xi0))

    # ---- claims
    t_below = {thr: {n: case1[n].first_time_below(thr) for n in CONTROLLERS} for thr in (1e-3, 1e-6)}
    accuracy = {
        mode: {n: float(np.mean([_mean_over(r, 6.0, t_final) for r in runs[f"case2_{mode}"][n]])) for n in CONTROLLERS}
        for mode in MODES
    }
    claims = []

    def claim(cid, text, ok, measured):
        claims.append({"id": cid, "claim": text, "holds": bool(ok), "measured": measured})

    for thr in (1e-3, 1e-6):
        tb = t_below[thr]
        claim(f"case1_finite_time_faster_than_u2_{thr:g}",
              f"Case 1: the finite-time controllers (u_hom, u_1) reach |xi| < {thr:g} before u_2",
              max(tb["u_hom"], tb["u_1"]) < tb["u_2"],
              {n: tb[n] for n in ("u_hom", "u_1", "u_2")})
        claim(f"case1_u_hom_faster_than_u1_{thr:g}",
              f"Case 1: u_hom reaches |xi| < {thr:g} before u_1", tb["u_hom"] < tb["u_1"],
              {n: tb[n] for n in ("u_hom", "u_1")})
    claim("case1_u_hom_less_energy_than_u1", "Case 1: u_hom needs less control energy than u_1 (E over [0, 4] s)",
          energy["case1"]["u_hom"] < energy["case1"]["u_1"], {n: energy["case1"][n] for n in ("u_hom", "u_1")})
    jumps1 = case1["u_hom"].jumps
    claim("case1_norm_decays_across_jump",
          "Fig. 2: the canonical homogeneous norm of u_hom does not increase across the jump",
          bool(jumps1) and all(j.norm_after <= j.norm_before for j in jumps1),
          [{"time": j.time, "norm_before": j.norm_before, "norm_after": j.norm_after} for j in jumps1])
    for mode in MODES:
        acc = accuracy[mode]
        en = energy[f"case2_{mode}"]
        claim(f"case2_{mode}_finite_time_more_accurate",
              f"Case 2 (delta_2 as {mode}): u_hom and u_1 are more accurate than u_2 (mean |xi| over [6, {t_final:g}] s)",
              acc["u_hom"] < acc["u_2"] and acc["u_1"] < acc["u_2"], {n: acc[n] for n in ("u_hom", "u_1", "u_2")})
        claim(f"case2_{mode}_u_hom_least_energy",
              f"Case 2 (delta_2 as {mode}): u_hom needs the least energy of u_hom, u_1, u_2",
              en["u_hom"] < min(en["u_1"], en["u_2"]), {n: en[n] for n in ("u_hom", "u_1", "u_2")})

    saturation = _saturation(runs, saturated_runs, t_final)

    wall = time.perf_counter() - wall0
    settings = {
        "integrator": batch.settings["integrator"],
        "dt": 1e-3,
        "control_period": 1e-3,
        "controller_sampling": sampling,
        "energy_quadrature": batch.settings["energy_quadrature"],
        "energy_horizon": ENERGY_HORIZON,
        "t_final": t_final,
        "seeds": list(range(1, seeds + 1)),
        "noise": "R~ = Exp(n_R) R, omega~ = omega + n_w, components uniform on [-0.05, 0.05], redrawn every 1 ms",
        "perturbation": "delta_2 = [0; 0.01 diag(2, 2, 1) omega], readings: " + ", ".join(MODES),
        "u_1_jacobian": jacobian,
        "u_fxt": fx.summary(),
        "reference": "DOP853 dense output of the quaternion ODE, rtol = atol = 1e-13",
        "closed_loops": N,
    }
    summary = {
        "energy": {
            "case1": energy["case1"],
            "case2_acceleration": energy["case2_acceleration"],
            "case2_torque": energy["case2_torque"],
        },
        "energy_std": energy_std,
        "paper_energy": C.PRINTED_ENERGY,
        "rho": rho,
        "settling_time_bound": settling,
        "paper_rho": C.PRINTED_RHO,
        "paper_settling_time_bound": C.PRINTED_SETTLING_TIME,
        "homogeneous_norm_xi0": float(design.norm(xi0)),
        "jumps": {case: {n: [j.time for j in runs[case][n][0].jumps] for n in CONTROLLERS} for case in ("case1",)},
        "jump_details_case1": {n: [j.as_dict() for j in case1[n].jumps] for n in CONTROLLERS},
        "time_below": {f"{thr:g}": t_below[thr] for thr in t_below},
        "case2_mean_xi_6_to_end": accuracy,
        "saturation": saturation,
        "claims": claims,
        "settings": settings,
        "runtime_s": wall,
    }
    _write_table(out, energy, energy_std, rho, settling, seeds, saturation)
    _write_claims(out, claims)
    _write_figures(out, case1, runs, seeds)
    summary["runtime_s"] = time.perf_counter() - wall0
    atomic_write_text(out / "summary.json", strict_json(summary))
    if progress:
        print(f"homatt reproduce: {2 * N} closed loops ({N} and {N} saturated), wrote {out}/ in "
              f"{summary['runtime_s']:.1f} s", file=sys.stderr)
        print((out / "table1.md").read_text())
    return summary


def _rel(a: float, b: float) -> str:
    return f"{100 * (a - b) / b:+.1f}%"


def _of_seeds(seeds: int) -> str:
    return "one seed" if seeds == 1 else f"mean of {seeds} seeds"


def _max_abs_torque(results) -> list:
    """Largest ``|M_i|`` per axis over time and over the runs given (N m)."""
    return np.max([np.abs(r.torque).max(axis=0) for r in results], axis=0).tolist()


def _saturation(runs, saturated_runs, t_final) -> dict:
    """max ``|M_i|`` per controller and case (unsaturated), and the saturated rerun's energy, times to
    1e-3 and 1e-6 (Case 1) and Case 2 accuracy."""
    cases = ("case1",) + tuple(f"case2_{m}" for m in MODES)
    peak = {case: {n: _max_abs_torque(runs[case][n]) for n in CONTROLLERS} for case in cases}
    exceeds = {case: {n: max(peak[case][n]) > TORQUE_BOUND for n in CONTROLLERS} for case in cases}
    sat_energy = {case: {n: float(np.mean([r.control_energy(ENERGY_HORIZON) for r in saturated_runs[case][n]]))
                         for n in CONTROLLERS} for case in cases}
    sat1 = {n: saturated_runs["case1"][n][0] for n in CONTROLLERS}
    below = {f"{thr:g}": {n: sat1[n].first_time_below(thr) for n in CONTROLLERS} for thr in (1e-3, 1e-6)}
    floor = {n: float(np.min(sat1[n].xi_norm[sat1[n].time >= t_final - 4.0])) for n in CONTROLLERS}
    accuracy = {m: {n: float(np.mean([_mean_over(r, 6.0, t_final) for r in saturated_runs[f"case2_{m}"][n]]))
                    for n in CONTROLLERS} for m in MODES}
    return {"bound": TORQUE_BOUND, "max_abs_torque": peak, "exceeds_bound": exceeds, "energy_saturated": sat_energy,
            "time_below_saturated": below, "min_xi_last_4s_saturated": floor,
            "case2_mean_xi_6_to_end_saturated": accuracy,
            "finite_time_survives": {n: math.isfinite(below["1e-06"][n]) for n in CONTROLLERS}}


def _write_table(out: Path, energy, energy_std, rho, settling, seeds, saturation=None):
    P = C.PRINTED_ENERGY
    rows = []
    for case, paper_case, label in (
        ("case1", "case1", "Case 1"),
        ("case2_acceleration", "case2", f"Case 2, delta_2 as acceleration ({_of_seeds(seeds)})"),
        ("case2_torque", "case2", f"Case 2, delta_2 as torque ({_of_seeds(seeds)})"),
    ):
        for n in CONTROLLERS:
            paper = P[paper_case].get(n)
            rows.append({
                "case": label, "controller": n, "E_homatt": energy[case][n],
                "E_std": energy_std.get(case, {}).get(n, 0.0), "E_paper": paper,
                "relative_difference": None if paper is None else (energy[case][n] - paper) / paper,
            })
    with open(out / "table1.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = [
        "# Table 1: control energy E = (int_0^4 |M|^2 dt)^(1/2)",
        "",
        "| case | controller | E (homatt) | E (paper) | difference |",
        "| --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        e = f"{r['E_homatt']:.4f}" + (f" ± {r['E_std']:.4f}" if r["E_std"] else "")
        p = "—" if r["E_paper"] is None else f"{r['E_paper']:.3f}"
        dlt = "—" if r["E_paper"] is None else _rel(r["E_homatt"], r["E_paper"])
        lines.append(f"| {r['case']} | {r['controller']} | {e} | {p} | {dlt} |")
    lines += [
        "",
        "| quantity | homatt | paper | difference |",
        "| --- | --- | --- | --- |",
        f"| rho_tilde | {rho:.4f} | {C.PRINTED_RHO} | {_rel(rho, C.PRINTED_RHO)} |",
        f"| settling-time bound (Theorem 3) | {settling:.2f} s | {C.PRINTED_SETTLING_TIME} s | {_rel(settling, C.PRINTED_SETTLING_TIME)} |",
        "",
        "u_fxt (Corollary 2, mu1 = 1/3, mu2 = -1/3) and lee (Lee, Leok and McClamroch's geometric controller,",
        "kR = 12 J, kOmega = 6 J: u_2's linearization) are homatt's extra columns; ± is the sample",
        "standard deviation over seeds.",
    ]
    if saturation is not None:
        lines += _saturation_lines(saturation, seeds)
    (out / "table1.md").write_text("\n".join(lines) + "\n")


def _saturation_lines(sat: dict, seeds: int) -> list:
    b = sat["bound"]
    labels = {"case1": "Case 1", "case2_acceleration": "Case 2, acceleration", "case2_torque": "Case 2, torque"}
    lines = ["", f"## Torque: the paper's bound |M_i| <= {b:g} N m", "",
             f"Largest |M_i| over the run (N m; Case 2: over all {seeds} seeds), without saturation:", "",
             "| controller | " + " | ".join(labels.values()) + " |", "| --- | --- | --- | --- |"]
    for n in CONTROLLERS:
        cells = [f"{max(sat['max_abs_torque'][c][n]):.3f}" + (" (exceeds)" if sat["exceeds_bound"][c][n] else "")
                 for c in labels]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    over = [f"{n} in {labels[c]} ({max(sat['max_abs_torque'][c][n]):.3f} N m)"
            for c in labels for n in CONTROLLERS if sat["exceeds_bound"][c][n]]
    lines += ["", ("Exceeding the paper's bound: " + "; ".join(over) + ".") if over
              else "Every controller stays within the paper's bound in every case."]
    lines += ["", f"Table 1 rerun with per-axis saturation at {b:g} N m (`torque_limit={b:g}`):", "",
              "| controller | E Case 1 | E Case 2 acc. | E Case 2 torque | Case 1 first reaches 1e-3 | first reaches 1e-6 | "
              "finite-time convergence | Case 2 acc. mean abs(xi) [6 s, end] |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for n in CONTROLLERS:
        e = sat["energy_saturated"]
        t3, t6 = sat["time_below_saturated"]["0.001"][n], sat["time_below_saturated"]["1e-06"][n]
        survives = "kept" if sat["finite_time_survives"][n] else "lost"
        if n in ("u_2", "lee"):
            survives = "n/a (linear)" if n == "u_2" else "n/a (not finite-time)"
        lines.append(f"| {n} | {e['case1'][n]:.4f} | {e['case2_acceleration'][n]:.4f} | {e['case2_torque'][n]:.4f} | "
                     f"{_fmt(t3)}{' s' if math.isfinite(t3) else ''} | {_fmt(t6)}{' s' if math.isfinite(t6) else ''} | "
                     f"{survives} | "
                     f"{sat['case2_mean_xi_6_to_end_saturated']['acceleration'][n]:.4g} |")
    return lines


def _fmt(v) -> str:
    if isinstance(v, float):
        return "never" if v == float("inf") else f"{v:.4g}"
    return str(v)


def _measured(m) -> str:
    """A claim's measurements in words: ``u_hom 1.914, u_1 2.247`` (``never``: not reached)."""
    if isinstance(m, dict):
        return ", ".join(f"{k} {_fmt(v)}" for k, v in m.items())
    if isinstance(m, list):
        return "; ".join(_measured(v) for v in m)
    return _fmt(m)


def _write_claims(out: Path, claims):
    lines = ["# The paper's Section 5 claims, checked", ""]
    for c in claims:
        lines.append(f"- **{_verdict(c['holds'])}** — {c['claim']}. Measured: {_measured(c['measured'])}")
    (out / "claims.md").write_text("\n".join(lines) + "\n")


def _write_figures(out: Path, case1, runs, seeds):
    save_figure(figure_xi_norm(case1, "Case 1: norm of the tracking error"), out, "fig1")
    save_figure(figure_jump(case1["u_hom"]), out, "fig2")
    per_mode = {mode: {n: runs[f"case2_{mode}"][n] for n in ("u_hom", "u_1", "u_2", "u_fxt")} for mode in MODES}
    save_figure(figure_case2(per_mode), out, "fig3")
