"""Controller design of Theorem 3 and Corollary 2: G_d, P, the epsilon bounds, rho-tilde, settling times.

Everything here is a pure function of the parameters (no state, no simulation).

Theorem 3 (paper Section 4.3): for ``mu in [-1, 1)``, ``K = [-K_1, -k_2 I_3]`` with
``K_1 > 0`` and ``k_2 > 0``,

* ``G_d = diag((1 - mu) I_3, I_3)``, ``P = [[I_3, eps I_3], [eps I_3, K_1^{-1}]]`` (eq. (21));
* ``0 < eps < min(eps_mu, eps_tilde)`` with
  ``eps_mu = 2 (1 - mu)^{1/2} / ((2 - mu) lambda_max(K_1)^{1/2})`` and
  ``eps_tilde = 4 k_2 / (2 c lambda_max(K_1) + k_2^2)``,
  ``c = max_{|theta| <= pi} lambda_max(J_r^{-1}(theta) + J_r^{-T}(theta))``;
* ``rho_tilde`` of eq. (22) (with ``K_2 = k_2 I_3``, ``docs/interpretation.md`` item 4): the ratio of the
  smallest eigenvalue of the pencil ``(-W, P)`` to the largest of ``(P G_d + G_d^T P, P)``, where
  ``-W = [[2 eps K_1, eps k_2 I], [eps k_2 I, 2 k_2 K_1^{-1} - eps c I]]``;
* settling time ``||xi(0)||_d^{-mu} / (-mu rho_tilde)`` for ``mu < 0`` (``docs/interpretation.md`` item 6).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

from .._checks import as_float_array, parse_number
from ..homogeneous import HomogeneousNorm, SwitchedNorm, validate_spd
from ..so3 import right_jacobian_inv

__all__ = [
    "CONTROLLER_OF_DESIGN",
    "controller_of",
    "AttitudeDesign",
    "FixedTimeDesign",
    "design_attitude",
    "design_fixed_time",
    "jacobian_bound",
    "epsilon_bounds",
    "convergence_rate",
    "parse_number",
    "gain_matrix",
]


def gain_matrix(k, name: str = "K1") -> np.ndarray:
    """A gain as a 3x3 symmetric positive definite matrix; a positive scalar k means ``k I_3``.

    Raises ``ValueError`` naming ``name`` (a non-positive scalar, a wrong shape, NaN/inf, a
    non-symmetric or non-positive-definite matrix)."""
    scalar = isinstance(k, (str, numbers.Real)) and not isinstance(k, (bool, np.bool_))
    arr = np.asarray(parse_number(k, name)) if scalar else as_float_array(k, name)
    if arr.ndim == 0:
        value = float(arr)
        if not math.isfinite(value) or value <= 0.0:
            raise ValueError(f"{name} must be positive definite: scalar {name} = {value} must be > 0")
        _check_gain_range(value, value, name)
        return value * np.eye(3)
    if arr.shape != (3, 3):
        raise ValueError(f"{name} must be a scalar or a 3x3 matrix, got shape {arr.shape}")
    if not np.isfinite(arr).all() or np.abs(arr).max() > GAIN_RANGE[1]:
        raise ValueError(f"{name} must have finite entries of magnitude <= {GAIN_RANGE[1]:g}")
    out = validate_spd(arr, name)
    lam = np.linalg.eigvalsh(out)
    _check_gain_range(lam[0], lam[-1], name)
    return out


GAIN_RANGE = (1e-100, 1e100)  # beyond it P = [[I, eps I], [eps I, K1^-1]] and the pencils overflow


def _check_gain_range(lo: float, hi: float, name: str) -> None:
    if lo < GAIN_RANGE[0] or hi > GAIN_RANGE[1]:
        what = f"lie within [{GAIN_RANGE[0]:g}, {GAIN_RANGE[1]:g}], got {lo:.3g}" if lo == hi else \
            f"have eigenvalues within [{GAIN_RANGE[0]:g}, {GAIN_RANGE[1]:g}], got [{lo:.3g}, {hi:.3g}]"
        raise ValueError(f"{name} must {what}")


def _check_mu(mu, lo_closed: float = -1.0, hi_open: float = 1.0, name: str = "mu") -> float:
    mu = parse_number(mu, name)
    if not (lo_closed <= mu < hi_open):
        raise ValueError(f"{name} must lie in [{lo_closed:g}, {hi_open:g}), got {mu:g} (Theorem 3)")
    return mu


def _check_k2(k2) -> float:
    k2 = parse_number(k2, "k2")
    if k2 <= 0.0:
        raise ValueError(f"k2 must be > 0, got {k2:g} (Theorem 3)")
    _check_gain_range(k2, k2, "k2")
    return k2


def jacobian_bound() -> float:
    """``c = max_{|theta| <= pi} lambda_max(J_r^{-1}(theta) + J_r^{-T}(theta))`` (Theorem 3), computed.

    ``J_r^{-1}(R theta) = R J_r^{-1}(theta) R^T`` for every rotation R, so the eigenvalues depend
    on ``|theta|`` only: the maximum is taken over ``theta = (0, 0, t)``, ``t in [0, pi]``, on a grid
    of 4097 angles refined by a bounded scalar search around the best grid point.  (Analytically
    the eigenvalues are 2 and ``2 - 2 c(t) t^2 <= 2``, so c = 2.)
    """
    return _jacobian_bound_cached()


_C_CACHE: list = []


def _jacobian_bound_cached() -> float:
    if _C_CACHE:
        return _C_CACHE[0]

    def lam_max(t):
        x = np.zeros(np.shape(t) + (3,))
        x[..., 2] = t
        Ji = right_jacobian_inv(x)
        return np.linalg.eigvalsh(Ji + np.swapaxes(Ji, -1, -2))[..., -1]

    grid = np.linspace(0.0, np.pi, 4097)
    values = lam_max(grid)
    k = int(np.argmax(values))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    best = float(values[k])
    if b > a:
        res = scipy.optimize.minimize_scalar(
            lambda t: -float(lam_max(np.array(t))), bounds=(a, b), method="bounded",
            options={"xatol": 1e-12},
        )
        best = max(best, -float(res.fun))
    _C_CACHE.append(best)
    return best


def epsilon_bounds(mu: float, K1, k2: float, c: float | None = None) -> tuple[float, float]:
    """``(eps_mu, eps_tilde)`` of Theorem 3 (eq. (21)); admissible ``eps`` lies in ``(0, min)``."""
    K1 = gain_matrix(K1)
    c = jacobian_bound() if c is None else float(c)
    lam = float(np.linalg.eigvalsh(K1)[-1])
    eps_mu = 2.0 * math.sqrt(1.0 - mu) / ((2.0 - mu) * math.sqrt(lam))
    eps_tilde = 4.0 * k2 / (2.0 * c * lam + k2 * k2)
    return eps_mu, eps_tilde


def _generator(mu: float) -> np.ndarray:
    G = np.eye(6)
    G[:3, :3] *= 1.0 - mu
    return G


def _lyapunov_matrix(K1: np.ndarray, eps: float) -> np.ndarray:
    P = np.zeros((6, 6))
    P[:3, :3] = np.eye(3)
    P[:3, 3:] = P[3:, :3] = eps * np.eye(3)
    P[3:, 3:] = np.linalg.inv(K1)
    return 0.5 * (P + P.T)


def convergence_rate(mu: float, K1, k2: float, eps: float, c: float | None = None) -> float:
    """``rho_tilde`` of eq. (22) (``K_2 = k_2 I_3``).

    Numerator ``lambda_min(P^{-1/2} (-W) P^{-1/2})`` and denominator
    ``lambda_max(P^{1/2} G P^{-1/2} + P^{-1/2} G^T P^{1/2})`` are the extreme eigenvalues of the
    symmetric pencils ``(-W, P)`` and ``(P G + G^T P, P)`` (same spectra, no matrix square roots).
    """
    K1 = gain_matrix(K1)
    c = jacobian_bound() if c is None else float(c)
    P = _lyapunov_matrix(K1, eps)
    G = _generator(mu)
    K1inv = np.linalg.inv(K1)
    minus_W = np.zeros((6, 6))
    minus_W[:3, :3] = 2.0 * eps * K1
    minus_W[:3, 3:] = minus_W[3:, :3] = eps * k2 * np.eye(3)
    minus_W[3:, 3:] = k2 * (K1inv + K1inv.T) - eps * c * np.eye(3)
    num = scipy.linalg.eigh(0.5 * (minus_W + minus_W.T), P, eigvals_only=True)[0]
    M = P @ G + G.T @ P
    den = scipy.linalg.eigh(0.5 * (M + M.T), P, eigvals_only=True)[-1]
    return float(num / den)


def _best_epsilon(objective, upper: float) -> float:
    """Maximise ``objective`` over ``(0, upper)``: 400-point grid, then a bounded refinement."""
    grid = upper * np.linspace(1e-3, 1.0 - 1e-3, 400)
    vals = np.array([objective(e) for e in grid])
    k = int(np.argmax(vals))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    res = scipy.optimize.minimize_scalar(
        lambda e: -objective(e), bounds=(a, b), method="bounded", options={"xatol": 1e-10 * upper}
    )
    return float(res.x) if -res.fun >= vals[k] else float(grid[k])


def _check_epsilon(epsilon, upper: float, what: str) -> float:
    eps = parse_number(epsilon, "epsilon")
    if not (0.0 < eps < upper):
        raise ValueError(
            f"epsilon = {eps:g} is outside the admissible interval (0, {upper:.6g}) = "
            f"(0, min({what}))"
        )
    return eps


@dataclass(frozen=True)
class AttitudeDesign:
    """Parameters and guarantees of the homogeneous attitude controller (Theorem 3).

    Attributes: ``mu``, ``K1`` (3x3), ``k2``, ``G_d`` (6x6), ``P`` (6x6), ``K = [-K1, -k2 I]``
    (3x6), ``epsilon``, ``epsilon_mu``, ``epsilon_tilde``, ``c``, ``rho`` (rho-tilde),
    ``norm`` (the canonical homogeneous norm of ``(G_d, P)``), ``epsilon_chosen`` (True when
    epsilon was picked by homatt to maximise rho).  Build with :func:`design_attitude`.
    """

    mu: float
    K1: np.ndarray
    k2: float
    G_d: np.ndarray
    P: np.ndarray
    K: np.ndarray
    epsilon: float
    epsilon_mu: float
    epsilon_tilde: float
    c: float
    rho: float
    epsilon_chosen: bool
    norm: HomogeneousNorm = field(repr=False, compare=False)

    def __post_init__(self):
        # every field follows from (mu, K1, k2, epsilon): a design edited field by field
        # (dataclasses.replace) is refused instead of silently running a law its bounds do not fit
        def bad(what):
            raise ValueError(f"AttitudeDesign is inconsistent: {what} (build designs with design_attitude; "
                             "dataclasses.replace does not recompute the other fields)")

        K1 = np.asarray(self.K1)
        if np.asarray(self.G_d).shape != (6, 6) or not np.array_equal(self.G_d, _generator(self.mu)):
            bad(f"G_d is not diag((1 - mu) I, I) for mu = {self.mu:g}")
        if not np.allclose(self.P, _lyapunov_matrix(K1, self.epsilon), rtol=1e-12, atol=0.0):
            bad("P is not [[I, eps I], [eps I, K1^-1]] for this K1 and epsilon")
        if not np.array_equal(self.K, np.hstack([-K1, -self.k2 * np.eye(3)])):
            bad("K is not [-K1, -k2 I]")
        if not self.c >= jacobian_bound() * (1 - 1e-15):
            bad(f"c = {self.c:g} is below max lambda_max(J_r^-1 + J_r^-T) = {jacobian_bound():g}")
        e_mu, e_t = epsilon_bounds(self.mu, K1, self.k2, self.c)
        if not (math.isclose(e_mu, self.epsilon_mu, rel_tol=1e-12) and math.isclose(e_t, self.epsilon_tilde,
                                                                                    rel_tol=1e-12)):
            bad("epsilon_mu / epsilon_tilde do not follow from mu, K1, k2")
        if not 0.0 < self.epsilon < min(e_mu, e_t):
            bad(f"epsilon = {self.epsilon:g} is outside (0, min(eps_mu, eps_tilde)) = (0, {min(e_mu, e_t):.6g})")
        if not math.isclose(self.rho, convergence_rate(self.mu, K1, self.k2, self.epsilon, self.c), rel_tol=1e-9):
            bad("rho is not eq. (22) of these parameters")
        if not (np.array_equal(self.norm.generator, self.G_d) and np.array_equal(self.norm.P, self.P)):
            bad("norm is not the canonical homogeneous norm of (G_d, P)")

    def time_to_level(self, xi0, level: float) -> np.ndarray:
        """Theorem 3 bound on the time for ``||xi||_d`` to fall from ``||xi0||_d`` to ``level``.

        From ``dV/dt <= -rho V^{1+mu}``: ``(V0^{-mu} - level^{-mu})/(-mu rho)`` for ``mu != 0``,
        ``ln(V0/level)/rho`` for ``mu = 0``; 0 where ``V0 <= level``.  ``level = 0`` is allowed only
        for ``mu < 0`` (finite-time convergence).  For ``mu > 0`` the bound is at most the uniform
        ``1/(rho mu level^mu)`` of Theorem 3 (see :meth:`uniform_time_to_level`).
        """
        level = parse_number(level, "level")
        if level < 0:
            raise ValueError(f"level must be >= 0, got {level}")
        if level == 0 and self.mu >= 0:
            raise ValueError(
                f"with mu = {self.mu:g} >= 0 the error converges asymptotically, not in finite "
                "time: give a level > 0"
            )
        V0 = np.asarray(self.norm(xi0))
        mu, rho = self.mu, self.rho
        with np.errstate(divide="ignore"):
            if mu == 0.0:
                t = np.log(V0 / level) / rho
            else:
                lv = 0.0 if level == 0 else level ** (-mu)
                t = (V0 ** (-mu) - lv) / (-mu * rho)
        t = np.where(V0 <= level, 0.0, t)
        return t if t.ndim else float(t)

    def settling_time_bound(self, xi0, level: float = 0.0):
        """Theorem 3: ``||xi(0)||_d^{-mu} / (-mu rho)`` for ``mu < 0`` (``xi0`` before any jump);
        for ``mu >= 0`` the time to reach ``||xi||_d <= level`` (``level > 0`` required)."""
        return self.time_to_level(xi0, level)

    def uniform_time_to_level(self, level: float) -> float:
        """``1/(rho mu level^mu)``: for ``mu > 0`` every solution has ``||xi||_d <= level`` after it
        (nearly fixed-time stability, Theorem 3)."""
        if self.mu <= 0:
            raise ValueError("the uniform (initial-error independent) bound needs mu > 0")
        level = parse_number(level, "level")
        if level <= 0:
            raise ValueError("level must be > 0")
        return 1.0 / (self.rho * self.mu * level**self.mu)

    @property
    def exponential_rate(self) -> float:
        """For ``mu = 0``: ``||xi(t)||_d <= e^{-rho t} ||xi(0)||_d`` (Theorem 3)."""
        return self.rho

    def summary(self) -> dict:
        """The design's numbers (gains, epsilon bounds, rho, P) as a JSON-ready dict."""
        return {
            "mu": self.mu,
            "K1": self.K1.tolist(),
            "k2": self.k2,
            "epsilon": self.epsilon,
            "epsilon_chosen_by_homatt": self.epsilon_chosen,
            "epsilon_mu": self.epsilon_mu,
            "epsilon_tilde": self.epsilon_tilde,
            "c": self.c,
            "rho": self.rho,
            "G_d": self.G_d.tolist(),
            "P": self.P.tolist(),
        }


