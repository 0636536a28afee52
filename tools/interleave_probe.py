"""Does interleaving trajectories pay?  A measurement of the interleaving idea, not part of homatt.

    python tools/interleave_probe.py [NOISE]

Runs the canonical-norm solve of the paper's u_hom design on K = 4 sequences of states (the
paper's Case 1 trajectory, each lane shifted in time, plus Gaussian noise of std NOISE on every
coordinate; 0 by default) two ways: homatt's ``norm_solve`` called row after row (what the engine
does today), and a *probe* that advances the four lanes statement by statement -- the same warm
start, coefficients, Halley/Newton steps and safeguards, each statement looping over the lanes, a
lane that has converged idling until all have -- so that the four dependency chains are
independent instructions the core can overlap.  It prints ns per solve of each, their ratio, and
how many roots agree bit for bit (the probe starts a lane without history at 0 rather than from
the data, and skips the log-space branch, which these states never need: it measures, it does not
replace ``norm_solve``).  The probe's loop is a lane-form copy of ``norm_solve``'s iteration, kept
here only as the evidence for item 2's route: when the engine gets its interleaved path, the lane
forms become the implementations (one lane for a single trajectory) and this probe goes.

    python tools/interleave_probe.py step

The whole closed-loop step of ``homatt verify`` (u_hom, its norm, the paper's reference, RKMK4 at
1 ms, held torque; K = 4 of verify's initial errors) two ways, both calling only homatt's own
kernels (``stage_state``, ``euler_acceleration``, ``finish_step``, ``check_state``,
``tracking_error_into``, ``control_torque``): one trajectory's whole step after another (the
engine's order), and each phase of the step (a stage, the update, the error map, the law) over
the four trajectories before the next phase.  The second is what interleaving gives without lane
forms of the kernels themselves; the law (with its norm solve) stays one call per trajectory.
It prints ns per trajectory-step of each and whether the four trajectories end bit for bit equal.
(The law is called with its record through numba's calling convention, not through the engine's
linked entry point, so the absolute times are not the engine's.)

    python tools/interleave_probe.py plant

The plant's RKMK4 step alone (held torque, no disturbance; K = 4 trajectories with rates of
~1 rad/s) three ways: homatt's kernels (``stage_state``, ``euler_acceleration``, ``finish_step``) one
trajectory after another, as the engine calls them; the same kernels phase by phase over the four;
and a lane form -- RK4's tableau fixed, every statement over the four trajectories before the
next, the stage and update factors from homatt's scalar helpers (``jr_inv_times``, ``angle3``,
``sinc``, ``one_minus_cos_over_t2``) called lane by lane -- the shape the plant's kernels would take
as the implementations of an interleaved engine path -- also on one trajectory at a time (the
single-trajectory case of that form).  All of them end bit for bit equal.
"""

from __future__ import annotations

import math
import sys
import time

import numba
import numpy as np

from homatt import paper_reference, simulate
from homatt._jit import jit
from homatt.controllers import build_controller
from homatt.experiments import constants as C
from homatt.experiments.paper import paper_parameters
from homatt.controllers.base import MEMORY
from homatt.homogeneous import MAX_ITER, TOLERANCE, norm_solve, norm_work_size, warm_start
from homatt.loop.engine import check_state
from homatt.loop.integrators import RKMK4, finish_step, stage_state
from homatt.loop.plant import euler_acceleration
from homatt.loop.tracker import control_torque
from homatt.loop.tracking_error import tracking_error_into
from homatt.so3 import angle3, jr_inv_times, one_minus_cos_over_t2, rodrigues_fill, sinc

LANES = 4


@numba.njit
def rows_one_by_one(T, seqs, reps, nw, roots):
    """``norm_solve`` on each lane of each step in turn (the engine's order)."""
    N, K, n = seqs.shape
    y = np.zeros((K, n))
    work = np.full((K, nw), np.nan)
    for _ in range(reps):
        work[:, :3] = np.nan
        for k in range(N):
            for lane in range(K):
                roots[k, lane] = norm_solve(T, seqs[k, lane], y[lane], work[lane])[0]


