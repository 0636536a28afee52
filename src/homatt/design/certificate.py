"""Rigorous certificates of a design: every inequality of Theorem 3 / Corollary 2 that a vehicle
design relies on, checked in interval arithmetic (python-flint's ``arb`` balls, 128 bits).

A condition passes only when the whole interval that encloses its exact value lies on the right
side: rounding can never make a false condition pass.  The design's floating-point numbers
(``mu``, ``K1``, ``k2``, ``epsilon``, the inertia, the limits) are taken as exact; everything derived
from them (``K1^{-1}``, ``P``, the pencils, the levels, the bounds) is enclosed.

Positive definiteness of a symmetric interval matrix is shown by a Cholesky factorisation run on
intervals (every pivot certainly positive: then every real matrix in the enclosure is positive
definite).  An extreme eigenvalue is bounded by a candidate ``m`` (the floating-point value,
pushed outwards by 1e-11) and the check that ``m B - A`` (or ``A - m B``) is positive definite.

``c = max_{|theta| <= pi} lambda_max(J_r^{-1} + J_r^{-T})``: ``J_r^{-1} + J_r^{-T} = 2 I + 2 g(t)
hat(theta)^2`` (the antisymmetric ``hat(theta)/2`` cancels), whose eigenvalues are 2 and
``2 - 2 t^2 g(t) = 2 - 2 h(t)`` with ``h(t) = 1 - (t/2) cot(t/2)``; so ``c <= 2`` is ``h >= 0`` on
``[0, pi]``.  On ``[0, 1/2]``, ``h(t) = sum_{n>=1} |B_2n| t^(2n)/(2n)!`` (Abramowitz and Stegun
4.3.70; radius 2 pi) has only positive terms; on ``[1/2, pi]`` the certificate evaluates ``h`` in
interval arithmetic on a cover of 2048 subintervals.  (At t = 0 the value 2 is attained: c = 2.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from .integral import integral_chain
from .set_bounds import gyroscopic_coefficients, initial_level, set_guarantee
from .theorem3 import AttitudeDesign, FixedTimeDesign

__all__ = ["Certificate", "certify_design", "certify_integral_chain", "require_flint"]

PRECISION = 128
COVER = 2048
# float candidates for eigenvalues and levels are pushed outwards by this much (relative) before the
# interval check; printed bounds are rounded up by STATED_ROUNDING, which must exceed a few PUSH
PUSH = 1e-11
STATED_ROUNDING = 1e-8


def require_flint():
    """python-flint's module, or ImportError saying how to install it."""
    try:
        import flint
    except ImportError:  # pragma: no cover - the test extra installs it
        raise ImportError('certificates need python-flint (interval arithmetic): pip install "homatt[certify]"') \
            from None
    flint.ctx.prec = PRECISION
    return flint


@dataclass
class Certificate:
    """The conditions checked: each a dict with ``name``, ``statement``, ``interval`` (the
    enclosure of the checked quantity, as ``[lo, hi]``), ``bound`` and ``passed``; ``passed`` is
    True when all pass.  ``rho`` (certified lower bound(s) of rho-tilde) and
    ``settling_time_bound`` / ``torque_bound`` (certified upper bounds)."""

    conditions: list = field(default_factory=list)
    rho: dict = field(default_factory=dict)
    settling_time_bound: float = math.inf
    torque_bound: list = field(default_factory=list)
    method: str = f"interval arithmetic (python-flint arb, {PRECISION}-bit balls)"

    @property
    def passed(self) -> bool:
        """True if every condition holds in interval arithmetic."""
        return bool(self.conditions) and all(c["passed"] for c in self.conditions)

    def failed(self) -> list:
        """The conditions that did not hold (empty for a certified design)."""
        return [c for c in self.conditions if not c["passed"]]

    def as_dict(self) -> dict:
        """The certificate as JSON-ready data: every condition with its interval and verdict."""
        return {"passed": self.passed, "method": self.method, "rho_lower": self.rho,
                "settling_time_bound_upper": self.settling_time_bound, "torque_bound_upper": self.torque_bound,
                "conditions": self.conditions}


