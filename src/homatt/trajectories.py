"""Desired attitude trajectories: R_d(t), omega_d(t) and d omega_d/dt (t).

A reference is any object with ``evaluate(t) -> (R_d, omega_d, domega_d)``, batched over ``t``
(shapes ``t.shape + (3, 3)``, ``t.shape + (3,)``, ``t.shape + (3,)``), where ``omega_d`` is the
desired *body* angular velocity, ``dR_d/dt = R_d hat(omega_d)``.

* :class:`ConstantAttitude` -- fixed R_d, omega_d = 0;
* :class:`IntegratedReference` -- R_d from accurate integration of ``dR_d/dt = R_d hat(omega_d)``
  for user-given ``omega_d(t)``, ``domega_d(t)``;
* :func:`paper_reference` -- Section 5's trajectory;
* :class:`FunctionReference` -- all three given by user callables.
"""

from __future__ import annotations

import math
from typing import Callable, Protocol

import numpy as np
import scipy.integrate

from .so3 import exp, quaternion_to_matrix, matrix_to_quaternion, validate_rotation, validate_vectors

__all__ = [
    "Reference",
    "ConstantAttitude",
    "IntegratedReference",
    "FunctionReference",
    "paper_reference",
]


class Reference(Protocol):
    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


def _times(t) -> np.ndarray:
    t = np.asarray(t, dtype=np.float64)
    if not np.all(np.isfinite(t)):
        raise ValueError("t contains NaN or inf")
    return t


class ConstantAttitude:
    """Constant desired attitude (regulation): ``R_d(t) = R_d``, ``omega_d = 0``."""

    def __init__(self, R_d=None):
        self.R_d = np.eye(3) if R_d is None else validate_rotation(R_d, "R_d")
        if self.R_d.shape != (3, 3):
            raise ValueError("ConstantAttitude takes one rotation matrix (3, 3)")

    def evaluate(self, t):
        t = _times(t)
        R = np.broadcast_to(self.R_d, t.shape + (3, 3)).copy()
        z = np.zeros(t.shape + (3,))
        return R, z, z.copy()


class FunctionReference:
    """A reference given by three callables ``R_d(t)``, ``omega_d(t)``, ``domega_d(t)``
    (vectorised over ``t``; the caller is responsible for their consistency)."""

    def __init__(self, R_d: Callable, omega_d: Callable, domega_d: Callable):
        for f, name in ((R_d, "R_d"), (omega_d, "omega_d"), (domega_d, "domega_d")):
            if not callable(f):
                raise TypeError(f"{name} must be callable")
        self._R, self._w, self._dw = R_d, omega_d, domega_d

    def evaluate(self, t):
        t = _times(t)
        R = validate_rotation(np.asarray(self._R(t), dtype=np.float64).reshape(t.shape + (3, 3)), "R_d(t)")
        w = validate_vectors(np.asarray(self._w(t), dtype=np.float64).reshape(t.shape + (3,)), "omega_d(t)")
        dw = validate_vectors(np.asarray(self._dw(t), dtype=np.float64).reshape(t.shape + (3,)), "domega_d(t)")
        return R, w, dw


