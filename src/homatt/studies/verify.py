"""``homatt verify``: Theorem 3 (u_hom) or Corollary 2 (u_fxt) checked on many initial errors, on Dask.

Samples ``xi(0) = [theta_e; omega_e]`` over the state space the theorem covers: ``theta_e``
uniform in the ball ``B^3[pi]``, plus a dedicated shell ``pi - 1e-3 <= |theta_e| <= pi``
(``shell_fraction`` of the samples), ``omega_e`` uniform in the ball of radius ``omega_max``.
Each closed loop (the paper's plant, gains and trajectory; 1 ms ZOH; RKMK4) runs until
``|xi| < tolerance`` and is checked for

(a) convergence before the bound: Theorem 3's ``||xi(0)||_d^{-mu}/(-mu rho)`` for u_hom, the
    fixed-time bound of Corollary 2 for u_fxt;
(b) the Lyapunov function (canonical homogeneous norm; switched norm for u_fxt) never increasing
    from one 1 ms sample to the next, jumps included, by more than ``increase_tolerance``
    (relative).

Work is split into chunks; chunk ``c`` draws its samples from
``numpy.random.SeedSequence([seed, c])``, so results do not depend on which worker ran it.  Each
finished chunk is written to ``OUT/chunks/chunk-NNNNNN.parquet`` (atomically); a restarted run with
the same arguments skips the finished chunks and gives bit-identical files.  The default cluster
is an embedded ``dask.distributed.LocalCluster`` with one single-threaded process per core;
``scheduler=ADDRESS`` uses an existing cluster.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from .._checks import nonnegative_integer, number_in, positive_integer, positive_number
from .._jit import set_num_threads
from ..controllers import CONTROLLER_KINDS, build_controller
from ..controllers.base import load_controller
from ..design.vehicle_design import set_samples
from ..experiments import constants as C
from ..experiments.constants import paper_reference
from ..experiments.paper import paper_parameters
from ..files import atomic_write_text, output_dir, read_json, strict_json
from ..loop.simulate import SaveAt, simulate, simulate_batch
from ..loop.trajectories import ConstantAttitude
from ..so3 import exp
from .chunked import cluster_arguments, default_folder, read_chunks, run_chunks
from .saved_designs import SavedIntegralDesign, design_from_file_data
from .slew_plan import PlannedSlew

__all__ = ["run_verification", "verify_chunk", "sample_initial_errors", "replay_sample", "VerificationSettings"]

TOLERANCE = 1e-5
INCREASE_TOLERANCE = 1e-6
SHELL_FRACTION = 0.1
SHELL_WIDTH = 1e-3


def sample_initial_errors(rng: np.random.Generator, n: int, omega_max: float,
                          shell_fraction: float = SHELL_FRACTION, shell_width: float = SHELL_WIDTH):
    """``(xi0 (n, 6), in_shell (n,))``: theta uniform in B^3[pi] or in the shell near ``|theta|`` = pi,
    omega_e uniform in B^3[omega_max]."""
    def directions(k):
        v = rng.normal(size=(k, 3))
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    in_shell = rng.random(n) < shell_fraction
    radius = np.where(in_shell, np.pi - shell_width * rng.random(n), np.pi * rng.random(n) ** (1 / 3))
    theta = directions(n) * radius[:, None]
    omega = directions(n) * (omega_max * rng.random(n) ** (1 / 3))[:, None]
    return np.concatenate([theta, omega], axis=1), in_shell


class VerificationSettings(dict):
    """The arguments that determine a run's results (written to OUT/settings.json)."""


class _Setup(tuple):
    """(controller, monitored norm, bound of each xi0, inertia, reference of a horizon, design)."""