class _Arb:
    """Interval helpers on python-flint's arb and arb_mat."""

    def __init__(self):
        self.flint = require_flint()
        self.arb, self.mat = self.flint.arb, self.flint.arb_mat

    def num(self, x):
        return self.arb(float(x))

    def matrix(self, A):
        A = np.asarray(A, dtype=float)
        return self.mat([[self.arb(float(v)) for v in row] for row in A])

    @staticmethod
    def lo(x) -> float:
        v = float(x.lower())
        return float(np.nextafter(v, -np.inf)) if math.isfinite(v) else v

    @staticmethod
    def hi(x) -> float:
        v = float(x.upper())
        return float(np.nextafter(v, np.inf)) if math.isfinite(v) else v

    def interval(self, x) -> list:
        return [self.lo(x), self.hi(x)]

    def positive_definite(self, A) -> tuple[bool, object]:
        """Interval Cholesky of a symmetric arb_mat: (all pivots certainly > 0, smallest pivot)."""
        n = A.nrows()
        L = [[self.arb(0) for _ in range(n)] for _ in range(n)]
        smallest = None
        for j in range(n):
            s = A[j, j]
            for k in range(j):
                s -= L[j][k] * L[j][k]
            smallest = s if smallest is None or self.hi(s) < self.hi(smallest) else smallest
            if not s > 0:
                return False, s
            L[j][j] = s.sqrt()
            for i in range(j + 1, n):
                t = 0.5 * (A[i, j] + A[j, i])
                for k in range(j):
                    t -= L[i][k] * L[j][k]
                L[i][j] = t / L[j][j]
        return True, smallest

    def lam_max_upper(self, A, B=None, candidate: float | None = None):
        """A certified upper bound of the largest eigenvalue of the symmetric pencil (A, B)
        (B = I when None), from the float candidate pushed out by 1e-9."""
        n = A.nrows()
        Bm = self.mat(np.eye(n).tolist()) if B is None else B
        mids = np.array([[float(A[i, j].mid()) for j in range(n)] for i in range(n)])
        midB = np.array([[float(Bm[i, j].mid()) for j in range(n)] for i in range(n)])
        if candidate is None:
            candidate = float(scipy.linalg.eigh(0.5 * (mids + mids.T), 0.5 * (midB + midB.T), eigvals_only=True)[-1])
        m = candidate + PUSH * abs(candidate) + 1e-300
        ok, _ = self.positive_definite(self.num(m) * Bm - A)
        return ok, m

    def lam_min_lower(self, A, B=None, candidate: float | None = None):
        n = A.nrows()
        Bm = self.mat(np.eye(n).tolist()) if B is None else B
        mids = np.array([[float(A[i, j].mid()) for j in range(n)] for i in range(n)])
        midB = np.array([[float(Bm[i, j].mid()) for j in range(n)] for i in range(n)])
        if candidate is None:
            candidate = float(scipy.linalg.eigh(0.5 * (mids + mids.T), 0.5 * (midB + midB.T), eigvals_only=True)[0])
        m = candidate - PUSH * abs(candidate) - 1e-300
        ok, _ = self.positive_definite(A - self.num(m) * Bm)
        return ok, m


def _jacobian_bound_holds(I: _Arb, c: float) -> dict:
    """``lambda_max(J_r^{-1} + J_r^{-T}) <= c`` on ``|theta| <= pi`` (module docstring)."""
    arb = I.arb
    need = (2 - I.num(c)) / 2  # h(t) >= need on [0, pi]
    ok = I.num(c) >= 2  # h >= 0 on [0, 1/2] by the series; the eigenvalue 2 is attained at t = 0
    lo_t, pi = arb(0.5), arb.pi()
    worst = None
    for k in range(COVER):
        t = lo_t + (pi - lo_t) * arb(k) / COVER
        t1 = lo_t + (pi - lo_t) * arb(k + 1) / COVER
        half = t.union(t1) / 2  # a ball that contains [t, t1]
        h = 1 - half * half.cos() / half.sin()
        worst = h if worst is None or I.lo(h) < I.lo(worst) else worst
        if not (h >= need):
            ok = False
    return {"name": "jacobian_bound",
            "statement": f"lambda_max(J_r^-1 + J_r^-T) <= c = {c:g} for |theta| <= pi (h(t) = 1 - (t/2)cot(t/2) "
                         "> 0 on [1/2, pi] by intervals, on [0, 1/2] by its positive series)",
            "interval": I.interval(worst), "bound": 0.0, "passed": bool(ok)}