def design_attitude(mu, K1, k2, epsilon=None) -> AttitudeDesign:
    """Design the homogeneous attitude controller of Theorem 3.

    Parameters
    ----------
    mu : float or str
        Homogeneity degree in ``[-1, 1)`` (``"-1/3"`` accepted).  ``mu < 0``: finite time,
        ``mu = 0``: exponential (linear PD), ``mu > 0``: nearly fixed time.
    K1 : float or (3, 3) array
        Symmetric positive definite gain (a scalar k means ``k I_3``).
    k2 : float
        Positive damping gain.
    epsilon : float, optional
        Off-diagonal entry of P; must lie in ``(0, min(eps_mu, eps_tilde))``.  ``None`` picks the
        admissible epsilon that maximises rho-tilde (the paper gives no rule; homatt's choice).

    Notes
    -----
    Raises ``ValueError`` naming the violated condition.
    """
    mu = _check_mu(mu)
    K1m = gain_matrix(K1)
    k2 = _check_k2(k2)
    c = jacobian_bound()
    eps_mu, eps_tilde = epsilon_bounds(mu, K1m, k2, c)
    upper = min(eps_mu, eps_tilde)
    chosen = epsilon is None
    if chosen:
        eps = _best_epsilon(lambda e: convergence_rate(mu, K1m, k2, e, c), upper)
    else:
        eps = _check_epsilon(epsilon, upper, f"eps_mu = {eps_mu:.6g}, eps_tilde = {eps_tilde:.6g}")
    rho = convergence_rate(mu, K1m, k2, eps, c)
    if not rho > 0.0:  # cannot happen for admissible eps; guards the numerics
        raise ValueError(f"rho_tilde = {rho:g} is not positive for epsilon = {eps:g}")
    G = _generator(mu)
    P = _lyapunov_matrix(K1m, eps)
    K = np.hstack([-K1m, -k2 * np.eye(3)])
    for arr in (K1m, G, P, K):
        arr.setflags(write=False)
    return AttitudeDesign(
        mu=mu, K1=K1m, k2=k2, G_d=G, P=P, K=K, epsilon=eps, epsilon_mu=eps_mu,
        epsilon_tilde=eps_tilde, c=c, rho=rho, epsilon_chosen=chosen, norm=HomogeneousNorm(G, P),
    )