def _setup(controller: str, design: dict | None = None):
    if design is not None:
        saved = design_from_file_data(design, "--design")
        if isinstance(saved, SavedIntegralDesign):
            raise ValueError("--design: an integral design (u_hom_pi) has no settling bound to verify over a set; its "
                             "verified time comes from its own check (homatt design --integral --max-angle ... --check N), "
                             "and homatt simulate --design flies it")
        vd = saved.design if isinstance(saved, PlannedSlew) else saved
        d = vd.design
        norm = d.lyapunov_function if vd.fixed_time else d.norm
        T = vd.guarantee.settling_time_bound
        if isinstance(saved, PlannedSlew):  # the tracking set around the plan's profile
            profile = saved.reference
            reference_of = lambda horizon: profile  # noqa: E731
        else:
            reference_of = _reference if vd.notes.get("reference") == "paper" else _pointing
        return _Setup((vd.controller(), norm, (lambda xi0: np.full(len(xi0), T)), vd.specs.inertia,
                       reference_of, vd))
    if isinstance(controller, str) and controller in CONTROLLER_KINDS:
        # a registered kind with the paper's parameters; its guarantee (Theorem 3's bound and norm for
        # u_hom, Corollary 2's for u_fxt) where it has one, else (Lee's, u_1, u_2, the digital laws)
        # convergence within the horizon is what is checked
        kind = CONTROLLER_KINDS[controller]
        ctrl, d = build_controller(controller, paper_parameters(controller), C.INERTIA)
        norm, bound_of = (None, (lambda xi0: np.full(len(xi0), np.nan))) if kind.guarantee is None or d is None \
            else kind.guarantee(d)
        return _Setup((ctrl, norm, bound_of, C.INERTIA, _reference, None))
    if isinstance(controller, str) and ":" in controller:
        # one's own controller by import path: no bound of the paper's; convergence within the
        # horizon is what is checked, as for Lee's (the workers import the same path)

        return _Setup((load_controller(controller, None, "--controller"), None, (lambda xi0: np.full(len(xi0), np.nan)),
                       C.INERTIA, _reference, None))
    raise ValueError(f"controller must be one of {', '.join(CONTROLLER_KINDS)} or an import path "
                     f"'package.module:Name', got {controller!r}")


#: horizon of a verification without a settling bound (Lee's controller) [s]
UNBOUNDED_HORIZON = 20.0


def _t_final(settings: dict, bound: np.ndarray) -> float:
    finite = bound[np.isfinite(bound)]
    return settings["t_final"] or (math.ceil(float(np.max(finite)) + 1.0) if finite.size else UNBOUNDED_HORIZON)


@functools.lru_cache(maxsize=4)
def _reference(horizon: float):
    """The paper's reference, built once per worker process and horizon (5 s steps)."""
    return paper_reference(horizon=horizon)


def _pointing(horizon: float):
    return ConstantAttitude(np.eye(3))


def _horizon(t_final: float) -> float:
    return 5.0 * math.ceil((t_final + 0.01) / 5.0)


def _chunk_samples(settings: dict, chunk: int, vd=None):
    """A chunk's initial errors; with a vehicle design (``vd``) over its own set: ``|theta_e|`` <= its
    max_angle (the shell near pi when the set reaches it), ``|omega_e|`` <= its max_rate, and chunk 0
    starting with the set's corners (:func:`homatt.design.vehicle_design.set_samples`)."""
    start = chunk * settings["chunk_size"]
    n = min(settings["chunk_size"], settings["samples"] - start)
    rng = np.random.default_rng(np.random.SeedSequence([settings["seed"], chunk]))
    if vd is None:
        xi0, shell = sample_initial_errors(rng, n, settings["omega_max"], settings["shell_fraction"], SHELL_WIDTH)
        return start, xi0, shell

    a, b = vd.specs.max_angle, vd.specs.max_rate
    xi0, shell = sample_initial_errors(rng, n, max(b, 1e-300), settings["shell_fraction"] if a > math.pi - SHELL_WIDTH
                                       else 0.0, SHELL_WIDTH)
    xi0[:, :3] *= np.where(shell, 1.0, a / math.pi)[:, None]  # the ball of radius pi scaled to max_angle
    if b == 0.0:
        xi0[:, 3:] = 0.0
    if chunk == 0:
        corners = set_samples(vd.specs, 0)
        k = min(len(corners), n)
        xi0[:k], shell[:k] = corners[:k], np.linalg.norm(corners[:k, :3], axis=1) > math.pi - SHELL_WIDTH
    return start, xi0, shell