@numba.njit
def lanes_interleaved(T, seqs, reps, roots):
    """The probe: the direct-scaling solve with the K lanes interleaved statement by statement."""
    N, K, n = seqs.shape
    g = T.weights
    nb = g.shape[0]
    terms, coef = T.terms, T.coef
    A = np.zeros((nb * nb, K))
    z = np.zeros((nb, K))
    y = np.zeros((n, K))
    delta, h, dh, d2h = np.zeros(K), np.zeros(K), np.zeros(K), np.zeros(K)
    lo, hi, step_old = np.zeros(K), np.zeros(K), np.zeros(K)
    done = np.zeros(K, np.bool_)
    history = np.full((3, K), np.nan)
    for _ in range(reps):
        history[:] = np.nan
        for k in range(N):
            x = seqs[k]
            for lane in range(K):
                delta[lane] = warm_start(history[0, lane], history[1, lane], history[2, lane])
                if not math.isfinite(delta[lane]):
                    delta[lane] = 0.0
                done[lane] = False
            A[:, :] = 0.0
            for t in range(coef.shape[0]):
                i0, i1, pair, c = terms[0, t], terms[1, t], terms[2, t], coef[t]
                for lane in range(K):
                    A[pair, lane] += c * x[lane, i0] * x[lane, i1]
            for it in range(MAX_ITER + 1):
                for b in range(nb):
                    for lane in range(K):
                        z[b, lane] = math.exp(-g[b] * delta[lane])
                for lane in range(K):
                    if done[lane]:
                        continue
                    q = dq = d2q = 0.0
                    for b in range(nb):
                        for c in range(b, nb):
                            a = A[b * nb + c, lane]
                            if a != 0.0:
                                w = g[b] + g[c]
                                term = a * z[b, lane] * z[c, lane]
                                q += term
                                dq -= w * term
                                d2q += w * w * term
                    inv_q = 1.0 / q
                    slope = dq * inv_q
                    h[lane], dh[lane], d2h[lane] = math.log(q), slope, d2q * inv_q - slope * slope
                all_done = True
                for lane in range(K):
                    if done[lane]:
                        continue
                    if it == 0:
                        r_near = h[lane] / (T.slope_hi * (1.0 + 1e-9))
                        r_far = h[lane] / (T.slope_lo * (1.0 - 1e-9))
                        lo[lane] = delta[lane] + min(r_near, r_far)
                        hi[lane] = delta[lane] + max(r_near, r_far)
                        step_old[lane] = math.inf
                    if h[lane] == 0.0:
                        done[lane] = True
                        continue
                    if it > 0:
                        if h[lane] > 0.0:
                            lo[lane] = delta[lane]
                        else:
                            hi[lane] = delta[lane]
                    denom = 2.0 * dh[lane] * dh[lane] - h[lane] * d2h[lane]
                    halley = denom > dh[lane] * dh[lane]
                    step = -2.0 * h[lane] * dh[lane] / denom if halley else -h[lane] / dh[lane]
                    trial = delta[lane] + step
                    bisect = trial < lo[lane] or trial > hi[lane] or abs(step) > 0.5 * abs(step_old[lane])
                    if bisect:
                        trial = 0.5 * (lo[lane] + hi[lane])
                    step = trial - delta[lane]
                    delta[lane] = trial
                    step_old[lane] = step
                    if abs(step) <= TOLERANCE * (1.0 + abs(trial)) or (
                            not bisect and abs(step) <= (1e-6 if halley else 1e-9)):
                        done[lane] = True
                    else:
                        all_done = False
                if all_done:
                    break
            for lane in range(K):
                history[2, lane], history[1, lane], history[0, lane] = history[1, lane], history[0, lane], delta[lane]
                roots[k, lane] = delta[lane]
            for b in range(nb):  # the projection, as norm_solve leaves it
                for lane in range(K):
                    z[b, lane] = math.exp(-g[b] * delta[lane])
            for i in range(n):
                for lane in range(K):
                    y[i, lane] = x[lane, i] * z[T.block_of[i], lane]


@jit(hot=True, cache=False)  # as the engine's kernels: inlined, no reference counting
def _stages(tab, h, J, Jinv, R, w, M, Kv, ka, sig, ws, s):
    """Stage ``s`` of one trajectory's RKMK4 step (held torque ``M``): its velocity and acceleration."""
    Kv[s, 0], Kv[s, 1], Kv[s, 2] = stage_state(tab, s, h, w, Kv, ka, sig, ws)
    ka[s, 0], ka[s, 1], ka[s, 2] = euler_acceleration(J, Jinv, ws[0], ws[1], ws[2], M[0], M[1], M[2])


@jit(hot=True, cache=False)
def _after_stages(tab, h, R, w, Kv, ka, Rn, wn, sig, E):
    """The update and the divergence test; the new state copied in."""
    finish_step(tab, h, R, w, Kv, ka, Rn, wn, sig, E)
    code = check_state(Rn, wn, h, math.pi)
    for a in range(3):
        w[a] = wn[a]
        for b in range(3):
            R[a, b] = Rn[a, b]
    return code


