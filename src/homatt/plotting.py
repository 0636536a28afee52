"""Figures of the paper's Section 5 (matplotlib, Agg backend; PNG and PDF)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figure_xi_norm", "figure_jump", "figure_case2", "save_figure"]

_STYLE = {
    "u_hom": {"color": "C3", "lw": 1.8},
    "u_1": {"color": "C0", "lw": 1.4},
    "u_2": {"color": "C2", "lw": 1.4},
    "u_fxt": {"color": "C7", "lw": 1.2, "ls": "--"},
}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, out_dir: Path, stem: str) -> list[Path]:
    paths = []
    for ext in ("png", "pdf"):
        p = Path(out_dir) / f"{stem}.{ext}"
        fig.savefig(p, dpi=150, bbox_inches="tight")
        paths.append(p)
    _plt().close(fig)
    return paths


def figure_xi_norm(results: dict, title: str):
    """|xi(t)| on a log scale for each controller (Fig. 1)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for name, res in results.items():
        ax.semilogy(res.time, np.maximum(res.xi_norm, 1e-300), label=name, **_STYLE.get(name, {}))
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$|\xi|$")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return fig


def figure_jump(res, window: float = 0.15):
    """The jump of theta_e at |theta_e| = pi and the homogeneous norm across it (Fig. 2)."""
    plt = _plt()
    t_jump = res.jumps[0].time if res.jumps else 0.0
    sel = (res.time >= max(0.0, t_jump - window)) & (res.time <= t_jump + window)
    fig, axes = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True)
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
    """|xi(t)| in Case 2 for each delta_2 reading: one seed drawn, and the mean over seeds."""
    plt = _plt()
    modes = list(per_mode)
    fig, axes = plt.subplots(1, len(modes), figsize=(6.0 * len(modes), 3.8), sharey=True, squeeze=False)
    for ax, mode in zip(axes[0], modes):
        for name, runs in per_mode[mode].items():
            xs = np.stack([r.xi_norm for r in runs])
            style = _STYLE.get(name, {})
            ax.semilogy(runs[seed_index].time, xs[seed_index], alpha=0.35, color=style.get("color"), lw=0.8)
            ax.semilogy(runs[0].time, xs.mean(axis=0), label=f"{name} (mean of {len(runs)} seeds)", **style)
        ax.set_title(rf"Case 2, $\delta_2$ as {mode}")
        ax.set_xlabel("t [s]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel(r"$|\xi|$")
    return fig
