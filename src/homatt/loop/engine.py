"""The closed-loop engine: every simulation of homatt is this one compiled loop.

:func:`advance` runs some trajectories (rows) of a batch from their current step to step
``k_end``.  All of a trajectory's state lives in the :class:`State` arrays, so a run may be cut
into segments (for progress reports) and spread over threads (chunks of rows), and the result is
bit for bit the same.  What the loop does is fixed by three arguments:

* :class:`Problem` -- what every part shares (inertias, torque limits, reference grid,
  integrator tableau, flags, what to save), assembled by :func:`homatt.loop.simulate.solve`;
* the controller's parameter record (dispatched by
  :func:`~homatt.controllers.base.control_law`);
* a :class:`homatt.loop.parts.Parts` record: the tuples of the disturbances', sensors' and stop
  events' records and the monitor's record, whose laws the loop calls generically
  (``numba.literal_unroll`` over each tuple).  Their types, with the controller's, select a
  compiled specialisation.

How it is compiled: a held run of a compiled law is :func:`_run_linked`, the whole loop in one
function compiled once per composition of parts, which calls the law through a C entry point
defined in the per-controller :func:`drive` (:mod:`homatt._jit.native`: a call then passes ten
pointers, where a numba call passes every word of the engine's records); stage sampling and laws
that call Python run :func:`_drive_direct`, compiled per (mode, controller).

The per-trajectory numbers are packed into a few wide arrays whose columns are named by the
:class:`Schema` objects below (``PARAMS``, ``FLOATS``, ``COUNTERS``, ``RECORD``, ``JUMP``; the
``P_*``, ``F_*``, ``C_*``, ``REC_*`` and ``J_*`` offsets are read from them) rather than one field
each: numba's compile time grows with the number of fields a record passes, and every call
passes them all.

One step ``k`` (``t_k = k dt``) of one trajectory
-------------------------------------------------
1. For each stage ``s`` of the integrator: stage state ``(R_s, w_s)``; the controller's torque
   (held, or with ``stage_sampling`` the tracker evaluated at the measured stage state); the
   applied torque adds the disturbances' torques; Euler's equation gives the stage acceleration,
   plus the disturbances' accelerations (``R_d^T G omega`` for delta_2 read as one).
2. Sample ``k`` is recorded (if saved); the control energy and the window statistics grow.
3. Divergence: a non-finite state, or a rotation of more than ``max_step_angle`` (pi) in one step,
   which no fixed-step integrator resolves, ends the trajectory with a status and a time
   (:func:`check_state`, shared with the MuJoCo host).
4. The true ``xi`` at ``t_{k+1}``; a sign flip of Log is a jump (:func:`~homatt.loop.tracking_error.is_jump`).
5. At a control instant: the parts' new draws (noise, random torque), the measured state
   (the trajectory's sensors in order) and, with zero-order hold, the tracker's new torque.
6. The monitored Lyapunov function (the controller's own value when it was just evaluated at the
   true state), its largest relative increase, and jump ratios.
7. Early stop when a stop event fires (``|xi| < stop_tolerance``, or one's own).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from numba import literal_unroll

from numba.core import types
from numba.extending import overload

from .._compat import renamed_call
from .._jit import JIT_DISABLED, JIT_OPTIONS, jit, overload_type_test
from .._jit.native import call_linked, linked_entry, view_of
from ..controllers.base import CONTROL_LAWS, MEMORY, TORQUE_LAWS
from .integrators import Tableau, finish_step, rotate_into, stage_state
from .parts import (DISTURBANCE_LAWS, DRAW_LAWS, EVENT_LAWS, MONITOR_LAWS, SENSOR_LAWS, disturbance_law, draw_law,
                    event_law, monitor_law, sensor_law)
from .plant import euler_acceleration
from ..so3 import exp_into
from .tracker import control_torque, tracker_step
from .tracking_error import is_jump, tracking_error_into, xi_norms

__all__ = ["Problem", "State", "advance", "drive", "HELD", "SAMPLED", "Held", "Sampled", "tracker_in_steps", "steps",
           "advance_held", "advance_sampled", "scratch", "STATUS", "check_state", "hold_energy", "held_energy",
           "P_COLUMNS", "F_COLUMNS", "C_COLUMNS", "REC_COLUMNS", "JUMP_COLUMNS"]

#: trajectory status codes
STATUS = {0: "ok", 1: "non-finite state", 2: "rotation per step above max_step_angle"}


class Schema:
    """Named columns of one of the engine's wide arrays: ``(name, size, meaning)`` in order.

    The engine's column offsets are read from it (:meth:`offsets`, checked against its order at
    import), and :mod:`homatt.simulate` reads results through it (:meth:`take`), so a column is
    added, resized or moved here and nowhere else."""

    def __init__(self, what: str, fields: tuple):
        self.what = what
        self.fields = tuple(fields)
        self.start: dict = {}
        self.size: dict = {}
        at = 0
        for name, size, _meaning in self.fields:
            self.start[name], self.size[name] = at, size
            at += size
        self.columns = at

    def offsets(self, *names) -> tuple:
        """The offsets of ``names`` (which must be every field, in order), then the width."""
        if names != tuple(f[0] for f in self.fields):
            raise AssertionError(f"{self.what}: offsets asked for {names}, schema has {[f[0] for f in self.fields]}")
        return tuple(self.start[n] for n in names) + (self.columns,)

    def take(self, array, name: str):
        """Column(s) ``name`` of ``array`` (last axis): a view; shape (...,) for a size-1 field."""
        a, n = self.start[name], self.size[name]
        return array[..., a] if n == 1 else array[..., a:a + n]

    def describe(self) -> str:
        """The columns as a table (for docs)."""
        return "\n".join(f"{self.start[n]:3d}  {n:<16s}{s:3d}  {m}" for n, s, m in self.fields)


#: Problem.params (per trajectory)
PARAMS = Schema("Problem.params", (
    ("LIMIT", 3, "per-axis torque limit (inf: none)"),
    # which kinds of part act on the row (1.0) -- the engine calls no law where none does
    ("DISTURBED", 1, "a disturbance acts"),
    ("SENSED", 1, "a sensor acts"),
    ("DRAWS", 1, "a part that draws at control instants acts"),
    ("EVENTS", 1, "a stop event acts"),
))
P_LIMIT, P_DISTURBED, P_SENSED, P_DRAWS, P_EVENTS, P_COLUMNS = PARAMS.offsets("LIMIT", "DISTURBED", "SENSED", "DRAWS",
                                                                             "EVENTS")

#: State.f: the float state of a trajectory and its summary
FLOATS = Schema("State.f", (
    ("W", 3, "body rate"),
    ("XI", 6, "true error"),
    ("M", 3, "controller torque held over the period"),
    ("M_PREV", 3, "torque of the previous step (total variation)"),
    ("V", 1, "monitored Lyapunov value"),
    ("ENERGY", 1, "integral of |M|^2"),
    ("CONVERGED", 1, "time a stop event ended the run (inf: none)"),
    ("FINAL_TIME", 1, "time of the last sample"),
    ("MAX_INCREASE", 1, "largest relative increase of V between samples"),
    ("MAX_JUMP_RATIO", 1, "largest V after / V before a jump"),
    ("INITIAL_V", 1, "V at t = 0"),
    ("STATUS_TIME", 1, "time of divergence (NaN: none)"),
    ("MAX_ABS_M", 3, "largest |torque| per axis"),
    ("WIN_SUM", 3, "sums of |xi|, |theta_e|, |omega_e| over the window"),
    ("WIN_MAX", 3, "their maxima"),
    ("WIN_VARIATION", 1, "total variation of the torque over the window"),
    ("WIN_ENERGY", 1, "control energy over the window"),
    ("XI_MEASURED", 6, "the controller's xi (measured state), measured rows"),
    ("W_MEASURED", 3, "the measured rate, measured rows"),
    ("V_CONTROLLER", 1, "the law's value at the true xi when it was evaluated there, else NaN"),
    ("THETA_BEFORE", 3, "theta_e before the step (the jump test)"),
))
(F_W, F_XI, F_M, F_M_PREV, F_V, F_ENERGY, F_CONVERGED, F_FINAL_TIME, F_MAX_INCREASE, F_MAX_JUMP_RATIO,
 F_INITIAL_V, F_STATUS_TIME, F_MAX_ABS_M, F_WIN_SUM, F_WIN_MAX, F_WIN_VARIATION, F_WIN_ENERGY, F_XI_MEASURED,
 F_W_MEASURED, F_V_CONTROLLER, F_THETA_BEFORE, F_COLUMNS) = FLOATS.offsets(
    "W", "XI", "M", "M_PREV", "V", "ENERGY", "CONVERGED", "FINAL_TIME", "MAX_INCREASE", "MAX_JUMP_RATIO",
    "INITIAL_V", "STATUS_TIME", "MAX_ABS_M", "WIN_SUM", "WIN_MAX", "WIN_VARIATION", "WIN_ENERGY", "XI_MEASURED",
    "W_MEASURED", "V_CONTROLLER", "THETA_BEFORE")

#: State.counters (int64)
COUNTERS = Schema("State.counters", (
    ("K", 1, "steps done"),
    ("PHASE", 1, "0 new, 1 running, 2 ended, 3 finished"),
    ("JUMPS", 1, "jumps seen"),
    ("STATUS", 1, "STATUS code"),
    ("WIN_COUNT", 1, "samples in the window"),
    ("REC_NEXT", 1, "next record slot"),
    ("MARK", 1, "selected for the next control instant / conclusion"),
    ("CONTROL", 1, "the tracker is to be evaluated now"),
    ("MEASURED", 1, "a sensor changed the state the tracker sees"),
))
(C_K, C_PHASE, C_JUMPS, C_STATUS, C_WIN_COUNT, C_REC_NEXT, C_MARK, C_CONTROL, C_MEASURED,
 C_COLUMNS) = COUNTERS.offsets("K", "PHASE", "JUMPS", "STATUS", "WIN_COUNT", "REC_NEXT", "MARK", "CONTROL", "MEASURED")

#: State.records: one saved sample
RECORD = Schema("State.records", (
    ("R", 9, "attitude, row-major"),
    ("OMEGA", 3, "body rate"),
    ("THETA_E", 3, "attitude error"),
    ("OMEGA_E", 3, "rate error"),
    ("TORQUE", 3, "controller torque"),
    ("V", 1, "monitored Lyapunov value"),
    ("ENERGY", 1, "control energy so far"),
))
REC_R, REC_OMEGA, REC_THETA_E, REC_OMEGA_E, REC_TORQUE, REC_V, REC_ENERGY, REC_COLUMNS = RECORD.offsets(
    "R", "OMEGA", "THETA_E", "OMEGA_E", "TORQUE", "V", "ENERGY")

#: State.jumps: one logged jump
JUMP = Schema("State.jumps", (
    ("TIME", 1, "time of the sample after the jump"),
    ("XI_BEFORE", 6, "xi before the step"),
    ("XI_AFTER", 6, "xi after it"),
    ("V_BEFORE", 1, "monitored V before"),
    ("V_AFTER", 1, "monitored V after"),
))
J_TIME, J_XI_BEFORE, J_XI_AFTER, J_V_BEFORE, J_V_AFTER, JUMP_COLUMNS = JUMP.offsets(
    "TIME", "XI_BEFORE", "XI_AFTER", "V_BEFORE", "V_AFTER")


class Problem(NamedTuple):
    """The composed closed loop, shared by all trajectories of a batch (arrays: one row each).

    The parts (disturbances, sensors, monitor, stop events) travel beside it, in a
    :class:`homatt.loop.parts.Parts` record."""

    inertia: np.ndarray  # (N, 3, 3, 3): plant J, plant J^{-1}, the torque law's J
    params: np.ndarray  # (N, P_COLUMNS)
    reference: np.ndarray  # (G, 5, 3): R_d (3 rows), omega_d, domega_d on the integrator's grid
    tableau: Tableau
    dt: float
    n_steps: int
    per_control: int  # integrator steps per control period
    stage_sampling: bool  # controller evaluated at every stage (else zero-order hold)
    need_attitude: bool  # stage attitudes are needed (stage sampling or a part reading R)
    monitored: bool
    shared_monitor: bool  # the controller's own value is the monitored function
    max_step_angle: float
    every: int  # record every this many steps (0: no record)
    window_start: float  # statistics over t >= window_start
    hist_lo: float  # log10 of the first histogram edge
    hist_per_decade: float


class State(NamedTuple):
    """Everything a trajectory carries from one step to the next, and what it leaves behind
    (the parts' own state is in their records' rows)."""

    R: np.ndarray  # (N, 3, 3) attitude
    f: np.ndarray  # (N, F_COLUMNS) the rest of the float state, and the summary
    counters: np.ndarray  # (N, C_COLUMNS) int64
    memory: np.ndarray  # (N, MEMORY) the control law's
    monitor_work: np.ndarray  # (N, W)
    histogram: np.ndarray  # (N, 3, B) counts of log10 |xi|, |theta_e|, |omega_e| in the window
    records: np.ndarray  # (N, T, REC_COLUMNS); T = 0 when nothing is saved
    jumps: np.ndarray  # (N, capacity, JUMP_COLUMNS)


class _Scratch(NamedTuple):
    """Work arrays of one thread (three arrays: every field is passed along in compiled calls).

    ``vec`` rows: the stages' so(3) velocities (``0 .. s-1``) and accelerations (``s .. 2s-1``),
    then ``V_SIG``, ``V_WS`` (stage rate), ``V_WM`` (measured rate), ``V_WNEW``, ``V_MS`` (stage
    torque), ``V_APPLIED``, ``V_U``, ``V_ACC`` (the parts' acceleration), ``V_OUT`` (the linked
    law's value); ``mat``: ``M_RS``
    (stage attitude), ``M_RM`` (measured), ``M_E``, ``M_RNEW``, ``M_RE``; ``six``: the tracker's
    xi and the monitor's projection."""

    vec: np.ndarray
    mat: np.ndarray
    six: np.ndarray


V_SIG, V_WS, V_WM, V_WNEW, V_MS, V_APPLIED, V_U, V_ACC, V_OUT = range(9)
M_RS, M_RM, M_E, M_RNEW, M_RE = range(5)


def scratch(stages: int) -> _Scratch:
    """Work arrays of one thread running :func:`advance` (allocated by the caller)."""
    return _Scratch(np.empty((2 * stages + 9, 3)), np.empty((5, 3, 3)), np.empty((2, 6)))


@jit(inline="always")  # a view cannot be returned from a compiled call without reference counting
def _v(X, P, k):
    """Row ``k`` of the scratch vectors (after the stages' rows)."""
    return X.vec[2 * P.tableau.b_num.shape[0] + k]


@jit(hot=True)
def hold_energy(M, h):
    """``h |M|^2``: the control energy of a torque held for ``h`` (exact for a zero-order hold)."""
    return h * (M[0] * M[0] + M[1] * M[1] + M[2] * M[2])


@jit
def held_energy(M, dt):
    """``sum_k dt_k |M_k|^2`` of torques ``M (N, 3)`` held over the steps ``dt (N,)``
    (:func:`hold_energy` per step; for hosts that record a run, e.g. Basilisk)."""
    total = 0.0
    for k in range(dt.shape[0]):
        total += hold_energy(M[k], dt[k])
    return total


@jit(hot=True)
def check_state(R, w, dt, max_step_angle):
    """Divergence test shared by every host: 0 ok, 1 non-finite, 2 ``|w| dt > max_step_angle``."""
    s = 0.0
    for a in range(3):
        s += w[a] * w[a]
        for b in range(3):
            if not math.isfinite(R[a, b]):
                return 1
    if not math.isfinite(s):
        return 1
    if math.sqrt(s) * dt > max_step_angle:
        return 2
    return 0


@jit(hot=True)
def _measure(sensing, i, R, w, Rm, wm, E):
    """``(Rm, wm) <-`` the state the tracker sees: ``(R, w)`` through the trajectory's sensors in
    order; True if one of them changed it."""
    for a in range(3):
        wm[a] = w[a]
        for b in range(3):
            Rm[a, b] = R[a, b]
    changed = False
    for sensor in literal_unroll(sensing.sensors):
        if sensor_law(sensor, i, Rm, wm, E):
            changed = True
    return changed


@jit(hot=True)
def _draw(sensing, i):
    """The new draws of trajectory ``i`` at a control instant (the records with a draw law)."""
    for part in literal_unroll(sensing.drawing):
        draw_law(part, i)


@jit(hot=True)
def _stops(watching, i, t, xi, V):
    """True if one of the stop events ends trajectory ``i`` at ``t``."""
    stop = False
    for e in literal_unroll(watching.events):
        if event_law(e, i, t, xi, V):
            stop = True
    return stop


@jit
def _record(rec, R, f, M):
    """One record row (:data:`RECORD`)."""
    for a in range(3):
        for b in range(3):
            rec[REC_R + 3 * a + b] = R[a, b]
        rec[REC_OMEGA + a] = f[F_W + a]
        rec[REC_THETA_E + a] = f[F_XI + a]
        rec[REC_OMEGA_E + a] = f[F_XI + 3 + a]
        rec[REC_TORQUE + a] = M[a]
    rec[REC_V] = f[F_V]
    rec[REC_ENERGY] = f[F_ENERGY]


@jit
def _window(f, counts, histogram, M, de, hist_lo, hist_per_decade):
    """Statistics of one sample over the window: norms, histogram, torque variation, energy."""
    nx, nt, no = xi_norms(f[F_XI:F_XI + 6])
    counts[C_WIN_COUNT] += 1
    B = histogram.shape[1]
    for q, v in enumerate((nx, nt, no)):
        f[F_WIN_SUM + q] += v
        if v > f[F_WIN_MAX + q]:
            f[F_WIN_MAX + q] = v
        if B > 0:
            b = 0
            if v > 0.0:
                b = min(max(int(math.floor((math.log10(v) - hist_lo) * hist_per_decade)), 0), B - 1)
            histogram[q, b] += 1
    d0 = M[0] - f[F_M_PREV]
    d1 = M[1] - f[F_M_PREV + 1]
    d2 = M[2] - f[F_M_PREV + 2]
    f[F_WIN_VARIATION] += math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    f[F_WIN_ENERGY] += de


@jit(internal=True)
def _begin(P, S, i, X):
    """Reset trajectory i and form xi(0); False if its initial state is already unresolvable."""
    f = S.f[i]
    c = S.counters[i]
    c[C_K] = 0
    c[C_PHASE] = 1
    c[C_JUMPS] = 0
    c[C_STATUS] = 0
    c[C_WIN_COUNT] = 0
    c[C_REC_NEXT] = 0
    for j in range(S.memory.shape[1]):
        S.memory[i, j] = math.nan
    for j in range(S.monitor_work.shape[1]):
        S.monitor_work[i, j] = math.nan
    for j in range(F_M, F_COLUMNS):
        f[j] = 0.0
    f[F_CONVERGED] = math.inf
    f[F_STATUS_TIME] = math.nan
    ref = P.reference[0]
    tracking_error_into(S.R[i], f[F_W:F_W + 3], ref[0:3], ref[3], f[F_XI:F_XI + 6], X.mat[M_RE])
    code = check_state(S.R[i], f[F_W:F_W + 3], P.dt, P.max_step_angle)
    if code != 0:
        c[C_STATUS] = code
        f[F_STATUS_TIME] = 0.0
        f[F_V] = math.nan
        f[F_INITIAL_V] = math.nan
        c[C_PHASE] = 2
        return False
    return True


@jit(internal=True, hot=True)
def _begin_monitor(watching, P, S, i, X):
    f = S.f[i]
    for a in range(3):
        f[F_M_PREV + a] = f[F_M + a]
    V = math.nan
    if P.monitored:
        V = f[F_V_CONTROLLER]
        if not (P.shared_monitor and V == V):
            V = monitor_law(watching.monitor, f[F_XI:F_XI + 6], X.six[1], S.monitor_work[i])
    f[F_V] = V
    f[F_INITIAL_V] = V
    if P.params[i, P_EVENTS] > 0.0 and _stops(watching, i, 0.0, f[F_XI:F_XI + 6], V):
        f[F_CONVERGED] = 0.0
        S.counters[i, C_PHASE] = 2


@jit(internal=True, hot=True)
def _stage_prepare(P, S, i, s, X):
    """Stage ``s`` of step k: its so(3) velocity (``X.vec[s]``), rate (``V_WS``) and, if needed,
    attitude (``M_RS``).  Returns its index on the reference grid."""
    tab = P.tableau
    sig = _v(X, P, V_SIG)
    n_st = tab.b_num.shape[0]
    Kv = X.vec[0:n_st]
    Kv[s, 0], Kv[s, 1], Kv[s, 2] = stage_state(tab, s, P.dt, S.f[i, F_W:F_W + 3], Kv, X.vec[n_st:2 * n_st], sig,
                                               _v(X, P, V_WS))
    if P.need_attitude:
        exp_into(sig, X.mat[M_E])
        rotate_into(S.R[i], X.mat[M_E], X.mat[M_RS])
    return tab.subdivisions * S.counters[i, C_K] + tab.c_index[s]


@jit(internal=True, hot=True)
def _stage_accelerate(acting, P, S, i, s, g, X):
    """The acceleration of stage ``s`` (``X.vec[stages + s]``) from its state and its controller
    torque (``V_MS``): the disturbances' torques added, Euler's equation (eq. (1b)), then the
    disturbances' accelerations added."""
    tab = P.tableau
    f = S.f[i]
    ws = _v(X, P, V_WS)
    Ms = _v(X, P, V_MS)
    applied = _v(X, P, V_APPLIED)
    extra = _v(X, P, V_ACC)
    for a in range(3):
        if abs(Ms[a]) > f[F_MAX_ABS_M + a]:
            f[F_MAX_ABS_M + a] = abs(Ms[a])
        applied[a] = Ms[a]
        extra[a] = 0.0
    if P.params[i, P_DISTURBED] > 0.0:
        t = (S.counters[i, C_K] + tab.c_index[s] / tab.subdivisions) * P.dt
        for d in literal_unroll(acting.disturbances):
            disturbance_law(d, i, t, X.mat[M_RS], ws, P.reference[g], applied, extra)
    J = P.inertia[i]
    a0, a1, a2 = euler_acceleration(J[0], J[1], ws[0], ws[1], ws[2], applied[0], applied[1], applied[2])
    n_st = tab.b_num.shape[0]
    X.vec[n_st + s, 0], X.vec[n_st + s, 1], X.vec[n_st + s, 2] = a0 + extra[0], a1 + extra[1], a2 + extra[2]


@jit(internal=True, hot=True)
def _integrate_held(acting, P, S, i, X):
    """The stages of step k with the controller's torque held (zero-order hold); returns the
    energy increment ``dt |M|^2``."""
    M = S.f[i, F_M:F_M + 3]
    Ms = _v(X, P, V_MS)
    for s in range(P.tableau.b_num.shape[0]):
        g = _stage_prepare(P, S, i, s, X)
        for a in range(3):
            Ms[a] = M[a]
        _stage_accelerate(acting, P, S, i, s, g, X)
    return hold_energy(M, P.dt)


@jit(internal=True)
def _integrate_sampled(ctrl, acting, sensing, P, S, i, X):
    """The stages of step k with the tracker evaluated at every stage, on the stage state
    measured with the sensors' held draws.  Returns the energy increment (the stage weights on
    ``|M_s|^2``) and leaves the torque at the sample in ``S.f[i, F_M:]``."""
    tab = P.tableau
    p = P.params[i]
    f = S.f[i]
    M = f[F_M:F_M + 3]
    Ms = _v(X, P, V_MS)
    e_stage = 0.0
    for s in range(tab.b_num.shape[0]):
        g = _stage_prepare(P, S, i, s, X)
        R, w = X.mat[M_RS], _v(X, P, V_WS)
        if p[P_SENSED] > 0.0 and _measure(sensing, i, R, w, X.mat[M_RM], _v(X, P, V_WM), X.mat[M_E]):
            R, w = X.mat[M_RM], _v(X, P, V_WM)
        ref = P.reference[g]
        tracker_step(ctrl, S.memory[i], P.inertia[i, 2], p[P_LIMIT:P_LIMIT + 3], R, w, ref[0:3], ref[3], ref[4],
                     Ms, X.six[0], _v(X, P, V_U), X.mat[M_RE])
        e_stage += tab.b_num[s] * (Ms[0] * Ms[0] + Ms[1] * Ms[1] + Ms[2] * Ms[2])
        if s == 0:
            for a in range(3):
                M[a] = Ms[a]
        _stage_accelerate(acting, P, S, i, s, g, X)
    return (P.dt / tab.b_den) * e_stage


@jit(internal=True, hot=True)
def _commit(P, S, i, X, de):
    """After the stages of step k: record sample k, energy and window statistics, divergence
    test, then the new state and its true xi.  False if the trajectory ended (diverged)."""
    tab = P.tableau
    f = S.f[i]
    c = S.counters[i]
    k = c[C_K]
    h = P.dt
    R = S.R[i]
    w = f[F_W:F_W + 3]
    M = f[F_M:F_M + 3]
    R_new = X.mat[M_RNEW]
    w_new = _v(X, P, V_WNEW)
    n_st = tab.b_num.shape[0]
    finish_step(tab, h, R, w, X.vec[0:n_st], X.vec[n_st:2 * n_st], R_new, w_new, _v(X, P, V_SIG), X.mat[M_E])
    if P.every > 0 and k % P.every == 0:
        _record(S.records[i, c[C_REC_NEXT]], R, f, M)
        c[C_REC_NEXT] += 1
    if k * h >= P.window_start:
        _window(f, c, S.histogram[i], M, de, P.hist_lo, P.hist_per_decade)
    for a in range(3):
        f[F_M_PREV + a] = M[a]
    f[F_ENERGY] += de
    code = check_state(R_new, w_new, h, P.max_step_angle)
    if code != 0:  # keep the last finite state
        c[C_STATUS] = code
        f[F_STATUS_TIME] = (k + 1) * h
        c[C_PHASE] = 2
        return False
    xi = f[F_XI:F_XI + 6]
    for a in range(3):
        w[a] = w_new[a]
        f[F_THETA_BEFORE + a] = xi[a]
        for b in range(3):
            R[a, b] = R_new[a, b]
    j = c[C_JUMPS]
    if j < S.jumps.shape[1]:  # xi before the step, kept in case this step is a jump
        for a in range(6):
            S.jumps[i, j, J_XI_BEFORE + a] = xi[a]
    k1 = k + 1
    c[C_K] = k1
    ref = P.reference[tab.subdivisions * k1]
    tracking_error_into(R, w, ref[0:3], ref[3], xi, X.mat[M_RE])
    return True


@jit(internal=True, hot=True)
def _conclude(watching, P, S, i, X):
    """Monitor, jump log, largest increase and early stop at the new sample."""
    f = S.f[i]
    V_ctrl = f[F_V_CONTROLLER]
    c = S.counters[i]
    k1 = c[C_K]
    xi = f[F_XI:F_XI + 6]
    before = f[F_THETA_BEFORE:F_THETA_BEFORE + 3]
    V_prev = f[F_V]
    V_new = V_ctrl
    if not P.monitored:
        V_new = math.nan
    elif not (P.shared_monitor and V_ctrl == V_ctrl):
        V_new = monitor_law(watching.monitor, xi, X.six[1], S.monitor_work[i])
    if is_jump(before[0], before[1], before[2], xi[0], xi[1], xi[2]):
        j = c[C_JUMPS]
        if j < S.jumps.shape[1]:
            log = S.jumps[i, j]
            log[J_TIME] = k1 * P.dt
            for a in range(6):
                log[J_XI_AFTER + a] = xi[a]
            log[J_V_BEFORE] = V_prev
            log[J_V_AFTER] = V_new
        c[C_JUMPS] = j + 1
        if V_prev > 0.0 and V_new / V_prev > f[F_MAX_JUMP_RATIO]:
            f[F_MAX_JUMP_RATIO] = V_new / V_prev
    if V_prev > 0.0:
        inc = (V_new - V_prev) / V_prev
        if inc > f[F_MAX_INCREASE]:
            f[F_MAX_INCREASE] = inc
    f[F_V] = V_new
    if P.params[i, P_EVENTS] > 0.0 and _stops(watching, i, k1 * P.dt, xi, V_new):
        f[F_CONVERGED] = k1 * P.dt
        c[C_PHASE] = 2
    elif k1 >= P.n_steps:
        c[C_PHASE] = 2


@jit(internal=True, hot=True)
def _finish(S, i, dt):
    """Final time; every record slot left gets the final state (with the torque in F_M)."""
    c = S.counters[i]
    f = S.f[i]
    f[F_FINAL_TIME] = c[C_K] * dt
    c[C_PHASE] = 3
    for slot in range(c[C_REC_NEXT], S.records.shape[1]):
        _record(S.records[i, slot], S.R[i], f, f[F_M:F_M + 3])
    c[C_REC_NEXT] = S.records.shape[1]


# ------------------------------------------------------------------- rows of a chunk, in lockstep
# The functions below loop over the rows of a chunk.  Only the tracker's evaluation depends on
# the controller's type: everything else is compiled once, with its kernels inlined, and the
# per-controller part is a loop of small calls (see :func:`_control_rows`).

@jit(internal=True)
def _begin_rows(P, S, rows, X):
    for i in rows:
        c = S.counters[i]
        c[C_MARK] = 0
        if c[C_PHASE] == 0 and _begin(P, S, i, X):
            c[C_MARK] = 1
            S.f[i, F_V_CONTROLLER] = math.nan


@jit(internal=True)
def _begin_monitor_rows(watching, P, S, rows, X):
    for i in rows:
        if S.counters[i, C_MARK]:
            S.counters[i, C_MARK] = 0
            _begin_monitor(watching, P, S, i, X)


@jit(internal=True, hot=True)
def _steps_held(acting, P, S, rows, k_end, X):
    """One step of every running row below ``k_end`` (held torque); marks the rows it stepped.
    Returns how many rows are still running below ``k_end``."""
    running = 0
    for i in rows:
        c = S.counters[i]
        if c[C_PHASE] == 1 and c[C_K] < k_end:
            if _commit(P, S, i, X, _integrate_held(acting, P, S, i, X)):
                c[C_MARK] = 1
                S.f[i, F_V_CONTROLLER] = math.nan
            if c[C_PHASE] == 1 and c[C_K] < k_end:
                running += 1
    return running


@jit(internal=True, hot=True)
def _prepare_control(sensing, P, S, rows, X, fresh):
    """For the marked rows at a control instant (``fresh``: the parts' new draws; with stage
    sampling the tracker then waits for the integrator) or, not fresh, at their final sample: the
    measured state (``F_XI_MEASURED``, ``F_W_MEASURED`` and ``C_MEASURED`` when a sensor changed
    it).  Flags the rows whose tracker is to be evaluated now (``C_CONTROL``)."""
    sub = P.tableau.subdivisions
    for i in rows:
        c = S.counters[i]
        c[C_CONTROL] = 0
        if not c[C_MARK] or (fresh and c[C_K] % P.per_control != 0):
            continue
        f = S.f[i]
        p = P.params[i]
        if fresh:
            if p[P_DRAWS] > 0.0:
                _draw(sensing, i)
            if P.stage_sampling:
                continue
        w_m = f[F_W_MEASURED:F_W_MEASURED + 3]
        c[C_MEASURED] = 0
        if p[P_SENSED] > 0.0 and _measure(sensing, i, S.R[i], f[F_W:F_W + 3], X.mat[M_RM], w_m, X.mat[M_E]):
            c[C_MEASURED] = 1
            ref = P.reference[sub * c[C_K]]
            tracking_error_into(X.mat[M_RM], w_m, ref[0:3], ref[3], f[F_XI_MEASURED:F_XI_MEASURED + 6],
                                X.mat[M_RE])
        c[C_CONTROL] = 1


@jit(inline="always")  # returns views: inlined, as _v
def _seen_state(f, measured):
    """The ``(xi, omega)`` the controller sees on a row: the measured ones where a sensor changed
    the state (``C_MEASURED``), else the true ones the engine holds."""
    if measured:
        return f[F_XI_MEASURED:F_XI_MEASURED + 6], f[F_W_MEASURED:F_W_MEASURED + 3]
    return f[F_XI:F_XI + 6], f[F_W:F_W + 3]


@jit(internal=True, hot=True)
def _control_row(ctrl, P, S, i, X):
    """The tracker on row ``i`` (the controller sees :func:`_seen_state`; on a row without a
    sensor its value at the true xi then serves the monitor)."""
    f = S.f[i]
    measured = S.counters[i, C_MEASURED]
    xi, w = _seen_state(f, measured)
    ref = P.reference[P.tableau.subdivisions * S.counters[i, C_K]]
    V = control_torque(ctrl, S.memory[i], P.inertia[i, 2], P.params[i, P_LIMIT:P_LIMIT + 3], xi, w, ref[0:3],
                       ref[3], ref[4], f[F_M:F_M + 3], _v(X, P, V_U))
    if not measured:
        f[F_V_CONTROLLER] = V


@jit(internal=True, inline="always")
def _control_rows(ctrl, P, S, rows, X):
    """The tracker on the rows :func:`_prepare_control` flagged (:func:`_control_row`, called
    directly: the path of the laws that call back into Python, and of stage sampling's ends)."""
    for i in rows:
        if S.counters[i, C_CONTROL]:
            _control_row(ctrl, P, S, i, X)


def _linked_control(ctrl, p_value, p_memory, p_J, p_limit, p_xi, p_w, p_ref, p_M, p_u):
    """The body of a controller's linked entry point (:func:`homatt._jit.native.linked_entry`):
    :func:`~homatt.loop.tracker.control_torque` on views of the engine's rows; the law's value
    goes to ``p_value[0]``."""
    ref = view_of(p_ref, (5, 3))
    value = view_of(p_value, (1,))
    value[0] = control_torque(ctrl, view_of(p_memory, (MEMORY,)), view_of(p_J, (3, 3)), view_of(p_limit, (3,)),
                              view_of(p_xi, (6,)), view_of(p_w, (3,)), ref[0:3], ref[3], ref[4], view_of(p_M, (3,)),
                              view_of(p_u, (3,)))


#: ``control_link(ctrl) -> (address, slot)``: the controller's linked entry point, defined in the
#: (per-controller) function that asks for it
control_link = linked_entry(_linked_control, 9, "control")


@jit(internal=True, hot=True)
def _control_rows_linked(P, S, rows, X, link):
    """:func:`_control_rows` through the controller's linked entry point (compiled once per
    composition of parts, for every controller).  Returns the first row whose law did not return
    (its numba status was not 0), else -1."""
    sub = P.tableau.subdivisions
    u = _v(X, P, V_U)
    value = _v(X, P, V_OUT)
    for i in rows:
        if S.counters[i, C_CONTROL]:
            f = S.f[i]
            measured = S.counters[i, C_MEASURED]
            xi, w = _seen_state(f, measured)
            ref = P.reference[sub * S.counters[i, C_K]]
            if call_linked(link, (value, S.memory[i], P.inertia[i, 2], P.params[i, P_LIMIT:P_LIMIT + 3], xi, w, ref,
                                  f[F_M:F_M + 3], u)) != 0:
                return i
            if not measured:
                f[F_V_CONTROLLER] = value[0]
    return -1


@jit(internal=True, hot=True)
def _conclude_rows(watching, P, S, rows, X):
    for i in rows:
        if S.counters[i, C_MARK]:
            S.counters[i, C_MARK] = 0
            _conclude(watching, P, S, i, X)


@jit(internal=True)
def _prepare_rows(sensing, P, S, rows, X, fresh):
    """:func:`_prepare_control` as a call of its own (inlined in the linked loop's steps; the one-off
    calls and the direct driver share this compiled copy)."""
    _prepare_control(sensing, P, S, rows, X, fresh)


@jit(internal=True)
def _conclude_all(watching, P, S, rows, X):
    """:func:`_conclude_rows` as a call of its own (see :func:`_prepare_rows`)."""
    _conclude_rows(watching, P, S, rows, X)


@jit(internal=True)
def _control_rows_linked_once(P, S, rows, X, link):
    """:func:`_control_rows_linked` as a call of its own (the run's first and final samples)."""
    return _control_rows_linked(P, S, rows, X, link)


@jit(internal=True)
def _mark_final(P, S, rows):
    """Mark the ended rows whose final record needs the torque the controller would apply there
    (not already held: stage sampling, or not a control instant)."""
    for i in rows:
        c = S.counters[i]
        c[C_MARK] = int(c[C_PHASE] == 2 and P.every > 0 and c[C_REC_NEXT] < S.records.shape[1]
                        and c[C_STATUS] == 0 and (P.stage_sampling or c[C_K] % P.per_control != 0))


@jit(internal=True)
def _finish_rows(P, S, rows):
    for i in rows:
        S.counters[i, C_MARK] = 0
        if S.counters[i, C_PHASE] == 2:
            _finish(S, i, P.dt)


@jit(internal=True)
def _steps_sampled(ctrl, acting, sensing, P, S, rows, k_end, X):
    """As :func:`_steps_held`, with the tracker at every integrator stage."""
    running = 0
    for i in rows:
        c = S.counters[i]
        if c[C_PHASE] == 1 and c[C_K] < k_end:
            if _commit(P, S, i, X, _integrate_sampled(ctrl, acting, sensing, P, S, i, X)):
                c[C_MARK] = 1
                S.f[i, F_V_CONTROLLER] = math.nan
            if c[C_PHASE] == 1 and c[C_K] < k_end:
                running += 1
    return running


@jit(internal=True)
def _run_linked(parts, P, S, rows, k_end, X, link):
    """The held loop of ``rows`` up to ``k_end``, whole, compiled once per composition of parts:
    the controller's law through its linked entry point ``link`` (:data:`control_link`), so a
    step re-enters no function that takes the engine's records.  Returns the first row whose law
    did not return (then the run stops there), else -1."""
    _begin_rows(P, S, rows, X)
    _prepare_rows(parts.sensing, P, S, rows, X, True)
    failed = _control_rows_linked_once(P, S, rows, X, link)
    if failed >= 0:
        return failed
    _begin_monitor_rows(parts.watching, P, S, rows, X)
    running = 1
    while running > 0:
        running = _steps_held(parts.acting, P, S, rows, k_end, X)
        _prepare_control(parts.sensing, P, S, rows, X, True)
        failed = _control_rows_linked(P, S, rows, X, link)
        if failed >= 0:
            return failed
        _conclude_rows(parts.watching, P, S, rows, X)
    _mark_final(P, S, rows)
    _prepare_rows(parts.sensing, P, S, rows, X, False)
    failed = _control_rows_linked_once(P, S, rows, X, link)
    if failed >= 0:
        return failed
    _finish_rows(P, S, rows)
    return -1


class Held(NamedTuple):
    """The driver's mode: the controller's torque held over each control period (the tracker at
    control instants only)."""

    held: bool


class Sampled(NamedTuple):
    """The driver's mode: the tracker evaluated at every integrator stage."""

    sampled: bool


HELD, SAMPLED = Held(True), Sampled(True)


def _reference_counted(ctrl_type) -> bool:
    """True for a law compiled with reference counting (it calls back into Python or allocates):
    its errors are Python exceptions, which a C call cannot carry, so it is called directly."""
    return CONTROL_LAWS.lookup(ctrl_type, True) is not None or TORQUE_LAWS.lookup(ctrl_type, True) is not None


_PART_LAWS = (DISTURBANCE_LAWS, SENSOR_LAWS, DRAW_LAWS, MONITOR_LAWS, EVENT_LAWS)


def _parts_reference_counted(parts_type) -> bool:
    """True if a part anywhere in the parts' record type has a law compiled with reference counting
    (a Python function's torque, a user's ``numba.njit`` law).  Such a run takes the direct driver:
    its errors are Python exceptions, and its per-step cost is the Python call's, next to which the
    linked loop's saving is nothing, while its compile (the whole loop again, for a composition no
    cache holds) is twice the direct driver's, whose passes are compiled per group of parts."""
    if isinstance(parts_type, types.BaseNamedTuple) and any(
            registry.lookup(parts_type, True) is not None for registry in _PART_LAWS):
        return True
    if isinstance(parts_type, types.BaseTuple):
        return any(_parts_reference_counted(t) for t in parts_type.types)
    return False


def tracker_in_steps(mode) -> bool:
    """True if the mode evaluates the tracker inside the integrator's steps (a compile-time
    constant in compiled code: the driver's branches on it cost nothing)."""
    return isinstance(mode, Sampled)


def steps(mode, ctrl, acting, sensing, P, S, rows, k_end, X):
    """One step of every running row: :func:`_steps_held` (compiled once per composition of parts)
    or :func:`_steps_sampled` (per controller), chosen by the mode at compile time."""
    if isinstance(mode, Sampled):
        return _steps_sampled(ctrl, acting, sensing, P, S, rows, k_end, X)
    return _steps_held(acting, P, S, rows, k_end, X)


def _install_mode_overloads():
    # not cached on their own (their callers are): tiny forwarding functions, chosen per mode type
    options = dict(JIT_OPTIONS, cache=False)

    def sampled(mode):
        return isinstance(mode, types.BaseNamedTuple) and mode.instance_class is Sampled

    overload_type_test(tracker_in_steps, sampled)

    @overload(steps, jit_options=options)
    def _steps(mode, ctrl, acting, sensing, P, S, rows, k_end, X):
        if sampled(mode):
            def run_sampled(mode, ctrl, acting, sensing, P, S, rows, k_end, X):
                return _steps_sampled(ctrl, acting, sensing, P, S, rows, k_end, X)
            return run_sampled

        def run_held(mode, ctrl, acting, sensing, P, S, rows, k_end, X):
            return _steps_held(acting, P, S, rows, k_end, X)
        return run_held


_install_mode_overloads()


@jit
def _drive_direct(mode, ctrl, parts, P, S, rows, k_end, X):
    """:func:`drive` with the law called directly, compiled per (mode, controller): stage
    sampling (the tracker inside the integrator's steps) and the laws that call back into
    Python."""
    held = not tracker_in_steps(mode)
    _begin_rows(P, S, rows, X)
    _prepare_rows(parts.sensing, P, S, rows, X, True)
    if held:
        _control_rows(ctrl, P, S, rows, X)
    _begin_monitor_rows(parts.watching, P, S, rows, X)
    running = 1
    while running > 0:
        running = steps(mode, ctrl, parts.acting, parts.sensing, P, S, rows, k_end, X)
        _prepare_rows(parts.sensing, P, S, rows, X, True)
        if held:
            _control_rows(ctrl, P, S, rows, X)
        _conclude_all(parts.watching, P, S, rows, X)
    _mark_final(P, S, rows)
    _prepare_rows(parts.sensing, P, S, rows, X, False)
    _control_rows(ctrl, P, S, rows, X)
    _finish_rows(P, S, rows)


def _drive_linked(mode, ctrl, parts, P, S, rows, k_end, X):
    """:func:`drive` for a held run of a compiled law: :func:`_run_linked` (compiled once) with the
    controller's entry point, defined here (the only code compiled per controller)."""
    failed = _run_linked(parts, P, S, rows, k_end, X, control_link(ctrl))
    if failed >= 0:
        _control_row(ctrl, P, S, failed, X)  # the law's own error, raised the direct way
        raise RuntimeError("homatt: the control law failed in its linked call and not when called directly")


def run_rows(mode, ctrl, parts, P, S, rows, k_end, X):
    """:func:`_drive_linked` for a held run of a compiled law whose parts are compiled without
    reference counting, else :func:`_drive_direct` (chosen at compile time)."""
    _drive_direct(mode, ctrl, parts, P, S, rows, k_end, X)


@overload(run_rows, jit_options=dict(JIT_OPTIONS, cache=False))
def _run_rows(mode, ctrl, parts, P, S, rows, k_end, X):
    if not (isinstance(mode, types.BaseNamedTuple) and mode.instance_class is Sampled) and not JIT_DISABLED \
            and not _reference_counted(ctrl) and not _parts_reference_counted(parts):
        return _drive_linked

    def direct(mode, ctrl, parts, P, S, rows, k_end, X):
        _drive_direct(mode, ctrl, parts, P, S, rows, k_end, X)
    return direct


@jit
def drive(mode, ctrl, parts, P, S, rows, k_end, X):
    """Run the trajectories ``rows`` up to step ``k_end`` (``n_steps``: to the end), in lockstep;
    ``mode`` (:data:`HELD` or :data:`SAMPLED`) says whether the controller's torque is held over
    each control period or the tracker runs at every integrator stage; ``X``: :func:`scratch` of
    the calling thread.  A held run of a compiled law is :func:`_run_linked`, compiled once for
    every controller, which calls the law through the entry point compiled here per controller;
    stage sampling and laws (the controller's or a part's) that call Python run
    :func:`_drive_direct`, per (mode, controller)."""
    run_rows(mode, ctrl, parts, P, S, rows, k_end, X)


def advance(ctrl, parts, P, S, rows, k_end, X):
    """The engine: :func:`drive` in the mode ``P.stage_sampling`` says."""
    drive(SAMPLED if P.stage_sampling else HELD, ctrl, parts, P, S, rows, k_end, X)


# the two drivers of 0.3.0, now the one template in its two modes
advance_held = renamed_call("homatt.loop.engine.advance_held", "homatt.loop.engine.drive(HELD, ...)", drive, HELD)
advance_sampled = renamed_call("homatt.loop.engine.advance_sampled", "homatt.loop.engine.drive(SAMPLED, ...)", drive,
                               SAMPLED)