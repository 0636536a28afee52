"""Rigid-body plant (paper eq. (dyn)) and its Lie-group Runge-Kutta integrator on SO(3) x R^3.

``dR/dt = R hat(omega)``, ``J domega/dt = -omega x J omega + M`` (M body-frame torque).

Integrator: Runge-Kutta-Munthe-Kaas of order 4 (RKMK4).  Over one step ``R(t) = R_n Exp(sigma)``
with ``d sigma/dt = J_r^{-1}(sigma) omega`` (exact dexp^{-1} on so(3)), and the classical RK4
tableau is applied to ``(sigma, omega)`` with ``sigma(0) = 0``.  Every stage and the update are
``R_n Exp(.)`` products, so R stays on SO(3) to rounding (no re-orthonormalisation).
"""

from __future__ import annotations

import numpy as np

from .so3 import as_float_array, cross, exp, right_jacobian_inv

__all__ = ["RigidBody", "validate_inertia", "rkmk4_step", "euler_acceleration"]


def validate_inertia(J) -> np.ndarray:
    """Inertia as float64 ``(3, 3)`` or ``(..., 3, 3)``, symmetric positive definite; else ValueError."""
    J = as_float_array(J, "inertia", copy=True)
    if J.ndim < 2 or J.shape[-2:] != (3, 3):
        raise ValueError(f"inertia must have shape (3, 3) or (..., 3, 3), got {J.shape}")
    if not np.all(np.isfinite(J)):
        raise ValueError("inertia contains NaN or inf")
    if np.abs(J - np.swapaxes(J, -1, -2)).max() > 1e-12 * np.abs(J).max():
        raise ValueError("inertia must be symmetric")
    J = 0.5 * (J + np.swapaxes(J, -1, -2))
    if np.linalg.eigvalsh(J)[..., 0].min() <= 0:
        raise ValueError("inertia must be positive definite (all principal moments > 0)")
    return J


class RigidBody:
    """Free rigid body with inertia ``J`` (kg m^2), eq. (dyn)."""

    def __init__(self, inertia):
        self.inertia = validate_inertia(inertia)
        self.inertia_inv = np.linalg.inv(self.inertia)

    def angular_acceleration(self, omega: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """``J^{-1} (M - omega x J omega)``, batched."""
        return euler_acceleration(self.inertia, self.inertia_inv, omega, torque)


def euler_acceleration(J, J_inv, omega, torque) -> np.ndarray:
    """Euler's equation (dyn2): ``J^{-1} (M - omega x J omega)``; J, J_inv ``(3, 3)`` or batched."""
    Jw = np.einsum("...ij,...j->...i", J, omega)
    return np.einsum("...ij,...j->...i", J_inv, torque - cross(omega, Jw))


def rkmk4_step(R, omega, t, h, acceleration, need_attitude: bool = True):
    """One RKMK4 step of ``dR/dt = R hat(omega)``, ``domega/dt = acceleration(t, R, omega, stage)``.

    ``acceleration(t_stage, R_stage, omega_stage, stage)`` returns ``(domega, extra)``; stage is
    0..3 (classical RK4 nodes 0, h/2, h/2, h).  ``R_stage`` is None when ``need_attitude`` is
    False (the acceleration then must not use it; saves three Exp per step).  Returns
    ``(R_new, omega_new, extras)`` with the four stages' extras (e.g. torques, for quadrature).
    """
    half = 0.5 * h
    k1, e1 = acceleration(t, R if need_attitude else None, omega, 0)
    s1 = omega
    sig2 = half * s1
    w2 = omega + half * k1
    R2 = R @ exp(sig2) if need_attitude else None
    k2, e2 = acceleration(t + half, R2, w2, 1)
    s2 = np.einsum("...ij,...j->...i", right_jacobian_inv(sig2), w2)
    sig3 = half * s2
    w3 = omega + half * k2
    R3 = R @ exp(sig3) if need_attitude else None
    k3, e3 = acceleration(t + half, R3, w3, 2)
    s3 = np.einsum("...ij,...j->...i", right_jacobian_inv(sig3), w3)
    sig4 = h * s3
    w4 = omega + h * k3
    R4 = R @ exp(sig4) if need_attitude else None
    k4, e4 = acceleration(t + h, R4, w4, 3)
    s4 = np.einsum("...ij,...j->...i", right_jacobian_inv(sig4), w4)
    sigma = (h / 6.0) * (s1 + 2.0 * s2 + 2.0 * s3 + s4)
    omega_new = omega + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return R @ exp(sigma), omega_new, (e1, e2, e3, e4)
