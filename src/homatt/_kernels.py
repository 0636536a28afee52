"""Compiled (numba) kernels, used automatically when numba is installed (``pip install homatt[fast]``).

They compute the same formulas as the NumPy code they accelerate, with the same numerical
branches (Taylor series below the same thresholds, largest-pivot quaternion Log, the same
safeguarded Halley/Newton solver with the same proven bracket), and are tested against it to
1e-12 (``tests/test_kernels.py``).  Nothing here is public: the public functions choose these
kernels at import time and fall back to NumPy without numba.

Set ``HOMATT_DISABLE_NUMBA=1`` to force the NumPy paths.
"""

from __future__ import annotations

import math
import os

import numpy as np

try:  # pragma: no cover - exercised when numba is installed
    if os.environ.get("HOMATT_DISABLE_NUMBA", "") not in ("", "0"):
        raise ImportError("disabled by HOMATT_DISABLE_NUMBA")
    from numba import njit, prange

    AVAILABLE = True
except ImportError:  # pragma: no cover - exercised without numba
    AVAILABLE = False

__all__ = ["AVAILABLE"]

if AVAILABLE:
    _SMALL = 1e-2
    _CANCEL = 0.2
    _TOL = 4.0 * np.finfo(np.float64).eps
    _MAX_ITER = 200
    _opts = dict(cache=True, fastmath=False, error_model="numpy")

    # ------------------------------------------------------------------ so(3) scalars
    @njit(**_opts)
    def _sinc(t):
        if t < _SMALL:
            t2 = t * t
            return 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0))
        return math.sin(t) / t

    @njit(**_opts)
    def _jr_inv_coef(t):
        if t < _CANCEL:
            t2 = t * t
            return 1.0 / 12.0 + t2 * (
                1.0 / 720.0
                + t2 * (1.0 / 30240.0 + t2 * (1.0 / 1209600.0 + t2 * (1.0 / 47900160.0 + t2 * (691.0 / 1307674368000.0))))
            )
        h = 0.5 * t
        return (1.0 - h * math.cos(h) / math.sin(h)) / (t * t)

    @njit(**_opts)
    def _angle(x0, x1, x2):
        s = x0 * x0 + x1 * x1 + x2 * x2
        if 1e-290 < s < 1e290:  # no over/underflow of the squares: plain sqrt is exact enough
            return math.sqrt(s)
        return math.hypot(math.hypot(x0, x1), x2)

    @njit(**_opts)
    def exp_into(x, out):
        """Exp(x) -> out (3, 3), Rodrigues as in so3.exp."""
        t = _angle(x[0], x[1], x[2])
        a = _sinc(t)
        s = _sinc(0.5 * t)
        b = 0.5 * s * s
        x0, x1, x2 = x[0], x[1], x[2]
        # X^2 = x x^T - |x|^2 I
        out[0, 0] = 1.0 + b * (x0 * x0 - t * t)
        out[1, 1] = 1.0 + b * (x1 * x1 - t * t)
        out[2, 2] = 1.0 + b * (x2 * x2 - t * t)
        out[0, 1] = -a * x2 + b * x0 * x1
        out[1, 0] = a * x2 + b * x0 * x1
        out[0, 2] = a * x1 + b * x0 * x2
        out[2, 0] = -a * x1 + b * x0 * x2
        out[1, 2] = -a * x0 + b * x1 * x2
        out[2, 1] = a * x0 + b * x1 * x2

    @njit(**_opts)
    def log_into(R, out):
        """Log(R) -> out (3,), largest-pivot quaternion + atan2 as in so3.log."""
        r00, r11, r22 = R[0, 0], R[1, 1], R[2, 2]
        tr = r00 + r11 + r22
        d21 = R[2, 1] - R[1, 2]
        d02 = R[0, 2] - R[2, 0]
        d10 = R[1, 0] - R[0, 1]
        s01 = R[0, 1] + R[1, 0]
        s02 = R[0, 2] + R[2, 0]
        s12 = R[1, 2] + R[2, 1]
        f0 = 1.0 + tr
        f1 = 1.0 + 2.0 * r00 - tr
        f2 = 1.0 + 2.0 * r11 - tr
        f3 = 1.0 + 2.0 * r22 - tr
        k = 0
        best = f0
        if f1 > best:
            k, best = 1, f1
        if f2 > best:
            k, best = 2, f2
        if f3 > best:
            k, best = 3, f3
        p4 = 2.0 * math.sqrt(max(best, 0.0))
        p2 = 0.25 * p4 * p4
        if k == 0:
            qx, qy, qz, qw = d21, d02, d10, p2
        elif k == 1:
            qx, qy, qz, qw = p2, s01, s02, d21
        elif k == 2:
            qx, qy, qz, qw = s01, p2, s12, d02
        else:
            qx, qy, qz, qw = s02, s12, p2, d10
        qx /= p4
        qy /= p4
        qz /= p4
        qw /= p4
        n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        qx /= n
        qy /= n
        qz /= n
        qw /= n
        if qw < 0.0:
            qx, qy, qz, qw = -qx, -qy, -qz, -qw
        nv = _angle(qx, qy, qz)
        if nv < 1e-8:
            factor = 2.0 / qw * (1.0 - (nv / qw) ** 2 / 3.0)
        else:
            factor = 2.0 * math.atan2(nv, qw) / nv
        out[0] = qx * factor
        out[1] = qy * factor
        out[2] = qz * factor

    @njit(**_opts)
    def _jr_inv_scalar(s0, s1, s2, w0, w1, w2):
        c = _jr_inv_coef(_angle(s0, s1, s2))
        a0 = s1 * w2 - s2 * w1
        a1 = s2 * w0 - s0 * w2
        a2 = s0 * w1 - s1 * w0
        return (w0 + 0.5 * a0 + c * (s1 * a2 - s2 * a1),
                w1 + 0.5 * a1 + c * (s2 * a0 - s0 * a2),
                w2 + 0.5 * a2 + c * (s0 * a1 - s1 * a0))

    @njit(**_opts)
    def jr_inv_apply(s, w, out):
        """out = J_r^{-1}(s) w = w + s x w / 2 + c(|s|) s x (s x w)."""
        out[0], out[1], out[2] = _jr_inv_scalar(s[0], s[1], s[2], w[0], w[1], w[2])

    @njit(parallel=True, **_opts)
    def exp_batch(X, out):
        for k in prange(X.shape[0]):
            exp_into(X[k], out[k])

    @njit(parallel=True, **_opts)
    def log_batch(R, out):
        for k in prange(R.shape[0]):
            log_into(R[k], out[k])

    # ------------------------------------------------------------------ homogeneous norm
    @njit(**_opts)
    def norm_solve(x, block_of, g, P, slope_lo, slope_hi, y):
        """(ln ||x||_d, ||x||_d); y <- pi_d(x) (zeros at x = 0)."""
        work = np.empty(0)
        return norm_solve_work(x, block_of, g, P, slope_lo, slope_hi, y, work, work[0:0])

    @njit(**_opts)
    def _eval2(delta, l0, l1, g0, g1, A00, A01, A11):
        e0 = l0 - g0 * delta
        e1 = l1 - g1 * delta
        F = e0 if e0 > e1 else e1
        z0 = math.exp(e0 - F)
        z1 = math.exp(e1 - F)
        t00 = A00 * z0 * z0
        t01 = A01 * z0 * z1
        t11 = A11 * z1 * z1
        w00 = 2.0 * g0
        w01 = g0 + g1
        w11 = 2.0 * g1
        q = t00 + t01 + t11
        dq = -(w00 * t00 + w01 * t01 + w11 * t11)
        d2q = w00 * w00 * t00 + w01 * w01 * t01 + w11 * w11 * t11
        slope = dq / q
        return 2.0 * F + math.log(q), slope, d2q / q - slope * slope

    @njit(**_opts)
    def _norm_solve_2(x, block_of, g, P, slope_lo, slope_hi, y, hint):
        """homogeneous._block_kernel + _safeguarded_newton for two blocks, on scalars."""
        n = x.shape[0]
        g0, g1 = g[0], g[1]
        m0 = 0.0
        m1 = 0.0
        for i in range(n):
            v = abs(x[i])
            if block_of[i] == 0:
                if v > m0:
                    m0 = v
            elif v > m1:
                m1 = v
        if m0 == 0.0 and m1 == 0.0:
            for i in range(n):
                y[i] = 0.0
            return -math.inf, 0.0
        lm0 = math.log(m0) if m0 > 0.0 else -math.inf
        lm1 = math.log(m1) if m1 > 0.0 else -math.inf
        r0 = lm0 / g0
        r1 = lm1 / g1
        sigma = r0 if r0 > r1 else r1
        l0 = 0.0 if r0 == sigma else lm0 - g0 * sigma
        l1 = 0.0 if r1 == sigma else lm1 - g1 * sigma
        # y holds the block-scaled x until the end (then the projection)
        for i in range(n):
            mb = m0 if block_of[i] == 0 else m1
            y[i] = x[i] / mb if mb > 0.0 else 0.0
        A00 = 0.0
        A01 = 0.0
        A11 = 0.0
        for i in range(n):
            bi = block_of[i]
            xi_ = y[i]
            if xi_ == 0.0:
                continue
            for j in range(i, n):
                bj = block_of[j]
                xj = y[j]
                c = P[i, j] * xi_ * xj
                if i != j:
                    c *= 2.0
                if bi == 0 and bj == 0:
                    A00 += c
                elif bi == 1 and bj == 1:
                    A11 += c
                else:
                    A01 += c
        if hint.shape[0] > 0 and math.isfinite(hint[0]):
            delta = hint[0] - sigma
        else:
            delta = -math.inf
            if A00 > 0.0:
                delta = (2.0 * l0 + math.log(A00)) / (2.0 * g0)
            if A11 > 0.0:
                d1 = (2.0 * l1 + math.log(A11)) / (2.0 * g1)
                if d1 > delta:
                    delta = d1
        h, dh, d2h = _eval2(delta, l0, l1, g0, g1, A00, A01, A11)
        r_near = h / (slope_hi * (1.0 + 1e-9))
        r_far = h / (slope_lo * (1.0 - 1e-9))
        lo = delta + min(r_near, r_far)
        hi = delta + max(r_near, r_far)
        step_old = math.inf
        frozen = h == 0.0
        for _ in range(_MAX_ITER):
            if frozen:
                break
            denom = 2.0 * dh * dh - h * d2h
            if denom > dh * dh:
                step = -2.0 * h * dh / denom
            else:
                step = -h / dh
            trial = delta + step
            if trial < lo or trial > hi or abs(step) > 0.5 * abs(step_old):
                trial = 0.5 * (lo + hi)
            step = trial - delta
            if abs(step) <= _TOL * (1.0 + abs(trial)):
                frozen = True
            delta = trial
            if frozen:
                break
            h, dh, d2h = _eval2(delta, l0, l1, g0, g1, A00, A01, A11)
            if h == 0.0:
                break
            if h > 0.0:
                lo = delta
            else:
                hi = delta
            step_old = step
        s = sigma + delta
        if hint.shape[0] > 0:
            hint[0] = s
        p0 = m0 ** (1.0 / g0) if m0 > 0.0 else 0.0
        p1 = m1 ** (1.0 / g1) if m1 > 0.0 else 0.0
        ref_power = p0 if p0 > p1 else p1
        r = ref_power * math.exp(delta) if ref_power < math.inf else math.exp(s)
        f0 = math.exp(l0 - g0 * delta) if m0 > 0.0 else 0.0
        f1 = math.exp(l1 - g1 * delta) if m1 > 0.0 else 0.0
        for i in range(n):
            y[i] *= f0 if block_of[i] == 0 else f1
        return s, r

    @njit(**_opts)
    def norm_solve_work(x, block_of, g, P, slope_lo, slope_hi, y, work, hint):
        """(ln ||x||_d, ||x||_d), y <- pi_d(x), for a diagonal generator with two distinct weights
        (the attitude generator; HomogeneousNorm compiles no other layout).

        ``hint[0]``, if finite, is a first guess of ``ln ||x||_d`` (e.g. the previous sample's in a
        simulation) and receives the result; the bracket is still proven from the evaluation
        there, so the hint changes the iteration count, not the root (to 4 ulp).  ``work`` is
        unused (kept for the callers' uniform signature)."""
        return _norm_solve_2(x, block_of, g, P, slope_lo, slope_hi, y, hint)

    @njit(parallel=True, **_opts)
    def norm_solve_batch(X, block_of, g, P, slope_lo, slope_hi, S, Rn, Y):
        n = X.shape[0]
        chunk = 1024
        nchunks = (n + chunk - 1) // chunk
        for c in prange(nchunks):
            work = np.empty(0)
            for k in range(c * chunk, min(n, (c + 1) * chunk)):
                S[k], Rn[k] = norm_solve_work(X[k], block_of, g, P, slope_lo, slope_hi, Y[k], work, work[0:0])

    @njit(**_opts)
    def rotation_defect(R):
        """(max |R^T R - I|, det R) of one 3x3 matrix."""
        worst = 0.0
        for a in range(3):
            for b in range(3):
                v = R[0, a] * R[0, b] + R[1, a] * R[1, b] + R[2, a] * R[2, b] - (1.0 if a == b else 0.0)
                if abs(v) > worst or v != v:
                    worst = abs(v) if v == v else math.inf
        det = (R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1]) - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
               + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0]))
        return worst, det

    # ------------------------------------------------------------------ controllers
    # kind: 0 u_hom, 1 u_fxt, 2 u_1 (Shi), 3 u_2 (linear).  Parameters packed in arrays:
    #   fpar = [mu, mu_outer, alpha, alpha2, jac_transpose]; K (3, 6); kp, kd (3, 3)
    #   norm tables: block_of (6,), g_in/g_out (nb,), P (6, 6), slopes_in/out (2,)
    WORK = 64  # scratch doubles per trajectory (controller: 6 + 9, integrator step: 12)

    @njit(**_opts)
    def _sig(v, a):
        if v > 0.0:
            return v**a
        if v < 0.0:
            return -((-v) ** a)
        return 0.0

    @njit(**_opts)
    def control(xi, kind, fpar, K, kp, kd, block_of, g_in, g_out, P, sl_in, sl_out, u, work, hint):
        """u <- u(xi); returns ||xi||_d of the (inner) norm used, or NaN if the law uses none.
        ``hint``: see :func:`norm_solve_work` (used by u_hom only)."""
        y = work[0:6]
        if kind == 3:
            for a in range(3):
                acc = 0.0
                for j in range(6):
                    acc += K[a, j] * xi[j]
                u[a] = acc
            return math.nan
        if kind == 2:
            p = work[0:3]
            s = work[3:6]
            jp = work[6:9]
            for a in range(3):
                acc = 0.0
                for j in range(3):
                    acc += kp[a, j] * _sig(xi[j], fpar[2])
                p[a] = acc
            # J_r^{-T}(theta) = J_r^{-1}(-theta)
            sgn = -1.0 if fpar[4] > 0.5 else 1.0
            for a in range(3):
                s[a] = sgn * xi[a]
            jr_inv_apply(s, p, jp)
            for a in range(3):
                acc = 0.0
                for j in range(3):
                    acc += kd[a, j] * _sig(xi[3 + j], fpar[3])
                u[a] = -jp[a] - acc
            return math.nan
        mu = fpar[0]
        scratch = work[6:]
        if kind == 1:
            q = 0.0
            for i in range(6):
                for j in range(6):
                    q += xi[i] * P[i, j] * xi[j]
            if q >= 1.0:
                _, r = norm_solve_work(xi, block_of, g_out, P, sl_out[0], sl_out[1], y, scratch, scratch[0:0])
                mu = fpar[1]
            else:
                _, r = norm_solve_work(xi, block_of, g_in, P, sl_in[0], sl_in[1], y, scratch, scratch[0:0])
        else:
            _, r = norm_solve_work(xi, block_of, g_in, P, sl_in[0], sl_in[1], y, scratch, hint)
        scale = r ** (1.0 + mu)
        for a in range(3):
            acc = 0.0
            for j in range(6):
                acc += K[a, j] * y[j]
            u[a] = scale * acc
        return r if (kind == 0 or mu == fpar[0]) else math.nan

    @njit(parallel=True, **_opts)
    def control_batch(X, kind, fpar, K, kp, kd, block_of, g_in, g_out, P, sl_in, sl_out, U):
        n = X.shape[0]
        chunk = 512
        for c in prange((n + chunk - 1) // chunk):
            work = np.empty(WORK)
            for k in range(c * chunk, min(n, (c + 1) * chunk)):
                control(X[k], kind, fpar, K, kp, kd, block_of, g_in, g_out, P, sl_in, sl_out, U[k], work, work[0:0])

    # ------------------------------------------------------------------ error map, torque law
    @njit(**_opts)
    def tracking_error_into(R, w, Rd, wd, xi, work):
        Re = work[0:9].reshape((3, 3))
        for a in range(3):
            for b in range(3):
                Re[a, b] = R[a, 0] * Rd[b, 0] + R[a, 1] * Rd[b, 1] + R[a, 2] * Rd[b, 2]
        log_into(Re, xi[0:3])
        for a in range(3):
            xi[3 + a] = Rd[a, 0] * (w[0] - wd[0]) + Rd[a, 1] * (w[1] - wd[1]) + Rd[a, 2] * (w[2] - wd[2])

    @njit(**_opts)
    def torque_into(u, Rd, w, wd, dwd, J, limit, M):
        """Eq. (att_control) with per-axis saturation ``limit`` (inf: none)."""
        a0 = Rd[0, 0] * u[0] + Rd[1, 0] * u[1] + Rd[2, 0] * u[2] - (wd[1] * w[2] - wd[2] * w[1]) + dwd[0]
        a1 = Rd[0, 1] * u[0] + Rd[1, 1] * u[1] + Rd[2, 1] * u[2] - (wd[2] * w[0] - wd[0] * w[2]) + dwd[1]
        a2 = Rd[0, 2] * u[0] + Rd[1, 2] * u[1] + Rd[2, 2] * u[2] - (wd[0] * w[1] - wd[1] * w[0]) + dwd[2]
        Jw0 = J[0, 0] * w[0] + J[0, 1] * w[1] + J[0, 2] * w[2]
        Jw1 = J[1, 0] * w[0] + J[1, 1] * w[1] + J[1, 2] * w[2]
        Jw2 = J[2, 0] * w[0] + J[2, 1] * w[1] + J[2, 2] * w[2]
        M[0] = J[0, 0] * a0 + J[0, 1] * a1 + J[0, 2] * a2 + (w[1] * Jw2 - w[2] * Jw1)
        M[1] = J[1, 0] * a0 + J[1, 1] * a1 + J[1, 2] * a2 + (w[2] * Jw0 - w[0] * Jw2)
        M[2] = J[2, 0] * a0 + J[2, 1] * a1 + J[2, 2] * a2 + (w[0] * Jw1 - w[1] * Jw0)
        for a in range(3):
            if M[a] > limit[a]:
                M[a] = limit[a]
            elif M[a] < -limit[a]:
                M[a] = -limit[a]

    @njit(**_opts)
    def tracker_torque(R, w, Rd, wd, dwd, J, limit, kind, fpar, K, kp, kd, block_of, g_in, g_out, P,
                       sl_in, sl_out, M, xi, u):
        work = np.empty(WORK)
        tracking_error_into(R, w, Rd, wd, xi, work)
        control(xi, kind, fpar, K, kp, kd, block_of, g_in, g_out, P, sl_in, sl_out, u, work, work[0:0])
        torque_into(u, Rd, w, wd, dwd, J, limit, M)

    # ------------------------------------------------------------------ plant step (ZOH torque)
    @njit(**_opts)
    def _accel(w0, w1, w2, M, J, Jinv):
        """J^{-1} (M - w x J w) on scalars (no temporaries: this is the innermost loop)."""
        Jw0 = J[0, 0] * w0 + J[0, 1] * w1 + J[0, 2] * w2
        Jw1 = J[1, 0] * w0 + J[1, 1] * w1 + J[1, 2] * w2
        Jw2 = J[2, 0] * w0 + J[2, 1] * w1 + J[2, 2] * w2
        t0 = M[0] - (w1 * Jw2 - w2 * Jw1)
        t1 = M[1] - (w2 * Jw0 - w0 * Jw2)
        t2 = M[2] - (w0 * Jw1 - w1 * Jw0)
        return (Jinv[0, 0] * t0 + Jinv[0, 1] * t1 + Jinv[0, 2] * t2,
                Jinv[1, 0] * t0 + Jinv[1, 1] * t1 + Jinv[1, 2] * t2,
                Jinv[2, 0] * t0 + Jinv[2, 1] * t1 + Jinv[2, 2] * t2)

    @njit(**_opts)
    def rkmk4_zoh_step(R, w, M, J, Jinv, h, R_out, w_out, work):
        """RKMK4 step with the torque held (plant.rkmk4_step with need_attitude=False)."""
        half = 0.5 * h
        w0, w1, w2 = w[0], w[1], w[2]
        k10, k11, k12 = _accel(w0, w1, w2, M, J, Jinv)
        v0, v1, v2 = w0 + half * k10, w1 + half * k11, w2 + half * k12
        k20, k21, k22 = _accel(v0, v1, v2, M, J, Jinv)
        s20, s21, s22 = _jr_inv_scalar(half * w0, half * w1, half * w2, v0, v1, v2)
        v0, v1, v2 = w0 + half * k20, w1 + half * k21, w2 + half * k22
        k30, k31, k32 = _accel(v0, v1, v2, M, J, Jinv)
        s30, s31, s32 = _jr_inv_scalar(half * s20, half * s21, half * s22, v0, v1, v2)
        v0, v1, v2 = w0 + h * k30, w1 + h * k31, w2 + h * k32
        k40, k41, k42 = _accel(v0, v1, v2, M, J, Jinv)
        s40, s41, s42 = _jr_inv_scalar(h * s30, h * s31, h * s32, v0, v1, v2)
        c = h / 6.0
        sig = work[0:3]
        sig[0] = c * (w0 + 2.0 * s20 + 2.0 * s30 + s40)
        sig[1] = c * (w1 + 2.0 * s21 + 2.0 * s31 + s41)
        sig[2] = c * (w2 + 2.0 * s22 + 2.0 * s32 + s42)
        w_out[0] = w0 + c * (k10 + 2.0 * k20 + 2.0 * k30 + k40)
        w_out[1] = w1 + c * (k11 + 2.0 * k21 + 2.0 * k31 + k41)
        w_out[2] = w2 + c * (k12 + 2.0 * k22 + 2.0 * k32 + k42)
        E = work[3:12].reshape((3, 3))
        exp_into(sig, E)
        for a in range(3):
            for b in range(3):
                R_out[a, b] = R[a, 0] * E[0, b] + R[a, 1] * E[1, b] + R[a, 2] * E[2, b]

    # ------------------------------------------------------------------ batched closed loop
    @njit(**_opts)
    def _monitor(xi, block_of, m_g, m_P, m_sl, m_switch, m_g2, m_sl2, y, work, hint):
        if m_switch:
            q = 0.0
            for i in range(6):
                for j in range(6):
                    q += xi[i] * m_P[i, j] * xi[j]
            if q >= 1.0:
                return norm_solve_work(xi, block_of, m_g2, m_P, m_sl2[0], m_sl2[1], y, work, work[0:0])[1]
        return norm_solve_work(xi, block_of, m_g, m_P, m_sl[0], m_sl[1], y, work, hint)[1]

    @njit(parallel=True, **_opts)
    def simulate_summary(R0, w0, J, Jinv, Rd, wd, dwd, dt, n_steps, per_control, limit,
                         kind, fpar, K, kp, kd, block_of, g_in, g_out, P, sl_in, sl_out,
                         monitor, shared, m_g, m_P, m_sl, m_switch, m_g2, m_sl2, stop_tol,
                         converged_time, final_xi, final_time, max_inc, jump_count, max_jump_ratio,
                         initial_norm, energy):
        """Noise-free closed loops with a zero-order-hold controller, summaries only
        (simulate.simulate_batch with store="summary"), one trajectory per parallel task.

        Noise-free, the controller's xi at a control instant is the true xi of that sample, so
        when the monitored norm is the controller's own (``shared``) one solve serves both.
        ``m_switch``: monitor Corollary 2's switched norm (``m_g2`` where xi^T P xi >= 1)."""
        N = R0.shape[0]
        for i in prange(N):
            Ji = J[i] if J.shape[0] == N else J[0]
            Jii = Jinv[i] if Jinv.shape[0] == N else Jinv[0]
            buf = np.empty(64 + 2 * WORK)
            R = buf[0:9].reshape((3, 3))
            R_new = buf[9:18].reshape((3, 3))
            w = buf[18:21]
            w_new = buf[21:24]
            xi = buf[24:30]
            M = buf[30:33]
            u = buf[33:36]
            ynorm = buf[36:42]
            work = buf[64:64 + WORK]
            work2 = buf[64 + WORK:64 + 2 * WORK]
            hint_c = buf[42:43]
            hint_m = buf[43:44]
            hint_c[0] = math.nan
            hint_m[0] = math.nan
            for a in range(3):
                w[a] = w0[i, a]
                for b in range(3):
                    R[a, b] = R0[i, a, b]
            tracking_error_into(R, w, Rd[0], wd[0], xi, work)
            r_c = control(xi, kind, fpar, K, kp, kd, block_of, g_in, g_out, P, sl_in, sl_out, u, work, hint_c)
            torque_into(u, Rd[0], w, wd[0], dwd[0], Ji, limit, M)
            V = 0.0
            if monitor:
                if shared and r_c == r_c:
                    V = r_c
                else:
                    V = _monitor(xi, block_of, m_g, m_P, m_sl, m_switch, m_g2, m_sl2, ynorm, work2, hint_m)
            initial_norm[i] = V
            e = 0.0
            mi = 0.0
            jc = 0
            mjr = 0.0
            ct = math.inf
            ft = n_steps * dt
            nrm = 0.0
            for a in range(6):
                nrm += xi[a] * xi[a]
            if stop_tol > 0.0 and math.sqrt(nrm) < stop_tol:
                ct = 0.0
                ft = 0.0
            else:
                for k in range(n_steps):
                    rkmk4_zoh_step(R, w, M, Ji, Jii, dt, R_new, w_new, work)
                    if not (math.isfinite(w_new[0]) and math.isfinite(w_new[1]) and math.isfinite(w_new[2])):
                        ft = -(k + 1) * dt  # negative: diverged at this time
                        break
                    e += dt * (M[0] * M[0] + M[1] * M[1] + M[2] * M[2])
                    for a in range(3):
                        w[a] = w_new[a]
                        for b in range(3):
                            R[a, b] = R_new[a, b]
                    th0, th1, th2 = xi[0], xi[1], xi[2]
                    tracking_error_into(R, w, Rd[2 * k + 2], wd[2 * k + 2], xi, work)
                    r_c = math.nan
                    if (k + 1) % per_control == 0 and k + 1 < n_steps:
                        r_c = control(xi, kind, fpar, K, kp, kd, block_of, g_in, g_out, P, sl_in, sl_out, u, work, hint_c)
                        torque_into(u, Rd[2 * k + 2], w, wd[2 * k + 2], dwd[2 * k + 2], Ji, limit, M)
                    V_new = 0.0
                    if monitor:
                        if shared and r_c == r_c:
                            V_new = r_c
                        else:
                            V_new = _monitor(xi, block_of, m_g, m_P, m_sl, m_switch, m_g2, m_sl2, ynorm, work2, hint_m)
                    d = (xi[0] - th0) ** 2 + (xi[1] - th1) ** 2 + (xi[2] - th2) ** 2
                    if math.sqrt(d) > math.pi:
                        jc += 1
                        if V > 0.0 and V_new / V > mjr:
                            mjr = V_new / V
                    if V > 0.0:
                        inc = (V_new - V) / V
                        if inc > mi:
                            mi = inc
                    V = V_new
                    if stop_tol > 0.0:
                        nrm = 0.0
                        for a in range(6):
                            nrm += xi[a] * xi[a]
                        if math.sqrt(nrm) < stop_tol:
                            ct = (k + 1) * dt
                            ft = ct
                            break
            converged_time[i] = ct
            final_time[i] = ft
            for a in range(6):
                final_xi[i, a] = xi[a]
            max_inc[i] = mi
            jump_count[i] = jc
            max_jump_ratio[i] = mjr
            energy[i] = e
