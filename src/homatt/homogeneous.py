"""Linear dilations, the canonical homogeneous norm, its gradient and the homogeneous projector.

Paper Section 3.1: a linear dilation ``d(s) = expm(s G)`` with an anti-Hurwitz generator ``G``
(eq. (2)) is monotone with respect to ``||x||_P = sqrt(x^T P x)`` when ``P > 0`` and
``P G + G^T P > 0`` (eq. (3)).  The canonical homogeneous norm (Definition 1) is
``||x||_d = e^{s}`` where ``||d(-s) x||_P = 1``; its gradient is eq. (4) and the
projector on the unit sphere is ``pi_d(x) = d(-ln||x||_d) x``.

Solver
------
``h(s) = ln ||d(-s) x||_P^2`` is strictly decreasing with ``-h'(s)`` in ``[lambda_min,
lambda_max]`` of the pencil ``(P G + G^T P, P)``.  One evaluation at a first guess ``s0``
therefore gives a *proven* bracket of the root, ``s0 + h(s0) / [lambda_max, lambda_min]``; a
safeguarded Halley/Newton iteration (bisection whenever a step leaves the bracket or fails to
halve the previous step, as in ``rtsafe``) converges in 1-6 steps and never takes more than
``MAX_ITER`` (enough bisections to shrink any bracket to machine precision).

For a diagonal generator (the attitude generator ``G_d = diag((1 - mu) I_3, I_3)`` and every
weighted dilation) the solver is the compiled :func:`norm_solve`, in log space: each block ``b`` of
equal weights is scaled by its own ``m_b = max|x_b|`` and the root is written ``s = sigma + delta``
with ``sigma = max_b ln(m_b)/g_b``, so Newton solves for an O(1) ``delta`` and nothing overflows or
underflows for any ``|x|`` in float64.  A non-diagonal generator has no compiled solver (numba has
no matrix exponential): the same safeguarded iteration runs in NumPy with ``scipy.linalg.expm``
and is limited to ``|s| * max Re eig(G) < ~700``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import scipy.linalg

from ._jit import jit, run_chunked
from .so3 import as_float_array

__all__ = ["Dilation", "HomogeneousNorm", "SwitchedNorm", "NormTables", "LyapunovRecord",
           "validate_spd", "norm_solve", "warm_start", "lyapunov_value", "norm_work_size"]

_EPS = float(np.finfo(np.float64).eps)
TOLERANCE = 4.0 * _EPS
MAX_ITER = 200
_CHUNK = 1 << 14


def _as_square(M, name: str) -> np.ndarray:
    A = as_float_array(M, name, copy=True)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty square matrix, got shape {A.shape}")
    if not np.isfinite(A).all():
        raise ValueError(f"{name} contains NaN or inf")
    return A


def validate_spd(M, name: str = "P") -> np.ndarray:
    """Return ``M`` symmetrised if it is symmetric positive definite; else raise ``ValueError``."""
    A = _as_square(M, name)
    asym = np.abs(A - A.T).max()
    if asym > 1e-12 * max(1.0, np.abs(A).max()):
        raise ValueError(f"{name} must be symmetric (max |{name} - {name}^T| = {asym:.3g})")
    A = 0.5 * (A + A.T)
    lam = np.linalg.eigvalsh(A)
    if lam[0] <= 0.0:
        raise ValueError(f"{name} must be positive definite (smallest eigenvalue {lam[0]:.6g} <= 0)")
    return A


class Dilation:
    """Linear dilation ``d(s) = expm(s G)`` (paper eq. (2)); ``G`` must be anti-Hurwitz.

    A diagonal ``G`` (weighted dilation) takes the exact path ``d(s) = diag(e^{g_i s})``.
    """

    def __init__(self, generator):
        G = _as_square(generator, "G")
        eig = np.linalg.eigvals(G)
        if eig.real.min() <= 0.0:
            raise ValueError(
                "G must be anti-Hurwitz (every eigenvalue with positive real part); "
                f"found an eigenvalue with real part {eig.real.min():.6g}"
            )
        self.generator = G
        self.generator.setflags(write=False)
        self.n = G.shape[0]
        self.is_diagonal = bool(np.all(G - np.diag(np.diag(G)) == 0.0))
        self.weights = np.diag(G).copy() if self.is_diagonal else None

    def __repr__(self) -> str:
        return f"Dilation(G={self.generator.tolist()})"

    def matrix(self, s) -> np.ndarray:
        """``d(s) = expm(s G)`` for ``s`` of any shape -> ``s.shape + (n, n)``."""
        s = np.asarray(s, dtype=np.float64)
        if self.is_diagonal:
            out = np.zeros(s.shape + (self.n, self.n))
            idx = np.arange(self.n)
            out[..., idx, idx] = np.exp(s[..., None] * self.weights)
            return out
        return scipy.linalg.expm(s[..., None, None] * self.generator)

    def apply(self, s, x) -> np.ndarray:
        """``d(s) x``, broadcasting ``s (...)`` against ``x (..., n)``.

        For a diagonal generator the factors ``e^{g_i s}`` are formed as ``exp(g_i s)`` and
        products that overflow only in the intermediate (tiny x, huge s) are kept representable
        by scaling ``x`` first."""
        s = np.asarray(s, dtype=np.float64)
        x = np.asarray(x, dtype=np.float64)
        if self.is_diagonal:
            with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
                e = s[..., None] * self.weights
                f = np.exp(e)
                # where e^{g s} alone over- or underflows, combine in log space
                logs = np.where(x == 0.0, 0.0, np.sign(x) * np.exp(np.log(np.abs(x)) + e))
                return np.where((f > 0.0) & np.isfinite(f), x * f, logs)
        return np.einsum("...ij,...j->...i", self.matrix(s), x)

    def is_monotone(self, P) -> bool:
        """True if ``P > 0`` and ``P G + G^T P > 0`` (eq. (3))."""
        try:
            P = validate_spd(P)
        except ValueError:
            return False
        if P.shape != self.generator.shape:
            return False
        M = P @ self.generator + self.generator.T @ P
        return bool(np.linalg.eigvalsh(0.5 * (M + M.T))[0] > 0.0)


# ============================================================================== records
class NormTables(NamedTuple):
    """What the compiled solver needs of a canonical norm with a diagonal generator.

    ``block_of[i]``: block of coordinate i (blocks: coordinates of equal weight),
    ``weights[b]``: weight ``g_b`` of block b, the slope bounds of ``h(s)``, and the nonzero terms
    of ``x^T P x = sum_t coef_t x_{i_t} x_{j_t}`` (``i_t <= j_t``, off-diagonal coefficients
    doubled): ``terms[:, t] = (i_t, j_t, pair_t)`` with ``pair_t = b(i_t) nb + b(j_t)`` the block
    pair the term adds to.  (Few fields: every field is passed along in compiled calls.)"""

    block_of: np.ndarray
    weights: np.ndarray
    slope_lo: float
    slope_hi: float
    terms: np.ndarray
    coef: np.ndarray


class LyapunovRecord(NamedTuple):
    """A Lyapunov function the engine monitors: a canonical norm, or Corollary 2's switched
    norm (``outer`` where ``x^T P x >= 1``, ``inner`` inside)."""

    inner: NormTables
    outer: NormTables
    switched: bool


def norm_work_size(tables: NormTables) -> int:
    """Length of the ``work`` array :func:`norm_solve` needs (``work[0:3]``: the warm start)."""
    nb = len(tables.weights)
    return _WARM + 3 * nb + nb * nb


# ======================================================================= compiled solver
#: slots ``work[0:_WARM]``: this caller's last results ``ln ||x||_d`` (newest first; NaN: none)
_WARM = 3
#: the linear extrapolation is used while the last two results differ by less than this ...
_SMOOTH_STEP = 1e-3
#: ... and the quadratic one while their second difference is below this fraction of the first
_SMOOTH_CURVATURE = 0.25


@jit(hot=True)
def warm_start(s1, s2, s3):
    """The solver's first guess from the last three roots ``s1`` (newest), ``s2``, ``s3`` of one
    caller: their quadratic extrapolation ``3 s1 - 3 s2 + s3`` where they lie on a smooth curve
    (second difference below a quarter of the first: along a trajectory sampled at ``dt`` the
    error is ``O(dt^3)``, below the solver's one-step threshold, so one evaluation suffices),
    else the linear one ``2 s1 - s2`` where the last two are within 1e-3, else ``s1`` (noisy
    arguments: a random walk's best guess), or NaN (none: the solver starts from the data).
    The bracket is proven at the guess, so the guess changes the iteration count, not the root."""
    if not (math.isfinite(s1) and math.isfinite(s2)):
        return s1
    d1 = s1 - s2
    if math.isfinite(s3) and abs(d1 - (s2 - s3)) <= _SMOOTH_CURVATURE * abs(d1):
        return 3.0 * d1 + s3
    return s1 + d1 if abs(d1) < _SMOOTH_STEP else s1


# The direct scaling (no per-block logarithms) is used while every nonzero block maximum lies in
# [1e-50, 1e50] and the warm start in (-40, 40): then no exponential of the iteration leaves
# float64's range (weights of a few units); anything else takes the log-space scaling.
_DIRECT_RANGE = 1e50
_DIRECT_HINT = 40.0


@jit(hot=True)
def _evaluate(delta, ell, z, A, g, nb, normalise):
    """``(h, h', h'')`` at ``delta`` of ``h = ln sum_{b <= b'} A_bb' e^{ell_b + ell_b' - (g_b + g_b') delta}``;
    leaves ``z_b = e^{ell_b - g_b delta - F}`` (``F`` the largest exponent if ``normalise``, else 0)."""
    F = 0.0
    for b in range(nb):
        z[b] = ell[b] - g[b] * delta
    if normalise:
        F = -math.inf
        for b in range(nb):
            if z[b] > F:
                F = z[b]
    for b in range(nb):
        z[b] = math.exp(z[b] - F)
    q = 0.0
    dq = 0.0
    d2q = 0.0
    for b in range(nb):
        for c in range(b, nb):
            a = A[b * nb + c]
            if a != 0.0:
                w = g[b] + g[c]
                term = a * z[b] * z[c]
                q += term
                dq -= w * term
                d2q += w * w * term
    inv_q = 1.0 / q
    slope = dq * inv_q
    return 2.0 * F + math.log(q), slope, d2q * inv_q - slope * slope


@jit(hot=True)
def _coefficients(T, x, y, m, A, nb, scaled):
    """``A_bb'`` of ``q`` in the block-scaled coordinates ``y_i = x_i / m_b`` (``m_b = 1`` unscaled),
    ``y`` left holding those coordinates."""
    n = x.shape[0]
    block_of = T.block_of
    for i in range(n):
        mb = m[block_of[i]]
        y[i] = (x[i] / mb if mb > 0.0 else 0.0) if scaled else x[i]
    for k in range(nb * nb):
        A[k] = 0.0
    terms = T.terms
    coef = T.coef
    for t in range(coef.shape[0]):
        A[terms[2, t]] += coef[t] * y[terms[0, t]] * y[terms[1, t]]


@jit(hot=True)
def _iterate(T, delta, ell, z, A, g, nb, normalise):
    """Safeguarded Halley/Newton from ``delta`` (see :func:`norm_solve`).  Returns ``(root, last
    evaluated point)``, or NaNs if an evaluation left float64's range (direct scaling only)."""
    h, dh, d2h = _evaluate(delta, ell, z, A, g, nb, normalise)
    evaluated = delta
    if not (math.isfinite(h) and math.isfinite(dh) and math.isfinite(d2h)):
        return math.nan, math.nan
    r_near = h / (T.slope_hi * (1.0 + 1e-9))
    r_far = h / (T.slope_lo * (1.0 - 1e-9))
    lo = delta + min(r_near, r_far)
    hi = delta + max(r_near, r_far)
    step_old = math.inf
    if h == 0.0:
        return delta, evaluated
    for _ in range(MAX_ITER):
        denom = 2.0 * dh * dh - h * d2h
        # Halley's step where its correction keeps it within 2x of Newton's, else Newton's
        halley = denom > dh * dh
        step = -2.0 * h * dh / denom if halley else -h / dh
        trial = delta + step
        bisect = trial < lo or trial > hi or abs(step) > 0.5 * abs(step_old)
        if bisect:
            trial = 0.5 * (lo + hi)
        step = trial - delta
        delta = trial
        if abs(step) <= TOLERANCE * (1.0 + abs(trial)):
            break
        if not bisect and abs(step) <= (1e-6 if halley else 1e-9):
            break
        h, dh, d2h = _evaluate(delta, ell, z, A, g, nb, normalise)
        evaluated = delta
        if not (math.isfinite(h) and math.isfinite(dh) and math.isfinite(d2h)):
            return math.nan, math.nan
        if h == 0.0:
            break
        if h > 0.0:
            lo = delta
        else:
            hi = delta
        step_old = step
    return delta, evaluated


@jit
def norm_solve(T, x, y, work):
    """Canonical homogeneous norm of ``x`` for a diagonal generator (tables ``T``).

    Returns ``(ln ||x||_d, ||x||_d)`` and writes ``y <- pi_d(x)`` (zeros at ``x = 0``, where the
    result is ``(-inf, 0)``).  ``work`` (length :func:`norm_work_size`): ``work[0:3]`` hold the
    last three results of this caller (NaN: none), from which :func:`warm_start` extrapolates the
    first guess.  The bracket is proven from the evaluation at the guess, so the warm start
    changes the iteration count, not the root.

    Stopping: a Halley step below ``1e-6`` in ``delta`` leaves an error below ``~10 * 1e-18`` (its
    error is ``K e^3`` with ``K`` bounded by the squared largest weight, ``h`` being a log-sum-exp
    of slope in ``[-slope_hi, -slope_lo]``), a Newton step below ``1e-9`` likewise; otherwise the
    iteration runs until a step falls below 4 ulp.
    """
    n = x.shape[0]
    g = T.weights
    nb = g.shape[0]
    block_of = T.block_of
    m = work[_WARM:_WARM + nb]
    ell = work[_WARM + nb:_WARM + 2 * nb]
    z = work[_WARM + 2 * nb:_WARM + 3 * nb]
    A = work[_WARM + 3 * nb:_WARM + 3 * nb + nb * nb]
    for b in range(nb):
        m[b] = 0.0
    for i in range(n):
        v = abs(x[i])
        b = block_of[i]
        if v > m[b]:
            m[b] = v
    direct = True
    empty = True
    for b in range(nb):
        if m[b] > 0.0:
            empty = False
            if not (1.0 / _DIRECT_RANGE < m[b] < _DIRECT_RANGE):
                direct = False
    if empty:
        for i in range(n):
            y[i] = 0.0
        return -math.inf, 0.0
    guess = warm_start(work[0], work[1], work[2])
    direct = direct and math.isfinite(guess) and abs(guess) < _DIRECT_HINT
    sigma = 0.0
    delta = math.nan
    evaluated = math.nan
    if direct:  # unscaled coordinates, delta = s
        for b in range(nb):
            ell[b] = 0.0
            m[b] = 1.0 if m[b] > 0.0 else 0.0
        _coefficients(T, x, y, m, A, nb, False)
        delta, evaluated = _iterate(T, guess, ell, z, A, g, nb, False)
        direct = math.isfinite(delta)
        if not direct:  # restore the block maxima for the scaled path
            for b in range(nb):
                m[b] = 0.0
            for i in range(n):
                v = abs(x[i])
                if v > m[block_of[i]]:
                    m[block_of[i]] = v
    if not direct:  # log space: s = sigma + delta, sigma = max_b ln(m_b)/g_b
        sigma = -math.inf
        for b in range(nb):
            if m[b] > 0.0:
                ell[b] = math.log(m[b])
                if ell[b] / g[b] > sigma:
                    sigma = ell[b] / g[b]
            else:
                ell[b] = -math.inf
        for b in range(nb):  # the block that attains sigma gets ell_b = 0 exactly
            if m[b] > 0.0:
                ell[b] = 0.0 if ell[b] / g[b] == sigma else ell[b] - g[b] * sigma
        _coefficients(T, x, y, m, A, nb, True)
        if math.isfinite(guess):
            delta = guess - sigma
        else:  # the largest root of a diagonal term alone
            delta = -math.inf
            for b in range(nb):
                a = A[b * nb + b]
                if a > 0.0:
                    d = (2.0 * ell[b] + math.log(a)) / (2.0 * g[b])
                    if d > delta:
                        delta = d
        delta, evaluated = _iterate(T, delta, ell, z, A, g, nb, True)
    s = sigma + delta
    work[2] = work[1]
    work[1] = work[0]
    work[0] = s
    if abs(s) < 30.0:
        r = math.exp(s)
    else:  # e^s would inherit the rounding of s itself (~|s| eps): use m_b^(1/g_b) e^delta
        ref = 0.0
        for b in range(nb):
            if m[b] > 0.0:
                p = m[b] ** (1.0 / g[b])
                if p > ref:
                    ref = p
        r = ref * math.exp(delta) if ref < math.inf else math.exp(s)
    # the projection y_i <- y_i e^{ell_b - g_b delta}; in direct scaling z_b = e^{-g_b evaluated}
    # is at hand, corrected by its Taylor series for the last step (below 1e-6: error < 1e-24)
    step = delta - evaluated
    for b in range(nb):
        if m[b] == 0.0:
            z[b] = 0.0
        elif direct and abs(step) < 1e-6:
            e = -g[b] * step
            z[b] *= 1.0 + e * (1.0 + e * (0.5 + e / 6.0))
        else:
            z[b] = math.exp(ell[b] - g[b] * delta)
    for i in range(n):
        y[i] *= z[block_of[i]]
    return s, r


@jit(hot=True)
def quadratic_form(T, x):
    """``x^T P x`` from the terms of the tables ``T``."""
    terms = T.terms
    coef = T.coef
    q = 0.0
    for t in range(coef.shape[0]):
        q += coef[t] * x[terms[0, t]] * x[terms[1, t]]
    return q


@jit
def lyapunov_value(L, x, y, work):
    """``V(x)`` of a :class:`LyapunovRecord` (``y``, ``work``: as for :func:`norm_solve`)."""
    if L.switched and quadratic_form(L.inner, x) >= 1.0:
        return norm_solve(L.outer, x, y, work)[1]
    return norm_solve(L.inner, x, y, work)[1]


@jit
def _solve_rows(T, X, S, Rn, Y, work):
    for k in range(X.shape[0]):
        for j in range(_WARM):
            work[j] = math.nan
        S[k], Rn[k] = norm_solve(T, X[k], Y[k], work)


@jit
def _lyapunov_rows(L, X, V, y, work):
    for k in range(X.shape[0]):
        for j in range(_WARM):
            work[j] = math.nan
        V[k] = lyapunov_value(L, X[k], y, work)


def _tables(weights: np.ndarray, P: np.ndarray, slopes) -> NormTables:
    values: list = []
    for g in weights.tolist():
        if g not in values:
            values.append(g)
    block_of = np.array([values.index(g) for g in weights.tolist()], dtype=np.int64)
    nb = len(values)
    terms = [(i, j, (1.0 if i == j else 2.0) * P[i, j],
              min(block_of[i], block_of[j]) * nb + max(block_of[i], block_of[j]))
             for i in range(len(P)) for j in range(i, len(P)) if P[i, j] != 0.0]
    ti, tj, tc, tp = (np.array(col) for col in zip(*terms))
    return NormTables(block_of, np.array(values, dtype=np.float64), float(slopes[0]), float(slopes[1]),
                      np.ascontiguousarray(np.stack([ti, tj, tp]).astype(np.int64)), tc.astype(np.float64))


class HomogeneousNorm:
    """Canonical homogeneous norm ``||x||_d`` induced by ``||x||_P`` (paper Definition 1).

    Parameters
    ----------
    generator : (n, n) array or :class:`Dilation`
        Anti-Hurwitz generator ``G`` of ``d(s) = expm(s G)``.
    P : (n, n) array
        Symmetric positive definite with ``P G + G^T P > 0`` (eq. (3)); otherwise
        ``ValueError``.

    Notes
    -----
    All methods take ``x`` of shape ``(..., n)`` and are vectorised over the leading dimensions.
    Relative error <= 1e-13 for ``|x|`` from 1e-200 to 1e200.
    """

    def __init__(self, generator, P):
        self.dilation = generator if isinstance(generator, Dilation) else Dilation(generator)
        G = self.dilation.generator
        P = validate_spd(P, "P")
        if P.shape != G.shape:
            raise ValueError(f"P has shape {P.shape} but G has shape {G.shape}")
        M = P @ G + G.T @ P
        # slopes of h(s) = ln||d(-s)x||_P^2: eigenvalues of the pencil (P G + G^T P, P)
        lam = scipy.linalg.eigh(0.5 * (M + M.T), P, eigvals_only=True)
        if lam[0] <= 0.0:
            raise ValueError(
                "the dilation is not monotone for this P: P G + G^T P must be positive definite "
                f"(smallest generalised eigenvalue {lam[0]:.6g} <= 0), eq. (3)"
            )
        self.P = P
        self.P.setflags(write=False)
        self.n = G.shape[0]
        self.slope_bounds = (float(lam[0]), float(lam[-1]))
        self.tables = _tables(self.dilation.weights, P, self.slope_bounds) if self.dilation.is_diagonal else None

    @property
    def generator(self) -> np.ndarray:
        """The dilation's generator G_d (n, n)."""
        return self.dilation.generator

    def __repr__(self) -> str:
        return f"HomogeneousNorm(G={self.generator.tolist()}, P={self.P.tolist()})"

    def lyapunov_record(self) -> LyapunovRecord:
        """This norm as the engine's monitored Lyapunov function (diagonal generators only)."""
        if self.tables is None:
            raise ValueError("the compiled engine monitors norms with a diagonal generator only")
        return LyapunovRecord(self.tables, self.tables, False)

    def monitor_record(self) -> LyapunovRecord:
        """This norm as a :class:`homatt.loop.parts.Monitor` (the record of :meth:`lyapunov_record`)."""
        return self.lyapunov_record()

    def monitor_work_size(self) -> int:
        """Doubles of per-trajectory warm start the engine keeps for this monitor."""
        return norm_work_size(self.lyapunov_record().inner)

    # ---------------------------------------------------------------- validation
    def _check(self, x) -> np.ndarray:
        x = as_float_array(x, "x")
        if x.ndim == 0 or x.shape[-1] != self.n:
            raise ValueError(f"x must have shape (..., {self.n}), got {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("x contains NaN or inf")
        return x

    # ---------------------------------------------------------------- core (unchecked)
    def solve(self, x: np.ndarray, projection: bool = True):
        """``(ln ||x||_d, ||x||_d, pi_d(x))`` without input checks; ``(-inf, 0, 0)`` at ``x = 0``.

        The one solver behind every public method (compiled for diagonal generators)."""
        x = np.asarray(x, dtype=np.float64)
        if self.tables is None:
            s, y = self._general_solve(x)
            with np.errstate(over="ignore"):
                return s, np.exp(s), (y if projection else None)
        X = np.ascontiguousarray(x.reshape(-1, self.n))
        S = np.empty(len(X))
        Rn = np.empty(len(X))
        Y = np.empty_like(X)
        size = norm_work_size(self.tables)

        def run(a, b):
            _solve_rows(self.tables, X[a:b], S[a:b], Rn[a:b], Y[a:b], np.empty(size))

        run_chunked(run, len(X), _CHUNK)
        shape = x.shape[:-1]
        return S.reshape(shape), Rn.reshape(shape), (Y.reshape(x.shape) if projection else None)

    def _general_solve(self, x: np.ndarray):
        """Non-diagonal generator: safeguarded Newton on ``s`` with ``scipy.linalg.expm``."""
        shape = x.shape
        X = x.reshape(-1, self.n)
        m = np.abs(X).max(axis=-1)
        zero = m == 0.0
        Xs = X / np.where(zero, 1.0, m)[:, None]
        Xs[zero, 0] = 1.0
        logm = np.log(np.where(zero, 1.0, m))
        G = self.generator
        M = self.P @ G + G.T @ self.P
        lo_slope, hi_slope = self.slope_bounds

        def evaluate(s):
            Y = np.einsum("kij,kj->ki", scipy.linalg.expm(-s[:, None, None] * G), Xs)
            my = np.abs(Y).max(axis=-1)
            if not np.isfinite(my).all() or (my == 0.0).any():
                raise ValueError(
                    "d(-s) x is not representable for this non-diagonal generator "
                    "(|s| * max Re eig(G) beyond ~700); use a diagonal generator"
                )
            Y = Y / my[:, None]
            q = np.einsum("ki,ij,kj->k", Y, self.P, Y)
            dq = -np.einsum("ki,ij,kj->k", Y, M, Y)
            d2q = np.einsum("ki,ij,kj->k", Y, G.T @ M + M @ G, Y)
            slope = dq / q
            return 2.0 * logm + 2.0 * np.log(my) + np.log(q), slope, d2q / q - slope * slope

        s = np.zeros(len(X))
        h, dh, d2h = evaluate(s)
        lo = s + np.minimum(h / (hi_slope * (1 + 1e-9)), h / (lo_slope * (1 - 1e-9)))
        hi = s + np.maximum(h / (hi_slope * (1 + 1e-9)), h / (lo_slope * (1 - 1e-9)))
        step_old = np.full(len(X), np.inf)
        done = h == 0.0
        for _ in range(MAX_ITER):
            step = -h / dh
            trial = s + step
            bisect = (trial < lo) | (trial > hi) | (np.abs(step) > 0.5 * np.abs(step_old))
            trial = np.where(done, s, np.where(bisect, 0.5 * (lo + hi), trial))
            step = trial - s
            done |= np.abs(step) <= TOLERANCE * (1.0 + np.abs(trial))
            s = trial
            if done.all():
                break
            h, dh, d2h = evaluate(s)
            done |= h == 0.0
            lo = np.where(h > 0.0, s, lo)
            hi = np.where(h > 0.0, hi, s)
            step_old = step
        Y = np.einsum("kij,kj->ki", scipy.linalg.expm(-s[:, None, None] * G), Xs) * np.exp(logm)[:, None]
        s = np.where(zero, -np.inf, s)
        Y[zero] = 0.0
        return s.reshape(shape[:-1]), Y.reshape(shape)

    # ---------------------------------------------------------------- public API
    def log_norm(self, x) -> np.ndarray:
        """``ln ||x||_d`` (``-inf`` at 0): representable even where ``||x||_d`` overflows."""
        return self.solve(self._check(x), projection=False)[0]

    def __call__(self, x):
        """Canonical homogeneous norm ``||x||_d`` (Definition 1); exactly 0 at ``x = 0`` only."""
        return self.solve(self._check(x), projection=False)[1]

    def project(self, x) -> np.ndarray:
        """Homogeneous projector ``pi_d(x) = d(-ln||x||_d) x`` onto the unit sphere ``||y||_P = 1``."""
        x = self._check(x)
        s, _, y = self.solve(x)
        if np.isneginf(s).any():
            raise ValueError("pi_d(x) is undefined at x = 0")
        return y

    def gradient(self, x) -> np.ndarray:
        """Gradient of ``||x||_d``, eq. (4): ``||x||_d y^T P d(-s) / (y^T P G y)``,
        ``y = pi_d(x)``, ``s = ln||x||_d``.  Undefined (``ValueError``) at ``x = 0``."""
        x = self._check(x)
        s, r, y = self.solve(x)
        if np.isneginf(s).any():
            raise ValueError("the homogeneous norm is not differentiable at x = 0")
        Py = y @ self.P
        denom = np.einsum("...i,...i->...", Py, y @ self.generator.T)
        if self.dilation.is_diagonal:
            # ||x||_d e^{-g_i s} = e^{(1 - g_i) s}: no overflow of the two factors separately
            with np.errstate(over="ignore"):
                scale = np.exp(np.asarray(s)[..., None] * (1.0 - self.dilation.weights))
            return scale * Py / denom[..., None]
        D = self.dilation.matrix(-np.asarray(s))
        return np.asarray(r)[..., None] * np.einsum("...i,...ij->...j", Py, D) / denom[..., None]

    def dilate(self, s, x) -> np.ndarray:
        """``d(s) x``; ``||d(s) x||_d = e^s ||x||_d`` (homogeneity of the canonical norm)."""
        s = as_float_array(s, "s")
        if not np.isfinite(s).all():
            raise ValueError("s contains NaN or inf")
        return self.dilation.apply(s, self._check(x))


class SwitchedNorm:
    """Lyapunov function of Corollary 2: ``||xi||_{d1}`` where ``xi^T P xi >= 1``, ``||xi||_{d2}``
    inside.  Both equal 1 on ``xi^T P xi = 1``, so it is continuous; it is what u_fxt decreases."""

    def __init__(self, inner: HomogeneousNorm, outer: HomogeneousNorm):
        if not np.array_equal(inner.P, outer.P):
            raise ValueError("the two norms of Corollary 2 share P")
        if inner.tables is None or outer.tables is None:
            raise ValueError("the switched norm needs diagonal generators")
        self.inner, self.outer, self.P = inner, outer, inner.P
        self.n = inner.n

    def lyapunov_record(self) -> LyapunovRecord:
        """The compiled record of the switched norm (for the engine's monitor)."""
        return LyapunovRecord(self.inner.tables, self.outer.tables, True)

    def monitor_record(self) -> LyapunovRecord:
        """This norm as a :class:`homatt.loop.parts.Monitor` (the record of :meth:`lyapunov_record`)."""
        return self.lyapunov_record()

    def monitor_work_size(self) -> int:
        """Doubles of per-trajectory warm start the engine keeps for this monitor."""
        return norm_work_size(self.inner.tables)

    def __call__(self, x):
        """The switched norm (compiled :func:`lyapunov_value`), batched."""
        return lyapunov_values(self.lyapunov_record(), self.inner._check(x))


def lyapunov_values(record: LyapunovRecord, X: np.ndarray) -> np.ndarray:
    """``V`` of a Lyapunov record on rows ``X (..., n)`` (compiled; for results and hosts)."""
    X = np.asarray(X, dtype=np.float64)
    flat = np.ascontiguousarray(X.reshape(-1, X.shape[-1]))
    V = np.empty(len(flat))
    size = norm_work_size(record.inner)

    def run(a, b):
        _lyapunov_rows(record, flat[a:b], V[a:b], np.empty(flat.shape[1]), np.empty(size))

    run_chunked(run, len(flat), _CHUNK)
    return V.reshape(X.shape[:-1])
