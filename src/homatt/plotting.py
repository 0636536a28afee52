"""Figures of the paper's Section 5 (matplotlib, Agg backend; PNG and PDF)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figure_xi_norm", "figure_jump", "figure_case2", "save_figure"]

# Colours and dash patterns that keep curves apart where they overlap (at the sampling floor
# u_hom, u_1 and u_fxt sit on one line): u_hom wide and solid underneath, the others dashed or
# dotted on top of it, so each stays visible.
_STYLE = {
    "u_hom": {"color": "C3", "lw": 3.0, "alpha": 0.85, "zorder": 2},
    "u_1": {"color": "C0", "lw": 1.4, "ls": (0, (5, 2)), "zorder": 3},
    "u_2": {"color": "C2", "lw": 1.4, "ls": "-.", "zorder": 3},
    "u_fxt": {"color": "k", "lw": 1.6, "ls": ":", "zorder": 4},
    "lee": {"color": "C1", "lw": 1.2, "ls": (0, (1, 1)), "zorder": 3},
}
_MARKERS = {"u_hom": "o", "u_1": "s", "u_2": "^", "u_fxt": "D", "lee": "v"}


def _log_limits(*arrays, floor: float = 1e-300):
    """y-limits of a log axis from the data: a quarter decade beyond the smallest and largest
    positive values, so a panel uses its whole height."""
    values = np.concatenate([np.ravel(a) for a in arrays])
    values = values[np.isfinite(values) & (values > floor)]
    if values.size == 0:
        return None
    lo, hi = np.log10(values.min()), np.log10(values.max())
    return 10 ** (lo - 0.25), 10 ** (hi + 0.25)


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, out_dir: Path, stem: str) -> list[Path]:
    """Save a figure as ``stem.png`` and ``stem.pdf`` in ``out`` and close it."""
    paths = []
    for ext in ("png", "pdf"):
        p = Path(out_dir) / f"{stem}.{ext}"
        # every figure uses constrained layout, which already keeps labels inside the canvas
        fig.savefig(p, dpi=150)
        paths.append(p)
    _plt().close(fig)
    return paths


def figure_xi_norm(results: dict, title: str):
    """``|xi(t)|`` on a log scale for each controller (Fig. 1)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 3.8), layout="constrained")
    level = 1e-6
    for name, res in results.items():
        y = np.maximum(res.xi_norm, 1e-300)
        below = np.flatnonzero(y < level)
        label = name
        style = dict(_STYLE.get(name, {}))
        if name == "u_hom":  # the paper's controller on top, translucent: the others share its floor
            style.update(zorder=5, alpha=0.55)
        if below.size:
            # the marker (also in the legend) is the first time each controller reaches 1e-6: the
            # curves separate there even where they later share the sampling floor
            t_hit = res.time[below[0]]
            style.update(marker=_MARKERS.get(name, "o"), markevery=[int(below[0])], ms=6)
            label = f"{name}: marker = |xi| < 1e-6 first, at {t_hit:.2f} s"
        ax.semilogy(res.time, y, label=label, **style)
    limits = _log_limits(*[r.xi_norm for r in results.values()])
    if limits:
        ax.set_ylim(*limits)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$|\xi|$")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def figure_jump(res, window: float = 0.15):
    """The jump of theta_e at ``|theta_e|`` = pi and the homogeneous norm across it (Fig. 2)."""
    plt = _plt()
    t_jump = res.jumps[0].time if res.jumps else 0.0
    sel = (res.time >= max(0.0, t_jump - window)) & (res.time <= t_jump + window)
    fig, axes = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True, layout="constrained")
    for i, ax_name in enumerate("xyz"):
        axes[0].plot(res.time[sel], res.theta_e[sel, i], label=rf"$\theta_{{e,{ax_name}}}$")
    axes[0].plot(res.time[sel], np.linalg.norm(res.theta_e[sel], axis=1), "k--", lw=1, label=r"$|\theta_e|$")
    axes[0].axhline(np.pi, color="gray", lw=0.6)
    axes[0].axhline(-np.pi, color="gray", lw=0.6)
    axes[0].set_ylabel(r"$\theta_e$ [rad]")
    axes[0].legend(ncol=4, fontsize=8)
    axes[1].plot(res.time[sel], res.homogeneous_norm[sel], "C3")
    for j in res.jumps:
        if sel.any() and res.time[sel][0] <= j.time <= res.time[sel][-1]:
            axes[0].axvline(j.time, color="C3", lw=0.6, ls=":")
            axes[1].axvline(j.time, color="C3", lw=0.6, ls=":")
            axes[1].annotate(
                f"jump at t = {j.time:.3f} s\n$\\|\\xi\\|_d$: {j.norm_before:.4f} -> {j.norm_after:.4f}",
                xy=(j.time, j.norm_after), xytext=(10, 10), textcoords="offset points", fontsize=8,
            )
    axes[1].set_ylabel(r"$\|\xi\|_{\mathbf{d}}$")
    axes[1].set_xlabel("t [s]")
    axes[0].set_title(r"Case 1, $u_{hom}$: the jump $\theta_e \to -\theta_e$ at $|\theta_e| = \pi$")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig


def figure_case2(per_mode: dict, seed_index: int = 0):
    """``|xi(t)|`` in Case 2 for each delta_2 reading: one seed drawn, and the mean over seeds."""
    plt = _plt()
    modes = list(per_mode)
    # each panel has its own y-range from its data: the two readings of delta_2 leave errors two
    # decades apart, and a shared axis would squeeze one of them into a third of its height
    fig, axes = plt.subplots(1, len(modes), figsize=(6.0 * len(modes), 3.8), squeeze=False, layout="constrained")
    for ax, mode in zip(axes[0], modes):
        drawn = []
        for name, runs in per_mode[mode].items():
            xs = np.stack([r.xi_norm for r in runs])
            style = dict(_STYLE.get(name, {}))
            style["lw"] = min(style.get("lw", 1.4), 1.8)
            mean = xs.mean(axis=0)
            if name == "u_hom":  # the paper's controller on top, translucent
                style.update(zorder=5, alpha=0.55)
            ax.semilogy(runs[seed_index].time, xs[seed_index], alpha=0.3, color=style.get("color"), lw=0.7,
                        zorder=style.get("zorder", 2) - 1)
            seeds = "1 seed" if len(runs) == 1 else f"mean of {len(runs)} seeds"
            ax.semilogy(runs[0].time, mean, label=f"{name} ({seeds})", **style)
            drawn += [xs[seed_index], mean]
        limits = _log_limits(*drawn)
        if limits:
            ax.set_ylim(*limits)
        ax.set_title(rf"Case 2, $\delta_2$ as {mode}")
        ax.set_ylabel(r"$|\xi|$")
        ax.set_xlabel("t [s]")
        ax.grid(True, which="both", alpha=0.3)
        handles, labels = ax.get_legend_handles_labels()
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="0.4", alpha=0.3, lw=0.7))
        labels.append(f"thin, faint: seed {seed_index + 1} alone")
        ax.legend(handles, labels, fontsize=8)
    return fig
