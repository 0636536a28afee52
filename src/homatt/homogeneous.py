"""Linear dilations, the canonical homogeneous norm, its gradient and the homogeneous projector.

Paper Section 3.1: a linear dilation ``d(s) = expm(s G)`` with an anti-Hurwitz generator ``G``
(eq. (dilation)) is monotone with respect to ``||x||_P = sqrt(x^T P x)`` when ``P > 0`` and
``P G + G^T P > 0`` (eq. (monoticity)).  The canonical homogeneous norm (Definition 1) is
``||x||_d = e^{s}`` where ``||d(-s) x||_P = 1``; its gradient is eq. (c_h_n_der) and the
projector on the unit sphere is ``pi_d(x) = d(-ln||x||_d) x``.

Solver
------
``h(s) = ln ||d(-s) x||_P^2`` is strictly decreasing with ``-h'(s)`` in
``[lambda_min, lambda_max]`` of the pencil ``(P G + G^T P, P)``.  One evaluation at a first
guess ``s0`` therefore gives a *proven* bracket of the root, ``s0 + h(s0) / [lambda_max,
lambda_min]``; a safeguarded Newton iteration (bisection whenever a Newton step leaves the
bracket or fails to halve the previous step, as in ``rtsafe``) converges in 3-6 steps and never
more than ``_MAX_ITER`` (enough bisections to shrink any bracket to machine precision).

Everything is done in log space, so there is no overflow or underflow for ``|x|`` anywhere in
float64: for a generator that is diagonal (the attitude case ``G_d = diag((1-mu) I_3, I_3)``
and every weighted dilation) each block ``b`` is scaled by its own ``m_b = max|x_b|`` and the
root is written ``s = sigma + delta`` with ``sigma = max_b ln(m_b)/g_b``, so that Newton solves
for an O(1) ``delta``.  A general (non-diagonal) generator uses ``scipy.linalg.expm`` inside the
same Newton driver and is limited to ``|s| * max Re eig(G) < ~700``.

For a single vector (``x.ndim == 1``) with a diagonal generator the same kernel runs on Python
floats (see :mod:`homatt._namespace`), which keeps a call near 10 microseconds.
"""

from __future__ import annotations

import concurrent.futures
import math
import os
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from . import _kernels
from ._namespace import NUMPY, NUMPY_ERRSTATE, SCALAR
from .so3 import as_float_array

__all__ = ["Dilation", "HomogeneousNorm", "validate_spd"]

_EPS = np.finfo(np.float64).eps
_TOL = 4.0 * _EPS
_MAX_ITER = 200


def _as_square(M, name: str) -> np.ndarray:
    A = as_float_array(M, name, copy=True)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty square matrix, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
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
        raise ValueError(
            f"{name} must be positive definite (smallest eigenvalue {lam[0]:.6g} <= 0)"
        )
    return A


