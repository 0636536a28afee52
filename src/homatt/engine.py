"""The closed-loop engine: every simulation of homatt is this one compiled loop.

:func:`advance` runs some trajectories (rows) of a batch from their current step to step
``k_end``.  All of a trajectory's state lives in the :class:`State` arrays, so a run may be cut
into segments (for progress reports) and spread over threads (chunks of rows), and the result is
bit for bit the same.  What the loop does is fixed by three records:

* :class:`Problem` -- the composed parts (plant, sensor, tracker, perturbations, reference grid,
  integrator tableau, monitor, what to save), assembled by :func:`homatt.simulate.solve`;
* the controller's parameter record (dispatched by
  :func:`~homatt.controllers.base.control_law`) and a user disturbance record
  (:func:`~homatt.disturbances.disturbance_torque`): the two arguments whose types select a
  compiled specialisation.

The per-trajectory numbers are packed into a few wide arrays (columns named by the ``P_*``,
``F_*`` and ``C_*`` offsets below) rather than one field each: numba's compile time grows with the
number of fields a record passes, and the engine is compiled once per controller type.

One step ``k`` (``t_k = k dt``) of one trajectory
-----------------------------------------------
1. For each stage ``s`` of the integrator: stage state ``(R_s, w_s)``; the controller's torque
   (held, or with ``stage_sampling`` the tracker evaluated at the measured stage state); the
   applied torque adds the perturbations; Euler's equation gives the stage acceleration (plus
   ``R_d^T G omega`` for delta_2 read as an acceleration).
2. Sample ``k`` is recorded (if saved); the control energy and the window statistics grow.
3. Divergence: a non-finite state, or a rotation of more than ``max_step_angle`` (pi) in one step,
   which no fixed-step integrator resolves, ends the trajectory with a status and a time
   (:func:`check_state`, shared with the MuJoCo host).
4. The true ``xi`` at ``t_{k+1}``; a sign flip of Log is a jump (:func:`~homatt.tracking_error.is_jump`).
5. At a control instant: new noise draw and, with zero-order hold, the tracker's new torque.
6. The monitored Lyapunov function (the controller's own value when it was just evaluated at the
   true state), its largest relative increase, and jump ratios.
7. Early stop when ``|xi| < stop_tolerance``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ._jit import jit
from .disturbances import disturbance_torque
from .homogeneous import LyapunovRecord, lyapunov_value
from .integrators import Tableau, finish_step, rotate_into, stage_state
from .plant import euler_acceleration
from .sensors import draw_direction, draw_noise, measure
from .so3 import exp_into
from .tracker import control_torque, tracker_step
from .tracking_error import is_jump, tracking_error_into

__all__ = ["Problem", "State", "advance", "advance_held", "advance_sampled", "scratch", "STATUS", "check_state", "hold_energy", "held_energy",
           "P_COLUMNS", "F_COLUMNS", "C_COLUMNS", "REC_COLUMNS", "JUMP_COLUMNS"]

#: trajectory status codes
STATUS = {0: "ok", 1: "non-finite state", 2: "rotation per step above max_step_angle"}

# Problem.params columns (per trajectory)
P_LIMIT = 0  # 3: per-axis torque limit (inf: none)
P_NOISE = 3  # 2: attitude (rad) and rate (rad/s) noise amplitudes
P_RANDOM = 5  # norm of the held random-direction torque
P_CONSTANT = 6  # 3: constant body torque
P_COLUMNS = 9
# State.f columns
F_W = 0  # 3: body rate
F_XI = 3  # 6: true error
F_M = 9  # 3: controller torque held over the period
F_M_PREV = 12  # 3: torque of the previous step (total variation)
F_NOISE = 15  # 6: held noise draw
F_RANDOM = 21  # 3: held random torque
F_V = 24  # monitored Lyapunov value
F_ENERGY = 25  # integral of |M|^2
F_CONVERGED = 26
F_FINAL_TIME = 27
F_MAX_INCREASE = 28
F_MAX_JUMP_RATIO = 29
F_INITIAL_V = 30
F_STATUS_TIME = 31
F_MAX_ABS_M = 32  # 3
F_WIN_SUM = 35  # 3: sums of |xi|, |theta_e|, |omega_e| over the window
F_WIN_MAX = 38  # 3
F_WIN_VARIATION = 41
F_WIN_ENERGY = 42
F_XI_MEASURED = 43  # 6: the controller's xi (measured state), noisy rows
F_W_MEASURED = 49  # 3: the measured rate, noisy rows
F_V_CONTROLLER = 55  # the law's value at the true xi when it was evaluated there, else NaN
F_THETA_BEFORE = 56  # 3: theta_e before the step (the jump test)
F_COLUMNS = 59
# State.counters columns
C_K = 0  # steps done
C_PHASE = 1  # 0 new, 1 running, 2 ended, 3 finished
C_JUMPS = 2
C_STATUS = 3
C_WIN_COUNT = 4
C_REC_NEXT = 5
C_MARK = 6  # selected for the next control instant / conclusion
C_CONTROL = 7  # the tracker is to be evaluated now
C_COLUMNS = 8
# record columns: R (9), omega (3), xi (6), torque (3), V, energy
REC_COLUMNS = 23
# jump log columns: time, xi before (6), xi after (6), V before, V after
JUMP_COLUMNS = 15


class Problem(NamedTuple):
    """The composed closed loop, shared by all trajectories of a batch (arrays: one row each)."""

    inertia: np.ndarray  # (N, 3, 3, 3): plant J, plant J^{-1}, the torque law's J
    gains: np.ndarray  # (N, 2, 3, 3): delta_2 gain as an error acceleration, as a body torque
    params: np.ndarray  # (N, P_COLUMNS)
    reference: np.ndarray  # (G, 5, 3): R_d (3 rows), omega_d, domega_d on the integrator's grid
    tableau: Tableau
    monitor: LyapunovRecord
    dt: float
    n_steps: int
    per_control: int  # integrator steps per control period
    stage_sampling: bool  # controller evaluated at every stage (else zero-order hold)
    need_attitude: bool  # stage attitudes are needed (stage sampling or a user disturbance)
    has_hook: bool  # a user disturbance acts
    any_acceleration: bool
    any_torque: bool
    any_extra_torque: bool
    monitored: bool
    shared_monitor: bool  # the controller's own value is the monitored function
    stop_tolerance: float  # <= 0: no early stop
    max_step_angle: float
    every: int  # record every this many steps (0: no record)
    window_start: float  # statistics over t >= window_start
    hist_lo: float  # log10 of the first histogram edge
    hist_per_decade: float


class State(NamedTuple):
    """Everything a trajectory carries from one step to the next, and what it leaves behind."""

    R: np.ndarray  # (N, 3, 3) attitude
    f: np.ndarray  # (N, F_COLUMNS) the rest of the float state, and the summary
    counters: np.ndarray  # (N, C_COLUMNS) int64
    rng: np.ndarray  # (N, 8) uint64: PCG64 streams of the noise and of the random torque
    memory: np.ndarray  # (N, MEMORY) the control law's
    monitor_work: np.ndarray  # (N, W)
    histogram: np.ndarray  # (N, 3, B) counts of log10 |xi|, |theta_e|, |omega_e| in the window
    records: np.ndarray  # (N, T, REC_COLUMNS); T = 0 when nothing is saved
    jumps: np.ndarray  # (N, capacity, JUMP_COLUMNS)


class _Scratch(NamedTuple):
    """Work arrays of one thread (three arrays: every field is passed along in compiled calls).

    ``vec`` rows: the stages' so(3) velocities (``0 .. s-1``) and accelerations (``s .. 2s-1``),
    then ``V_SIG``, ``V_WS`` (stage rate), ``V_WM`` (measured rate), ``V_WNEW``, ``V_MS`` (stage
    torque), ``V_APPLIED``, ``V_U``; ``mat``: ``M_RS``
    (stage attitude), ``M_RM`` (measured), ``M_E``, ``M_RNEW``, ``M_RE``; ``six``: the tracker's
    xi and the monitor's projection."""

    vec: np.ndarray
    mat: np.ndarray
    six: np.ndarray