@jit(cache=False)
def steps_one_by_one(ctrl, tab, h, J, Jinv, limit, Rd, wd, dwd, R, w, M, memory, scratch, xi, u, n_steps):
    """Each trajectory's whole step in turn: stages, update, error map, law (the engine's order)."""
    K = R.shape[0]
    bad = 0
    Kv, ka, sig, ws, Rn, wn, E = scratch
    for k in range(n_steps):
        for lane in range(K):
            for s in range(4):
                _stages(tab, h, J, Jinv, R[lane], w[lane], M[lane], Kv[lane], ka[lane], sig[lane], ws[lane], s)
            bad += _after_stages(tab, h, R[lane], w[lane], Kv[lane], ka[lane], Rn[lane], wn[lane], sig[lane], E[lane])
            tracking_error_into(R[lane], w[lane], Rd[k + 1], wd[k + 1], xi[lane], E[lane])
            control_torque(ctrl, memory[lane], J, limit, xi[lane], w[lane], Rd[k + 1], wd[k + 1], dwd[k + 1],
                           M[lane], u[lane])
    return bad


@jit(cache=False)
def steps_by_phase(ctrl, tab, h, J, Jinv, limit, Rd, wd, dwd, R, w, M, memory, scratch, xi, u, n_steps):
    """The same, each phase over every trajectory before the next phase."""
    K = R.shape[0]
    bad = 0
    Kv, ka, sig, ws, Rn, wn, E = scratch
    for k in range(n_steps):
        for s in range(4):
            for lane in range(K):
                _stages(tab, h, J, Jinv, R[lane], w[lane], M[lane], Kv[lane], ka[lane], sig[lane], ws[lane], s)
        for lane in range(K):
            bad += _after_stages(tab, h, R[lane], w[lane], Kv[lane], ka[lane], Rn[lane], wn[lane], sig[lane], E[lane])
        for lane in range(K):
            tracking_error_into(R[lane], w[lane], Rd[k + 1], wd[k + 1], xi[lane], E[lane])
        for lane in range(K):
            control_torque(ctrl, memory[lane], J, limit, xi[lane], w[lane], Rd[k + 1], wd[k + 1], dwd[k + 1],
                           M[lane], u[lane])
    return bad


def main_step() -> None:
    from homatt.studies.verify import _initial_states, sample_initial_errors

    ctrl, _design = build_controller("u_hom", paper_parameters("u_hom"), C.INERTIA)
    record = ctrl.record()
    n_steps, h = 2000, 1e-3
    reference = paper_reference(horizon=n_steps * h + 1.0)
    Rd, wd, dwd = (np.ascontiguousarray(a) for a in reference.evaluate(np.arange(n_steps + 1) * h))
    xi0, _ = sample_initial_errors(np.random.default_rng(3), LANES, 5.0)
    R0, w0 = _initial_states(xi0, reference)
    J = np.ascontiguousarray(C.INERTIA, dtype=np.float64)
    Jinv, limit, tab = np.linalg.inv(J), np.full(3, np.inf), RKMK4.record()

    def fresh():
        scratch = (np.zeros((LANES, 4, 3)), np.zeros((LANES, 4, 3)), np.zeros((LANES, 3)), np.zeros((LANES, 3)),
                   np.zeros((LANES, 3, 3)), np.zeros((LANES, 3)), np.zeros((LANES, 3, 3)))
        R, w, xi, u, M = R0.copy(), w0.copy(), np.zeros((LANES, 6)), np.zeros((LANES, 3)), np.zeros((LANES, 3))
        memory = np.full((LANES, MEMORY), np.nan)
        for lane in range(LANES):  # the torque at t = 0, as the engine's first sample
            tracking_error_into(R[lane], w[lane], Rd[0], wd[0], xi[lane], scratch[4][lane])
            control_torque(record, memory[lane], J, limit, xi[lane], w[lane], Rd[0], wd[0], dwd[0], M[lane], u[lane])
        return (record, tab, h, J, Jinv, limit, Rd, wd, dwd, R, w, M, memory, scratch, xi, u)

    for run in (steps_one_by_one, steps_by_phase):
        run(*fresh(), 5)
    for _ in range(3):  # alternated, one timing at a time
        a, b = fresh(), fresh()
        t0 = time.perf_counter()
        steps_one_by_one(*a, n_steps)
        t1 = time.perf_counter()
        steps_by_phase(*b, n_steps)
        t2 = time.perf_counter()
        per = n_steps * LANES
        same = np.array_equal(a[9], b[9]) and np.array_equal(a[10], b[10]) and np.array_equal(a[11], b[11])
        print(f"verify's step: one trajectory after another {(t1 - t0) / per * 1e9:.1f} ns, "
              f"each phase over {LANES} trajectories {(t2 - t1) / per * 1e9:.1f} ns per trajectory-step, "
              f"ratio {(t1 - t0) / (t2 - t1):.2f}; states bit for bit equal: {same}")