class Dilation:
    """Linear dilation ``d(s) = expm(s G)`` (paper eq. (dilation)); ``G`` must be anti-Hurwitz.

    A diagonal ``G`` (weighted dilation; block-scalar generators such as
    ``G_d = diag((1 - mu) I_3, I_3)``) takes an exact fast path ``d(s) = diag(e^{g_i s})``.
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
        off = G - np.diag(np.diag(G))
        self.is_diagonal = bool(np.all(off == 0.0))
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
        """``d(s) x``, broadcasting ``s (...)`` against ``x (..., n)``."""
        s = np.asarray(s, dtype=np.float64)
        x = np.asarray(x, dtype=np.float64)
        if self.is_diagonal:
            return x * np.exp(s[..., None] * self.weights)
        return np.einsum("...ij,...j->...i", self.matrix(s), x)

    def is_monotone(self, P) -> bool:
        """True if ``P > 0`` and ``P G + G^T P > 0`` (eq. (monoticity))."""
        try:
            P = validate_spd(P)
        except ValueError:
            return False
        if P.shape != self.generator.shape:
            return False
        M = P @ self.generator + self.generator.T @ P
        return bool(np.linalg.eigvalsh(0.5 * (M + M.T))[0] > 0.0)


@dataclass(frozen=True)
class _BlockLayout:
    """Structure of a diagonal generator: blocks of equal weights and the terms of q(s)."""

    blocks: tuple  # tuple of index tuples
    weights: tuple  # weight g_b of each block
    terms: tuple  # (b, b', ((i, j, coef), ...)) for b <= b'


def _block_layout(weights: np.ndarray, P: np.ndarray) -> _BlockLayout:
    values = []
    for g in weights.tolist():
        if g not in values:
            values.append(g)
    blocks = tuple(tuple(i for i, g in enumerate(weights.tolist()) if g == v) for v in values)
    terms = []
    for b in range(len(blocks)):
        for bb in range(b, len(blocks)):
            triples = []
            for i in blocks[b]:
                for j in blocks[bb]:
                    if b == bb and j < i:
                        continue
                    coef = P[i, j] if (b == bb and i == j) else 2.0 * P[i, j]
                    if coef != 0.0:
                        triples.append((i, j, float(coef)))
            terms.append((b, bb, tuple(triples)))
    return _BlockLayout(blocks, tuple(float(v) for v in values), tuple(terms))


def _safeguarded_newton(evaluate, x0, slope_lo, slope_hi, xp):
    """Root of a decreasing ``h`` whose slope ``-h'`` lies in ``[slope_lo, slope_hi]``.

    ``evaluate(x) -> (h, h', h'')``.  The first evaluation yields a proven bracket
    ``x0 + h(x0) / [slope_hi, slope_lo]``.  Each step is Halley's (cubic convergence; Newton's
    where Halley's denominator is not safely positive) when it stays inside the bracket and at
    least halves the previous step, else a bisection, so the bracket shrinks geometrically
    whatever ``h`` looks like.  An entry whose step fell below 4 ulp is frozen; the loop stops when
    all are, after at most ``_MAX_ITER`` iterations (enough bisections for any float64 bracket).
    Written against the namespace ``xp`` so it runs on arrays and on Python floats alike.
    """
    x = x0
    h, dh, d2h = evaluate(x)
    r_near = h / (slope_hi * (1.0 + 1e-9))
    r_far = h / (slope_lo * (1.0 - 1e-9))
    lo = x + xp.minimum(r_near, r_far)
    hi = x + xp.maximum(r_near, r_far)
    step_old = math.inf
    frozen = h == 0.0
    for _ in range(_MAX_ITER):
        denom = 2.0 * dh * dh - h * d2h
        halley = denom > dh * dh  # Halley's correction keeps the step within 2x of Newton's
        step = xp.where(halley, -2.0 * h * dh / xp.where(halley, denom, 1.0), -h / dh)
        trial = x + step
        bisect = (trial < lo) | (trial > hi) | (xp.abs(step) > 0.5 * xp.abs(step_old))
        trial = xp.where(bisect, 0.5 * (lo + hi), trial)
        trial = xp.where(frozen, x, trial)
        step = trial - x
        frozen = frozen | (xp.abs(step) <= _TOL * (1.0 + xp.abs(trial)))
        x = trial
        if xp.all(frozen):
            break
        h, dh, d2h = evaluate(x)
        frozen = frozen | (h == 0.0)
        above = h > 0.0  # root lies above x
        lo = xp.where(above, x, lo)
        hi = xp.where(above, hi, x)
        step_old = step
    return x


def _block_kernel(cols, layout: _BlockLayout, slope_lo: float, slope_hi: float, xp,
                  projection: bool = True):
    """Canonical homogeneous norm for a diagonal generator, on columns ``cols[i]`` (arrays or floats).

    Returns ``(s, r, y)``: ``s = ln ||x||_d`` (``-inf`` at x = 0), ``r = ||x||_d`` and
    ``y = pi_d(x)`` as a list of columns (zeros at x = 0; None unless ``projection``).
    ``r`` is formed as ``m_ref^(1/g_ref) e^delta`` (a power of the reference block's scale), not
    as ``e^s``: ``e^s`` would inherit the rounding of ``s`` itself, ~|s| eps = 1e-13 at 1e200.
    """
    g = layout.weights
    # per-block scale m_b = max |x_b| and scaled columns
    logm = []
    scales = []
    scaled = list(cols)
    for idx in layout.blocks:
        m = xp.absmax([cols[i] for i in idx])
        safe = xp.where(m > 0.0, m, 1.0)
        for i in idx:
            scaled[i] = cols[i] / safe  # a division: 1/m overflows for subnormal m
        logm.append(xp.log(m))
        scales.append(m)
    # reference scale sigma = max_b ln(m_b)/g_b; the block attaining it gets ell_b = 0 exactly,
    # so Newton solves for an O(1) delta = s - sigma
    ratios = [lm / gb for lm, gb in zip(logm, g)]
    sigma = xp.maxof(ratios)
    zero = sigma == -math.inf
    sigma = xp.where(zero, 0.0, sigma)
    ell = [xp.where(r == sigma, 0.0, lm - gb * sigma) for r, lm, gb in zip(ratios, logm, g)]
    # coefficients of q(delta) = sum_t a_t exp(ell_b + ell_b' - (g_b + g_b') delta)
    coefs = []
    for _, _, triples in layout.terms:
        a = 0.0
        for i, j, c in triples:
            a = a + c * scaled[i] * scaled[j]
        coefs.append(a)
    if xp.any(zero):
        # x = 0: solve a dummy problem (a_00 = 1, ell = 0); the result is overridden below
        ell[0] = xp.where(zero, 0.0, ell[0])
        coefs[0] = xp.where(zero, 1.0, coefs[0])
    pairs = [(b, bb, g[b] + g[bb], a) for (b, bb, _), a in zip(layout.terms, coefs)]

    def evaluate(delta):
        expo = [e - gb * delta for e, gb in zip(ell, g)]
        F = xp.maxof(expo)
        z = [xp.exp(e - F) for e in expo]
        q = dq = d2q = 0.0
        for b, bb, w, a in pairs:
            term = a * z[b] * z[bb]
            q = q + term
            dq = dq - w * term
            d2q = d2q + w * w * term
        slope = dq / q
        return 2.0 * F + xp.log(q), slope, d2q / q - slope * slope

    # first guess: the largest root of a diagonal term alone
    delta0 = xp.maxof([(2.0 * ell[b] + xp.log(a)) / w for b, bb, w, a in pairs if b == bb])
    delta = _safeguarded_newton(evaluate, delta0, slope_lo, slope_hi, xp)
    s = xp.where(zero, -math.inf, sigma + delta)
    ref_power = xp.maxof([xp.power(m, 1.0 / gb) for m, gb in zip(scales, g)])
    r = xp.where(ref_power < math.inf, ref_power * xp.exp(delta), xp.exp(s))
    if not projection:
        return s, r, None
    y = list(cols)
    for b, idx in enumerate(layout.blocks):
        factor = xp.where(zero, 0.0, xp.exp(ell[b] - g[b] * delta))
        for i in idx:
            y[i] = scaled[i] * factor
    return s, r, y


# Chunks of this many vectors keep the kernel's temporaries in cache; NumPy's ufuncs release
# the GIL, so chunks run in parallel on a thread pool (HOMATT_NUM_THREADS, default: all cores).
_CHUNK = 1 << 14
_POOL = None
_POOL_SIZE = [0]
# Above this many vectors the vectorised NumPy kernel on the thread pool beats the compiled
# per-vector kernel (bench/run.py here: 7.6e6 vs 5.3e6 norms/s at N = 1e6), so it is used.
_COMPILED_MAX_BATCH = 1 << 15


def _thread_count() -> int:
    value = os.environ.get("HOMATT_NUM_THREADS", "")
    return int(value) if value.isdigit() and int(value) > 0 else _CORES


_CORES = os.cpu_count() or 1


def _run_chunked(run, count: int) -> None:
    """Call ``run(start, stop)`` over ``[0, count)`` in chunks, in parallel when it pays."""
    global _POOL
    bounds = [(a, min(a + _CHUNK, count)) for a in range(0, count, _CHUNK)]
    threads = _thread_count()
    if len(bounds) < 4 or threads == 1:
        for a, b in bounds:
            run(a, b)
        return
    if _POOL is None or _POOL_SIZE[0] != threads:
        _POOL = concurrent.futures.ThreadPoolExecutor(threads, thread_name_prefix="homatt")
        _POOL_SIZE[0] = threads
    for future in [_POOL.submit(run, a, b) for a, b in bounds]:
        future.result()


class HomogeneousNorm:
    """Canonical homogeneous norm ``||x||_d`` induced by ``||x||_P`` (paper Definition 1).

    Parameters
    ----------
    generator : (n, n) array or :class:`Dilation`
        Anti-Hurwitz generator ``G`` of ``d(s) = expm(s G)``.
    P : (n, n) array
        Symmetric positive definite with ``P G + G^T P > 0`` (eq. (monoticity)); otherwise
        ``ValueError``.

    All methods take ``x`` of shape ``(..., n)`` and are vectorised over the leading dimensions.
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
                f"(smallest generalised eigenvalue {lam[0]:.6g} <= 0), eq. (monoticity)"
            )
        self.P = P
        self.P.setflags(write=False)
        self.n = G.shape[0]
        self.slope_bounds = (float(lam[0]), float(lam[-1]))
        self._layout = (
            _block_layout(self.dilation.weights, P) if self.dilation.is_diagonal else None
        )
        # (block_of, g, P, slopes) for the compiled kernel, which handles two distinct weights
        # (the attitude generator diag((1 - mu) I, I), mu != 0); other layouts run on NumPy
        self.numba_tables = None
        if self._layout is not None and len(self._layout.blocks) == 2:
            block_of = np.empty(self.n, dtype=np.int64)
            for b, idx in enumerate(self._layout.blocks):
                block_of[list(idx)] = b
            self.numba_tables = (block_of, np.array(self._layout.weights), np.ascontiguousarray(P),
                                 np.array(self.slope_bounds))

    @property
    def generator(self) -> np.ndarray:
        return self.dilation.generator

    def __repr__(self) -> str:
        return f"HomogeneousNorm(G={self.generator.tolist()}, P={self.P.tolist()})"

    # ---------------------------------------------------------------- validation
    def _check(self, x) -> np.ndarray:
        x = as_float_array(x, "x")
        if x.ndim == 0 or x.shape[-1] != self.n:
            raise ValueError(f"x must have shape (..., {self.n}), got {x.shape}")
        # x.sum() is finite iff no entry is NaN/inf (barring overflow of the sum, checked next)
        if not math.isfinite(x.sum()) and not np.all(np.isfinite(x)):
            raise ValueError("x contains NaN or inf")
        return x

    # ---------------------------------------------------------------- core (unchecked)
    def solve(self, x: np.ndarray, projection: bool = True):
        """``(ln ||x||_d, ||x||_d, pi_d(x))`` without input checks; ``(-inf, 0, 0)`` at ``x = 0``.

        This is the single solver behind every public method and every controller.  With
        ``projection=False`` the third item is None (saves the projection's work).
        """
        lo, hi = self.slope_bounds
        if (self.numba_tables is not None and _kernels.AVAILABLE
                and x.size <= _COMPILED_MAX_BATCH * self.n):
            return self._solve_compiled(x, projection)
        if self._layout is not None:
            if x.ndim == 1 or x.size == self.n:
                shape = x.shape[:-1]
                s, r, y = _block_kernel(x.ravel().tolist(), self._layout, lo, hi, SCALAR, projection)
                if shape:  # a batch of one vector: keep the batch shape
                    s, r = np.full(shape, s), np.full(shape, r)
                return s, r, (np.array(y).reshape(x.shape) if projection else None)
            shape = x.shape
            xt = np.ascontiguousarray(x.reshape(-1, self.n).T)
            count = xt.shape[1]
            s = np.empty(count)
            r = np.empty(count)
            y = np.empty((count, self.n)) if projection else None

            def run(start: int, stop: int) -> None:
                with np.errstate(**NUMPY_ERRSTATE):  # per thread: errstate is thread-local
                    s_c, r_c, y_c = _block_kernel(
                        list(xt[:, start:stop]), self._layout, lo, hi, NUMPY, projection
                    )
                s[start:stop] = s_c
                r[start:stop] = r_c
                if projection:
                    y[start:stop] = np.stack(y_c, axis=-1)

            _run_chunked(run, count)
            y = y.reshape(shape) if projection else None
            return s.reshape(shape[:-1]), r.reshape(shape[:-1]), y
        s, y = self._general_log_norm_and_projection(x)
        with np.errstate(over="ignore"):
            r = np.exp(s)
        return s, r, (y if projection else None)

    def _solve_compiled(self, x: np.ndarray, projection: bool):
        block_of, g, P, sl = self.numba_tables
        if x.ndim == 1:
            y = np.empty(self.n)
            s, r = _kernels.norm_solve(np.ascontiguousarray(x, dtype=np.float64), block_of, g, P, sl[0], sl[1], y)
            return s, r, (y if projection else None)
        X = np.ascontiguousarray(x.reshape(-1, self.n), dtype=np.float64)
        S = np.empty(len(X))
        Rn = np.empty(len(X))
        Y = np.empty_like(X)
        _kernels.norm_solve_batch(X, block_of, g, P, sl[0], sl[1], S, Rn, Y)
        shape = x.shape[:-1]
        return S.reshape(shape), Rn.reshape(shape), (Y.reshape(x.shape) if projection else None)

    def solve_numpy(self, x: np.ndarray, projection: bool = True):
        """:meth:`solve` forced onto the NumPy path (reference for the compiled kernels)."""
        saved = _kernels.AVAILABLE
        try:
            _kernels.AVAILABLE = False
            return self.solve(x, projection)
        finally:
            _kernels.AVAILABLE = saved

    def _general_log_norm_and_projection(self, x: np.ndarray):
        shape = x.shape
        X = x.reshape(-1, self.n)
        m = np.abs(X).max(axis=-1)
        zero = m == 0.0
        Xs = X / np.where(zero, 1.0, m)[:, None]
        Xs[zero, 0] = 1.0
        logm = np.log(np.where(zero, 1.0, m))
        G = self.generator
        M = self.P @ G + G.T @ self.P

        def evaluate(s):
            Y = np.einsum("kij,kj->ki", scipy.linalg.expm(-s[:, None, None] * G), Xs)
            my = np.abs(Y).max(axis=-1)
            if not np.all(np.isfinite(my)) or np.any(my == 0.0):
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

        lo, hi = self.slope_bounds
        with np.errstate(**NUMPY_ERRSTATE):
            s = _safeguarded_newton(evaluate, np.zeros(len(X)), lo, hi, NUMPY)
        Y = np.einsum("kij,kj->ki", scipy.linalg.expm(-s[:, None, None] * G), Xs)
        Y = Y * np.exp(logm)[:, None]
        s = np.where(zero, -np.inf, s)
        Y[zero] = 0.0
        return s.reshape(shape[:-1]), Y.reshape(shape)

    # ---------------------------------------------------------------- public API
    def log_norm(self, x) -> np.ndarray:
        """``ln ||x||_d`` (``-inf`` at 0): representable even where ``||x||_d`` overflows."""
        return self.solve(self._check(x), projection=False)[0]

    def __call__(self, x):
        """Canonical homogeneous norm ``||x||_d`` (Definition 1); exactly 0 at ``x = 0`` only.

        Relative error <= 1e-13 for ``|x|`` from 1e-200 to 1e200 (``inf`` only where the norm
        itself exceeds float64, e.g. a tiny weight g; :meth:`log_norm` is then still finite)."""
        return self.solve(self._check(x), projection=False)[1]

    def project(self, x) -> np.ndarray:
        """Homogeneous projector ``pi_d(x) = d(-ln||x||_d) x`` onto the unit sphere ``||y||_P = 1``."""
        x = self._check(x)
        s, _, y = self.solve(x)
        if np.any(np.isneginf(s)):
            raise ValueError("pi_d(x) is undefined at x = 0")
        return y

    def gradient(self, x) -> np.ndarray:
        """Gradient of ``||x||_d``, eq. (c_h_n_der): ``||x||_d y^T P d(-s) / (y^T P G y)``,
        ``y = pi_d(x)``, ``s = ln||x||_d``.  Undefined (``ValueError``) at ``x = 0``."""
        x = self._check(x)
        s, r, y = self.solve(x)
        if np.any(np.isneginf(s)):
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
        return self.dilation.apply(s, self._check(x))
