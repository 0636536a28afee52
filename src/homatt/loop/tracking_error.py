"""The error map: (R, omega) and the reference (R_d, omega_d) -> xi = [theta_e; omega_e], and jumps.

Paper Section 4.2, eq. (17): ``R_e = R R_d^T = Exp(theta_e)`` with ``|theta_e| <= pi`` and
``omega_e = R_d (omega - omega_d)``; then ``dR_e/dt = R_e hat(omega_e)`` and
``d theta_e/dt = J_r^{-1}(theta_e) omega_e``.  R maps body to inertial frame, omega and omega_d
are body-frame angular velocities.

A jump of the impulsive model (eq. (19): ``theta_e -> -theta_e`` when ``|theta_e|`` reaches
pi moving outwards) shows up between two samples of the rotation-matrix plant as a sign flip of
Log: between nearby samples theta_e moves by O(dt), across a jump by ~2 pi.  :func:`is_jump` is
the one test for it, used by the engine at every step and by :func:`log_sign_flipped` on sampled
trajectories (results, MuJoCo).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit
from ..so3 import log_into, validate_rotation, validate_vectors

__all__ = ["tracking_error", "tracking_error_into", "is_jump", "log_sign_flipped", "xi_norms"]


@jit(hot=True)
def tracking_error_into(R, w, Rd, wd, xi, Re):
    """``xi (6,) <- [Log(R R_d^T); R_d (w - w_d)]`` (``Re``: 3x3 scratch, left holding R_e)."""
    for a in range(3):
        for b in range(3):
            Re[a, b] = R[a, 0] * Rd[b, 0] + R[a, 1] * Rd[b, 1] + R[a, 2] * Rd[b, 2]
    log_into(Re, xi[0:3])
    d0, d1, d2 = w[0] - wd[0], w[1] - wd[1], w[2] - wd[2]
    for a in range(3):
        xi[3 + a] = Rd[a, 0] * d0 + Rd[a, 1] * d1 + Rd[a, 2] * d2


@jit(hot=True)
def is_jump(t0, t1, t2, s0, s1, s2):
    """True if theta_e went from ``t`` to ``s`` through a reset: ``|s - t| > pi``."""
    d0, d1, d2 = s0 - t0, s1 - t1, s2 - t2
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) > math.pi


@jit
def _error_rows(R, w, Rd, wd, xi, Re):
    for k in range(R.shape[0]):
        tracking_error_into(R[k], w[k], Rd[k], wd[k], xi[k], Re)


@jit
def _jump_rows(a, b, out):
    for k in range(a.shape[0]):
        out[k] = is_jump(a[k, 0], a[k, 1], a[k, 2], b[k, 0], b[k, 1], b[k, 2])


def log_sign_flipped(theta_prev, theta_new) -> np.ndarray:
    """True where Log jumped between two samples (:func:`is_jump`), batched over leading axes."""
    a, b = np.broadcast_arrays(np.asarray(theta_prev, dtype=np.float64), np.asarray(theta_new, dtype=np.float64))
    fa = np.ascontiguousarray(a.reshape(-1, 3))
    fb = np.ascontiguousarray(b.reshape(-1, 3))
    out = np.empty(len(fa), dtype=np.bool_)
    _jump_rows(fa, fb, out)
    return out.reshape(a.shape[:-1])


def tracking_error(R, omega, R_d, omega_d) -> np.ndarray:
    """``xi = [Log(R R_d^T); R_d (omega - omega_d)]`` of shape ``(..., 6)``, batched (broadcast).

    Rotations are validated (:func:`homatt.so3.validate_rotation`), vectors must be finite."""
    R = validate_rotation(R, "R")
    R_d = validate_rotation(R_d, "R_d")
    omega = validate_vectors(omega, "omega")
    omega_d = validate_vectors(omega_d, "omega_d")
    shape = np.broadcast_shapes(R.shape[:-2], R_d.shape[:-2], omega.shape[:-1], omega_d.shape[:-1])
    flat = [np.ascontiguousarray(np.broadcast_to(a, shape + a.shape[-k:]).reshape((-1,) + a.shape[-k:]))
            for a, k in ((R, 2), (omega, 1), (R_d, 2), (omega_d, 1))]
    xi = np.empty((flat[0].shape[0], 6))
    _error_rows(*flat, xi, np.empty((3, 3)))
    return xi.reshape(shape + (6,))


@jit(hot=True)
def xi_norms(xi):
    """``(|xi|, |theta_e|, |omega_e|)`` of ``xi (6,)`` (the window statistics and the stop at
    ``|xi| < stop_tolerance``)."""
    t = math.sqrt(xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2])
    o = math.sqrt(xi[3] * xi[3] + xi[4] * xi[4] + xi[5] * xi[5])
    return math.sqrt(t * t + o * o), t, o