@jit(cache=False)
def plant_one_by_one(tab, h, J, Jinv, R, w, M, Kv, ka, sig, ws, Rn, wn, E, n_steps):
    """homatt's plant kernels, one trajectory's step after another (the engine's order)."""
    for _ in range(n_steps):
        for lane in range(R.shape[0]):
            for s in range(4):
                _stages(tab, h, J, Jinv, R[lane], w[lane], M[lane], Kv[lane], ka[lane], sig[lane], ws[lane], s)
            _after_stages(tab, h, R[lane], w[lane], Kv[lane], ka[lane], Rn[lane], wn[lane], sig[lane], E[lane])


@jit(cache=False)
def plant_by_phase(tab, h, J, Jinv, R, w, M, Kv, ka, sig, ws, Rn, wn, E, n_steps):
    """The same kernels, each phase over every trajectory before the next phase."""
    K = R.shape[0]
    for _ in range(n_steps):
        for s in range(4):
            for lane in range(K):
                _stages(tab, h, J, Jinv, R[lane], w[lane], M[lane], Kv[lane], ka[lane], sig[lane], ws[lane], s)
        for lane in range(K):
            _after_stages(tab, h, R[lane], w[lane], Kv[lane], ka[lane], Rn[lane], wn[lane], sig[lane], E[lane])


@jit(cache=False)
def plant_lanes(h, J, Jinv, R, w, M, Kv, ka, E, Rn, n_steps):
    """A lane form of the RKMK4 step (RK4's tableau fixed): every statement over the lanes."""
    K = R.shape[0]
    nodes = (0.0, 0.5, 0.5, 1.0)
    bad = 0
    for _ in range(n_steps):
        for s in range(4):
            a = h * nodes[s]
            for lane in range(K):
                v0, v1, v2 = w[lane, 0], w[lane, 1], w[lane, 2]
                if s == 0:
                    Kv[lane, 0, 0], Kv[lane, 0, 1], Kv[lane, 0, 2] = v0, v1, v2
                else:
                    v0 += a * ka[lane, s - 1, 0]
                    v1 += a * ka[lane, s - 1, 1]
                    v2 += a * ka[lane, s - 1, 2]
                    Kv[lane, s, 0], Kv[lane, s, 1], Kv[lane, s, 2] = jr_inv_times(
                        a * Kv[lane, s - 1, 0], a * Kv[lane, s - 1, 1], a * Kv[lane, s - 1, 2], v0, v1, v2)
                ka[lane, s, 0], ka[lane, s, 1], ka[lane, s, 2] = euler_acceleration(
                    J, Jinv, v0, v1, v2, M[lane, 0], M[lane, 1], M[lane, 2])
        c = h / 6.0
        for lane in range(K):
            x0 = c * (Kv[lane, 0, 0] + 2.0 * Kv[lane, 1, 0] + 2.0 * Kv[lane, 2, 0] + Kv[lane, 3, 0])
            x1 = c * (Kv[lane, 0, 1] + 2.0 * Kv[lane, 1, 1] + 2.0 * Kv[lane, 2, 1] + Kv[lane, 3, 1])
            x2 = c * (Kv[lane, 0, 2] + 2.0 * Kv[lane, 1, 2] + 2.0 * Kv[lane, 2, 2] + Kv[lane, 3, 2])
            for q in range(3):
                w[lane, q] += c * (ka[lane, 0, q] + 2.0 * ka[lane, 1, q] + 2.0 * ka[lane, 2, q] + ka[lane, 3, q])
            t = angle3(x0, x1, x2)  # Exp of the step (the small angles of these rates)
            rodrigues_fill(x0, x1, x2, t * t, sinc(t), one_minus_cos_over_t2(t), E[lane])
        for lane in range(K):
            for p in range(3):
                for q in range(3):
                    Rn[lane, p, q] = R[lane, p, 0] * E[lane, 0, q] + R[lane, p, 1] * E[lane, 1, q] + \
                        R[lane, p, 2] * E[lane, 2, q]
        for lane in range(K):
            bad += check_state(Rn[lane], w[lane], h, math.pi)  # as the engine's step (w is the new rate)
            for p in range(3):
                for q in range(3):
                    R[lane, p, q] = Rn[lane, p, q]
    return bad


