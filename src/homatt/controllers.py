"""Virtual controls u(xi) = d omega_e/dt for the error system (paper eq. (att_err)).

Every controller maps ``xi = [theta_e; omega_e]`` of shape ``(..., 6)`` to ``u`` of shape
``(..., 3)`` and is vectorised over the leading dimensions.  ``controller(xi)`` validates its
input; ``controller.evaluate(xi)`` is the unchecked core used in the simulator's hot loop.

* :class:`HomogeneousController` -- ``u_hom`` of Theorem 3, eq. (hom_con_Q);
* :class:`FixedTimeController` -- ``u_fxt`` of Corollary 2, eq. (fxt);
* :class:`ShiFiniteTime` -- ``u_1`` of Shi et al. (Section 5), with SPEC-NOTES items 1-2;
* :class:`LinearPD` -- ``u_2`` (Section 5), the mu = 0 member of the homogeneous family.
"""

from __future__ import annotations


import numpy as np

from . import _kernels
from .design import AttitudeDesign, FixedTimeDesign, gain_matrix, parse_number
from .homogeneous import HomogeneousNorm
from .so3 import right_jacobian_inv, validate_vectors

__all__ = [
    "Controller",
    "HomogeneousController",
    "FixedTimeController",
    "ShiFiniteTime",
    "LinearPD",
    "gain_matrix",
]


class Controller:
    """Base class: ``u = controller(xi)``, xi ``(..., 6)`` -> u ``(..., 3)``."""

    name = "controller"
    #: homogeneous norm used to monitor this controller's Lyapunov function (None if none)
    norm: HomogeneousNorm | None = None

    def evaluate(self, xi: np.ndarray) -> np.ndarray:
        """``u(xi)`` without input checks: the compiled kernel when available, else NumPy."""
        params = self.numba_params()
        if params is None or not _kernels.AVAILABLE:
            return self.evaluate_numpy(xi)
        X = np.ascontiguousarray(np.asarray(xi, dtype=np.float64).reshape(-1, 6))
        U = np.empty((len(X), 3))
        _kernels.control_batch(X, *params, U)
        return U.reshape(np.shape(xi)[:-1] + (3,))

    def evaluate_numpy(self, xi: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def numba_params(self):
        """Parameters of the compiled controller kernel, or None (no compiled version)."""
        return None

    def __call__(self, xi) -> np.ndarray:
        return self.evaluate(validate_vectors(xi, "xi", size=6))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name})"


def _homogeneous_control(norm: HomogeneousNorm, K: np.ndarray, mu: float, xi: np.ndarray,
                         numpy: bool = False) -> np.ndarray:
    """``||xi||_d^{1+mu} K d(-ln||xi||_d) xi`` = ``||xi||_d^{1+mu} K pi_d(xi)``; 0 at xi = 0.

    Using the projection keeps the evaluation bounded (``|pi_d(xi)|_P = 1``) for every size of xi.
    """
    _, r, y = norm.solve_numpy(xi) if numpy else norm.solve(xi)
    with np.errstate(over="ignore"):
        scale = np.power(r, 1.0 + mu)
    return np.asarray(scale)[..., None] * (y @ K.T)


class HomogeneousController(Controller):
    """``u_hom = ||xi||_d^{1+mu} K d(-ln ||xi||_d) xi`` (Theorem 3, eq. (hom_con_Q)).

    With ``mu = 0`` and the paper's ``P`` it equals the linear PD ``K xi`` exactly.
    """

    name = "u_hom"

    def __init__(self, design: AttitudeDesign):
        if not isinstance(design, AttitudeDesign):
            raise TypeError("HomogeneousController needs an AttitudeDesign (see design_attitude)")
        self.design = design
        self.norm = design.norm
        self._K = np.ascontiguousarray(design.K)

    def evaluate_numpy(self, xi):
        return _homogeneous_control(self.norm, self._K, self.design.mu, xi, numpy=True)

    def numba_params(self):
        t = self.norm.numba_tables
        if t is None:
            return None
        block_of, g, P, sl = t
        fpar = np.array([self.design.mu, 0.0, 0.0, 0.0, 0.0])
        z = np.zeros((3, 3))
        return (0, fpar, self._K, z, z, block_of, g, g, P, sl, sl)