V_SIG, V_WS, V_WM, V_WNEW, V_MS, V_APPLIED, V_U = range(7)
M_RS, M_RM, M_E, M_RNEW, M_RE = range(5)


def scratch(stages: int) -> _Scratch:
    """Work arrays of one thread running :func:`advance` (allocated by the caller)."""
    return _Scratch(np.empty((2 * stages + 7, 3)), np.empty((5, 3, 3)), np.empty((2, 6)))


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
def _noisy(p):
    return p[P_NOISE] > 0.0 or p[P_NOISE + 1] > 0.0


@jit(hot=True)
def _xi_norms(xi):
    t = math.sqrt(xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2])
    o = math.sqrt(xi[3] * xi[3] + xi[4] * xi[4] + xi[5] * xi[5])
    return math.sqrt(t * t + o * o), t, o


@jit
def _record(rec, R, f, M):
    """One record row: R (9), omega (3), xi (6), torque (3), V, energy."""
    for a in range(3):
        for b in range(3):
            rec[3 * a + b] = R[a, b]
        rec[9 + a] = f[F_W + a]
        rec[12 + a] = f[F_XI + a]
        rec[15 + a] = f[F_XI + 3 + a]
        rec[18 + a] = M[a]
    rec[21] = f[F_V]
    rec[22] = f[F_ENERGY]