def _condition(name, statement, value, bound, passed, I):
    return {"name": name, "statement": statement, "interval": I.interval(value) if not isinstance(value, list)
            else value, "bound": bound, "passed": bool(passed)}


def _theorem3(I: _Arb, mu: float, K1: np.ndarray, k2: float, eps: float, c: float, tag: str = "") -> tuple:
    """Theorem 3's conditions for one degree; returns (conditions, rho lower bound as arb, P, K1inv)."""
    arb = I.arb
    conds = []
    sfx = f" ({tag})" if tag else ""
    m, k, e, cc = I.num(mu), I.num(k2), I.num(eps), I.num(c)
    conds.append(_condition("degree" + tag, f"mu = {mu:g} in [-1, 1)", m, [-1.0, 1.0], (m >= -1) and (m < 1), I))
    K1a = I.matrix(K1)
    ok, piv = I.positive_definite(K1a)
    conds.append(_condition("K1_positive_definite", "K1 > 0 (interval Cholesky: smallest pivot)", piv, 0.0, ok, I))
    conds.append(_condition("k2_positive", "k2 > 0", k, 0.0, k > 0, I))
    K1inv = K1a.inv()
    lam_ok, lam = I.lam_max_upper(K1a)
    lam_a = I.num(lam)
    eps_mu = 2 * (1 - m).sqrt() / ((2 - m) * lam_a.sqrt())   # decreasing in lambda_max: a lower bound
    eps_tilde = 4 * k / (2 * cc * lam_a + k * k)
    conds.append(_condition("epsilon_mu" + tag, f"epsilon = {eps:.17g} < eps_mu = 2(1-mu)^(1/2)/((2-mu) "
                            "lambda_max(K1)^(1/2))" + sfx, eps_mu, eps, lam_ok and (e < eps_mu), I))
    conds.append(_condition("epsilon_tilde", "epsilon < eps_tilde = 4 k2/(2 c lambda_max(K1) + k2^2)",
                            eps_tilde, eps, lam_ok and (e < eps_tilde), I))
    n = 6
    Z = [[arb(0)] * n for _ in range(n)]
    P = [row[:] for row in Z]
    G = [row[:] for row in Z]
    mW = [row[:] for row in Z]
    for i in range(3):
        P[i][i] = arb(1)
        P[i][3 + i] = P[3 + i][i] = e
        G[i][i] = 1 - m
        G[3 + i][3 + i] = arb(1)
        for j in range(3):
            P[3 + i][3 + j] = K1inv[i, j]
            mW[i][j] = 2 * e * K1a[i, j]
            mW[3 + i][3 + j] = k * (K1inv[i, j] + K1inv[j, i])
        mW[i][3 + i] = mW[3 + i][i] = e * k
        mW[3 + i][3 + i] -= e * cc
    Pm, Gm, mWm = I.mat(P), I.mat(G), I.mat(mW)
    ok, piv = I.positive_definite(Pm)
    conds.append(_condition("P_positive_definite" + tag, "P = [[I, eps I], [eps I, K1^-1]] > 0 (eq. (21))",
                            piv, 0.0, ok, I))
    PG = Pm * Gm + Gm.transpose() * Pm
    ok, piv = I.positive_definite(PG)
    conds.append(_condition("monotone_dilation" + tag, "P G_d + G_d^T P > 0 (the dilation is monotone)",
                            piv, 0.0, ok, I))
    ok_num, num = I.lam_min_lower(mWm, Pm)
    ok_den, den = I.lam_max_upper(PG, Pm)
    rho = I.num(num) / I.num(den)
    conds.append(_condition("rho_tilde" + tag, "rho_tilde >= lambda_min(-W, P)/lambda_max(P G_d + G_d^T P, P) > 0 "
                            "(eq. (22), pencils checked by Cholesky)", rho, 0.0,
                            ok_num and ok_den and num > 0 and rho > 0, I))
    Pi_commutes = all(float(G[i][j].mid()) == 0.0 for i in range(3) for j in range(3, 6))
    conds.append(_condition("jump_commutes" + tag, "G_d Pi = Pi G_d, Pi = diag(-I, I) (Theorem 1, "
                            "hybrid_condition_a: G_d is block diagonal)", [0.0, 0.0], 0.0, Pi_commutes, I))
    conds.append(_condition("jump_decrease" + tag, "y^T Pi^T P Pi y = y^T P y - 4 eps theta_y.omega_y <= 1 on "
                            "pi_d(D), where theta_y.omega_y >= 0 (Theorem 1, hybrid_condition_b): eps >= 0 and "
                            "1 - mu > 0", e, 0.0, (e >= 0) and (1 - m > 0), I))
    return conds, rho, Pm, K1inv