@dataclass(frozen=True)
class FixedTimeDesign:
    """Corollary 2: two homogeneous controllers sharing ``P``, switched on ``xi^T P xi = 1``.

    ``outer`` (degree ``mu1 > 0``) acts where ``xi^T P xi >= 1``, ``inner`` (``mu2 < 0``) inside.
    ``fixed_time_bound = 1/(-rho_2 mu_2) + 1/(rho_1 mu_1)``, independent of the initial error.
    """

    mu1: float
    mu2: float
    outer: AttitudeDesign
    inner: AttitudeDesign
    epsilon: float
    epsilon_chosen: bool
    fixed_time_bound: float

    def __post_init__(self):
        o, i = self.outer, self.inner
        ok = (isinstance(o, AttitudeDesign) and isinstance(i, AttitudeDesign) and o.mu == self.mu1
              and i.mu == self.mu2 and -1.0 <= self.mu2 < 0.0 < self.mu1 < 1.0 and o.epsilon == i.epsilon == self.epsilon
              and np.array_equal(o.K1, i.K1) and o.k2 == i.k2)
        if not ok or not math.isclose(self.fixed_time_bound, 1.0 / (-i.rho * self.mu2) + 1.0 / (o.rho * self.mu1),
                                      rel_tol=1e-12):
            raise ValueError("FixedTimeDesign is inconsistent: its outer and inner designs must share K1, k2 and "
                             "epsilon with degrees mu1 > 0 > mu2, and the bound must be Corollary 2's (build it "
                             "with design_fixed_time)")

    @property
    def P(self) -> np.ndarray:
        """The Lyapunov matrix of eq. (21), shared by both norms."""
        return self.inner.P

    @property
    def lyapunov_function(self) -> SwitchedNorm:
        """The switched canonical norm of Corollary 2 (inner degree inside xi^T P xi < 1)."""
        return SwitchedNorm(self.inner.norm, self.outer.norm)

    @property
    def K(self) -> np.ndarray:
        """The gain ``K = [-K1, -k2 I]`` (3, 6), shared by both degrees."""
        return self.inner.K

    def summary(self) -> dict:
        """The design's numbers (both degrees, gains, rho, the uniform bound) as a JSON-ready dict."""
        return {
            "mu1": self.mu1,
            "mu2": self.mu2,
            "epsilon": self.epsilon,
            "epsilon_chosen_by_homatt": self.epsilon_chosen,
            "rho1": self.outer.rho,
            "rho2": self.inner.rho,
            "fixed_time_bound": self.fixed_time_bound,
        }


