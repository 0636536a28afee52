"""The plant: a rigid body, paper eq. (1).

``dR/dt = R hat(omega)``, ``J domega/dt = -omega x J omega + M`` (M the body-frame torque, N m;
J the inertia about the centre of mass in the body frame, kg m^2).  :func:`euler_acceleration` is
Euler's equation (1b), compiled; the integrator (:mod:`homatt.loop.integrators`) calls it at every
stage and :meth:`RigidBody.angular_acceleration` is its batched wrapper.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit
from .._checks import validate_inertia

__all__ = ["RigidBody", "validate_inertia", "euler_acceleration"]


@jit(hot=True)
def euler_acceleration(J, Jinv, w0, w1, w2, M0, M1, M2):
    """``J^{-1} (M - omega x J omega)`` on scalars (eq. (1b); the innermost loop of every run)."""
    Jw0 = J[0, 0] * w0 + J[0, 1] * w1 + J[0, 2] * w2
    Jw1 = J[1, 0] * w0 + J[1, 1] * w1 + J[1, 2] * w2
    Jw2 = J[2, 0] * w0 + J[2, 1] * w1 + J[2, 2] * w2
    t0 = M0 - (w1 * Jw2 - w2 * Jw1)
    t1 = M1 - (w2 * Jw0 - w0 * Jw2)
    t2 = M2 - (w0 * Jw1 - w1 * Jw0)
    return (Jinv[0, 0] * t0 + Jinv[0, 1] * t1 + Jinv[0, 2] * t2,
            Jinv[1, 0] * t0 + Jinv[1, 1] * t1 + Jinv[1, 2] * t2,
            Jinv[2, 0] * t0 + Jinv[2, 1] * t1 + Jinv[2, 2] * t2)


@jit
def _acceleration_rows(J, Jinv, w, M, out):
    per = J.shape[0] > 1
    for k in range(w.shape[0]):
        j = k if per else 0
        out[k, 0], out[k, 1], out[k, 2] = euler_acceleration(
            J[j], Jinv[j], w[k, 0], w[k, 1], w[k, 2], M[k, 0], M[k, 1], M[k, 2])


class RigidBody:
    """Free rigid body with inertia ``J`` (kg m^2), eq. (1); ``J`` may be one ``(3, 3)`` or one
    per trajectory ``(N, 3, 3)``."""

    def __init__(self, inertia):
        self.inertia = validate_inertia(inertia)
        self.inertia_inv = np.linalg.inv(self.inertia)

    def __repr__(self) -> str:
        return f"RigidBody(inertia={self.inertia.tolist()})"

    def per_trajectory(self, n: int):
        """``(J, J^{-1})`` as ``(n, 3, 3)`` arrays (the engine's plant record)."""
        J = self.inertia.reshape(-1, 3, 3)
        if len(J) not in (1, n):
            raise ValueError(f"inertia has {len(J)} matrices for {n} trajectories")
        Ji = self.inertia_inv.reshape(-1, 3, 3)
        return (np.ascontiguousarray(np.broadcast_to(J, (n, 3, 3))),
                np.ascontiguousarray(np.broadcast_to(Ji, (n, 3, 3))))

    def angular_acceleration(self, omega, torque) -> np.ndarray:
        """``J^{-1} (M - omega x J omega)``, batched over leading dimensions."""
        omega, torque = np.broadcast_arrays(np.asarray(omega, dtype=np.float64), np.asarray(torque, dtype=np.float64))
        w = np.ascontiguousarray(omega.reshape(-1, 3))
        M = np.ascontiguousarray(torque.reshape(-1, 3))
        J = np.ascontiguousarray(self.inertia.reshape(-1, 3, 3))
        Ji = np.ascontiguousarray(self.inertia_inv.reshape(-1, 3, 3))
        if len(J) not in (1, len(w)):
            raise ValueError(f"inertia has {len(J)} matrices for {len(w)} states")
        out = np.empty_like(w)
        _acceleration_rows(J, Ji, w, M, out)
        return out.reshape(omega.shape)