def _level_upper(I: _Arb, mu_a, lam_inv_a, e, a, b, candidate: float):
    """A certified upper bound of max ||xi||_d over the set: ``f(ln r) <= 1`` at r = candidate(1 + 1e-9)."""
    r = I.num(candidate * (1 + PUSH) + 1e-300)
    s = r.log()
    A, B = I.num(a), I.num(b)
    f = A * A * (-2 * (1 - mu_a) * s).exp() + 2 * e * A * B * (-(2 - mu_a) * s).exp() + \
        B * B * lam_inv_a * (-2 * s).exp()
    return bool(f <= 1), r, f


def certify_design(design, specs, settling_time_bound: float | None = None, torque_bound=None) -> Certificate:
    """Check ``design`` (an :class:`~homatt.design.AttitudeDesign` or
    :class:`~homatt.design.FixedTimeDesign`) for the vehicle ``specs`` rigorously; the stated
    ``settling_time_bound`` and ``torque_bound`` (per axis) are checked to be upper bounds of the
    certified ones, and the torque bound to be within the specs' limit."""
    I = _Arb()
    arb = I.arb
    cert = Certificate()
    g = set_guarantee(design, specs)
    fixed = isinstance(design, FixedTimeDesign)
    if not fixed and not isinstance(design, AttitudeDesign):
        raise TypeError(f"design must be an AttitudeDesign or a FixedTimeDesign, got {type(design).__name__}")
    inner = design.inner if fixed else design
    K1, k2, eps, c = inner.K1, inner.k2, design.epsilon, inner.c
    cert.conditions.append(_jacobian_bound_holds(I, c))
    degrees = [("mu2", design.mu2), ("mu1", design.mu1)] if fixed else [("", design.mu)]
    rhos = {}
    P = K1inv = None
    for tag, mu in degrees:
        conds, rho, P, K1inv = _theorem3(I, mu, K1, k2, eps, c, tag)
        names = {x["name"] for x in cert.conditions}
        cert.conditions += [x for x in conds if x["name"] not in names]
        rhos[tag or "mu"] = rho
        cert.rho[tag or "mu"] = I.lo(rho)
    if fixed:
        cert.conditions.append(_condition("degrees", "-1 <= mu2 < 0 < mu1 < 1 (Corollary 2)", [design.mu2, design.mu1],
                                          0.0, -1 <= design.mu2 < 0 < design.mu1 < 1, I))
    else:
        cert.conditions.append(_condition("finite_time", "mu < 0 (finite-time convergence)", I.num(design.mu), 0.0,
                                          design.mu < 0, I))
    # the initial set's level
    a, b = specs.max_angle, specs.max_rate
    lam_ok, lam_min = I.lam_min_lower(I.matrix(K1))
    lam_ok = lam_ok and lam_min > 0
    lam_inv = 1 / I.num(lam_min)
    e = I.num(eps)
    A, B = I.num(a), I.num(b)
    # the float level only seeds the interval bound: without a positive lambda_min (lam_ok False,
    # which fails the condition below) any positive stand-in does
    lam_inv_seed = 1.0 / lam_min if lam_min > 0 else 1.0
    if fixed:
        q = A * A + 2 * e * A * B + B * B * lam_inv
        outer = not (q <= 1)
        mu_eff = design.mu1 if outer else design.mu2
        cand = max(1.0, initial_level(design.mu1, lam_inv_seed, eps, a, b)) if outer else \
            initial_level(design.mu2, lam_inv_seed, eps, a, b)
    else:
        mu_eff = design.mu
        cand = initial_level(design.mu, lam_inv_seed, eps, a, b)
    if a == 0.0 and b == 0.0:  # pragma: no cover - VehicleSpecs refuses a one-point set
        raise ValueError("the initial set is a single point")
    ok_level, r0, f = _level_upper(I, I.num(mu_eff), lam_inv, e, a, b, max(cand, 1e-300))
    if fixed and outer:
        r0 = arb(max(1.0, I.hi(r0)))
    cert.conditions.append(_condition("initial_set_level", f"max ||xi||_d over |theta_e| <= {a:.6g}, |omega_e| <= "
                                      f"{b:.6g} is at most r0 = {I.hi(r0):.10g} (the set lies in the norm's "
                                      "sublevel set: max xi^T d(-ln r0)^T P d(-ln r0) xi <= 1)", f, 1.0,
                                      lam_ok and ok_level, I))
    # settling time
    if fixed:
        r1, r2 = rhos["mu1"], rhos["mu2"]
        m1, m2 = I.num(design.mu1), I.num(design.mu2)
        if outer:
            T = (1 - r0 ** (-m1)) / (m1 * r1) + 1 / (-m2 * r2)
        else:
            T = r0 ** (-m2) / (-m2 * r2)
        what = "Corollary 2: time to reach xi^T P xi = 1 with degree mu1, then to 0 with mu2"
    else:
        m = I.num(design.mu)
        T = r0 ** (-m) / (-m * rhos["mu"])
        what = "Theorem 3: ||xi(0)||_d^(-mu)/(-mu rho_tilde) over the set"
    cert.settling_time_bound = I.hi(T)
    stated = g.settling_time_bound if settling_time_bound is None else float(settling_time_bound)
    cert.conditions.append(_condition("settling_time_bound", f"{what} <= {stated:.10g} s", T, stated, T <= stated, I))
    # torque: |u| <= V(t)^(1+deg) sigma, |omega_e| <= V(t) w, V(t) the decay bound of Theorem 3
    K = I.matrix(design.K)
    KtK = K.transpose() * K
    ok_s, sigma2 = I.lam_max_upper(KtK, P)
    E = [[arb(0)] * 6 for _ in range(6)]
    for i in range(3):
        E[3 + i][3 + i] = arb(1)
    ok_w, w2 = I.lam_max_upper(I.mat(E), P)
    sigma, w = I.num(sigma2).sqrt(), I.num(w2).sqrt()
    windows = specs.windows
    V = _decay_upper(I, r0, design, rhos, fixed and outer, windows[:, 0])
    J = specs.inertia
    stated_M = g.torque_bound if torque_bound is None else np.asarray(torque_bound, dtype=float)
    qf = gyroscopic_coefficients(J)
    profile_c = profile_g = None
    if specs.reference_profile is not None and specs.reference_windows is not None:
        pconds, profile_c, profile_g, vp, alpha = _profile_windows(I, J, specs.reference_profile, windows)
        cert.conditions += pconds
        tiles = bool(np.all(windows[1:, 0] == windows[:-1, 1]))
        covered = tiles and all(all(I.hi(profile_c[k][i]) <= windows[k, 2 + i] and I.hi(profile_g[k][i])
                                    <= windows[k, 5 + i] for i in range(3)) for k in range(len(windows)))
        worst = max((I.hi(profile_c[k][i]) / max(windows[k, 2 + i], 1e-300) for k in range(len(windows))
                     for i in range(3)), default=0.0)
        cert.conditions.append(_condition(
            "reference_windows_cover_profile", f"the {len(windows)} stated windows tile [0, {specs.horizon:g} s] and "
            "each stated maximum of |c_i| and |g_i| is at least the profile's, enclosed in interval arithmetic "
            "(largest ratio of the profile's |c_i| to the stated)", [float(worst), float(worst)], 1.0, covered, I))
        top_rate = max(abs(float(specs.reference_profile["start_rate"])), I.hi(vp))
        cert.conditions.append(_condition(
            "reference_bounds_cover_profile", f"the stated reference bounds {specs.reference_rate:.10g} rad/s, "
            f"{specs.reference_acceleration:.10g} rad/s^2 are at least the profile's peak rate and acceleration",
            [top_rate, I.hi(alpha)], [specs.reference_rate, specs.reference_acceleration],
            top_rate <= specs.reference_rate * (1 + 1e-12) and I.hi(alpha) <= specs.reference_acceleration *
            (1 + 1e-12), I))
    bounds = []
    for i in range(3):
        row = arb(0)
        for j in range(3):
            row += I.num(J[i, j]) ** 2
        row = row.sqrt()
        Ji = I.matrix(0.5 * (_hat_row(J, i) + _hat_row(J, i).T))
        ok_q, q_hi = I.lam_max_upper(Ji, candidate=float(qf[i]))
        ok_q2, q_lo = I.lam_min_lower(Ji, candidate=-float(qf[i]))
        qi = I.num(max(abs(q_hi), abs(q_lo)))
        if specs.reference_windows is None:
            Wr, Ar = I.num(specs.reference_rate), I.num(specs.reference_acceleration)
            ci, gi = [row * Ar + qi * Wr * Wr], [row * Wr + 2 * qi * Wr]
            how = "|J_i|(W V w + A) + q_i(W^2 + 2 W V w)"
        elif profile_c is not None:
            ci = [profile_c[k][i] for k in range(len(windows))]
            gi = [profile_g[k][i] for k in range(len(windows))]
            how = (f"max over {len(windows)} windows of the profile's |c_i| + |g_i| V(t) w (enclosed in interval "
                   f"arithmetic from its angle, acceleration and start rate)")
        else:
            ci = [I.num(x) for x in windows[:, 2 + i]]
            gi = [I.num(x) for x in windows[:, 5 + i]]
            how = (f"max over {len(windows)} windows of the reference's |c_i| + |g_i| V(t) w (maxima over its "
                   f"samples in floating point, raised by 1e-12: a bound between samples only where the "
                   f"reference's coefficients are monotone between them)")
        Mi = None
        for k, (Vk, deg) in enumerate(V):
            rate = Vk * w
            value = row * sigma * Vk ** (1 + I.num(deg)) + ci[k] + gi[k] * rate + qi * rate * rate
            Mi = value if Mi is None or I.hi(value) > I.hi(Mi) else Mi
        bounds.append(I.hi(Mi))
        cert.conditions.append(_condition(
            f"torque_bound_axis_{i + 1}",
            f"|M_{i + 1}| <= |J_i| sigma V(t)^(1+mu) + {how} + q_i (V(t) w)^2 <= stated "
            f"{stated_M[i]:.10g} N m and <= limit {specs.torque_limit[i]:.10g} N m", Mi, float(stated_M[i]),
            ok_s and ok_w and ok_q and ok_q2 and (Mi <= float(stated_M[i])) and (Mi <= float(specs.torque_limit[i])),
            I))
    if specs.reference_windows is not None:
        cert.conditions.append(_condition("reference_horizon", f"the settling-time bound is within the reference's "
                                          f"horizon {specs.horizon:g} s (the torque bound covers [0, horizon])",
                                          T, specs.horizon, T <= specs.horizon, I))
    cert.torque_bound = bounds
    return cert


