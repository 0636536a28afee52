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
    with DOP853 (``rtol = atol = 1e-13``); ``evaluate`` uses the 7th-order dense output and
    renormalises, so ``R_d`` is a rotation to rounding and within ~1e-12 of the exact solution
    over 10 s for the paper's trajectory (tested against an independent integration of the 9-entry
    matrix ODE).  ``omega_d`` and ``domega_d`` are the user's callables, vectorised over ``t``.
    """

    def __init__(self, omega_d: Callable, domega_d: Callable, R_d0=None, horizon: float = 30.0):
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
            w = np.asarray(omega_d(np.asarray(t)), dtype=np.float64).reshape(3)
            qw, qx, qy, qz = q
            # q * (0, w) / 2 (Hamilton product, body-frame rate)
            return 0.5 * np.array(
                [
                    -qx * w[0] - qy * w[1] - qz * w[2],
                    qw * w[0] + qy * w[2] - qz * w[1],
                    qw * w[1] - qx * w[2] + qz * w[0],
                    qw * w[2] + qx * w[1] - qy * w[0],
                ]
            )

        sol = scipy.integrate.solve_ivp(
            rhs, (0.0, horizon), q0, method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True
        )
        if not sol.success:  # pragma: no cover - DOP853 on a smooth bounded ODE
            raise RuntimeError(f"reference integration failed: {sol.message}")
        self._sol = sol.sol

    def evaluate(self, t):
        t = _times(t)
        if np.any(t < -1e-12) or np.any(t > self.horizon * (1 + 1e-12)):
            raise ValueError(
                f"t must lie in [0, horizon = {self.horizon:g}] s for this reference "
                "(build it with a larger horizon)"
            )
        q = self._sol(np.clip(t, 0.0, self.horizon).ravel()).T  # (n, 4)
        R = quaternion_to_matrix(q, scalar_first=True).reshape(t.shape + (3, 3))
        w = np.asarray(self._w(t), dtype=np.float64).reshape(t.shape + (3,))
        dw = np.asarray(self._dw(t), dtype=np.float64).reshape(t.shape + (3,))
        return R, w, dw


def paper_reference(horizon: float = 30.0) -> IntegratedReference:
    """Section 5: ``omega_d = [-0.2 t, -0.2 t + 3, t]``, ``R_d(0) = Exp([-0.1 pi, 0.95 pi, 0])``."""
    from .experiments import constants

    return IntegratedReference(constants.omega_d, constants.domega_d, exp(constants.THETA_D0), horizon)
