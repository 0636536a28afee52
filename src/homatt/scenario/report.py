"""What a scenario's run leaves for a reader: the figure of one run, its table (CSV, and Parquet
with pyarrow) and the lines ``homatt simulate`` prints."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["scenario_summary_lines"]


def _figure(res, limit, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(7.0, 9.0), sharex=True, layout="constrained")
    axes[0].semilogy(res.time, np.maximum(res.xi_norm, 1e-300), "C3")
    axes[0].set_ylabel(r"$|\xi|$")
    for i, ax_name in enumerate("xyz"):
        axes[1].plot(res.time, res.theta_e[:, i], label=ax_name)
        axes[2].plot(res.time, res.omega_e[:, i], label=ax_name)
        axes[3].plot(res.time, res.torque[:, i], label=ax_name)
    axes[1].set_ylabel(r"$\theta_e$ [rad]")
    axes[2].set_ylabel(r"$\omega_e$ [rad/s]")
    axes[3].set_ylabel("M [N m]")
    if limit is not None:
        lim = np.broadcast_to(np.asarray(limit, dtype=float), (3,))
        for j, v in enumerate(np.unique(lim)):
            axes[3].axhline(v, color="k", lw=0.8, ls="--", label=f"torque limit +-{v:g} N m" if j == 0 else None)
            axes[3].axhline(-v, color="k", lw=0.8, ls="--")
        axes[3].legend(ncol=4, fontsize=8)
    axes[3].set_xlabel("t [s]")
    axes[1].legend(ncol=3, fontsize=8)
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _write_table(res, stem: Path) -> None:
    cols = res.columns()
    header = ",".join(cols)
    np.savetxt(stem.with_suffix(".csv"), np.column_stack(list(cols.values())), delimiter=",", header=header,
               comments="", fmt="%.17g")
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # Parquet only with the dask extra; CSV always
        return
    pq.write_table(pa.table(cols), stem.with_suffix(".parquet"))


def _practical_line(p: dict) -> str:
    """The practical guarantee's verdict on one run, in words."""
    if p is None:
        return ""
    box = (f"|theta_e| <= {math.degrees(p['attitude_accuracy']):.3g} deg and |omega_e| <= "
           f"{p['rate_accuracy']:.3g} rad/s from {p['time_to_accuracy']:.4g} s")
    if not p["applies"]:
        return f"\n    practical guarantee ({box}) not applicable: {'; '.join(p['why_not'])}"
    seen = "never within it" if p["within_from"] is None else f"within it from {p['within_from']:.4g} s"
    return (f"\n    practical guarantee ({box}, {p['method']}): {'met' if p['met'] else 'NOT met'} "
            f"(this run: {seen})")


def _settle(v) -> str:
    """How the summary says a settling time: 'from 1.914 s' (stays below from then on) or 'never'."""
    return "never (does not stay below)" if v is None or not math.isfinite(v) else f"from {v:.3f} s"


def scenario_summary_lines(summary: dict, out) -> list:
    """The lines ``homatt simulate`` prints at its end, one per seed."""
    lines = [f"homatt simulate: {summary['controller']}, {summary['t_final']:g} s, "
             f"{len(summary['runs'])} run(s) -> {out}"]
    for r in summary["runs"]:
        tb = r["settling_time"]
        bound = ""
        if r["convergence_bound_s"] is not None:
            bound = f"; bound {r['convergence_bound_s']:.3f} s"
            if not r["bound_applies"]:
                bound += f" (not applicable: {r['bound_note'].split(':')[0]})"
        lines.append(
            f"  seed {r['seed']}: |xi| stays < 1e-3 {_settle(tb['0.001'])}, "
            f"< 1e-6 {_settle(tb['1e-06'])}{bound}; energy "
            f"{r['energy_0_to_end']:.4g}"
            + (f" (0-4 s {r['energy_0_to_4']:.4g})" if summary["t_final"] > 4.0 else "")
            + f"; jumps {len(r['jumps'])}; "
            f"max |M_i| {max(r['max_abs_torque']):.3g} N m; final |xi| {r['final_xi_norm']:.3g}; last quarter "
            f"|theta_e| <= {math.degrees(r['last_quarter']['attitude']):.3g} deg, |omega_e| <= "
            f"{r['last_quarter']['rate']:.3g} rad/s" + _practical_line(r.get("practical")))
    return lines