@jit
def _window(f, counts, histogram, M, de, hist_lo, hist_per_decade):
    """Statistics of one sample over the window: norms, histogram, torque variation, energy."""
    nx, nt, no = _xi_norms(f[F_XI:F_XI + 6])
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
def _begin_monitor(P, S, i, X):
    f = S.f[i]
    for a in range(3):
        f[F_M_PREV + a] = f[F_M + a]
    V = math.nan
    if P.monitored:
        V = f[F_V_CONTROLLER]
        if not (P.shared_monitor and V == V):
            V = lyapunov_value(P.monitor, f[F_XI:F_XI + 6], X.six[1], S.monitor_work[i])
    f[F_V] = V
    f[F_INITIAL_V] = V
    if P.stop_tolerance > 0.0 and _xi_norms(f[F_XI:F_XI + 6])[0] < P.stop_tolerance:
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
def _stage_accelerate(hook, P, S, i, s, g, X):
    """The acceleration of stage ``s`` (``X.vec[stages + s]``) from its state and its controller
    torque (``V_MS``): perturbations added, then Euler's equation."""
    tab = P.tableau
    p = P.params[i]
    f = S.f[i]
    ws = _v(X, P, V_WS)
    Ms = _v(X, P, V_MS)
    applied = _v(X, P, V_APPLIED)
    for a in range(3):
        if abs(Ms[a]) > f[F_MAX_ABS_M + a]:
            f[F_MAX_ABS_M + a] = abs(Ms[a])
        applied[a] = Ms[a]
    ws0, ws1, ws2 = ws[0], ws[1], ws[2]
    if P.any_torque:
        G = P.gains[i, 1]
        for a in range(3):
            applied[a] += G[a, 0] * ws0 + G[a, 1] * ws1 + G[a, 2] * ws2
    if P.any_extra_torque:
        for a in range(3):
            applied[a] += p[P_CONSTANT + a] + f[F_RANDOM + a]
    if P.has_hook:
        disturbance_torque(hook, (S.counters[i, C_K] + tab.c_index[s] / tab.subdivisions) * P.dt, X.mat[M_RS],
                           ws, applied)
    J = P.inertia[i]
    a0, a1, a2 = euler_acceleration(J[0], J[1], ws0, ws1, ws2, applied[0], applied[1], applied[2])
    if P.any_acceleration:
        # delta_2 adds G omega to d omega_e/dt = R_d (... + d omega/dt): body frame R_d^T G omega
        G = P.gains[i, 0]
        g0 = G[0, 0] * ws0 + G[0, 1] * ws1 + G[0, 2] * ws2
        g1 = G[1, 0] * ws0 + G[1, 1] * ws1 + G[1, 2] * ws2
        g2 = G[2, 0] * ws0 + G[2, 1] * ws1 + G[2, 2] * ws2
        Rd = P.reference[g]
        a0 += Rd[0, 0] * g0 + Rd[1, 0] * g1 + Rd[2, 0] * g2
        a1 += Rd[0, 1] * g0 + Rd[1, 1] * g1 + Rd[2, 1] * g2
        a2 += Rd[0, 2] * g0 + Rd[1, 2] * g1 + Rd[2, 2] * g2
    n_st = tab.b_num.shape[0]
    X.vec[n_st + s, 0], X.vec[n_st + s, 1], X.vec[n_st + s, 2] = a0, a1, a2


@jit(internal=True, hot=True)
def _integrate_held(hook, P, S, i, X):
    """The stages of step k with the controller's torque held (zero-order hold); returns the
    energy increment ``dt |M|^2``."""
    M = S.f[i, F_M:F_M + 3]
    Ms = _v(X, P, V_MS)
    for s in range(P.tableau.b_num.shape[0]):
        g = _stage_prepare(P, S, i, s, X)
        for a in range(3):
            Ms[a] = M[a]
        _stage_accelerate(hook, P, S, i, s, g, X)
    return hold_energy(M, P.dt)


