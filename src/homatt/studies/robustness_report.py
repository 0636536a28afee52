"""``homatt robustness``'s run and what it writes for a reader: the sweep of :mod:`homatt.studies.robustness`
on the cluster, then the figure and the plain-words summary."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..files import atomic_write_text, output_dir, strict_json
from .chunked import cluster_arguments, default_folder, read_chunks, run_chunks
from .robustness import (
    CASE2_NOISE,
    KINDS,
    diverged_runs,
    fit_slopes,
    robustness_chunk,
    robustness_settings,
    seed_means,
    sweep_rows,
)

__all__ = ["run_robustness", "figure", "summary_markdown", "best_controller_ranges", "case2_position"]

TITLES = {
    "torque_constant": "constant body torque [N m]",
    "torque_random": "random torque, redrawn each period [N m]",
    "noise": "measurement noise amplitude [rad, rad/s]",
    "delta2_acceleration": r"$\delta_2$ factor, as acceleration",
    "delta2_torque": r"$\delta_2$ factor, as torque",
}
WORDS = {
    "torque_constant": "a constant body torque",
    "torque_random": "a random torque redrawn every period",
    "noise": "measurement noise",
    "delta2_acceleration": "delta_2 read as an acceleration",
    "delta2_torque": "delta_2 read as a torque",
}
UNITS = {"torque_constant": "N m", "torque_random": "N m", "noise": "rad", "delta2_acceleration": "x G",
         "delta2_torque": "x G"}


_DEGREE_COLOURS = ("#7b3294", "C3", "C1", "#8c510a", "#c51b7d", "#1b7837")


def _style(name: str, index: int, n_hom: int) -> dict:
    if name.startswith("u_hom"):
        # one colour per degree; mu = 0 (which equals u_2 exactly) wide and faint underneath
        colour = _DEGREE_COLOURS[index % len(_DEGREE_COLOURS)]
        if name == "u_hom(mu=0)":
            return {"color": colour, "lw": 4.0, "alpha": 0.45, "marker": "o", "ms": 4}
        return {"color": colour, "lw": 1.6, "marker": "o", "ms": 3}
    return {"u_fxt": {"color": "k", "lw": 1.4, "ls": ":", "marker": "D", "ms": 3},
            "u_1": {"color": "C0", "lw": 1.4, "ls": (0, (5, 2)), "marker": "s", "ms": 3},
            "u_2": {"color": "C2", "lw": 1.4, "ls": "-.", "marker": "^", "ms": 3}}.get(name, {})


def _case2(df, name: str, mode: str) -> float:
    sel = df[(df["controller"] == name) & (df["kind"] == f"case2_{mode}") & (df["status"] == 0)]
    return float(sel["mean_xi"].mean()) if len(sel) else math.nan


def figure(df, slopes, path) -> None:
    """The robustness figure: steady error against amplitude per kind, predicted slopes, floors and Case 2."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(df["controller"]))
    n_hom = sum(n.startswith("u_hom") for n in names)
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.4), layout="constrained")
    fits = {(r["controller"], r["kind"]): r for r in slopes if r["quantity"] == "xi"}
    for ax, kind in zip(axes.flat, KINDS):
        for i, name in enumerate(names):
            st = _style(name, i, n_hom)
            a, e = seed_means(df, name, kind)
            if not len(a):
                continue
            ax.loglog(a, e, label=name, **st)
            # amplitudes where a run diverged (left out of the curve) marked on the axis' top edge
            bad = sorted(set(df[(df["controller"] == name) & (df["kind"] == kind) & (df["status"] != 0)]["amplitude"]))
            if bad:
                ax.plot(bad, [1.0] * len(bad), "x", ms=7, mew=1.5, color=st.get("color"),
                        transform=ax.get_xaxis_transform(), clip_on=False)
            fit = fits.get((name, kind))
            if fit and np.isfinite(fit["slope"]):
                # the predicted slope, drawn through the middle of the fitted range
                lo, hi = fit["a_low"], fit["a_high"]
                mid = math.sqrt(lo * hi)
                e_mid = float(np.exp(np.interp(np.log(mid), np.log(a), np.log(e))))
                xs = np.array([lo, hi])
                ax.loglog(xs, e_mid * (xs / mid) ** fit["predicted"], color=st.get("color"), lw=5, alpha=0.18,
                          solid_capstyle="butt")
        if kind == "noise" or kind.startswith("delta2_"):
            x_case = CASE2_NOISE if kind == "noise" else 1.0
            mode = "acceleration" if kind in ("noise", "delta2_acceleration") else "torque"
            for i, name in enumerate(names):
                v = _case2(df, name, mode)
                if np.isfinite(v):
                    ax.plot(x_case, v, "*", ms=11, color=_style(name, i, n_hom).get("color"), mec="k", mew=0.5)
            ax.annotate(f"Case 2 ({mode})", (x_case, ax.get_ylim()[1]), xytext=(0, -12), textcoords="offset points",
                        ha="center", fontsize=8)
        ax.set_xlabel(TITLES[kind])
        ax.set_ylabel(r"steady mean $|\xi|$")
        ax.grid(True, which="both", alpha=0.25)
    # last panel: the floors and Case 2, per controller
    ax = axes.flat[5]
    x = np.arange(len(names))
    floor = [float(df[(df["controller"] == n) & (df["kind"] == "none")]["mean_xi"].mean()) for n in names]
    ax.bar(x - 0.27, floor, 0.27, color="0.6", label="no perturbation (1 ms hold floor)")
    ax.bar(x, [_case2(df, n, "acceleration") for n in names], 0.27, color="C1", label="Case 2, acceleration")
    ax.bar(x + 0.27, [_case2(df, n, "torque") for n in names], 0.27, color="C4", label="Case 2, torque")
    ax.set_yscale("log")
    ax.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel(r"steady mean $|\xi|$")
    ax.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, frameon=False)  # above the bars
    ax.grid(True, axis="y", which="both", alpha=0.25)
    from matplotlib.lines import Line2D

    handles, labels = axes.flat[0].get_legend_handles_labels()
    handles += [Line2D([], [], ls="", marker="*", ms=11, color="0.5", mec="k", mew=0.5),
                Line2D([], [], ls="", marker="x", ms=7, mew=1.5, color="0.3")]
    labels += ["the paper's Case 2", "a run diverged (top edge)"]
    axes.flat[0].legend(handles, labels, fontsize=8, title="wide faint: predicted slope", title_fontsize=8)
    fig.text(0.01, 0.005, "Curves that overlap are equal laws here: u_hom(mu=-1/3) and u_fxt agree inside the unit "
             "level set of the norm; u_hom(mu=0) is the PD u_2.", fontsize=8)
    fig.suptitle("Steady tracking error against the size of a perturbation (Section 5 loop, 1 ms hold)")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def best_controller_ranges(df, kind: str) -> list:
    """``[(a_from, a_to, controller, error)]``: which controller has the smallest steady mean ``|xi|``
    over which amplitudes (diverged runs excluded)."""
    names = list(dict.fromkeys(df["controller"]))
    table = {}
    for name in names:
        a, e = seed_means(df, name, kind)
        for ai, ei in zip(a, e):
            table.setdefault(float(ai), {})[name] = float(ei)
    out = []
    for a in sorted(table):
        errors = table[a]
        least = min(errors.values())
        # controllers within 1 % of the best count as equal (u_hom(mu=0) is u_2; u_fxt acts as
        # u_hom(mu=-1/3) inside its switching surface)
        best = " = ".join(n for n in names if n in errors and errors[n] <= least * 1.01)
        if out and out[-1][2] == best:
            out[-1][1] = a
        else:
            out.append([a, a, best, least])
    return [tuple(r) for r in out]


