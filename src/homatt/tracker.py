"""The torque law (paper eq. (att_control)) and the real-time :class:`AttitudeTracker`.

One control period: measured (R, omega) and the reference at t -> xi (error map) -> u(xi)
(controller) -> torque ``M = J [R_d^T u - hat(omega_d) omega + domega_d] + omega x J omega``.
With this M, ``d omega_e/dt = u`` exactly for the rigid body (dyn) (proof of Theorem 3).
The simulator calls the same :meth:`AttitudeTracker.torque_unchecked` as a flight loop does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _kernels
from .controllers import Controller
from .plant import validate_inertia
from .so3 import cross, validate_rotation, validate_vectors
from .tracking_error import tracking_error_unchecked

__all__ = ["torque_law", "AttitudeTracker", "TrackerOutput"]


def torque_law(u, R_d, omega, omega_d, domega_d, inertia) -> np.ndarray:
    """Eq. (att_control): ``M = J [R_d^T u - omega_d x omega + domega_d] + omega x J omega``.

    All arguments batched: u, omega, omega_d, domega_d ``(..., 3)``, R_d ``(..., 3, 3)``,
    inertia ``(3, 3)`` or ``(..., 3, 3)``.  ``omega`` is the (measured) body rate.
    """
    a = np.einsum("...ji,...j->...i", R_d, u) - cross(omega_d, omega) + domega_d
    Ja = np.einsum("...ij,...j->...i", inertia, a)
    Jw = np.einsum("...ij,...j->...i", inertia, omega)
    return Ja + cross(omega, Jw)


@dataclass(frozen=True)
class TrackerOutput:
    """One tracker evaluation: ``torque`` (body frame, N m), ``xi`` and the virtual control ``u``."""

    torque: np.ndarray
    xi: np.ndarray
    u: np.ndarray


class AttitudeTracker:
    """Real-time attitude tracker: ``tracker(t, R, omega) -> torque``.

    Parameters
    ----------
    controller : :class:`~homatt.controllers.Controller`
        ``u(xi)``, e.g. ``HomogeneousController(design_attitude(-1/3, 12, 6))``.
    inertia : (3, 3) array
        Inertia matrix J used by the torque law (kg m^2), symmetric positive definite.
    reference : object with ``evaluate(t) -> (R_d, omega_d, domega_d)``
        See :mod:`homatt.trajectories`.
    torque_limit : float or (3,) array, optional
        Per-axis saturation ``|M_i| <= limit_i`` applied to the returned torque.

    ``R`` maps body to inertial frame (validated as a rotation), ``omega`` is the body rate.
    """

    def __init__(self, controller: Controller, inertia, reference, torque_limit=None):
        if not isinstance(controller, Controller):
            raise TypeError("controller must be a homatt Controller (u_hom, u_fxt, u_1, u_2, ...)")
        if not hasattr(reference, "evaluate"):
            raise TypeError("reference must have evaluate(t) -> (R_d, omega_d, domega_d)")
        self.controller = controller
        self.inertia = validate_inertia(inertia)
        self.reference = reference
        self.torque_limit = _validate_limit(torque_limit)
        self._compiled = controller.numba_params() if _kernels.AVAILABLE and self.inertia.shape == (3, 3) else None
        self._limit = np.full(3, np.inf) if self.torque_limit is None else self.torque_limit

    def torque_unchecked(self, R, omega, R_d, omega_d, domega_d, inertia=None) -> TrackerOutput:
        """The control period without input checks (the simulator's hot path).

        ``inertia`` overrides the tracker's J for this call (the simulator passes the rows of a
        per-trajectory inertia).  A single state (R of shape (3, 3)) runs one compiled kernel
        when numba is available."""
        J = self.inertia if inertia is None else inertia
        if self._compiled is not None and inertia is None and np.ndim(R) == 2 and np.ndim(R_d) == 2:
            M, xi, u = np.empty(3), np.empty(6), np.empty(3)
            _kernels.tracker_torque(
                np.ascontiguousarray(R, dtype=np.float64), np.ascontiguousarray(omega, dtype=np.float64),
                np.ascontiguousarray(R_d), np.ascontiguousarray(omega_d), np.ascontiguousarray(domega_d),
                self.inertia, self._limit, *self._compiled, M, xi, u,
            )
            return TrackerOutput(M, xi, u)
        xi = tracking_error_unchecked(R, omega, R_d, omega_d)
        u = self.controller.evaluate(xi)
        M = torque_law(u, R_d, omega, omega_d, domega_d, J)
        if self.torque_limit is not None:
            M = np.clip(M, -self.torque_limit, self.torque_limit)
        return TrackerOutput(M, xi, u)

    def step(self, t, R, omega) -> TrackerOutput:
        """Validated evaluation at time ``t`` (scalar or batch matching R's leading shape)."""
        R = validate_rotation(R, "R")
        omega = validate_vectors(omega, "omega")
        if R.shape[:-2] != omega.shape[:-1]:
            raise ValueError(f"R {R.shape} and omega {omega.shape} have different batch shapes")
        t = np.asarray(t, dtype=np.float64)
        if not np.all(np.isfinite(t)):
            raise ValueError("t must be finite")
        R_d, omega_d, domega_d = self.reference.evaluate(float(t) if t.ndim == 0 else t)
        return self.torque_unchecked(R, omega, R_d, omega_d, domega_d)

    def __call__(self, t, R, omega) -> np.ndarray:
        """Torque ``M`` (body frame) for measured ``(R, omega)`` at time ``t``."""
        return self.step(t, R, omega).torque


def _validate_limit(limit):
    if limit is None:
        return None
    arr = np.asarray(limit, dtype=np.float64)
    if arr.shape not in ((), (3,)) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError("torque_limit must be a positive number or 3 positive numbers")
    return np.broadcast_to(arr, (3,)).copy()
