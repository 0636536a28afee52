"""Compile ahead: the kernels every command needs, in parallel, into the shared kernel cache.

``homatt compile`` (or :func:`compile_kernels`) runs a few tiny closed loops, tracker calls and norm
evaluations -- one *group* per worker process, side by side -- so that numba compiles the kernels
of every built-in controller, disturbance, sensor and sampling mode once and writes them to the
on-disk cache (:mod:`homatt._jit`).  Later processes (a script, ``homatt verify``'s Dask workers
on the same machine, the test suite's workers) load them instead of compiling.

The groups are cut so that kernels they share are few: numba compiles a kernel once per process
that needs it before it is cached, so two groups needing the same large kernel would both pay
for it.  Nothing here is required: a kernel missing from the cache is compiled where it is first
called, as always.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import time

import numpy as np

from . import so3
from ._jit import CACHE
from .controllers import CONTROLLER_KINDS, build_controller
from .design.vehicle_design import design_for_vehicle
from .experiments import constants as C
from .experiments.constants import paper_reference
from .experiments.paper import paper_controllers, paper_parameters
from .loop.disturbances import RatePerturbation, TorqueDisturbance
from .loop.parts import SCENARIO_PARTS
from .loop.sensors import MeasurementNoise
from .loop.simulate import SaveAt, simulate, simulate_batch
from .loop.tracker import AttitudeTracker

__all__ = ["GROUPS", "compile_kernels"]


def _paper():
    controllers, design, fixed_time = paper_controllers()
    return C, controllers, design, fixed_time, paper_reference(2.0)


def _simulations() -> None:
    """The closed-loop engine (held torque): every paper controller alone and in one mixed batch,
    noise, perturbations, saturation, a Python torque, summaries with the monitor and stop (the
    implicit laws' engine is in "trackers")."""
    C, ctrls, d, fx, ref = _paper()
    simulate(ctrls["u_hom"], C.INERTIA, ref, C.R0, C.OMEGA0, 0.004)
    n = 3
    R0, w0 = np.broadcast_to(C.R0, (n, 3, 3)), np.broadcast_to(C.OMEGA0, (n, 3))
    simulate_batch(ctrls["u_hom"], C.INERTIA, ref, R0, w0, 0.004, saveat=SaveAt.summary(), monitor=d.norm,
                   stop_tolerance=1e-6)
    simulate_batch(ctrls["u_fxt"], C.INERTIA, ref, R0, w0, 0.004, saveat=SaveAt.summary(),
                   monitor=fx.lyapunov_function, stop_tolerance=1e-6)
    mixed = list(ctrls.values())
    m = len(mixed)
    for limit in (None, 0.5):  # homatt reproduce's batch, unsaturated and saturated
        simulate_batch(mixed, C.INERTIA, ref, np.broadcast_to(C.R0, (m, 3, 3)), np.broadcast_to(C.OMEGA0, (m, 3)),
                       0.004, sensor=[MeasurementNoise(0.05, 0.05)] * m,
                       disturbances=[RatePerturbation(mode="torque")] * (m - 1) + [RatePerturbation()],
                       seeds=list(range(m)), monitor=d.norm, torque_limit=limit)
    # every registered scenario part with warm-up values (a new one is warmed up without an edit)
    for entry in SCENARIO_PARTS:
        part = entry.build(entry.warmup) if entry.warmup is not None else None
        if part is not None:
            sensing = entry.slot in ("noise", "sensors")
            simulate(ctrls["u_hom"], C.INERTIA, ref, C.R0, C.OMEGA0, 0.004, sensor=part if sensing else None,
                     disturbances=None if sensing else part)
    simulate(ctrls["u_hom"], C.INERTIA, ref, C.R0, C.OMEGA0, 0.004,
             disturbances=TorqueDisturbance(lambda t, R, w: np.zeros(3)))


def _trackers() -> None:
    """The tracker of every controller, the norms, the SO(3) maps, the loop sampled at the
    integrator's stages, the engine of the registered kinds the paper's batch does not run, and
    the design search."""
    C, ctrls, d, fx, ref = _paper()
    # every registered controller kind, with the paper's parameters (a new kind is warmed up here
    # without an edit)
    kinds = {}
    for name in CONTROLLER_KINDS:
        try:
            kinds[name] = build_controller(name, paper_parameters(name), C.INERTIA)[0]
        except ImportError:  # a kind whose design needs an extra this machine lacks (cvxpy)
            continue
    for c in kinds.values():
        AttitudeTracker(c, C.INERTIA, ref)(0.0, C.R0, C.OMEGA0)
    x = np.ones((2, 6))
    d.norm(x), d.norm.project(x), fx.lyapunov_function(x)
    v = np.full((2, 3), 0.3)
    so3.log(so3.exp(v)), so3.right_jacobian(v), so3.matrix_to_quaternion(so3.exp(v), order="xyzw")
    simulate(ctrls["u_hom"], C.INERTIA, ref, C.R0, C.OMEGA0, 0.004, sampling="stage")
    # the engine of the kinds the paper's batch does not run (the digital laws) here rather than in
    # "simulations": it balances the two processes
    for name, c in kinds.items():
        if name not in ctrls:
            simulate(c, C.INERTIA, ref, C.R0, C.OMEGA0, 0.004)
    # the design search's kernels (homatt design, the slews, the real loop's designs)
    design_for_vehicle(C.INERTIA, 0.5, 1.0, 0.5, certify=False)


#: name -> the function whose calls compile that group (its docstring says what); each group runs in its own process
GROUPS = {
    "simulations": _simulations,
    "trackers": _trackers,
}


def _run_group(name: str) -> float:
    start = time.perf_counter()
    GROUPS[name]()
    return time.perf_counter() - start


def compile_kernels(jobs: int | None = None, groups=None, report=None) -> dict:
    """Compile the kernels of ``groups`` (default: all of :data:`GROUPS`) into the kernel cache,
    ``jobs`` processes at a time (default: one per group, at most the number of cores).

    ``report(name, seconds)`` is called as each group finishes.  Returns ``{name: seconds}``.
    Raises ``ValueError`` for an unknown group, ``RuntimeError`` if the kernel cache is off."""
    if not CACHE:
        raise RuntimeError("the kernel cache is off (HOMATT_NO_CACHE or NUMBA_DISABLE_JIT): nothing to compile into")
    names = list(GROUPS) if groups is None else list(groups)
    unknown = [g for g in names if g not in GROUPS]
    if unknown:
        raise ValueError(f"unknown kernel groups {unknown}; the groups are {list(GROUPS)}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    jobs = jobs or max(1, min(len(names), os.cpu_count() or 1))
    times: dict = {}
    context = multiprocessing.get_context("spawn")  # a fresh interpreter: no inherited threads or locks
    quiet = os.environ.get("HOMATT_QUIET_COMPILE")
    os.environ["HOMATT_QUIET_COMPILE"] = "1"  # the workers inherit it: this call reports instead
    try:
        with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=context) as pool:
            futures = {pool.submit(_run_group, name): name for name in names}
            for future in concurrent.futures.as_completed(futures):
                name = futures[future]
                times[name] = future.result()
                if report is not None:
                    report(name, times[name])
    finally:
        if quiet is None:
            os.environ.pop("HOMATT_QUIET_COMPILE", None)
        else:
            os.environ["HOMATT_QUIET_COMPILE"] = quiet
    return times
