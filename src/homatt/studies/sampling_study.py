"""``homatt sampling``: what a control rate costs, explicit (zero-order hold) against the implicit
(consistent) and semi-implicit digital laws of :mod:`homatt.controllers.implicit`.

For control periods h from 0.1 ms to 20 ms, and on to 200 ms to find where each loop stops converging (plant integrated with RKMK4 at dt = 0.1 ms, so h is a
whole number of steps) and each controller -- u_hom and u_fxt explicit and implicit, u_1 and u_2
explicit -- three scenarios:

* ``constant``: regulation to a constant attitude, no perturbation (the disturbance-free case:
  the explicit finite-time laws keep a limit cycle, the implicit ones do not);
* ``paper``: the paper's Case 1 trajectory (the held torque law's feed-forward then acts as a
  disturbance of order h);
* ``case2``: the paper's Case 2 noise and delta_2 (acceleration reading), several seeds.

Per run: the floor (mean and max ``|xi|`` over the late window), the torque chattering (total
variation of M per second over the window), the energy ``(int |M|^2)^(1/2)`` over the run, the
time to ``|xi|`` < 1e-3 and whether the run converged (``|xi|`` < 1e-3 reached and the window's max
below 1e-2).  :func:`predicted_floor_slope` gives the explicit scheme's floor law from
homogeneity, :func:`fit_floor_slopes` fits it.  Runs as chunks on Dask like the other studies
(:mod:`homatt.studies.chunked`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import stats

from .._jit import set_num_threads
from .._checks import positive_integer
from ..controllers import ImplicitFixedTimeController, ImplicitHomogeneousController, SemiImplicitHomogeneousController
from ..experiments import constants as C
from ..experiments.constants import paper_reference
from ..experiments.paper import paper_controllers
from ..files import atomic_write_text, output_dir, strict_json
from ..loop.disturbances import MeasurementNoise, RatePerturbation
from ..loop.simulate import SaveAt, simulate_batch
from ..loop.trajectories import ConstantAttitude
from ..so3 import exp
from .chunked import cluster_arguments, default_folder, read_chunks, run_chunks
from .sampling_report import figure, floors_markdown

__all__ = ["run_sampling_study", "sampling_chunk", "sampling_settings", "predicted_floor_slope", "fit_floor_slopes",
           "period2_amplitude",
           "CONTROLLERS", "SCENARIOS"]

CONTROLLERS = ("u_hom", "u_hom(implicit)", "u_hom(semi-implicit)", "u_fxt", "u_fxt(implicit)", "u_1", "u_2")
SCENARIOS = ("constant", "paper", "case2")
#: control periods as multiples of the 0.1 ms integrator step: 0.1 ms .. 20 ms, log-spaced, then on
#: to 200 ms to find the largest period at which each loop still converges
STEPS = (1, 2, 3, 5, 8, 13, 20, 32, 50, 80, 126, 200, 320, 500, 800, 1260, 2000)
QUICK_STEPS = (1, 3, 8, 20, 50, 126, 200)
DT = 1e-4
CONSTANT_TARGET = (0.5, -0.3, 0.2)      # R_d = Exp of this rotation vector
CONSTANT_OMEGA0 = (0.2, -0.5, 0.1)      # body rate at t = 0 (R(0) = I)
CONVERGED = 1e-3


def sampling_settings(quick: bool = False, seeds: int | None = None, chunk_size: int = 64) -> dict:
    """The settings of a sampling study (what its folder is keyed on)."""
    seeds = positive_integer(seeds if seeds is not None else (2 if quick else 4), "seeds")
    return {"steps": list(QUICK_STEPS if quick else STEPS), "dt": DT, "seeds": seeds,
            "controllers": list(CONTROLLERS), "scenarios": list(SCENARIOS),
            "t_final": {"constant": 4.0 if quick else 6.0, "paper": 8.0 if quick else 10.0,
                        "case2": 8.0 if quick else 10.0},
            "window_start": {"constant": 2.5 if quick else 4.0, "paper": 5.0 if quick else 6.0,
                             "case2": 5.0 if quick else 6.0},
            "chunk_size": positive_integer(chunk_size, "chunk_size")}


def _tasks(settings: dict) -> list:
    """One chunk per (scenario, period)."""
    return [(sc, k) for sc in settings["scenarios"] for k in settings["steps"]]


def _rows(settings: dict, scenario: str) -> list:
    seeds = range(1, settings["seeds"] + 1) if scenario == "case2" else [0]
    return [(name, s) for name in settings["controllers"] for s in seeds]


def _controllers(names, h: float) -> dict:
    """The study's controllers for period ``h`` (the paper's gains; implicit ones designed for h)."""
    ctrls, design, fx = paper_controllers()
    ctrls = dict(ctrls, **{"u_hom(implicit)": ImplicitHomogeneousController(design, h),
                           "u_hom(semi-implicit)": SemiImplicitHomogeneousController(design, h),
                           "u_fxt(implicit)": ImplicitFixedTimeController(fx, h)})
    return {name: ctrls[name] for name in names}


def sampling_chunk(settings: dict, chunk: int) -> dict:
    """Columns of one (scenario, period) chunk: one batch through the engine, one thread."""
    set_num_threads(1)
    scenario, k = _tasks(settings)[chunk]
    dt = settings["dt"]
    h = k * dt
    t_final = settings["t_final"][scenario]
    window = settings["window_start"][scenario]
    rows = _rows(settings, scenario)
    N = len(rows)
    if scenario == "constant":
        reference = ConstantAttitude(exp(np.array(CONSTANT_TARGET)))
        R0, w0 = np.eye(3), np.array(CONSTANT_OMEGA0)
    else:
        reference = paper_reference(horizon=t_final + 1.0)
        R0, w0 = C.R0, C.OMEGA0
    noise = MeasurementNoise(0.05, 0.05) if scenario == "case2" else None
    pert = RatePerturbation(mode="acceleration") if scenario == "case2" else None
    controllers = _controllers(settings["controllers"], h)
    every = max(1, int(round(1e-3 / dt)))
    batch = simulate_batch(
        [controllers[r[0]] for r in rows], C.INERTIA, reference, np.broadcast_to(R0, (N, 3, 3)),
        np.broadcast_to(w0, (N, 3)), t_final, dt=dt, control_period=h, sensor=noise, disturbances=pert,
        seeds=[r[1] for r in rows], monitor=None, on_divergence="flag", threads=1,
        saveat=SaveAt(every=every, jumps=4, window_start=window),
    )
    s = batch.summary
    length = t_final - window
    t_hit = []
    for res in batch.trajectories:
        below = np.flatnonzero(res.xi_norm < CONVERGED)
        t_hit.append(float(res.time[below[0]]) if below.size else math.inf)
    t_hit = np.array(t_hit)
    ok = (s.status == 0) & np.isfinite(t_hit) & (s.window_max[:, 0] < 10 * CONVERGED)
    return {
        "scenario": [scenario] * N, "controller": [r[0] for r in rows], "seed": np.array([r[1] for r in rows]),
        "period": np.full(N, h), "status": s.status.astype(np.int64),
        "floor_mean": s.window_mean[:, 0], "floor_max": s.window_max[:, 0],
        "chattering": s.window_variation / length, "energy": np.sqrt(np.maximum(s.energy_sq, 0.0)),
        "time_to_1e-3": t_hit, "converged": ok, "max_abs_torque": s.max_abs_torque.max(axis=1),
    }


def predicted_floor_slope(controller: str, scenario: str):
    """Exponent p of ``floor ~ h^p`` the homogeneity argument predicts for the explicit scheme, or
    None (``docs/discretization.md``).

    ``constant``: the zero-order-hold loop of a degree-mu law is invariant under
    ``x -> d(s) x``, ``t -> e^{-mu s} t``, ``h -> e^{-mu s} h``, so its limit cycle has
    ``||x||_d ~ h^{-1/mu}``: ``|omega_e|`` ~ h^{-1/mu} (3 for mu = -1/3) dominates ``|xi|``; u_2 (mu = 0)
    has no cycle and converges to rounding.  ``paper``: the held feed-forward of the torque law is
    a slowly varying disturbance of order h, so the floor follows the robustness law
    ``h^{(1 - mu)/(1 + mu)}`` (2 for mu = -1/3, 1 for u_2) wherever it exceeds the cycle."""
    if controller.endswith("implicit)") or scenario == "case2":
        return None
    mu = 0.0 if controller == "u_2" else -1.0 / 3.0  # u_hom, u_fxt's inner law and u_1 (alpha = 1/2)
    if scenario == "constant":
        return None if mu == 0.0 else -1.0 / mu
    return (1.0 - mu) / (1.0 + mu)


def period2_amplitude(h, mu: float, k1: float, k2: float):
    """The explicit held u_hom's period-2 orbit on the double integrator, in closed form
    (``docs/discretization.md``): ``theta_e = 0`` and ``omega_e = +-w*`` at the sample instants,
    ``w* = sqrt(k1) (k2 h / 2)^(-1/mu)`` for ``K1 = k1 I`` (any direction), ``|theta_e| <= w* h/4``
    in between; so the late window's max of ``|xi|`` is ``w*`` and its mean over a fine grid ``~w*/2``."""
    return math.sqrt(k1) * (k2 * np.asarray(h, dtype=float) / 2.0) ** (-1.0 / mu)