def _profile_windows(I: _Arb, J: np.ndarray, profile: dict, windows: np.ndarray) -> tuple:
    """The eigenaxis profile's feed-forward maxima per window, in interval arithmetic, and its
    conditions.

    The profile (:class:`~homatt.loop.trajectories.EigenaxisSlew`) is ``omega_d = phi' e``,
    ``domega_d = phi'' e`` with ``phi'' = +alpha`` on ``[0, t_s]``, ``-alpha`` on ``[t_s, T]``, 0
    after, ``phi'`` affine on each piece; the exact ``t_s = (v_p - v_0)/alpha`` and ``T = t_s +
    v_p/alpha`` (``v_p = sqrt(alpha angle + v_0^2/2)``) are computed here from ``(angle, alpha,
    v_0)``.  Then ``c = phi'^2 (e x J e) + phi'' J e`` is affine in ``phi'^2`` on each piece (its
    largest magnitude is at the extremes of ``phi'^2``) and ``|g_i| = |phi'| |G(e)_i|``; each
    piece a window can touch contributes its enclosure.  Returns ``(conditions, c, g)`` with ``c``
    and ``g`` lists of per-window arb triples."""
    arb = I.arb
    conds = []
    e = [I.num(x) for x in profile["axis"]]
    angle, alpha, v0 = I.num(profile["angle"]), I.num(profile["acceleration"]), I.num(profile["start_rate"])
    vp = (alpha * angle + v0 * v0 / 2).sqrt()
    ts = (vp - v0) / alpha
    T = ts + vp / alpha
    norm_e = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
    consistent = bool(abs(norm_e - 1) < 1e-12 and 0 < profile["angle"] <= math.pi * (1 + 1e-15) and alpha > 0
                      and v0 <= (2 * alpha * angle).sqrt()
                      and abs(I.num(profile["switch"]) - ts) <= 1e-12 * (1 + abs(ts))
                      and abs(I.num(profile["duration"]) - T) <= 1e-12 * (1 + abs(T)))
    conds.append(_condition("reference_profile", f"the profile is a unit axis, an angle in (0, pi], a start rate <= "
                            f"sqrt(2 alpha angle), and its switch {profile['switch']:.12g} s and duration "
                            f"{profile['duration']:.12g} s are those of its angle, acceleration and start rate (to "
                            f"1e-12)", T, float(profile["duration"]), consistent, I))
    Jm = [[I.num(J[i, j]) for j in range(3)] for i in range(3)]
    Je = [sum((Jm[i][j] * e[j] for j in range(3)), arb(0)) for i in range(3)]
    q = [e[1] * Je[2] - e[2] * Je[1], e[2] * Je[0] - e[0] * Je[2], e[0] * Je[1] - e[1] * Je[0]]
    # G(e) = hat(e) J - J hat(e) - hat(J e), row norms
    H = [[arb(0), -e[2], e[1]], [e[2], arb(0), -e[0]], [-e[1], e[0], arb(0)]]
    HJe = [[arb(0), -Je[2], Je[1]], [Je[2], arb(0), -Je[0]], [-Je[1], Je[0], arb(0)]]
    G = [[sum((H[i][k] * Jm[k][j] - Jm[i][k] * H[k][j] for k in range(3)), arb(0)) - HJe[i][j] for j in range(3)]
         for i in range(3)]
    gnorm = [sum((G[i][j] * G[i][j] for j in range(3)), arb(0)).sqrt() for i in range(3)]
    pieces = [(arb(0), ts, alpha, lambda t: v0 + alpha * t), (ts, T, -alpha, lambda t: alpha * (T - t)),
              (T, None, arb(0), lambda t: arb(0))]
    cs, gs = [], []
    for w0, w1 in windows[:, :2]:
        c_up, g_up = [arb(0)] * 3, [arb(0)] * 3
        for start, end, acc, rate in pieces:
            lo = max(float(w0), I.lo(start))
            hi = float(w1) if end is None else min(float(w1), I.hi(end))
            if lo > hi:
                continue
            # phi' is affine on the piece: its range is the hull of its values at the two ends (a ball
            # over the whole span would carry arb's 30-bit radius, ~1e-9 of the span)
            ends = (rate(arb(lo)), rate(arb(hi)))
            r_lo, r_hi = min(I.lo(x) for x in ends), max(I.hi(x) for x in ends)
            rmax = max(abs(r_lo), abs(r_hi))
            smax = arb(rmax) * arb(rmax)
            smin = arb(0) if r_lo <= 0 <= r_hi else arb(min(abs(r_lo), abs(r_hi))) ** 2
            for i in range(3):
                top = max(I.hi(abs(q[i] * smin + acc * Je[i])), I.hi(abs(q[i] * smax + acc * Je[i])))
                c_up[i] = arb(max(I.hi(c_up[i]), top))
                g_up[i] = arb(max(I.hi(g_up[i]), I.hi(arb(rmax) * gnorm[i])))
        cs.append(c_up)
        gs.append(g_up)
    return conds, cs, gs, vp, alpha


