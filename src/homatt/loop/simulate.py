"""Closed-loop simulation on SO(3): the parts of the loop, composed and run by one engine.

In the spirit of diffrax's ``diffeqsolve(terms, solver, saveat=..., event=...)``, a run is
:func:`solve` of separate parts:

* the **plant** -- :class:`~homatt.loop.plant.RigidBody` (one inertia, or one per trajectory);
* the **tracker** -- :class:`~homatt.loop.tracker.AttitudeTracker`: error map, controller, torque law
  (with its own inertia, which may differ from the plant's) and saturation; one for all
  trajectories or one per trajectory, all with the same reference;
* the **sensor** -- :class:`~homatt.loop.sensors.MeasurementNoise` or any
  :class:`~homatt.loop.parts.Sensor` (or None; a tuple applies several in order), per trajectory;
* the **disturbances** -- :mod:`homatt.loop.disturbances` (delta_2 in either reading, constant and
  random torques, a user torque) or any :class:`~homatt.loop.parts.Disturbance`, per trajectory;
* the **integrator** -- an :class:`~homatt.loop.integrators.ExplicitRKMK` (default
  :data:`~homatt.loop.integrators.RKMK4`) with step ``dt``; its nodes fix the reference grid and its
  weights the energy quadrature under stage sampling;
* the **sampling** of the controller -- zero-order hold every ``control_period`` (default ``dt``)
  or ``"stage"`` (evaluated at every integrator stage, as a continuous Simulink block would be;
  the measurement noise is still held over the period);
* **what to save** -- :class:`SaveAt` (every k-th sample, or summaries only; the jump log; the
  statistics window), and the **events** that end a trajectory early: ``stop_tolerance``
  (:class:`~homatt.loop.events.ConvergedBelow`: once ``|xi| < stop_tolerance``) and any
  :class:`~homatt.loop.parts.StopEvent` in ``events``;
* the **monitor** -- the Lyapunov function evaluated along the run (a
  :class:`~homatt.homogeneous.HomogeneousNorm`, a :class:`~homatt.homogeneous.SwitchedNorm`, or
  any :class:`~homatt.loop.parts.Monitor`).

Every part but the plant and the integrator is a record and compiled laws registered for its
class (:mod:`homatt.loop.parts`), so a part of one's own runs in the same compiled engine.

:func:`simulate_batch` and :func:`simulate` build these parts from keyword arguments.  Every run,
single or batch, noisy or not, recorded or summarised, is the compiled loop of
:mod:`homatt.loop.engine`; a batch equals N single runs bit for bit.
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .._checks import positive_integer, positive_number
from .._jit import get_num_threads, run_chunked
from ..controllers.base import MEMORY, Controller
from .disturbances import TorqueDisturbance
from . import engine as E
from . import monitors  # noqa: F401  (registers the norms' monitor law)
from .engine import Problem, State, advance, scratch
from ..errors import SimulationDivergedError
from .events import ConvergedBelow
from ..homogeneous import HomogeneousNorm
from .integrators import RKMK4, ExplicitRKMK
from .parts import (MONITOR_LAWS, Disturbance, Parts, Sensor, StopEvent, check_record, compose,
                    standard_classes)
from .plant import RigidBody, validate_inertia
from ..progress import as_callback
from .results import BatchResult, BatchSummary, Jump, SimulationResult
from ..so3 import validate_rotation, validate_vectors
from .tracker import AttitudeTracker
from .trajectories import reference_table

__all__ = ["solve", "simulate", "simulate_batch", "SaveAt", "SimulationDivergedError", "SAMPLING_MODES"]

SAMPLING_MODES = ("zoh", "stage")
_DUMMY_MONITOR = None


@dataclass(frozen=True)
class SaveAt:
    """What a run keeps.

    ``every``: record every k-th integrator step (and the last); 0 keeps summaries only.
    ``jumps``: how many jumps per trajectory are logged in detail (all are counted).
    ``window_start``: statistics (mean, max, histogram of ``|xi|``, torque variation, energy)
    over ``t >= window_start``; ``histogram``: keep the log-histogram (20 bins per decade from
    1e-16 to 1e4) for quantiles.
    """

    every: int = 1
    jumps: int = 64
    window_start: float = math.inf
    histogram: bool = False

    def __post_init__(self):
        for name in ("every", "jumps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not 0 <= v <= 2**62:
                raise ValueError(f"SaveAt.{name} must be an integer in [0, 2^62], got {v!r}")
        ws = self.window_start
        if isinstance(ws, bool) or not isinstance(ws, numbers.Real) or math.isnan(ws) or ws < 0:
            raise ValueError(f"SaveAt.window_start must be a time >= 0 (s) or inf, got {ws!r}")

    @classmethod
    def summary(cls, **kw) -> "SaveAt":
        """Keep no samples, only each trajectory's summary (and no jump log unless ``jumps=k``)."""
        return cls(every=0, jumps=kw.pop("jumps", 0), **kw)