class IntegratedReference:
    """``R_d(t)`` from ``dR_d/dt = R_d hat(omega_d(t))``, ``R_d(0) = R_d0``, on ``[0, horizon]``.

    Integrated once, at construction, as the unit-quaternion ODE ``dq/dt = q * (0, omega_d)/2``
    with DOP853 (``rtol = atol = 1e-13``), tabulated every ``table_step`` (default 0.25 ms) with
    the exact derivative ``q * (0, omega_d)/2``.  ``evaluate`` interpolates the table by cubic
    Hermite polynomials (error <= h^4 max|d^4 q/dt^4|/384, ~1e-14 for the paper's trajectory) and
    renormalises, so ``R_d`` is a rotation to rounding and within 1e-10 of the exact solution
    (tested against an independent integration of the 9-entry matrix ODE).  A table lookup keeps
    one evaluation at a few microseconds, for the real-time tracker.  ``omega_d`` and
    ``domega_d`` are the user's callables, vectorised over ``t``.
    """

    def __init__(self, omega_d: Callable, domega_d: Callable, R_d0=None, horizon: float = 30.0,
                 table_step: float = 2.5e-4):
        if not callable(omega_d) or not callable(domega_d):
            raise TypeError("omega_d and domega_d must be callables of t")
        horizon = float(horizon)
        if not np.isfinite(horizon) or horizon <= 0:
            raise ValueError(f"horizon must be > 0, got {horizon}")
        R0 = np.eye(3) if R_d0 is None else validate_rotation(R_d0, "R_d0")
        self._w, self._dw = omega_d, domega_d
        self.horizon = horizon
        q0 = matrix_to_quaternion(R0, scalar_first=True)

        def rhs(t, q):
            w = np.asarray(omega_d(np.asarray(t)), dtype=np.float64).reshape(1, 3)
            return _quat_rate(q.reshape(1, 4), w)[0]

        sol = scipy.integrate.solve_ivp(
            rhs, (0.0, horizon), q0, method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True
        )
        if not sol.success:  # pragma: no cover - DOP853 on a smooth bounded ODE
            raise RuntimeError(f"reference integration failed: {sol.message}")
        n = int(np.ceil(horizon / table_step)) + 1
        self._h = horizon / (n - 1)
        grid = np.arange(n) * self._h
        q = sol.sol(grid).T
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        w = np.asarray(omega_d(grid), dtype=np.float64).reshape(n, 3)
        self._q = q
        self._dq = _quat_rate(q, w)
        self._q_list = q.tolist()  # Python floats for the single-time fast path
        self._dq_list = self._dq.tolist()

    def _quaternion_at(self, t: float):
        """Cubic Hermite interpolation of the table at one time, on Python floats (fast path)."""
        u = min(max(t, 0.0), self.horizon) / self._h
        k = min(int(u), len(self._q) - 2)
        s = u - k
        s2 = s * s
        s3 = s2 * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * self._h, -2 * s3 + 3 * s2, (s3 - s2) * self._h
        qa, qb, da, db = self._q_list[k], self._q_list[k + 1], self._dq_list[k], self._dq_list[k + 1]
        q = [h00 * qa[i] + h10 * da[i] + h01 * qb[i] + h11 * db[i] for i in range(4)]
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])

    def evaluate(self, t):
        if isinstance(t, (float, int)) and not isinstance(t, bool) and math.isfinite(t):
            if t < -1e-12 or t > self.horizon * (1 + 1e-12):
                raise ValueError(
                    f"t must lie in [0, horizon = {self.horizon:g}] s for this reference "
                    "(build it with a larger horizon)"
                )
            ta = np.asarray(float(t))
            R = self._quaternion_at(float(t))
            w = np.asarray(self._w(ta), dtype=np.float64).reshape(3)
            dw = np.asarray(self._dw(ta), dtype=np.float64).reshape(3)
            return R, w, dw
        t = _times(t)
        if np.any(t < -1e-12) or np.any(t > self.horizon * (1 + 1e-12)):
            raise ValueError(
                f"t must lie in [0, horizon = {self.horizon:g}] s for this reference "
                "(build it with a larger horizon)"
            )
        u = np.clip(t, 0.0, self.horizon).ravel() / self._h
        k = np.minimum(np.floor(u).astype(np.int64), len(self._q) - 2)
        s = (u - k)[:, None]
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        q = h00 * self._q[k] + h10 * self._h * self._dq[k] + h01 * self._q[k + 1] + h11 * self._h * self._dq[k + 1]
        R = quaternion_to_matrix(q, scalar_first=True).reshape(t.shape + (3, 3))
        w = np.asarray(self._w(t), dtype=np.float64).reshape(t.shape + (3,))
        dw = np.asarray(self._dw(t), dtype=np.float64).reshape(t.shape + (3,))
        return R, w, dw


def _quat_rate(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``q * (0, w) / 2`` (Hamilton product, scalar first, body-frame rate), batched."""
    qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return 0.5 * np.stack([
        -qx * w[:, 0] - qy * w[:, 1] - qz * w[:, 2],
        qw * w[:, 0] + qy * w[:, 2] - qz * w[:, 1],
        qw * w[:, 1] - qx * w[:, 2] + qz * w[:, 0],
        qw * w[:, 2] + qx * w[:, 1] - qy * w[:, 0],
    ], axis=1)


def paper_reference(horizon: float = 30.0) -> IntegratedReference:
    """Section 5: ``omega_d = [-0.2 t, -0.2 t + 3, t]``, ``R_d(0) = Exp([-0.1 pi, 0.95 pi, 0])``."""
    from .experiments import constants

    return IntegratedReference(constants.omega_d, constants.domega_d, exp(constants.THETA_D0), horizon)