def _decay_upper(I: _Arb, r0, design, rhos: dict, switched: bool, times) -> list:
    """Upper bounds ``(V(t_k), degree)`` of ``||xi(t_k)||_d`` from Theorem 3's inequality with the
    certified rho lower bounds (``homatt.design.set_bounds.decay_bound``): for mu < 0,
    ``V(t) <= max(0, r0^-mu + mu rho t)^(-1/mu)``; for Corollary 2 from r0 > 1 the outer degree
    until ``t1 = (1 - r0^-mu1)/(mu1 rho1)`` (rho1 lower: the latest possible switch), then the
    inner degree from 1."""
    arb = I.arb

    def inner(V0, mu, rho, elapsed):
        m = I.num(mu)
        X = I.hi(V0 ** (-m) + m * arb(I.lo(rho)) * arb(max(0.0, I.lo(elapsed))))  # less elapsed: larger V
        return arb(0) if X <= 0 else arb(X) ** (-1 / m)

    out = []
    if switched:
        m1, rho1 = I.num(design.mu1), arb(I.lo(rhos["mu1"]))
        t1 = I.hi((1 - r0 ** (-m1)) / (m1 * rho1))
        for t in times:
            if t < t1:
                out.append((arb(I.hi((r0 ** (-m1) + m1 * rho1 * I.num(t)) ** (-1 / m1))), design.mu1))
            else:
                out.append((inner(arb(1), design.mu2, rhos["mu2"], I.num(t) - arb(t1)), design.mu2))
        return out
    mu, rho = (design.mu2, rhos["mu2"]) if hasattr(design, "mu2") else (design.mu, rhos["mu"])
    if mu >= 0:
        return [(r0, mu) for _ in times]
    return [(inner(r0, mu, rho, I.num(t)), mu) for t in times]


