"""Does interleaving trajectories pay?  A measurement for issue 32's item 2, not part of homatt.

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
"""

from __future__ import annotations

import math
import sys
import time

import numba
import numpy as np

from homatt import paper_reference, simulate
from homatt.controllers import build_controller
from homatt.experiments import constants as C
from homatt.experiments.paper import paper_parameters
from homatt.homogeneous import MAX_ITER, TOLERANCE, norm_solve, norm_work_size, warm_start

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


def main() -> None:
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