class FixedTimeController(Controller):
    """``u_fxt`` of Corollary 2, eq. (fxt): the ``mu1 > 0`` controller where ``xi^T P xi >= 1``,
    the ``mu2 < 0`` one inside (``d_1``/``d_2`` as meant, SPEC-NOTES item 7).  Continuous across
    ``xi^T P xi = 1``, where both equal ``K xi``."""

    name = "u_fxt"

    def __init__(self, design: FixedTimeDesign):
        if not isinstance(design, FixedTimeDesign):
            raise TypeError("FixedTimeController needs a FixedTimeDesign (see design_fixed_time)")
        self.design = design
        self.norm = design.lyapunov_function  # ||.||_d1 outside xi^T P xi = 1, ||.||_d2 inside
        self._K = np.ascontiguousarray(design.K)
        self._P = design.P

    def evaluate_numpy(self, xi):
        xi = np.asarray(xi, dtype=np.float64)
        outside = np.einsum("...i,ij,...j->...", xi, self._P, xi) >= 1.0
        outer, inner = self.design.outer, self.design.inner
        if xi.ndim == 1:
            d = outer if outside else inner
            return _homogeneous_control(d.norm, self._K, d.mu, xi, numpy=True)
        u = np.empty(xi.shape[:-1] + (3,))
        if np.any(outside):
            u[outside] = _homogeneous_control(outer.norm, self._K, outer.mu, xi[outside], numpy=True)
        if not np.all(outside):
            inside = ~outside
            u[inside] = _homogeneous_control(inner.norm, self._K, inner.mu, xi[inside], numpy=True)
        return u

    def numba_params(self):
        ti, to = self.design.inner.norm.numba_tables, self.design.outer.norm.numba_tables
        if ti is None or to is None or not np.array_equal(ti[0], to[0]):
            return None
        fpar = np.array([self.design.mu2, self.design.mu1, 0.0, 0.0, 0.0])
        z = np.zeros((3, 3))
        return (1, fpar, self._K, z, z, ti[0], ti[1], to[1], ti[2], ti[3], to[3])


def _sig(x: np.ndarray, alpha: float) -> np.ndarray:
    """``sig(x)^alpha = [|x_i|^alpha sign(x_i)]_i`` (SPEC-NOTES item 1)."""
    return np.sign(x) * np.abs(x) ** alpha


class ShiFiniteTime(Controller):
    """``u_1 = -J_r^{-T}(theta_e) k_p sig(theta_e)^{a1} - k_d sig(omega_e)^{a2}`` (Section 5).

    ``a1 = alpha``, ``a2 = 2 alpha/(1 + alpha)``, ``alpha in (0, 1)``; the closed loop is
    homogeneous of degree ``(alpha - 1)/(alpha + 1)`` (-1/3 for alpha = 1/2).
    ``jacobian="inv_transpose"`` (default, as printed) or ``"inv"`` (SPEC-NOTES item 2).
    """

    name = "u_1"

    def __init__(self, kp=12.0, kd=6.0, alpha=0.5, jacobian: str = "inv_transpose"):
        self.kp = gain_matrix(kp, "kp")
        self.kd = gain_matrix(kd, "kd")
        alpha = parse_number(alpha, "alpha")
        if not 0.0 < alpha < 1.0:
            raise ValueError(f"alpha must lie in (0, 1), got {alpha:g}")
        if jacobian not in ("inv_transpose", "inv"):
            raise ValueError(f"jacobian must be 'inv_transpose' or 'inv', got {jacobian!r}")
        self.alpha = alpha
        self.alpha2 = 2.0 * alpha / (1.0 + alpha)
        self.jacobian = jacobian

    def numba_params(self):
        fpar = np.array([0.0, 0.0, self.alpha, self.alpha2, 1.0 if self.jacobian == "inv_transpose" else 0.0])
        return _numba_plain(2, fpar, np.zeros((3, 6)), self.kp, self.kd)

    def evaluate_numpy(self, xi):
        xi = np.asarray(xi, dtype=np.float64)
        theta, omega = xi[..., :3], xi[..., 3:]
        Ji = right_jacobian_inv(theta)
        if self.jacobian == "inv_transpose":
            Ji = np.swapaxes(Ji, -1, -2)
        p = _sig(theta, self.alpha) @ self.kp.T
        return -np.einsum("...ij,...j->...i", Ji, p) - _sig(omega, self.alpha2) @ self.kd.T


class LinearPD(Controller):
    """``u_2 = -k_p theta_e - k_d omega_e`` (Section 5; Theorem 3 with mu = 0)."""

    name = "u_2"

    def __init__(self, kp=12.0, kd=6.0):
        self.kp = gain_matrix(kp, "kp")
        self.kd = gain_matrix(kd, "kd")
        self._K = np.hstack([-self.kp, -self.kd])

    def numba_params(self):
        return _numba_plain(3, np.zeros(5), self._K, np.zeros((3, 3)), np.zeros((3, 3)))

    def evaluate_numpy(self, xi):
        return np.asarray(xi, dtype=np.float64) @ self._K.T


def _numba_plain(kind, fpar, K, kp, kd):
    """Kernel parameters of a controller that uses no homogeneous norm (dummy norm tables)."""
    block_of = np.zeros(6, dtype=np.int64)
    g = np.ones(1)
    return (kind, fpar, np.ascontiguousarray(K), np.ascontiguousarray(kp), np.ascontiguousarray(kd),
            block_of, g, g, np.eye(6), np.array([1.0, 1.0]), np.array([1.0, 1.0]))