_HIST_LO, _HIST_PER_DECADE, _HIST_BINS = -16.0, 20.0, 400


def _per_trajectory(value, n: int, allowed: tuple, name: str, combine: bool = False, names: str | None = None) -> list:
    """One entry per trajectory from None, one object, or a list of length n (a tuple too,
    unless ``combine``: then a tuple is several objects acting together on every trajectory)."""
    sequence = (list,) if combine else (list, tuple)
    items = list(value) if isinstance(value, sequence) else [value] * n
    if len(items) != n:
        raise ValueError(f"{name} has {len(items)} entries for {n} trajectories")
    names = names or ", ".join(c.__name__ for c in allowed)
    for v in items:
        parts = v if combine and isinstance(v, tuple) else (v,)
        for part in parts:
            if part is not None and not isinstance(part, allowed):
                raise TypeError(f"{name} entries must be {names} or None, got {type(part).__name__}")
    return items


MAX_STEPS = 1e9  # integrator steps per run: beyond it a run takes hours and its arrays do not fit


def _monitor(monitor, trackers) -> tuple:
    """``(record or None, object, shared)`` for the monitored Lyapunov function."""
    if monitor is None:
        return None, None, False
    if isinstance(monitor, str):
        if monitor != "controller":
            raise ValueError(f"monitor must be 'controller', a HomogeneousNorm, a SwitchedNorm, a homatt Monitor or None, "
                             f"got {monitor!r}")
        norms = {id(t.controller.norm): t.controller.norm for t in trackers}
        if len(norms) != 1 or None in norms.values():
            return None, None, False
        obj = next(iter(norms.values()))
        return obj.monitor_record(), obj, True
    if not callable(getattr(monitor, "monitor_record", None)):
        raise TypeError(f"monitor must be a HomogeneousNorm, a SwitchedNorm, a homatt Monitor (with monitor_record()), "
                        f"'controller' or None, got {type(monitor).__name__}")
    if getattr(monitor, "n", 6) != 6:
        raise ValueError(f"monitor must be a function of the 6-dimensional error xi = [theta_e; omega_e], got one of "
                         f"dimension {monitor.n}")
    shared = all(t.controller.norm is monitor for t in trackers)
    record = monitor.monitor_record()
    check_record(record, MONITOR_LAWS, f"{type(monitor).__name__}.monitor_record()")
    return record, monitor, shared


def _kinds(kind) -> str:
    """What a part argument accepts, for its error message."""
    builtin = [c.__name__ for c in standard_classes(kind)] + (["TorqueDisturbance"] if kind is Disturbance else [])
    return f"{', '.join(builtin)} or another homatt.loop.parts.{kind.__name__}"


def _items(entry) -> list:
    """The parts of one trajectory: None, one part, or a tuple/list of parts."""
    return list(entry) if isinstance(entry, (list, tuple)) else ([] if entry is None else [entry])


def _describe(entry) -> str | None:
    return "; ".join(d.describe() for d in _items(entry)) or None