def case2_position(df, name: str, mode: str) -> dict:
    """Case 2 for one controller next to the sweeps at its amplitudes: noise 0.05 alone, delta_2
    factor 1 alone, both (Case 2)."""
    def at(kind, x):
        a, e = seed_means(df, name, kind)
        if not len(a):
            return math.nan
        return float(np.exp(np.interp(np.log(x), np.log(a), np.log(e))))

    return {"noise_alone": at("noise", CASE2_NOISE), "delta2_alone": at(f"delta2_{mode}", 1.0),
            "case2": _case2(df, name, mode)}


def _g(v) -> str:
    return "n/a" if v is None or not np.isfinite(v) else f"{v:.3g}"


def summary_markdown(df, slopes, summary) -> str:
    """The sweep's summary.md: slopes against predictions, what diverged, the best controller per range."""
    s = summary["settings"]
    lines = ["# Robustness of the Section 5 loop: steady error against perturbation size", "",
             f"{summary['closed_loops']} closed loops ({len(s['controllers'])} controllers x {len(s['kinds'])} "
             f"perturbation kinds x {s['points']} amplitudes, {s['seeds']} seeds for the random kinds, plus the "
             f"unperturbed floor and the paper's Case 2), {s['t_final']:g} s each, steady error = mean over "
             f"[{s['window_start']:g}, {s['t_final']:g}] s; {summary['wall_time_s']:.1f} s on the cluster. "
             f"{summary['diverged']} runs diverged and are left out"
             + (":" if summary.get("diverged_runs") else ".")] + [
             f"- {d['controller']}, {d['kind']}: {d['runs']} run(s) at {d['amplitudes']} amplitude(s) in "
             f"[{d['amplitude_min']:.3g}, {d['amplitude_max']:.3g}]: {d['why']}" for d in summary.get("diverged_runs", [])
             ] + ["",
             "## Slopes: steady |xi| ~ a^p", "",
             "Fitted over amplitudes where the error is 10x above the controller's floor and below 0.1; "
             "95 % interval; the prediction is derived in docs/robustness.md; 'agrees' means within "
             "max(interval, 0.15).", "",
             "| controller | mu | perturbation | fitted p (xi) | predicted | agrees | points | range of a |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in slopes:
        if r["quantity"] != "xi":
            continue
        ok = np.isfinite(r["slope"]) and abs(r["slope"] - r["predicted"]) <= max(r["ci95"], 0.15)
        fitted = f"{r['slope']:.3f} +- {r['ci95']:.3f}" if np.isfinite(r["slope"]) else "too few points"
        rng = f"{_g(r['a_low'])} - {_g(r['a_high'])}" if np.isfinite(r["slope"]) else ""
        lines.append(f"| {r['controller']} | {r['mu']:.3g} | {r['kind']} | {fitted} | {r['predicted']:.3f} | "
                     f"{'yes' if ok else 'no'} | {r['points']} | {rng} |")
    lines += ["", "theta_e and omega_e separately: `slopes.csv`.", "",
              "## Sampling floor (no perturbation, 1 ms zero-order hold)", "",
              "| controller | floor of mean abs(xi) |", "| --- | --- |"]
    lines += [f"| {n} | {_g(v)} |" for n, v in summary["floors"].items()]
    lines += ["", "## Which controller is more accurate, in plain words", ""]
    for kind in s["kinds"]:
        parts = []
        for a0, a1, name, err in best_controller_ranges(df, kind):
            span = f"at {_g(a0)} {UNITS[kind]}" if a0 == a1 else f"from {_g(a0)} to {_g(a1)} {UNITS[kind]}"
            parts.append(f"{name} {span}")
        lines.append(f"- Under {WORDS[kind]}, the smallest steady error is reached by " + "; ".join(parts) + ".")
    lines += ["", "## Where the paper's Case 2 sits", "",
              f"Case 2 is noise {CASE2_NOISE:g} on attitude and rate plus delta_2 with factor 1. For each controller: "
              "steady mean |xi| with the noise alone (the noise sweep at 0.05), with delta_2 alone (the delta_2 "
              "sweep at 1) and with both (Case 2).", "",
              "| controller | reading | noise alone | delta_2 alone | Case 2 |", "| --- | --- | --- | --- | --- |"]
    for name in s["controllers"]:
        for mode in ("acceleration", "torque"):
            p = case2_position(df, name, mode)
            lines.append(f"| {name} | {mode} | {_g(p['noise_alone'])} | {_g(p['delta2_alone'])} | {_g(p['case2'])} |")
    lines.append("")
    for mode in ("acceleration", "torque"):
        parts = []
        for name in s["controllers"]:
            p = case2_position(df, name, mode)
            if not (np.isfinite(p["noise_alone"]) and np.isfinite(p["delta2_alone"])):
                continue
            which = "the noise" if p["noise_alone"] >= p["delta2_alone"] else "delta_2"
            parts.append(f"{name}: {which}")
        if parts:
            lines.append(f"- Case 2 with delta_2 read as {mode}: the larger share of the steady error comes from "
                         + "; ".join(parts) + ".")
    lines.append("")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------- the run


def run_robustness(out=None, quick: bool = False, seeds: int | None = None, points: int | None = None,
                   t_final: float | None = None, window_start: float | None = None, degrees=None,
                   workers: int | None = None, scheduler: str | None = None, scheduler_timeout: float = 10.0,
                   chunk_size: int = 96, progress: bool = True, overwrite: bool = False) -> dict:
    """Run (or resume) the sweep into ``out`` and write ``sweep.csv``, ``slopes.csv``,
    ``summary.md``, ``summary.json`` and ``robustness.png``; returns the summary dict."""
    settings = robustness_settings(quick, seeds, points, t_final, window_start, degrees, chunk_size)
    workers, scheduler_timeout = cluster_arguments("robustness", workers, scheduler, scheduler_timeout)
    out = output_dir(default_folder("robustness", settings) if out is None else out, "robustness folder")
    n_rows = len(sweep_rows(settings))
    size = settings["chunk_size"]
    n_chunks = (n_rows + size - 1) // size
    run = run_chunks("robustness", out, settings, n_chunks, lambda c: min(size, n_rows - c * size),
                     robustness_chunk, what="robustness sweep", workers=workers, scheduler=scheduler,
                     scheduler_timeout=scheduler_timeout, progress=progress, overwrite=overwrite)
    df = read_chunks(out, n_chunks)
    df.to_csv(out / "sweep.csv", index=False)
    slopes = fit_slopes(df)
    import pandas as pd

    pd.DataFrame(slopes).to_csv(out / "slopes.csv", index=False)
    summary = {
        "settings": settings, "closed_loops": n_rows, "wall_time_s": run["wall_time_s"],
        "chunks": n_chunks, "chunks_reused": run["chunks_reused"], "chunks_recomputed": run["chunks_recomputed"],
        "diverged": int((df["status"] != 0).sum()),
        "diverged_runs": diverged_runs(df),
        "floors": {name: float(df[(df["controller"] == name) & (df["kind"] == "none")]["mean_xi"].mean())
                   for name in settings["controllers"]},
        "slopes": slopes,
    }
    atomic_write_text(out / "summary.md", summary_markdown(df, slopes, summary))
    atomic_write_text(out / "summary.json", strict_json(summary))
    figure(df, slopes, Path(out) / "robustness.png")
    return summary