def fit_floor_slopes(df, h_max: float = 5e-3, floor_min: float = 1e-12, metric: str = "floor_max"):
    """Fitted log-log slope of the floor (seed mean of the late window's max ``|xi|``, or of ``metric``)
    against h, over the periods up to ``h_max`` where the run converged and the floor is above
    ``floor_min`` (rounding: the consistent laws sit at 1e-14 .. 2e-13), with a 95 % interval, next to :func:`predicted_floor_slope`.  The max
    is the orbit's amplitude at the sample instants; the window's mean on the plant grid would
    average the period-2 orbit's sawtooth over a number of grid points that changes with h, which
    biased the earlier fits (2.84-2.89 against 3)."""
    out = []
    for scenario in dict.fromkeys(df["scenario"]):
        for name in dict.fromkeys(df["controller"]):
            sel = df[(df["scenario"] == scenario) & (df["controller"] == name) & (df["status"] == 0)]
            g = sel.groupby("period")[metric].mean()
            h, f = g.index.to_numpy(dtype=float), g.to_numpy(dtype=float)
            use = (h <= h_max * (1 + 1e-9)) & (f > floor_min) & np.isfinite(f)
            row = {"scenario": scenario, "controller": name, "predicted": predicted_floor_slope(name, scenario),
                   "slope": math.nan, "ci95": math.nan, "points": int(use.sum()),
                   "floor_at_1ms": float(np.interp(np.log(1e-3), np.log(h), f)) if len(h) else math.nan}
            if use.sum() >= 3:
                fit = stats.linregress(np.log10(h[use]), np.log10(f[use]))
                row.update(slope=float(fit.slope), ci95=float(stats.t.ppf(0.975, use.sum() - 2) * fit.stderr))
            conv = sel.groupby("period")["converged"].all()
            good = conv[conv].index.to_numpy(dtype=float)
            row["largest_converging_period"] = float(good.max()) if len(good) else math.nan
            out.append(row)
    return out