def solve(plant: RigidBody, tracker, R0, omega0, t_final: float, *, integrator: ExplicitRKMK = RKMK4,
          dt: float = 1e-3, control_period: float | None = None, sampling: str = "zoh", sensor=None,
          disturbances=None, saveat: SaveAt = SaveAt(), stop_tolerance: float | None = None,
          monitor="controller", seeds: Sequence | None = None, max_step_angle: float = math.pi,
          on_divergence: str = "raise", threads: int | None = None, progress=None, events=None) -> BatchResult:
    """Run N closed loops: ``R0 (N, 3, 3)``, ``omega0 (N, 3)`` (see module doc for the parts).

    ``monitor``: the Lyapunov function recorded and checked along the run -- ``"controller"``
    (each controller's own, if they share one), a :class:`~homatt.homogeneous.HomogeneousNorm`,
    a :class:`~homatt.homogeneous.SwitchedNorm`, any :class:`~homatt.loop.parts.Monitor`, or None.
    ``sensor``, ``disturbances``, ``events``: one part (or a tuple of parts acting together) for
    all trajectories, or a list with one entry per trajectory (:mod:`homatt.loop.parts`).  ``seeds``: one per trajectory
    (default ``0..N-1``), for the noise and the random torques.  ``on_divergence``: ``"raise"``
    (:class:`SimulationDivergedError` naming the trajectory and the time) or ``"flag"`` (only
    ``summary.status``).  ``threads``: for the batch (default :func:`homatt.get_num_threads`);
    a single trajectory always runs on the calling thread.  ``progress``: True for a progress bar
    on stderr, or a callable ``(done, total)``.
    """
    if not isinstance(plant, RigidBody):
        raise TypeError(f"plant must be a homatt RigidBody, got {type(plant).__name__}")
    if not isinstance(integrator, ExplicitRKMK):
        raise TypeError(f"integrator must be an ExplicitRKMK (e.g. homatt.loop.integrators.RKMK4), got {type(integrator).__name__}")
    if not isinstance(saveat, SaveAt):
        raise TypeError(f"saveat must be a SaveAt, got {type(saveat).__name__}")
    if sampling not in SAMPLING_MODES:
        raise ValueError(f"sampling must be one of {SAMPLING_MODES}, got {sampling!r}")
    if on_divergence not in ("raise", "flag"):
        raise ValueError(f"on_divergence must be 'raise' or 'flag', got {on_divergence!r}")
    R = np.array(validate_rotation(R0, "R0"), dtype=np.float64, order="C")
    omega = np.array(validate_vectors(omega0, "omega0"), dtype=np.float64, order="C")
    if R.ndim != 3 or omega.ndim != 2 or R.shape[0] != omega.shape[0]:
        raise ValueError(f"R0 must be (N, 3, 3) and omega0 (N, 3) with the same N; got {R.shape}, {omega.shape}")
    n = R.shape[0]
    if n == 0:
        raise ValueError("R0 holds no trajectory")
    dt = positive_number(dt, "dt")
    t_final = positive_number(t_final, "t_final")
    period = dt if control_period is None else positive_number(control_period, "control_period")
    per_control = int(round(period / dt))
    if per_control < 1 or abs(per_control * dt - period) > 1e-9 * period:
        raise ValueError(f"control_period = {period} must be a whole multiple of dt = {dt}")
    if t_final / dt > MAX_STEPS:
        raise ValueError(f"t_final / dt = {t_final:g} / {dt:g} = {t_final / dt:.3g} steps: at most {MAX_STEPS:.0e} "
                         "steps per run (shorten t_final or lengthen dt)")
    n_steps = int(round(t_final / dt))
    if n_steps < 1 or abs(n_steps * dt - t_final) > 1e-9 * t_final:
        raise ValueError(f"t_final = {t_final} must be a whole multiple of dt = {dt}")
    max_step_angle = positive_number(max_step_angle, "max_step_angle")
    threads = None if threads is None else positive_integer(threads, "threads")
    stop = -1.0 if stop_tolerance is None else positive_number(stop_tolerance, "stop_tolerance")
    trackers = _per_trajectory(tracker, n, (AttitudeTracker,), "tracker")
    if any(t is None for t in trackers):
        raise TypeError("tracker must be an AttitudeTracker or a list of them (one per trajectory)")
    for t in trackers:
        # a digital law designed for one control period (homatt.controllers.implicit) runs only
        # as a zero-order hold with that period
        designed = getattr(t.controller, "control_period", None)
        if designed is not None and (sampling != "zoh" or abs(designed - period) > 1e-9 * period):
            raise ValueError(
                f"{t.controller.name} is designed for a zero-order hold with control_period = {designed:g} s; "
                f"this run has sampling = {sampling!r}, control_period = {period:g} s")
    reference = trackers[0].reference
    if any(t.reference is not reference for t in trackers):
        raise ValueError("all trackers of a batch must share one reference")
    sensors = _per_trajectory(sensor, n, (Sensor,), "sensor", combine=True, names=_kinds(Sensor))
    dist = _per_trajectory(disturbances, n, (Disturbance,), "disturbances", combine=True, names=_kinds(Disturbance))
    stops = _per_trajectory(events, n, (StopEvent,), "events", combine=True, names=_kinds(StopEvent))
    seeds = list(range(n)) if seeds is None else list(seeds)
    if len(seeds) != n:
        raise ValueError(f"seeds has {len(seeds)} entries for {n} trajectories")
    J, J_inv = plant.per_trajectory(n)
    m_record, m_object, shared = _monitor(monitor, trackers)
    acting = [_items(e) for e in dist]
    stop_rows = [_items(e) + ([] if stop <= 0 else [ConvergedBelow(stop)]) for e in stops]
    if m_record is None:
        m_record, work = _placeholder_monitor()
    else:
        work = int(m_object.monitor_work_size())
    sensed = [_items(e) for e in sensors]
    drawing: set = set()
    d_records = compose(Disturbance, acting, seeds, "disturbances", drawing)
    s_records = compose(Sensor, sensed, seeds, "sensor", drawing)
    parts = Parts.of(d_records, s_records, m_record, compose(StopEvent, stop_rows, seeds, "events"))
    reads_attitude = any(type(d).needs_attitude for items in acting for d in items)

    # the reference, tabulated once on the integrator's grid
    grid = integrator.grid(n_steps, dt)
    if hasattr(reference, "horizon") and grid[-1] > reference.horizon * (1 + 1e-12):
        raise ValueError(f"t_final = {t_final:g} s exceeds the reference's horizon ({reference.horizon:g} s)")
    # the grid is j dt / subdivisions, j = 0 .. subdivisions n_steps: these three name it exactly
    table = reference_table(reference, grid, key=(integrator.record().subdivisions, n_steps, float(dt)))

    params = np.zeros((n, E.P_COLUMNS))
    E.PARAMS.take(params, "LIMIT")[:] = np.stack([t._limit for t in trackers])
    E.PARAMS.take(params, "DISTURBED")[:] = [bool(items) for items in acting]
    E.PARAMS.take(params, "SENSED")[:] = [bool(items) for items in sensed]
    E.PARAMS.take(params, "DRAWS")[:] = [any(type(p) in drawing for p in a + s) for a, s in zip(acting, sensed)]
    E.PARAMS.take(params, "EVENTS")[:] = [bool(items) for items in stop_rows]
    problem = Problem(
        inertia=np.ascontiguousarray(np.stack([J, J_inv, np.stack([t.inertia for t in trackers])], axis=1)),
        params=params,
        reference=table,
        tableau=integrator.record(), dt=dt, n_steps=n_steps, per_control=per_control,
        stage_sampling=sampling == "stage", need_attitude=sampling == "stage" or reads_attitude,
        monitored=m_object is not None, shared_monitor=bool(shared),
        max_step_angle=max_step_angle, every=int(saveat.every),
        window_start=float(saveat.window_start), hist_lo=_HIST_LO, hist_per_decade=_HIST_PER_DECADE,
    )
    T = 0 if saveat.every == 0 else len(_record_steps(n_steps, saveat.every))
    f = np.zeros((n, E.F_COLUMNS))
    E.FLOATS.take(f, "W")[:] = omega
    state = State(
        R=R, f=f, counters=np.zeros((n, E.C_COLUMNS), dtype=np.int64),
        memory=np.full((n, MEMORY), np.nan), monitor_work=np.full((n, work), np.nan),
        histogram=np.zeros((n, 3, _HIST_BINS if saveat.histogram else 0), dtype=np.int64),
        records=np.zeros((n, T, E.REC_COLUMNS)), jumps=np.zeros((n, int(saveat.jumps), E.JUMP_COLUMNS)),
    )
    callback, close = as_callback(progress, "homatt simulate", "steps" if n == 1 else "chunks")
    try:
        _run(trackers, parts, problem, state, n, n_steps, threads, callback)
    finally:
        close()
    status = E.COUNTERS.take(state.counters, "STATUS")
    if on_divergence == "raise" and status.any():
        i = int(np.flatnonzero(status)[0])
        w = float(np.linalg.norm(E.FLOATS.take(state.f[i], "W")))
        why = (f"the state is not finite (|omega| = {w:.3g} rad/s before)" if status[i] == 1 else
               f"the body turns {w * dt:.3g} rad in one step of {dt:g} s (|omega| = {w:.3g} rad/s), more than "
               f"max_step_angle = {max_step_angle:.3g}: no fixed-step integrator follows that")
        raise SimulationDivergedError(
            f"the closed loop diverged at t = {E.FLOATS.take(state.f[i], 'STATUS_TIME'):.6g} s in trajectory {i}: {why}"
        )
    settings = {
        "integrator": integrator.describe(),
        "dt": dt,
        "control_period": period,
        "sampling": sampling,
        "energy_quadrature": integrator.energy_quadrature(sampling),
        "torque_limit": None if trackers[0].torque_limit is None else trackers[0].torque_limit.tolist(),
        "t_final": t_final,
        "engine": "numba (homatt.loop.engine)",
        "disturbance": any(isinstance(d, TorqueDisturbance) for items in acting for d in items),
    }
    result = _assemble(state, problem, trackers, sensors, dist, seeds, settings, saveat, m_object, n_steps)
    result.parts = parts
    return result


