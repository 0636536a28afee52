"""The error map: (R, omega) and the reference (R_d, omega_d) -> xi = [theta_e; omega_e].

Paper Section 4.2, eq. (err_def): ``R_e = R R_d^T = Exp(theta_e)`` with ``|theta_e| <= pi`` and
``omega_e = R_d (omega - omega_d)``; then ``dR_e/dt = R_e hat(omega_e)`` and
``d theta_e/dt = J_r^{-1}(theta_e) omega_e``.  R maps body to inertial frame, omega and omega_d
are body-frame angular velocities.  Batched over leading dimensions.
"""

from __future__ import annotations

import numpy as np

from .so3 import _log_unchecked, validate_rotation, validate_vectors

__all__ = ["tracking_error", "tracking_error_unchecked", "log_sign_flipped"]


def log_sign_flipped(theta_prev, theta_new) -> np.ndarray:
    """True where Log jumped between two samples: ``|theta_new - theta_prev| > pi``.

    Between nearby samples theta_e moves by O(dt); a jump of the impulsive model (eq. (att_err):
    theta_e -> -theta_e at |theta_e| = pi) moves it by ~2 pi.  Batched over leading dimensions.
    """
    d = np.asarray(theta_new) - np.asarray(theta_prev)
    return np.einsum("...i,...i->...", d, d) > np.pi**2


def tracking_error_unchecked(R, omega, R_d, omega_d) -> np.ndarray:
    """``xi = [Log(R R_d^T); R_d (omega - omega_d)]`` of shape ``(..., 6)``, no input checks."""
    theta = _log_unchecked(R @ np.swapaxes(R_d, -1, -2))
    omega_e = np.einsum("...ij,...j->...i", R_d, omega - omega_d)
    return np.concatenate([theta, omega_e], axis=-1)


def tracking_error(R, omega, R_d, omega_d) -> np.ndarray:
    """Validated :func:`tracking_error_unchecked`: rotations checked, vectors finite ``(..., 3)``."""
    R = validate_rotation(R, "R")
    R_d = validate_rotation(R_d, "R_d")
    omega = validate_vectors(omega, "omega")
    omega_d = validate_vectors(omega_d, "omega_d")
    return tracking_error_unchecked(R, omega, R_d, omega_d)