def _initial_states(xi0: np.ndarray, reference):
    """(R0, omega0) with tracking error exactly xi0 at t = 0: R0 = Exp(theta) R_d(0),
    omega0 = omega_d(0) + R_d(0)^T omega_e."""
    R_d, w_d, _ = reference.evaluate(np.array(0.0))
    R0 = exp(xi0[:, :3]) @ R_d
    w0 = w_d + xi0[:, 3:] @ R_d  # R_d^T omega_e, row-wise
    return R0, w0


def verify_chunk(settings: dict, chunk: int) -> dict:
    """Run one chunk; returns its columns (also what a worker writes to Parquet)."""
    set_num_threads(1)  # one thread per worker process: the cluster provides the parallelism

    controller, norm, bound_of, inertia, reference_of, vd = _setup(settings["controller"], settings.get("design"))
    start, xi0, shell = _chunk_samples(settings, chunk, vd)
    bound = bound_of(xi0)
    t_final = _t_final(settings, bound)
    reference = reference_of(_horizon(t_final))
    R0, w0 = _initial_states(xi0, reference)
    res = simulate_batch(
        controller, inertia, reference, R0, w0, float(t_final), saveat=SaveAt.summary(), monitor=norm,
        stop_tolerance=settings["tolerance"],
    )
    sm = res.summary
    ratio = sm.converged_time / bound
    # no bound (NaN): converging within the horizon is what is checked; no norm: nothing to check
    ok_time = np.isfinite(sm.converged_time) & ((sm.converged_time <= bound) | np.isnan(bound))
    ok_norm = (sm.max_norm_increase <= settings["increase_tolerance"]) | (norm is None)
    # a vehicle design also promises its per-axis torque bound over the set
    torque_bound = np.full(3, np.inf) if vd is None else np.asarray(vd.guarantee.torque_bound)
    ok_torque = (sm.max_abs_torque <= torque_bound).all(axis=1)
    cols = {
        "sample": np.arange(start, start + len(xi0)),
        "chunk": np.full(len(xi0), chunk),
        "index_in_chunk": np.arange(len(xi0)),
        "in_shell": shell,
        "converged_time": sm.converged_time,
        "bound": bound,
        "ratio": ratio,
        "max_norm_increase": sm.max_norm_increase,
        "jump_count": sm.jump_count,
        "max_jump_ratio": sm.max_jump_ratio,
        "initial_norm": sm.initial_norm,
        "ok_time": ok_time,
        "ok_norm": ok_norm,
        "ok_torque": ok_torque,
        "peak_torque_x": sm.max_abs_torque[:, 0],
        "peak_torque_y": sm.max_abs_torque[:, 1],
        "peak_torque_z": sm.max_abs_torque[:, 2],
        "engine": np.array([res.settings.get("engine", "numpy")] * len(xi0)),
    }
    for i, name in enumerate(("theta_x", "theta_y", "theta_z", "omega_x", "omega_y", "omega_z")):
        cols[f"xi0_{name}"] = xi0[:, i]
    return cols


def replay_sample(out_dir, sample: int):
    """Re-run one sample of a finished (or partial) run with full recording: a SimulationResult."""
    settings = read_json(Path(out_dir) / "settings.json", "verification settings")
    sample = nonnegative_integer(sample, "sample")
    if not isinstance(settings, dict) or "chunk_size" not in settings or "samples" not in settings:
        raise ValueError(f"{out_dir}: settings.json is not a homatt verify run's")
    if sample >= settings["samples"]:
        raise ValueError(f"sample must be below the run's {settings['samples']} samples, got {sample}")
    chunk, idx = divmod(sample, settings["chunk_size"])
    controller, norm, bound_of, inertia, reference_of, vd = _setup(settings["controller"], settings.get("design"))
    _, xi0, _ = _chunk_samples(settings, chunk, vd)
    bound = bound_of(xi0)
    t_final = _t_final(settings, bound)
    reference = reference_of(_horizon(t_final))
    R0, w0 = _initial_states(xi0[idx:idx + 1], reference)
    return simulate(controller, inertia, reference, R0[0], w0[0], float(t_final), monitor=norm)


def default_out(settings: dict) -> str:
    """The default output folder of a run: named by its controller, size and a short hash of all
    its arguments, so runs with other arguments never meet in one folder."""
    return default_folder(f"verify-{settings['controller']}-{settings['samples']}", settings)