@jit(internal=True)
def _integrate_sampled(ctrl, hook, P, S, i, X):
    """The stages of step k with the tracker evaluated at every stage, on the stage state
    measured with the held noise.  Returns the energy increment (the stage weights on |M_s|^2)
    and leaves the torque at the sample in ``S.f[i, F_M:]``."""
    tab = P.tableau
    p = P.params[i]
    f = S.f[i]
    M = f[F_M:F_M + 3]
    Ms = _v(X, P, V_MS)
    noisy = _noisy(p)
    e_stage = 0.0
    for s in range(tab.b_num.shape[0]):
        g = _stage_prepare(P, S, i, s, X)
        R, w = X.mat[M_RS], _v(X, P, V_WS)
        if noisy:
            measure(f[F_NOISE:F_NOISE + 6], R, w, X.mat[M_RM], _v(X, P, V_WM), X.mat[M_E])
            R, w = X.mat[M_RM], _v(X, P, V_WM)
        ref = P.reference[g]
        tracker_step(ctrl, S.memory[i], P.inertia[i, 2], p[P_LIMIT:P_LIMIT + 3], R, w, ref[0:3], ref[3], ref[4],
                     Ms, X.six[0], _v(X, P, V_U), X.mat[M_RE])
        e_stage += tab.b_num[s] * (Ms[0] * Ms[0] + Ms[1] * Ms[1] + Ms[2] * Ms[2])
        if s == 0:
            for a in range(3):
                M[a] = Ms[a]
        _stage_accelerate(hook, P, S, i, s, g, X)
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
            S.jumps[i, j, 1 + a] = xi[a]
    k1 = k + 1
    c[C_K] = k1
    ref = P.reference[tab.subdivisions * k1]
    tracking_error_into(R, w, ref[0:3], ref[3], xi, X.mat[M_RE])
    return True


@jit(internal=True, hot=True)
def _conclude(P, S, i, X):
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
        V_new = lyapunov_value(P.monitor, xi, X.six[1], S.monitor_work[i])
    if is_jump(before[0], before[1], before[2], xi[0], xi[1], xi[2]):
        j = c[C_JUMPS]
        if j < S.jumps.shape[1]:
            log = S.jumps[i, j]
            log[0] = k1 * P.dt
            for a in range(6):
                log[7 + a] = xi[a]
            log[13] = V_prev
            log[14] = V_new
        c[C_JUMPS] = j + 1
        if V_prev > 0.0 and V_new / V_prev > f[F_MAX_JUMP_RATIO]:
            f[F_MAX_JUMP_RATIO] = V_new / V_prev
    if V_prev > 0.0:
        inc = (V_new - V_prev) / V_prev
        if inc > f[F_MAX_INCREASE]:
            f[F_MAX_INCREASE] = inc
    f[F_V] = V_new
    if P.stop_tolerance > 0.0 and _xi_norms(xi)[0] < P.stop_tolerance:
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
def _begin_monitor_rows(P, S, rows, X):
    for i in rows:
        if S.counters[i, C_MARK]:
            S.counters[i, C_MARK] = 0
            _begin_monitor(P, S, i, X)


@jit(internal=True)
def _steps_held(hook, P, S, rows, k_end, X):
    """One step of every running row below ``k_end`` (held torque); marks the rows it stepped.
    Returns how many rows are still running below ``k_end``."""
    running = 0
    for i in rows:
        c = S.counters[i]
        if c[C_PHASE] == 1 and c[C_K] < k_end:
            if _commit(P, S, i, X, _integrate_held(hook, P, S, i, X)):
                c[C_MARK] = 1
                S.f[i, F_V_CONTROLLER] = math.nan
            if c[C_PHASE] == 1 and c[C_K] < k_end:
                running += 1
    return running


@jit(internal=True)
def _prepare_control(P, S, rows, X, fresh):
    """For the marked rows at a control instant (``fresh``: new draws; with stage sampling the
    tracker then waits for the integrator) or, not fresh, at their final sample: the measured
    state of noisy rows (``F_XI_MEASURED``, ``F_W_MEASURED``).  Flags the rows whose tracker is to
    be evaluated now (``C_CONTROL``)."""
    sub = P.tableau.subdivisions
    for i in rows:
        c = S.counters[i]
        c[C_CONTROL] = 0
        if not c[C_MARK] or (fresh and c[C_K] % P.per_control != 0):
            continue
        p = P.params[i]
        f = S.f[i]
        noisy = _noisy(p)
        if fresh:
            if noisy:
                draw_noise(S.rng[i, 0:4], p[P_NOISE], p[P_NOISE + 1], f[F_NOISE:F_NOISE + 6])
            if p[P_RANDOM] > 0.0:
                draw_direction(S.rng[i, 4:8], p[P_RANDOM], f[F_RANDOM:F_RANDOM + 3])
            if P.stage_sampling:
                continue
        if noisy:
            ref = P.reference[sub * c[C_K]]
            w_m = f[F_W_MEASURED:F_W_MEASURED + 3]
            measure(f[F_NOISE:F_NOISE + 6], S.R[i], f[F_W:F_W + 3], X.mat[M_RM], w_m, X.mat[M_E])
            tracking_error_into(X.mat[M_RM], w_m, ref[0:3], ref[3], f[F_XI_MEASURED:F_XI_MEASURED + 6],
                                X.mat[M_RE])
        c[C_CONTROL] = 1