def design_fixed_time(mu1=None, mu2=-1.0 / 3.0, K1=12.0, k2=6.0, epsilon=None) -> FixedTimeDesign:
    """Design the fixed-time switched controller of Corollary 2.

    ``-1 <= mu2 < 0 < mu1 < 1``.  The paper does not give ``mu1`` (``docs/interpretation.md`` item 7):
    ``mu1=None`` takes ``mu1 = -mu2`` (the same speed-up far from the origin as the slow-down
    near it), clipped to ``< 1``.  ``epsilon`` must lie in
    ``(0, min(eps_mu1, eps_mu2, eps_tilde))``; ``None`` picks the one that minimises the
    fixed-time bound.
    """
    mu2 = _check_mu(mu2, -1.0, 0.0, "mu2")
    if mu1 is None:
        mu1 = min(-mu2, 0.99)
    mu1 = parse_number(mu1, "mu1")
    if not (0.0 < mu1 < 1.0):
        raise ValueError(f"mu1 must lie in (0, 1), got {mu1:g} (Corollary 2)")
    K1m = gain_matrix(K1)
    k2 = _check_k2(k2)
    c = jacobian_bound()
    e1, et = epsilon_bounds(mu1, K1m, k2, c)
    e2, _ = epsilon_bounds(mu2, K1m, k2, c)
    upper = min(e1, e2, et)

    def bound(e: float) -> float:
        r1 = convergence_rate(mu1, K1m, k2, e, c)
        r2 = convergence_rate(mu2, K1m, k2, e, c)
        return 1.0 / (-r2 * mu2) + 1.0 / (r1 * mu1) if r1 > 0 and r2 > 0 else math.inf

    chosen = epsilon is None
    if chosen:
        eps = _best_epsilon(lambda e: -bound(e), upper)
    else:
        eps = _check_epsilon(
            epsilon, upper, f"eps_mu1 = {e1:.6g}, eps_mu2 = {e2:.6g}, eps_tilde = {et:.6g}"
        )
    outer = design_attitude(mu1, K1m, k2, eps)
    inner = design_attitude(mu2, K1m, k2, eps)
    return FixedTimeDesign(mu1, mu2, outer, inner, eps, chosen, bound(eps))


#: the controller class that runs a design, by design type: filled by :mod:`homatt.controllers`
#: (``controllers.homogeneous`` registers u_hom for :class:`AttitudeDesign`, ``controllers.fixed_time``
#: u_fxt for :class:`FixedTimeDesign`), so the design layer never imports the controllers above it
CONTROLLER_OF_DESIGN: dict = {}


def controller_of(design):
    """The controller of ``design`` (u_hom for an AttitudeDesign, u_fxt for a FixedTimeDesign)."""
    factory = CONTROLLER_OF_DESIGN.get(type(design))
    if factory is None:
        raise TypeError(f"no controller is registered for {type(design).__name__} (import homatt.controllers; "
                        "a design type of one's own registers its controller in CONTROLLER_OF_DESIGN)")
    return factory(design)