def run_verification(samples: int = 10000, out=None, controller: str = "u_hom", workers: int | None = None,
                     scheduler: str | None = None, chunk_size: int = 1000, seed: int = 0, omega_max: float = 5.0,
                     t_final: float | None = None, progress: bool = True, tolerance: float = TOLERANCE,
                     increase_tolerance: float = INCREASE_TOLERANCE, shell_fraction: float = SHELL_FRACTION,
                     overwrite: bool = False, scheduler_timeout: float = 10.0, design=None) -> dict:
    """Run (or resume) a verification; returns the summary (also ``OUT/summary.json``).

    ``out`` (default :func:`default_out` of the arguments): a folder holding a run with the same
    arguments is resumed -- finished chunks are kept, a chunk whose checksum does not match is
    reported and recomputed; one with other arguments is refused unless ``overwrite`` (which
    deletes its chunks).  A second run started on a folder in use is refused (a lock file).
    ``scheduler``: address of an existing Dask scheduler, reached within ``scheduler_timeout``
    seconds; else an embedded ``LocalCluster`` of ``workers`` single-threaded processes.
    ``design``: a saved vehicle design (path of ``homatt design --save``): its controller, body
    and reference, samples over its own initial set, and checks of its settling-time bound and
    per-axis torque bound (``omega_max`` and ``controller`` are then ignored).
    """
    samples = positive_integer(samples, "samples")
    chunk_size = positive_integer(chunk_size, "chunk_size")
    omega_max = positive_number(omega_max, "omega_max")
    if t_final is not None:
        t_final = positive_number(t_final, "t_final")
    tolerance = positive_number(tolerance, "tolerance")
    increase_tolerance = positive_number(increase_tolerance, "increase_tolerance")
    shell_fraction = number_in(shell_fraction, "shell_fraction", 0.0, 1.0)
    seed = nonnegative_integer(seed, "seed")
    design_data = None
    if design is not None:
        design_data = read_json(design, "design file")
        controller = "u_fxt" if isinstance(design_data, dict) and design_data.get("kind") == "u_fxt" else "u_hom"
    _setup(controller, design_data)  # validates the name and the design
    workers, scheduler_timeout = cluster_arguments("verify", workers, scheduler, scheduler_timeout)

    settings = VerificationSettings(
        samples=samples, controller=controller, chunk_size=chunk_size, seed=int(seed), omega_max=float(omega_max),
        t_final=None if t_final is None else float(t_final), tolerance=float(tolerance),
        increase_tolerance=float(increase_tolerance), shell_fraction=shell_fraction, dt=1e-3, control_period=1e-3,
    )
    if design_data is not None:
        settings["design"] = design_data
    out = output_dir(default_out(settings) if out is None else out, "verification folder")
    n_chunks = (samples + chunk_size - 1) // chunk_size
    run = run_chunks("verify", out, dict(settings), n_chunks,
                     lambda c: min(chunk_size, samples - c * chunk_size), verify_chunk, what="verification",
                     workers=workers, scheduler=scheduler, scheduler_timeout=scheduler_timeout, progress=progress,
                     overwrite=overwrite)
    return _summarise(out, settings, n_chunks, run["wall_time_s"], run["chunks_reused"], run["chunks_recomputed"],
                      run.get("this_run_s"))