def main_plant() -> None:
    h, n_steps = 1e-3, 20000
    J = np.ascontiguousarray(C.INERTIA, dtype=np.float64)
    Jinv, tab = np.linalg.inv(J), RKMK4.record()
    rng = np.random.default_rng(2)
    w0 = rng.normal(size=(LANES, 3))
    M = 0.01 * rng.normal(size=(LANES, 3))

    def state():
        return np.repeat(np.eye(3)[None], LANES, axis=0), w0.copy()

    def general(run, R, w):
        run(tab, h, J, Jinv, R, w, M, np.zeros((LANES, 4, 3)), np.zeros((LANES, 4, 3)), np.zeros((LANES, 3)),
            np.zeros((LANES, 3)), np.zeros((LANES, 3, 3)), np.zeros((LANES, 3)), np.zeros((LANES, 3, 3)), n)

    def lanes(R, w):
        plant_lanes(h, J, Jinv, R, w, M, np.zeros((LANES, 4, 3)), np.zeros((LANES, 4, 3)), np.zeros((LANES, 3, 3)),
                    np.zeros((LANES, 3, 3)), n)

    def one_lane_at_a_time(R, w):  # the lane form on one trajectory, each in turn
        for lane in range(LANES):
            Rl, wl = R[lane:lane + 1].copy(), w[lane:lane + 1].copy()
            plant_lanes(h, J, Jinv, Rl, wl, M[lane:lane + 1], np.zeros((1, 4, 3)), np.zeros((1, 4, 3)),
                        np.zeros((1, 3, 3)), np.zeros((1, 3, 3)), n)
            R[lane], w[lane] = Rl[0], wl[0]

    n = 3
    general(plant_one_by_one, *state()), general(plant_by_phase, *state()), lanes(*state()), one_lane_at_a_time(*state())
    n = n_steps
    per = n_steps * LANES
    for _ in range(3):  # alternated, one timing at a time
        out = []
        times = []
        for label in ("one", "phase", "lanes", "lane alone"):
            R, w = state()
            t0 = time.perf_counter()
            if label == "lanes":
                lanes(R, w)
            elif label == "lane alone":
                one_lane_at_a_time(R, w)
            else:
                general(plant_one_by_one if label == "one" else plant_by_phase, R, w)
            times.append((time.perf_counter() - t0) / per * 1e9)
            out.append((R, w))
        same = all(np.array_equal(out[0][0], o[0]) and np.array_equal(out[0][1], o[1]) for o in out[1:])
        print(f"plant RKMK4 step: kernels one trajectory after another {times[0]:.1f} ns, by phase over {LANES} "
              f"{times[1]:.1f} ns, lane form {times[2]:.1f} ns (on one trajectory at a time {times[3]:.1f} ns) per "
              f"trajectory-step (ratios {times[0] / times[1]:.2f}, {times[0] / times[2]:.2f}); bit for bit equal: {same}")


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "step":
        main_step()
        return
    if len(sys.argv) > 1 and sys.argv[1] == "plant":
        main_plant()
        return
    noise = float(sys.argv[1]) if len(sys.argv) > 1 else 0.0
    ctrl, design = build_controller("u_hom", paper_parameters("u_hom"), C.INERTIA)
    T = design.norm.tables
    xi = simulate(ctrl, C.INERTIA, paper_reference(horizon=11.0), C.R0, C.OMEGA0, 10.0).xi[:8000]
    rng = np.random.default_rng(1)
    seqs = np.ascontiguousarray(np.stack([np.roll(xi, 37 * lane, axis=0) + noise * rng.normal(size=xi.shape)
                                          for lane in range(LANES)], axis=1))
    nw = norm_work_size(T)
    one, four = np.zeros(seqs.shape[:2]), np.zeros(seqs.shape[:2])
    rows_one_by_one(T, seqs[:10], 1, nw, one[:10])
    lanes_interleaved(T, seqs[:10], 1, four[:10])
    reps = 5
    solves = reps * seqs.shape[0] * LANES
    for _ in range(3):  # alternated, one timing at a time
        t0 = time.perf_counter()
        rows_one_by_one(T, seqs, reps, nw, one)
        t1 = time.perf_counter()
        lanes_interleaved(T, seqs, reps, four)
        t2 = time.perf_counter()
        print(f"noise {noise:g}: norm_solve row by row {(t1 - t0) / solves * 1e9:.1f} ns/solve, "
              f"{LANES} lanes interleaved {(t2 - t1) / solves * 1e9:.1f} ns/solve, ratio {(t1 - t0) / (t2 - t1):.2f}")
    diff = np.abs(one - four)
    print(f"roots: {np.mean(diff == 0) * 100:.2f} % identical, largest difference {diff.max():.2g}")


if __name__ == "__main__":
    main()