def _hat_row(J: np.ndarray, i: int) -> np.ndarray:
    """``hat(e_i) J``: ``e_i . (w x J w) = -w^T hat(e_i) J w``."""
    e = np.zeros(3)
    e[i] = 1.0
    H = np.array([[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]])
    return H @ J


def certify_integral_chain(design, rho_claimed: float | None = None) -> Certificate:
    """The homogeneous PID's chain inequalities (``docs/integral.md``) in interval arithmetic: the
    PID stabilises the chain (``ki, kp, kd > 0``, ``kd kp > ki``), ``P > 0``, ``P G + G P > 0`` (the
    dilation is monotone) and a certified lower bound of the chain's rate, the smallest eigenvalue
    of the pencil ``(-(P A_cl + A_cl^T P), P G + G P)``, so that along the *linear chain*
    ``d||eta||_d/dt <= -rho ||eta||_d^{1+mu}``; with ``rho_claimed`` (a saved design's), also that
    the claim does not exceed the certified bound.  It certifies the chain, not the attitude
    system (``J_r^{-1}(theta_e) != I``, the disturbance's equilibrium): see ``docs/integral.md``."""
    I = _Arb()
    cert = Certificate()
    ki, kp, kd = (I.num(v) for v in (design.ki, design.kp, design.kd))
    conds = cert.conditions
    for name, v in (("ki", ki), ("kp", kp), ("kd", kd)):
        conds.append(_condition(f"{name}_positive", f"{name} > 0", v, 0.0, v > 0, I))
    routh = kd * kp - ki
    conds.append(_condition("routh", "kd kp > ki (the PID stabilises the chain s^3 + kd s^2 + kp s + ki)", routh, 0.0,
                            routh > 0, I))
    A, B = integral_chain()
    K = np.hstack([-design.ki * np.eye(3), -design.kp * np.eye(3), -design.kd * np.eye(3)])
    Pm, Gm = I.matrix(design.P), I.matrix(design.G)
    Acl = I.matrix(A) + I.matrix(B) * I.matrix(K)
    ok, piv = I.positive_definite(Pm)
    conds.append(_condition("P_positive_definite", "P > 0 (interval Cholesky: smallest pivot)", piv, 0.0, ok, I))
    N = Pm * Gm + Gm.transpose() * Pm
    ok, piv = I.positive_definite(N)
    conds.append(_condition("dilation_monotone", "P G + G P > 0 (the canonical norm's dilation is monotone)", piv, 0.0,
                            ok, I))
    M = -(Pm * Acl + Acl.transpose() * Pm)
    ok, rho = I.lam_min_lower(M, N)  # the candidate from the enclosure itself: a file rechecks to the same bound
    conds.append({"name": "chain_rate", "statement": "rho <= lambda_min(-(P A_cl + A_cl^T P), P G + G P): the norm "
                  "decreases along the linear chain", "interval": [rho, rho], "bound": 0.0,
                  "passed": bool(ok and rho > 0)})
    cert.rho = {"chain": rho if ok else 0.0}
    if rho_claimed is not None:
        conds.append({"name": "claimed_rate", "statement": f"the saved rho = {rho_claimed!r} is at most the certified bound",
                      "interval": [float(rho_claimed), float(rho_claimed)], "bound": rho,
                      "passed": bool(ok and float(rho_claimed) <= rho)})
    return cert