def _summarise(out: Path, settings: dict, n_chunks: int, wall: float, resumed: int, recomputed: list,
               this_run: float | None = None) -> dict:
    df = read_chunks(out, n_chunks)
    ok_torque = df["ok_torque"] if "ok_torque" in df else True
    bad = df[~(df["ok_time"] & df["ok_norm"] & ok_torque)]
    bad.to_csv(out / "violations.csv", index=False)
    finite = df["ratio"][np.isfinite(df["ratio"])]
    summary = {
        "settings": dict(settings),
        "samples": int(len(df)),
        "shell_samples": int(df["in_shell"].sum()),
        "converged": int(np.isfinite(df["converged_time"]).sum()),
        "worst_ratio_time_over_bound": float(finite.max()) if len(finite) else None,
        "median_ratio": float(finite.median()) if len(finite) else None,
        "violations_time": int((~df["ok_time"]).sum()),
        "violations_norm_increase": int((~df["ok_norm"]).sum()),
        "violations_torque": int((~df["ok_torque"]).sum()) if "ok_torque" in df else 0,
        "peak_torque": [float(df[f"peak_torque_{a}"].max()) for a in "xyz"] if "peak_torque_x" in df else None,
        "worst_norm_increase": float(df["max_norm_increase"].max()),
        "samples_with_jumps": int((df["jump_count"] > 0).sum()),
        "worst_jump_ratio": float(df["max_jump_ratio"].max()),
        "engine": sorted(set(df["engine"])),
        "wall_time_s": wall,  # compute time of the runs that built the chunks
        "this_run_s": wall if this_run is None else this_run,
        "chunks": n_chunks,
        "chunks_reused": resumed,
        "chunks_recomputed": recomputed,
        "violating_samples": [int(s) for s in bad["sample"].head(100)],
        "replay": "homatt.studies.verify.replay_sample(OUT, sample) re-runs a sample with full recording",
    }
    atomic_write_text(out / "summary.json", strict_json(summary))
    _histogram(out, df, _bound_name(settings))
    return summary


def _bound_name(settings: dict) -> str:
    """Whose settling bound the ratios are taken against: u_fxt's is Corollary 2's."""
    return "Corollary 2 bound" if settings.get("controller") == "u_fxt" else "Theorem 3 bound"


def summary_lines(summary: dict, out) -> list:
    """What a finished (or resumed) run says at its end."""
    return [
        f"homatt verify: {summary['samples']} samples ({summary['converged']} converged, "
        f"{summary['samples_with_jumps']} with jumps) in {summary['wall_time_s']:.1f} s"
        + (f" ({summary['this_run_s']:.1f} s in this resumed run)" if summary.get("chunks_reused") else "")
        + f" -> {out}",
        f"  violations: {summary['violations_time']} of the time bound, {summary['violations_norm_increase']} "
        f"of the norm's decrease, {summary.get('violations_torque', 0)} of the torque bound; "
        + (f"worst convergence time / bound {summary['worst_ratio_time_over_bound']:.4g} (median "
           f"{summary['median_ratio']:.4g})" if summary["worst_ratio_time_over_bound"] is not None else
           "no settling bound to compare with")
        + f"; worst jump ratio {summary['worst_jump_ratio']:.4g}",
    ] + ([f"  {summary['chunks_reused']} of {summary['chunks']} chunks reused from an earlier run"]
         if summary.get("chunks_reused") else []) + [
        f"  chunk {r['chunk']} was unusable ({r['problem']}) and was recomputed" for r in summary.get("chunks_recomputed", [])
    ]


def _histogram(out: Path, df, bound: str = "Theorem 3 bound") -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
    r = df["ratio"][np.isfinite(df["ratio"])]
    if len(r):
        # the axis always reaches the bound (ratio 1), drawn as a line, so how far below it the
        # samples sit is visible
        hi = float(r.max())
        ax.hist(r, bins=np.linspace(0.0, max(hi, 1.0) * 1.02, 61), color="C3", alpha=0.8, label="samples")
        ax.axvline(1.0, color="k", lw=1, label=bound)
        ax.set_xlabel(f"convergence time / {bound}")
        ax.set_title(f"{df.shape[0]} initial errors: worst ratio {hi:.3f} (bound = 1)")
    else:  # no settling-time bound (Lee's controller): the convergence times themselves
        t = df["converged_time"][np.isfinite(df["converged_time"])]
        hi = float(t.max()) if len(t) else 1.0
        ax.hist(t, bins=np.linspace(0.0, hi * 1.02, 61), color="C3", alpha=0.8, label="samples")
        ax.set_xlabel("convergence time [s] (this controller has no settling-time bound)")
        ax.set_title(f"{df.shape[0]} initial errors: slowest {hi:.3g} s")
    ax.legend(loc="upper right")
    ax.set_ylabel("samples")
    ax.set_yscale("log")
    fig.savefig(out / "ratio_histogram.png", dpi=130)
    plt.close(fig)
