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

__all__ = ["Problem", "State", "advance", "scratch", "STATUS", "check_state", "hold_energy",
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
F_COLUMNS = 43
# State.counters columns
C_K = 0  # steps done
C_PHASE = 1  # 0 new, 1 running, 2 ended, 3 finished
C_JUMPS = 2
C_STATUS = 3
C_WIN_COUNT = 4
C_REC_NEXT = 5
C_COLUMNS = 6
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
    Kv: np.ndarray  # (stages, 3) so(3) velocities of the stages
    ka: np.ndarray  # (stages, 3) accelerations of the stages
    vectors: np.ndarray  # (8, 3): sig, ws, wm, w_new, Ms, applied, u, theta before the step
    matrices: np.ndarray  # (6, 3, 3): Rs, Rm, E, R_new, Re, spare
    xi_c: np.ndarray
    y: np.ndarray


def scratch(stages: int) -> _Scratch:
    """Work arrays of one thread running :func:`advance` (allocated by the caller)."""
    return _Scratch(np.empty((stages, 3)), np.empty((stages, 3)), np.empty((8, 3)), np.empty((6, 3, 3)),
                    np.empty(6), np.empty(6))


@jit(hot=True)
def hold_energy(M, h):
    """``h |M|^2``: the control energy of a torque held for ``h`` (exact for a zero-order hold)."""
    return h * (M[0] * M[0] + M[1] * M[1] + M[2] * M[2])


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
def _control_instant(ctrl, P, S, i, k, X, fresh):
    """The tracker at sample ``k`` -> the held torque ``S.f[i, F_M:]``.

    ``fresh``: a control instant -- new noise and random-torque draws first; with stage sampling
    the torque is then left to the integrator.  Returns the law's value at the true xi when it was
    evaluated there (noise-free), else NaN."""
    p = P.params[i]
    f = S.f[i]
    noisy = _noisy(p)
    if fresh:
        if noisy:
            draw_noise(S.rng[i, 0:4], p[P_NOISE], p[P_NOISE + 1], f[F_NOISE:F_NOISE + 6])
        if p[P_RANDOM] > 0.0:
            draw_direction(S.rng[i, 4:8], p[P_RANDOM], f[F_RANDOM:F_RANDOM + 3])
        if P.stage_sampling:
            return math.nan
    ref = P.reference[P.tableau.subdivisions * k]
    w = f[F_W:F_W + 3]
    if noisy:
        R = X.matrices[1]
        w_m = X.vectors[2]
        measure(f[F_NOISE:F_NOISE + 6], S.R[i], w, R, w_m, X.matrices[2])
        tracker_step(ctrl, S.memory[i], P.inertia[i, 2], p[P_LIMIT:P_LIMIT + 3], R, w_m, ref[0:3], ref[3], ref[4],
                     f[F_M:F_M + 3], X.xi_c, X.vectors[6], X.matrices[4])
        return math.nan
    # noise-free: the controller sees the true state, whose xi the engine holds already
    return control_torque(ctrl, S.memory[i], P.inertia[i, 2], p[P_LIMIT:P_LIMIT + 3], f[F_XI:F_XI + 6], w,
                          ref[0:3], ref[3], ref[4], f[F_M:F_M + 3], X.vectors[6])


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
    tracking_error_into(S.R[i], f[F_W:F_W + 3], ref[0:3], ref[3], f[F_XI:F_XI + 6], X.matrices[4])
    code = check_state(S.R[i], f[F_W:F_W + 3], P.dt, P.max_step_angle)
    if code != 0:
        c[C_STATUS] = code
        f[F_STATUS_TIME] = 0.0
        f[F_V] = math.nan
        f[F_INITIAL_V] = math.nan
        c[C_PHASE] = 2
        return False
    return True


@jit(internal=True)
def _monitor(P, S, i, V_ctrl, X):
    if not P.monitored:
        return math.nan
    if P.shared_monitor and V_ctrl == V_ctrl:
        return V_ctrl
    return lyapunov_value(P.monitor, S.f[i, F_XI:F_XI + 6], X.y, S.monitor_work[i])


@jit(internal=True)
def _begin_monitor(P, S, i, X, V_ctrl):
    f = S.f[i]
    for a in range(3):
        f[F_M_PREV + a] = f[F_M + a]
    V = _monitor(P, S, i, V_ctrl, X)
    f[F_V] = V
    f[F_INITIAL_V] = V
    if P.stop_tolerance > 0.0 and _xi_norms(f[F_XI:F_XI + 6])[0] < P.stop_tolerance:
        f[F_CONVERGED] = 0.0
        S.counters[i, C_PHASE] = 2


@jit(internal=True, hot=True)
def _stage_prepare(P, S, i, s, X):
    """Stage ``s`` of step k: its so(3) velocity ``X.Kv[s]``, state ``X.vectors[1]`` and (if needed)
    attitude ``X.matrices[0]``.  Returns its index on the reference grid."""
    tab = P.tableau
    sig = X.vectors[0]
    X.Kv[s, 0], X.Kv[s, 1], X.Kv[s, 2] = stage_state(tab, s, P.dt, S.f[i, F_W:F_W + 3], X.Kv, X.ka, sig,
                                                     X.vectors[1])
    if P.need_attitude:
        exp_into(sig, X.matrices[2])
        rotate_into(S.R[i], X.matrices[2], X.matrices[0])
    return tab.subdivisions * S.counters[i, C_K] + tab.c_index[s]


@jit(internal=True, hot=True)
def _stage_accelerate(hook, P, S, i, s, g, X):
    """The acceleration ``X.ka[s]`` of stage ``s`` from its state and its controller torque
    ``X.vectors[4]``: perturbations added, then Euler's equation."""
    tab = P.tableau
    p = P.params[i]
    f = S.f[i]
    ws = X.vectors[1]
    Ms = X.vectors[4]
    applied = X.vectors[5]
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
    disturbance_torque(hook, (S.counters[i, C_K] + tab.c_index[s] / tab.subdivisions) * P.dt, X.matrices[0], ws,
                       applied)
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
    X.ka[s, 0], X.ka[s, 1], X.ka[s, 2] = a0, a1, a2


@jit(internal=True)
def _integrate_held(hook, P, S, i, X):
    """The stages of step k with the controller's torque held (zero-order hold); returns the
    energy increment ``dt |M|^2``."""
    M = S.f[i, F_M:F_M + 3]
    Ms = X.vectors[4]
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
    Ms = X.vectors[4]
    noisy = _noisy(p)
    e_stage = 0.0
    for s in range(tab.b_num.shape[0]):
        g = _stage_prepare(P, S, i, s, X)
        R, w = X.matrices[0], X.vectors[1]
        if noisy:
            measure(f[F_NOISE:F_NOISE + 6], R, w, X.matrices[1], X.vectors[2], X.matrices[2])
            R, w = X.matrices[1], X.vectors[2]
        ref = P.reference[g]
        tracker_step(ctrl, S.memory[i], P.inertia[i, 2], p[P_LIMIT:P_LIMIT + 3], R, w, ref[0:3], ref[3], ref[4],
                     Ms, X.xi_c, X.vectors[6], X.matrices[4])
        e_stage += tab.b_num[s] * (Ms[0] * Ms[0] + Ms[1] * Ms[1] + Ms[2] * Ms[2])
        if s == 0:
            for a in range(3):
                M[a] = Ms[a]
        _stage_accelerate(hook, P, S, i, s, g, X)
    return (P.dt / tab.b_den) * e_stage


@jit(internal=True)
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
    R_new = X.matrices[3]
    w_new = X.vectors[3]
    finish_step(tab, h, R, w, X.Kv, X.ka, R_new, w_new, X.vectors[0], X.matrices[2])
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
    before = X.vectors[7]
    for a in range(3):
        w[a] = w_new[a]
        before[a] = xi[a]
        for b in range(3):
            R[a, b] = R_new[a, b]
    j = c[C_JUMPS]
    if j < S.jumps.shape[1]:  # xi before the step, kept in case this step is a jump
        for a in range(6):
            S.jumps[i, j, 1 + a] = xi[a]
    k1 = k + 1
    c[C_K] = k1
    ref = P.reference[tab.subdivisions * k1]
    tracking_error_into(R, w, ref[0:3], ref[3], xi, X.matrices[4])
    return True


@jit(internal=True)
def _conclude(P, S, i, X, V_ctrl):
    """Monitor, jump log, largest increase and early stop at the new sample."""
    f = S.f[i]
    c = S.counters[i]
    k1 = c[C_K]
    xi = f[F_XI:F_XI + 6]
    before = X.vectors[7]
    V_prev = f[F_V]
    V_new = V_ctrl
    if not P.monitored:
        V_new = math.nan
    elif not (P.shared_monitor and V_ctrl == V_ctrl):
        V_new = lyapunov_value(P.monitor, xi, X.y, S.monitor_work[i])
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


@jit(internal=True)
def _finish(S, i, dt):
    """Final time; every record slot left gets the final state (with the torque in F_M)."""
    c = S.counters[i]
    f = S.f[i]
    f[F_FINAL_TIME] = c[C_K] * dt
    c[C_PHASE] = 3
    for slot in range(c[C_REC_NEXT], S.records.shape[1]):
        _record(S.records[i, slot], S.R[i], f, f[F_M:F_M + 3])
    c[C_REC_NEXT] = S.records.shape[1]


@jit
def advance(ctrl, hook, P, S, rows, k_end, X):
    """Run the trajectories ``rows`` up to step ``k_end`` (``n_steps``: to the end); ``X``:
    :func:`scratch` of the calling thread."""
    for i in rows:
        c = S.counters[i]
        if c[C_PHASE] == 0 and _begin(P, S, i, X):
            _begin_monitor(P, S, i, X, _control_instant(ctrl, P, S, i, c[C_K], X, c[C_PHASE] == 1))
        while c[C_PHASE] == 1 and c[C_K] < k_end:
            if P.stage_sampling:
                de = _integrate_sampled(ctrl, hook, P, S, i, X)
            else:
                de = _integrate_held(hook, P, S, i, X)
            if _commit(P, S, i, X, de):
                V_ctrl = math.nan
                if c[C_K] % P.per_control == 0:
                    V_ctrl = _control_instant(ctrl, P, S, i, c[C_K], X, c[C_PHASE] == 1)
                _conclude(P, S, i, X, V_ctrl)
        if c[C_PHASE] == 2:
            # the torque the controller would apply at the final sample (if not already held)
            if (P.every > 0 and c[C_REC_NEXT] < S.records.shape[1] and c[C_STATUS] == 0
                    and (P.stage_sampling or c[C_K] % P.per_control != 0)):
                _control_instant(ctrl, P, S, i, c[C_K], X, False)
            _finish(S, i, P.dt)