def run_sampling_study(out=None, quick: bool = False, seeds: int | None = None, workers: int | None = None,
                       scheduler: str | None = None, scheduler_timeout: float = 10.0, progress: bool = True,
                       overwrite: bool = False) -> dict:
    """Run (or resume) the study; writes ``runs.csv``, ``slopes.csv``, ``floors.md`` (the table of
    floors vs h and the plain-words summary), ``summary.json`` and ``sampling.png``."""
    settings = sampling_settings(quick, seeds)
    workers, scheduler_timeout = cluster_arguments("sampling", workers, scheduler, scheduler_timeout)
    out = output_dir(default_folder("sampling", settings) if out is None else out, "sampling study folder")
    tasks = _tasks(settings)
    run = run_chunks("sampling", out, settings, len(tasks), lambda c: len(_rows(settings, tasks[c][0])),
                     sampling_chunk, what="sampling study", workers=workers, scheduler=scheduler,
                     scheduler_timeout=scheduler_timeout, progress=progress, overwrite=overwrite)
    df = read_chunks(out, len(tasks))
    df.to_csv(out / "runs.csv", index=False)
    slopes = fit_floor_slopes(df)
    import pandas as pd

    pd.DataFrame(slopes).to_csv(out / "slopes.csv", index=False)

    summary = {"settings": settings, "closed_loops": int(len(df)), "wall_time_s": run["wall_time_s"],
               "chunks": len(tasks), "chunks_reused": run["chunks_reused"],
               "chunks_recomputed": run["chunks_recomputed"], "slopes": slopes}
    atomic_write_text(out / "floors.md", floors_markdown(df, slopes, summary))
    atomic_write_text(out / "summary.json", strict_json(summary))
    figure(df, slopes, Path(out) / "sampling.png")
    return summary