def _placeholder_monitor() -> tuple:
    """A valid monitor record (and its work size) for runs that monitor nothing (the engine then
    never evaluates it)."""
    global _DUMMY_MONITOR
    if _DUMMY_MONITOR is None:
        norm = HomogeneousNorm(np.diag([2.0, 2.0, 2.0, 1.0, 1.0, 1.0]), np.eye(6))
        _DUMMY_MONITOR = norm.monitor_record(), norm.monitor_work_size()
    return _DUMMY_MONITOR


def _record_steps(n_steps: int, every: int) -> np.ndarray:
    steps = np.arange(0, n_steps + 1, every)
    return steps if steps[-1] == n_steps else np.append(steps, n_steps)


def _run(trackers, parts, problem, state, n, n_steps, threads, progress) -> None:
    """Group the trajectories by controller and run the engine over them (threads, segments)."""
    groups: dict = {}
    for i, t in enumerate(trackers):
        groups.setdefault(id(t._record), (t._record, []))[1].append(i)
    threads = get_num_threads() if threads is None else threads
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if n == 1:
            record = trackers[0]._record
            rows = np.zeros(1, dtype=np.int64)
            segments = 50 if progress is not None else 1
            bounds = np.linspace(0, n_steps, segments + 1).round().astype(np.int64)[1:]
            X = scratch(problem.tableau.b_num.shape[0])
            for k_end in bounds:
                advance(record, parts, problem, state, rows, int(k_end), X)
                if progress is not None:
                    progress(int(k_end), n_steps)
            return
        tasks = []
        for record, rows in groups.values():
            rows = np.array(rows, dtype=np.int64)
            # rows of a task run in lockstep: the per-step calls are shared by the task's rows, and
            # 128 rows of state (~140 kB) stay in the core's cache while they are swept
            chunk = max(1, min(128, -(-len(rows) // (2 * max(threads, 1)))))
            for a in range(0, len(rows), chunk):
                tasks.append((record, rows[a:a + chunk]))
        done = [0]

        def run(a, b):
            X = scratch(problem.tableau.b_num.shape[0])
            for record, rows in tasks[a:b]:
                advance(record, parts, problem, state, rows, n_steps, X)

        def report(count):
            done[0] += count
            if progress is not None:
                progress(done[0], len(tasks))

        if progress is not None:
            progress(0, len(tasks))
        run_chunked(run, len(tasks), 1, threads=threads, done=report)


def _assemble(state: State, problem: Problem, trackers, sensors, dist, seeds, settings, saveat, monitor,
              n_steps) -> BatchResult:
    n = len(trackers)
    F, C = E.FLOATS, E.COUNTERS

    def f(name):
        return F.take(state.f, name).copy()

    count = C.take(state.counters, "WIN_COUNT").copy()
    jump_count = C.take(state.counters, "JUMPS")
    with np.errstate(invalid="ignore", divide="ignore"):
        window_mean = np.where(count[:, None] > 0, f("WIN_SUM") / count[:, None], np.nan)
    hist = state.histogram if state.histogram.shape[-1] else None
    summary = BatchSummary(
        converged_time=f("CONVERGED"), final_xi=f("XI"), final_time=f("FINAL_TIME"),
        max_norm_increase=f("MAX_INCREASE"), jump_count=jump_count.copy(), max_jump_ratio=f("MAX_JUMP_RATIO"),
        initial_norm=f("INITIAL_V") if monitor is not None else np.full(n, np.nan),
        energy_sq=f("ENERGY"), max_abs_torque=f("MAX_ABS_M"),
        status=C.take(state.counters, "STATUS").copy(), status_time=f("STATUS_TIME"), window_count=count,
        window_mean=window_mean, window_max=f("WIN_MAX"), window_variation=f("WIN_VARIATION"),
        window_energy=f("WIN_ENERGY"), histogram=hist,
        histogram_edges=None if hist is None else _HIST_LO + np.arange(_HIST_BINS + 1) / _HIST_PER_DECADE,
    )
    trajectories = []
    if saveat.every > 0:
        steps = _record_steps(n_steps, saveat.every)
        times = steps * problem.dt
        ref = problem.reference[problem.tableau.subdivisions * steps]
        R_d, w_d = ref[:, 0:3], ref[:, 3]
        Rec, Jl = E.RECORD, E.JUMP
        for i in range(n):
            logged = min(int(jump_count[i]), state.jumps.shape[1])
            jumps = [Jump(float(Jl.take(jl, "TIME")), Jl.take(jl, "XI_BEFORE").copy(), Jl.take(jl, "XI_AFTER").copy(),
                          float(Jl.take(jl, "V_BEFORE")), float(Jl.take(jl, "V_AFTER")))
                     for jl in state.jumps[i, :logged]]
            per_run = dict(settings, controller=trackers[i].controller.name, seed=seeds[i],
                           noise=_describe(sensors[i]), perturbation=_describe(dist[i]), jumps_logged=logged,
                           jump_count=int(jump_count[i]))
            r = state.records[i]
            trajectories.append(SimulationResult(
                time=times, R=Rec.take(r, "R").reshape(-1, 3, 3), omega=Rec.take(r, "OMEGA"), R_d=R_d, omega_d=w_d,
                theta_e=Rec.take(r, "THETA_E"), omega_e=Rec.take(r, "OMEGA_E"), torque=Rec.take(r, "TORQUE"),
                homogeneous_norm=Rec.take(r, "V") if monitor is not None else np.full(len(times), np.nan),
                energy_sq=Rec.take(r, "ENERGY"), jumps=jumps, settings=per_run,
            ))
    return BatchResult(summary=summary, trajectories=trajectories, settings=settings)


def simulate_batch(controller, inertia, reference, R0, omega0, t_final: float, *, dt: float = 1e-3,
                   control_period: float | None = None, sampling: str = "zoh", torque_limit=None, sensor=None,
                   disturbances=None, seeds=None, controller_inertia=None, monitor="controller",
                   saveat: SaveAt | None = None, stop_tolerance: float | None = None,
                   integrator: ExplicitRKMK = RKMK4, on_divergence: str = "raise", threads: int | None = None,
                   progress=None, events=None, **renamed) -> BatchResult:
    """Simulate N closed loops at once: ``R0 (N, 3, 3)``, ``omega0 (N, 3)``.

    ``controller``: one :class:`~homatt.controllers.Controller` or one per trajectory;
    ``inertia``: the plant's ``(3, 3)`` or ``(N, 3, 3)``; ``controller_inertia``: the torque
    law's (default: the plant's); ``sensor`` (:class:`~homatt.loop.sensors.MeasurementNoise`) one for
    all or one per trajectory; ``disturbances``: what acts on the body -- any of
    :mod:`homatt.loop.disturbances` (delta_2 in either reading, constant and random torques, a
    :class:`~homatt.loop.disturbances.TorqueDisturbance`) or a tuple of them, one for all or one per
    trajectory; ``monitor``: the Lyapunov function recorded along the run (see :func:`solve`);
    ``saveat``: what to keep (:class:`SaveAt`: every k-th sample, or summaries only);
    ``events``: stop events (:class:`~homatt.loop.parts.StopEvent`) besides ``stop_tolerance``.  The
    rest as in :func:`solve`.  The former names ``noise``, ``perturbation``, ``disturbance``, ``norm``,
    ``record_every`` and ``store`` still work for this release, with a ``FutureWarning``.
    """
    sensor, disturbances, monitor, saveat = _former_names("simulate_batch", renamed, sensor, disturbances, monitor,
                                                          saveat)
    if not hasattr(reference, "evaluate"):
        raise TypeError("reference must have evaluate(t) -> (R_d, omega_d, domega_d)")
    if saveat is None:
        saveat = SaveAt()
    R0 = validate_rotation(R0, "R0")
    n = R0.shape[0] if R0.ndim == 3 else 1
    plant = RigidBody(inertia)
    J_c = plant.inertia if controller_inertia is None else validate_inertia(controller_inertia, "controller_inertia")
    J_rows = J_c.reshape(-1, 3, 3)
    if len(J_rows) not in (1, n):
        raise ValueError(f"controller_inertia has {len(J_rows)} matrices for {n} trajectories")
    controllers = _per_trajectory(controller, n, (Controller,), "controller")
    if any(c is None for c in controllers):
        raise TypeError("controller must be a homatt Controller or a list of them (one per trajectory)")
    cache: dict = {}
    trackers = []
    for i, c in enumerate(controllers):
        Ji = J_rows[i if len(J_rows) == n else 0]
        key = (id(c), Ji.tobytes())
        if key not in cache:
            cache[key] = AttitudeTracker(c, Ji, reference, torque_limit)
        trackers.append(cache[key])
    return solve(plant, trackers, R0, omega0, t_final, integrator=integrator, dt=dt, control_period=control_period,
                 sampling=sampling, sensor=sensor, disturbances=disturbances, saveat=saveat,
                 stop_tolerance=stop_tolerance, monitor=monitor, seeds=seeds, on_divergence=on_divergence,
                 threads=threads, progress=progress, events=events)


#: the front ends' former keyword names -> the one name each part has now (``solve``'s)
FORMER_NAMES = {"noise": "sensor", "perturbation": "disturbances", "disturbance": "disturbances",
                "norm": "monitor", "record_every": "saveat", "store": "saveat"}


def _former_names(function: str, renamed: dict, sensor, disturbances, monitor, saveat):
    """Map the deprecated keywords of :func:`simulate` / :func:`simulate_batch` onto the current
    ones (``FutureWarning``); an unknown keyword or a part given under both names is a TypeError."""
    if not renamed:
        return sensor, disturbances, monitor, saveat
    unknown = sorted(set(renamed) - set(FORMER_NAMES))
    if unknown:
        raise TypeError(f"{function}() got an unexpected keyword argument {unknown[0]!r}")
    for old in renamed:
        warnings.warn(f"{function}({old}=...) is deprecated: use {FORMER_NAMES[old]}= (one name per part of the "
                      "loop); the old name goes in homatt 0.4", FutureWarning, stacklevel=3)
    for old, kind in (("noise", Sensor), ("perturbation", Disturbance)):
        for entry in (renamed[old] if isinstance(renamed.get(old), list) else [renamed.get(old)]):
            for part in _items(entry):
                if not isinstance(part, kind):
                    raise TypeError(f"{old} (now {FORMER_NAMES[old]}=) entries must be {_kinds(kind)} or None, "
                                    f"got {type(part).__name__}")
    if "noise" in renamed:
        if sensor is not None:
            raise TypeError(f"{function}(): give the sensor once (sensor= or the deprecated noise=)")
        sensor = renamed["noise"]
    if "perturbation" in renamed or "disturbance" in renamed:
        if disturbances is not None:
            raise TypeError(f"{function}(): give the disturbances once (disturbances=, or the deprecated "
                            "perturbation= / disturbance=)")
        user = renamed.get("disturbance")
        if user is not None and not isinstance(user, TorqueDisturbance):
            raise TypeError(f"disturbance must be a TorqueDisturbance, got {type(user).__name__}")
        disturbances = renamed.get("perturbation")
        if user is not None:  # the user torque acts on every trajectory, beside its perturbations
            def with_user(p):
                return tuple(p if isinstance(p, (list, tuple)) else ([] if p is None else [p])) + (user,)

            disturbances = ([with_user(p) for p in disturbances] if isinstance(disturbances, list)
                            else with_user(disturbances))
    if "norm" in renamed:
        if monitor != "controller":
            raise TypeError(f"{function}(): give the monitor once (monitor= or the deprecated norm=)")
        monitor = renamed["norm"]
    if "record_every" in renamed or "store" in renamed:
        if saveat is not None:
            raise TypeError(f"{function}(): give saveat once (saveat=, or the deprecated record_every= / store=)")
        store, every = renamed.get("store", "full"), renamed.get("record_every", 1)
        if store not in ("full", "summary"):
            raise ValueError(f"store must be 'full' or 'summary', got {store!r}")
        if isinstance(every, bool) or not isinstance(every, numbers.Integral) or not 1 <= every <= 2**62:
            raise ValueError(f"record_every must be an integer in [1, 2^62], got {every!r}")
        saveat = SaveAt.summary() if store == "summary" else SaveAt(every=int(every))
    return sensor, disturbances, monitor, saveat


def simulate(controller, inertia, reference, R0, omega0, t_final: float, *, dt: float = 1e-3,
             control_period: float | None = None, sampling: str = "zoh", torque_limit=None, sensor=None,
             disturbances=None, seed: int | None = 0, controller_inertia=None, monitor="controller",
             saveat: SaveAt | None = None, integrator: ExplicitRKMK = RKMK4, progress=None,
             **renamed) -> SimulationResult:
    """Simulate one closed loop on ``[0, t_final]`` and return its :class:`SimulationResult`.

    Parameters
    ----------
    controller : :class:`~homatt.controllers.Controller`
        u_hom, u_fxt, u_1, u_2 or any other controller.
    inertia : (3, 3) array
        Plant inertia J (kg m^2); the torque law uses ``controller_inertia`` if given (model
        mismatch), else J.
    reference : :class:`~homatt.loop.trajectories.Reference`
        Desired trajectory.
    R0, omega0 : (3, 3), (3,)
        Initial attitude (body to inertial) and body rate (rad/s).
    t_final : float
        Simulated time (s), a whole multiple of ``dt``.
    dt : float
        Integrator step (s).  ``control_period`` (default ``dt``) must be a whole multiple of it.
    sampling : ``"zoh"`` | ``"stage"``
        Zero-order-hold sampled controller, or evaluated at every integrator stage.
    torque_limit : float or (3,), optional
        Per-axis saturation of the controller's torque.
    sensor : :class:`~homatt.loop.sensors.MeasurementNoise`, optional
        What the controller measures (default: the true state); ``seed`` seeds the noise and the
        random torques (same seed, same result).
    disturbances : optional
        What acts on the body: any of :mod:`homatt.loop.disturbances` (delta_2 in either reading,
        constant and random torques, a :class:`~homatt.loop.disturbances.TorqueDisturbance`) or a tuple.
    monitor : ``"controller"``, HomogeneousNorm, SwitchedNorm or None
        Lyapunov function recorded along the run and at jumps (default: the controller's own).
    saveat : :class:`SaveAt`, optional
        What to keep: ``SaveAt(every=k)`` every k-th sample (the jump detector and the energy
        still see every step).  The former names ``noise``, ``perturbation``, ``disturbance``,
        ``norm`` and ``record_every`` still work for this release, with a ``FutureWarning``.
    progress : bool or callable ``(done_steps, total_steps)``, optional
        True shows a progress bar on stderr.

    Notes
    -----
    Raises ``ValueError``/``TypeError`` on bad input and :class:`SimulationDivergedError` if the
    state becomes non-finite or rotates more than pi per step (with the time).
    """
    R0 = validate_rotation(R0, "R0")
    omega0 = validate_vectors(omega0, "omega0")
    if R0.shape != (3, 3) or omega0.shape != (3,):
        raise ValueError("simulate takes one initial state: R0 (3, 3), omega0 (3,); use simulate_batch")
    if isinstance(controller, (list, tuple)):
        raise TypeError("simulate takes one controller; use simulate_batch for several")
    if "store" in renamed:
        raise TypeError("simulate() got an unexpected keyword argument 'store'")
    sensor, disturbances, monitor, saveat = _former_names("simulate", renamed, sensor, disturbances, monitor, saveat)
    if saveat is not None and isinstance(saveat, SaveAt) and saveat.every == 0:
        raise ValueError("simulate keeps the trajectory: saveat must save samples (use simulate_batch for summaries)")
    batch = simulate_batch(
        controller, inertia, reference, R0[None], omega0[None], t_final, dt=dt,
        control_period=control_period, sampling=sampling, torque_limit=torque_limit, sensor=sensor,
        disturbances=disturbances, seeds=[seed], controller_inertia=controller_inertia, monitor=monitor,
        saveat=saveat, integrator=integrator, progress=progress,
    )
    return batch[0]