@jit(internal=True)
def _control_rows(ctrl, P, S, rows, X):
    """The tracker on the rows :func:`_prepare_control` flagged: the per-controller loop, one small
    call per row (the controller sees the measured state; noise-free, the true xi the engine
    holds, and its value then serves the monitor)."""
    sub = P.tableau.subdivisions
    u = _v(X, P, V_U)
    for i in rows:
        if S.counters[i, C_CONTROL]:
            f = S.f[i]
            ref = P.reference[sub * S.counters[i, C_K]]
            if _noisy(P.params[i]):
                control_torque(ctrl, S.memory[i], P.inertia[i, 2], P.params[i, P_LIMIT:P_LIMIT + 3],
                               f[F_XI_MEASURED:F_XI_MEASURED + 6], f[F_W_MEASURED:F_W_MEASURED + 3], ref[0:3],
                               ref[3], ref[4], f[F_M:F_M + 3], u)
            else:
                f[F_V_CONTROLLER] = control_torque(
                    ctrl, S.memory[i], P.inertia[i, 2], P.params[i, P_LIMIT:P_LIMIT + 3], f[F_XI:F_XI + 6],
                    f[F_W:F_W + 3], ref[0:3], ref[3], ref[4], f[F_M:F_M + 3], u)


@jit(internal=True)
def _conclude_rows(P, S, rows, X):
    for i in rows:
        if S.counters[i, C_MARK]:
            S.counters[i, C_MARK] = 0
            _conclude(P, S, i, X)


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
def _steps_sampled(ctrl, hook, P, S, rows, k_end, X):
    """As :func:`_steps_held`, with the tracker at every integrator stage."""
    running = 0
    for i in rows:
        c = S.counters[i]
        if c[C_PHASE] == 1 and c[C_K] < k_end:
            if _commit(P, S, i, X, _integrate_sampled(ctrl, hook, P, S, i, X)):
                c[C_MARK] = 1
                S.f[i, F_V_CONTROLLER] = math.nan
            if c[C_PHASE] == 1 and c[C_K] < k_end:
                running += 1
    return running


@jit
def advance_held(ctrl, hook, P, S, rows, k_end, X):
    """Run the trajectories ``rows`` up to step ``k_end`` (``n_steps``: to the end), in lockstep,
    with the controller's torque held over each control period; ``X``: :func:`scratch` of the
    calling thread."""
    _begin_rows(P, S, rows, X)
    _prepare_control(P, S, rows, X, True)
    _control_rows(ctrl, P, S, rows, X)
    _begin_monitor_rows(P, S, rows, X)
    running = 1
    while running > 0:
        running = _steps_held(hook, P, S, rows, k_end, X)
        _prepare_control(P, S, rows, X, True)
        _control_rows(ctrl, P, S, rows, X)
        _conclude_rows(P, S, rows, X)
    _mark_final(P, S, rows)
    _prepare_control(P, S, rows, X, False)
    _control_rows(ctrl, P, S, rows, X)
    _finish_rows(P, S, rows)


@jit
def advance_sampled(ctrl, hook, P, S, rows, k_end, X):
    """As :func:`advance_held`, with the tracker evaluated at every integrator stage."""
    _begin_rows(P, S, rows, X)
    _prepare_control(P, S, rows, X, True)
    _begin_monitor_rows(P, S, rows, X)
    running = 1
    while running > 0:
        running = _steps_sampled(ctrl, hook, P, S, rows, k_end, X)
        _prepare_control(P, S, rows, X, True)
        _conclude_rows(P, S, rows, X)
    _mark_final(P, S, rows)
    _prepare_control(P, S, rows, X, False)
    _control_rows(ctrl, P, S, rows, X)
    _finish_rows(P, S, rows)


def advance(ctrl, hook, P, S, rows, k_end, X):
    """The engine: :func:`advance_sampled` or :func:`advance_held` by ``P.stage_sampling``."""
    (advance_sampled if P.stage_sampling else advance_held)(ctrl, hook, P, S, rows, k_end, X)
