"""Running a checked scenario: one closed loop per seed, each judged against the guarantee that
applies to it (Theorem 3 / Corollary 2's bound, a saved design's practical guarantee) or told why
none does; results, figures and ``summary.json`` written to the output folder."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

from ..design.vehicle_design import VehicleDesign
from ..studies.slew_plan import PlannedSlew
from ..files import atomic_write_text, output_dir, strict_json
from ..loop.sensors import ComputationDelay
from ..loop.simulate import simulate
from ..loop.trajectories import ConstantAttitude
from ..studies.real_loop import judge_run
from .parse import _scenario_path, load_scenario
from .report import _figure, _settle, _write_table

__all__ = ["run_scenario"]


def _bound(scn: dict, xi0) -> float | None:
    design = scn["design"]
    if design is None:
        return None
    if isinstance(design, PlannedSlew):  # on the target at rest by its completion bound (continuous loop)
        return float(design.completion_bound)
    if hasattr(design, "guarantee"):  # a design from specs: its bound holds over its initial set
        return float(design.guarantee.settling_time_bound)
    if hasattr(design, "fixed_time_bound"):
        return float(design.fixed_time_bound)
    try:
        return float(design.settling_time_bound(xi0))
    except (ValueError, TypeError):
        return None


def run_scenario(source, out="scenario-out", progress: bool = False, design=None) -> dict:
    """Run a scenario (path or TOML text), one closed loop per seed; write results, figures and
    ``summary.json`` to ``out``; returns the summary.  A scenario that is rejected or a run that
    fails leaves no output folder behind (an existing folder is left as it was found).
    ``design``: a saved design (``homatt design --save``) flown in place of ``[controller]``."""
    scn = load_scenario(source, design)  # a rejected scenario stops here, before any folder exists
    existed = Path(out).exists()
    try:
        return _run_loaded(scn, source, output_dir(out, "scenario output folder"), progress)
    except BaseException:
        if not existed:  # no half-written output folder of a run that failed

            shutil.rmtree(out, ignore_errors=True)
        raise


def _run_loaded(scn, source, out, progress):
    path = _scenario_path(source)
    atomic_write_text(out / "scenario.toml", path.read_text() if path is not None else str(source))
    runs = []
    opts = scn["options"]
    acting = (opts["perturbation"] or ()) + ((opts["disturbance"],) if opts["disturbance"] is not None else ())
    for seed in scn["seeds"]:
        vd = scn["design"].design if isinstance(scn["design"], PlannedSlew) else \
            scn["design"] if isinstance(scn["design"], VehicleDesign) else None
        # a saved design's torque law uses the inertia it was designed for (the plant may differ)
        res = simulate(scn["controller"], scn["inertia"], scn["reference"], scn["R0"], scn["omega0"],
                       scn["t_final"], dt=opts["dt"], control_period=opts["control_period"],
                       sampling=opts["sampling"], torque_limit=opts["torque_limit"], sensor=_sensor(opts),
                       disturbances=acting or None, seed=seed, progress=progress,
                       controller_inertia=None if vd is None else vd.specs.inertia)
        stem = f"seed{seed}"
        res.save(out / f"{stem}.npz")
        _write_table(res, out / stem)
        bound = _bound(scn, res.xi[0])
        below = {f"{thr:g}": res.settling_time(thr) for thr in (1e-3, 1e-6)}
        peak = np.abs(res.torque).max(axis=0)
        saturated = opts["torque_limit"] is not None and bool(
            (peak >= np.broadcast_to(np.asarray(opts["torque_limit"], float), (3,)) * (1 - 1e-12)).any())
        why_not = [w for w, on in (("saturation was active", saturated), ("measurement noise", opts["noise"]),
                                   ("sensors act", opts.get("sensors")),
                                   ("perturbations act", opts["perturbation"]),
                                   ("a torque of one's own acts", opts["disturbance"]),
                                   # the held feed-forward jumps at the profile's breakpoints; what the
                                   # sampled loop keeps is the plan's practical guarantee (judged below)
                                   ("a planned slew's completion bound is the continuous-time loop's",
                                    isinstance(scn["design"], PlannedSlew) and opts["control_period"])) if on]
        runs.append({
            "seed": seed,
            "energy_0_to_end": res.control_energy(scn["t_final"]),
            "energy_0_to_4": res.control_energy(min(4.0, scn["t_final"])),
            # the time after which |xi| stays below the level (None: it never settles there)
            "settling_time": {k: (None if not math.isfinite(v) else v) for k, v in below.items()},
            "jumps": [j.time for j in res.jumps],
            "max_abs_torque": peak.tolist(),
            "saturation_active": saturated,
            "bound_applies": bound is not None and not why_not,
            # the largest errors over the run's last quarter: what a noisy or perturbed loop holds
            "last_quarter": _last_quarter(res),
            "bound_note": None if bound is None else ("; ".join(why_not) + ": the bound does not apply"
                                                      if why_not else "no saturation, noise or perturbation"),
            "final_xi_norm": float(res.xi_norm[-1]),
            "convergence_bound_s": bound,
            # settled below 1e-6 (above the sampling floor) before the Theorem 3 / Corollary 2 bound;
            # None where the bound does not apply (noise, perturbations, saturation)
            "bound_respected": None if (bound is None or why_not) else bool(below["1e-06"] <= bound),
            "practical": None if vd is None or vd.practical is None else judge_run(
                vd, res, plant_inertia=scn["inertia"], control_period=opts["control_period"],
                sampling=opts["sampling"], torque_limit=opts["torque_limit"], sensor=opts["noise"],
                disturbances=acting, constant_reference=isinstance(scn["reference"], ConstantAttitude),
                delay=opts["delay"]),
            "design": None if vd is None else {"gains": {"mu": vd.as_dict()["mu"], "K1": vd.as_dict()["K1"],
                                                         "k2": vd.design.inner.k2 if vd.fixed_time else vd.design.k2,
                                                         "epsilon": vd.design.epsilon},
                                               "settling_time_bound": vd.guarantee.settling_time_bound,
                                               "torque_bound": vd.guarantee.torque_bound.tolist()},
            "files": [f"{stem}.npz", f"{stem}.csv"] + ([f"{stem}.parquet"] if (out / f"{stem}.parquet").exists() else [])
            + [f"{stem}.png"],
        })
        _figure(res, opts["torque_limit"], out / f"{stem}.png",
                f"{scn['controller'].name}, seed {seed}: |xi| < 1e-3 {_settle(below['0.001'])}, "
                f"energy over [0, {scn['t_final']:g}] s {runs[-1]['energy_0_to_end']:.4g}")
    summary = {"controller": scn["controller"].name, "t_final": scn["t_final"], "runs": runs,
               "scenario": scn["data"]}
    atomic_write_text(out / "summary.json", strict_json(summary))
    return summary


def _sensor(opts: dict):
    """The run's sensor: the noise, the further sensors, then one period of delay if the scenario
    has it."""
    parts = tuple(p for p in (opts["noise"], *opts.get("sensors", ()), ComputationDelay() if opts["delay"] else None)
                  if p is not None)
    return parts or None


def _last_quarter(res) -> dict:
    """``{attitude, rate}``: the largest ``|theta_e|`` (rad) and ``|omega_e|`` (rad/s) over the
    run's last quarter."""
    late = res.time >= 0.75 * res.time[-1]
    return {"attitude": float(np.linalg.norm(res.theta_e[late], axis=1).max()),
            "rate": float(np.linalg.norm(res.omega_e[late], axis=1).max())}
