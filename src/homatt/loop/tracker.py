"""The torque law (paper eq. (23)) and the real-time :class:`AttitudeTracker`.

One control period: measured (R, omega) and the reference at t -> xi (error map) -> u(xi)
(controller) -> torque ``M = J [R_d^T u - hat(omega_d) omega + domega_d] + omega x J omega``,
then per-axis saturation.  With this M, ``d omega_e/dt = u`` exactly for the rigid body (eq. (1))
(proof of Theorem 3).  :func:`tracker_step` is that period, compiled; the simulator calls it at
every control instant and :class:`AttitudeTracker` once per call, so a flight loop and a
simulation run the same code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import as_float_array
from .._jit import jit
from ..controllers.base import MEMORY, Controller, control_law, is_torque_law, torque_law_of
from .plant import validate_inertia
from ..so3 import (EXACT_ROTATION_DEFECT, QUATERNION_ORDERS, ROTATION_TOLERANCE, quaternion_to_matrix, rotation_defect,
                   validate_rotation, validate_vectors)
from .tracking_error import tracking_error_into
from .trajectories import Reference, reference_at, sample_reference

__all__ = ["torque_law", "torque_law_into", "tracker_step", "control_torque", "AttitudeTracker", "TrackerOutput",
           "validate_torque_limit", "add_wheel_momentum", "attitude_from_quaternion", "QUATERNION_TOLERANCE"]


@jit(hot=True)
def torque_law_into(u, Rd, w, wd, dwd, J, limit, M):
    """Eq. (23), then ``|M_i| <= limit_i`` (``limit`` inf: no saturation)."""
    a0 = Rd[0, 0] * u[0] + Rd[1, 0] * u[1] + Rd[2, 0] * u[2] - (wd[1] * w[2] - wd[2] * w[1]) + dwd[0]
    a1 = Rd[0, 1] * u[0] + Rd[1, 1] * u[1] + Rd[2, 1] * u[2] - (wd[2] * w[0] - wd[0] * w[2]) + dwd[1]
    a2 = Rd[0, 2] * u[0] + Rd[1, 2] * u[1] + Rd[2, 2] * u[2] - (wd[0] * w[1] - wd[1] * w[0]) + dwd[2]
    Jw0 = J[0, 0] * w[0] + J[0, 1] * w[1] + J[0, 2] * w[2]
    Jw1 = J[1, 0] * w[0] + J[1, 1] * w[1] + J[1, 2] * w[2]
    Jw2 = J[2, 0] * w[0] + J[2, 1] * w[1] + J[2, 2] * w[2]
    M[0] = J[0, 0] * a0 + J[0, 1] * a1 + J[0, 2] * a2 + (w[1] * Jw2 - w[2] * Jw1)
    M[1] = J[1, 0] * a0 + J[1, 1] * a1 + J[1, 2] * a2 + (w[2] * Jw0 - w[0] * Jw2)
    M[2] = J[2, 0] * a0 + J[2, 1] * a1 + J[2, 2] * a2 + (w[0] * Jw1 - w[1] * Jw0)
    saturate(M, limit)


@jit(hot=True)
def add_wheel_momentum(M, w, h0, h1, h2, limit):
    """``M <- sat(M + omega x h_w)``: with reaction wheels of total angular momentum ``h_w``
    (body frame, N m s) the body's angular momentum is ``J omega + h_w``, and eq. (23)'s
    gyroscopic term becomes ``omega x (J omega + h_w)`` (``M`` here is the unsaturated torque
    of eq. (23); the wheels' own momentum change is the actuator's, not the law's)."""
    M[0] += w[1] * h2 - w[2] * h1
    M[1] += w[2] * h0 - w[0] * h2
    M[2] += w[0] * h1 - w[1] * h0
    saturate(M, limit)


@jit(hot=True)
def saturate(M, limit):
    """``|M_i| <= limit_i`` (``limit`` inf: no saturation)."""
    for a in range(3):
        if M[a] > limit[a]:
            M[a] = limit[a]
        elif M[a] < -limit[a]:
            M[a] = -limit[a]


@jit(hot=True)
def control_torque(controller, memory, J, limit, xi, w, Rd, wd, dwd, M, u):
    """The control period from a known error ``xi``: ``u`` (law), ``M`` (torque law +
    saturation); returns the law's Lyapunov value at xi (NaN if none).  A controller whose law
    gives the torque itself (``controllers.base.TORQUE_LAWS``, e.g. Lee's) skips eq. (23)."""
    if is_torque_law(controller):
        V = torque_law_of(controller, xi, w, Rd, wd, dwd, J, M, u, memory)
        saturate(M, limit)
        return V
    V = control_law(controller, xi, u, memory)
    torque_law_into(u, Rd, w, wd, dwd, J, limit, M)
    return V


@jit
def tracker_step(controller, memory, J, limit, R, w, Rd, wd, dwd, M, xi, u, Re):
    """One control period: ``xi`` (error map), ``u`` (law), ``M`` (torque law + saturation).

    Returns the law's Lyapunov value at xi (NaN if none).  ``Re``: 3x3 scratch."""
    tracking_error_into(R, w, Rd, wd, xi, Re)
    return control_torque(controller, memory, J, limit, xi, w, Rd, wd, dwd, M, u)


_NO_LIMIT = np.full(3, np.inf)

# status codes of the single-call kernel (raised as ValueError by AttitudeTracker)
_OK, _NOT_ROTATION, _NEEDS_FIX, _BAD_RATE, _BAD_TIME, _BAD_OUTPUT = 0, 1, 2, 3, 4, 5


@jit
def _check_state(R, w):
    ortho, det = rotation_defect(R)
    if not (ortho <= ROTATION_TOLERANCE and abs(det - 1.0) <= ROTATION_TOLERANCE):
        return _NOT_ROTATION
    if ortho > EXACT_ROTATION_DEFECT:
        return _NEEDS_FIX
    if not (math.isfinite(w[0]) and math.isfinite(w[1]) and math.isfinite(w[2])):
        return _BAD_RATE
    return _OK


@jit
def _checked_step(controller, memory, J, limit, R, w, Rd, wd, dwd, M, xi, u, Re):
    tracker_step(controller, memory, J, limit, R, w, Rd, wd, dwd, M, xi, u, Re)
    if not (math.isfinite(M[0]) and math.isfinite(M[1]) and math.isfinite(M[2])):
        return _BAD_OUTPUT
    return _OK


@jit
def _track_once(controller, reference, memory, J, limit, t, R, w, M, xi, u, Rd, wd, dwd, Re):
    """The tracker's single call: checks, reference at t (compiled), control period."""
    status = _check_state(R, w)
    if status != _OK:
        return status
    if not math.isfinite(t) or not reference_at(reference, t, Rd, wd, dwd):
        return _BAD_TIME
    return _checked_step(controller, memory, J, limit, R, w, Rd, wd, dwd, M, xi, u, Re)


@jit
def _track_given(controller, memory, J, limit, R, w, Rd, wd, dwd, M, xi, u, Re):
    """The single call for a reference sample given by the host."""
    status = _check_state(R, w)
    if status != _OK:
        return status
    return _checked_step(controller, memory, J, limit, R, w, Rd, wd, dwd, M, xi, u, Re)


@jit
def _track_wheels(controller, reference, memory, J, limit, t, R, w, h, M, xi, u, Rd, wd, dwd, Re, free):
    """The single call with wheel momentum ``h`` (3,): eq. (23) unsaturated (``free``: inf limits),
    then the wheels' gyroscopic term and the saturation."""
    status = _track_once(controller, reference, memory, J, free, t, R, w, M, xi, u, Rd, wd, dwd, Re)
    if status == _OK:
        add_wheel_momentum(M, w, h[0], h[1], h[2], limit)
    return status


@jit
def _wheel_rows(M, w, h, limit):
    for k in range(M.shape[0]):
        add_wheel_momentum(M[k], w[k], h[k, 0], h[k, 1], h[k, 2], limit)


@jit
def _track_rows(controller, J, limit, R, w, Rd, wd, dwd, M, xi, u, V, memory, Re):
    for k in range(R.shape[0]):
        for j in range(MEMORY):
            memory[j] = math.nan
        V[k] = tracker_step(controller, memory, J, limit, R[k], w[k], Rd[k], wd[k], dwd[k], M[k], xi[k], u[k], Re)


def torque_law(u, R_d, omega, omega_d, domega_d, inertia, torque_limit=None) -> np.ndarray:
    """Eq. (23): ``M = J [R_d^T u - omega_d x omega + domega_d] + omega x J omega``.

    Batched (broadcast): u, omega, omega_d, domega_d ``(..., 3)``, R_d ``(..., 3, 3)``; inertia
    ``(3, 3)``.  ``omega`` is the (measured) body rate."""
    J = validate_inertia(inertia)
    if J.shape != (3, 3):
        raise ValueError("torque_law takes one 3x3 inertia")
    limit = validate_torque_limit(torque_limit)
    arrays = [validate_vectors(u, "u"), validate_rotation(R_d, "R_d"), validate_vectors(omega, "omega"),
              validate_vectors(omega_d, "omega_d"), validate_vectors(domega_d, "domega_d")]
    shape = np.broadcast_shapes(arrays[0].shape[:-1], arrays[1].shape[:-2], *(a.shape[:-1] for a in arrays[2:]))
    u, Rd, w, wd, dwd = (np.ascontiguousarray(np.broadcast_to(a, shape + a.shape[-(2 if i == 1 else 1):]).reshape(
        (-1,) + a.shape[-(2 if i == 1 else 1):])) for i, a in enumerate(arrays))
    M = np.empty((len(u), 3))
    _torque_rows(u, Rd, w, wd, dwd, J, limit, M)
    return M.reshape(shape + (3,))


@jit
def _torque_rows(u, Rd, w, wd, dwd, J, limit, M):
    for k in range(u.shape[0]):
        torque_law_into(u[k], Rd[k], w[k], wd[k], dwd[k], J, limit, M[k])


#: largest accepted ``| |q| - 1 |`` of an attitude quaternion (the C library's HOMATT_QUAT_TOL)
QUATERNION_TOLERANCE = 1e-3


def attitude_from_quaternion(q, order: str, name: str = "q") -> np.ndarray:
    """Rotation matrices of unit quaternions ``q (..., 4)`` in ``order`` ("wxyz" / "xyzw"); a norm
    further than :data:`QUATERNION_TOLERANCE` from 1 is a ValueError naming ``name`` (a matrix, a
    3-vector or a scaled quaternion passed by mistake is not taken for an attitude)."""
    q = validate_vectors(q, name, size=4)
    n = np.linalg.norm(q, axis=-1)
    if not (np.abs(n - 1.0) <= QUATERNION_TOLERANCE).all():
        bad = float(np.asarray(n).ravel()[np.argmax(np.abs(np.asarray(n).ravel() - 1.0))])
        raise ValueError(f"{name} must be a unit quaternion ({order}; | |q| - 1 | <= {QUATERNION_TOLERANCE:g}), "
                         f"got |q| = {bad:.6g}")
    return quaternion_to_matrix(q, order=order)


def validate_torque_limit(limit) -> np.ndarray:
    """Per-axis saturation as a (3,) array (inf: none); a positive number or 3 positive numbers."""
    if limit is None:
        return np.full(3, np.inf)
    arr = np.asarray(limit, dtype=np.float64) if not isinstance(limit, str) else None
    if arr is None or arr.shape not in ((), (3,)) or not (arr > 0).all() or np.isnan(arr).any():
        raise ValueError(f"torque_limit must be a positive number or 3 positive numbers (N m), got {limit!r}")
    return np.ascontiguousarray(np.broadcast_to(arr, (3,)), dtype=np.float64).copy()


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
    reference : :class:`~homatt.loop.trajectories.Reference`
        ``evaluate(t) -> (R_d, omega_d, domega_d)``.
    torque_limit : float or (3,) array, optional
        Per-axis saturation ``|M_i| <= limit_i`` applied to the returned torque.

    quaternion_order : "wxyz" or "xyzw", optional
        Take the attitude as a unit quaternion ``q (..., 4)`` of R in this order (scalar first, as
        homatt's C library and PX4, or last, as scipy and RotorPy) wherever a rotation matrix is
        taken otherwise (``R`` of :meth:`step`, ``R`` and ``R_d`` of :meth:`step_with_reference`);
        ``| |q| - 1 | > QUATERNION_TOLERANCE`` is refused, as the C library refuses it.

    Notes
    -----
    ``R`` maps body to inertial frame (validated as a rotation), ``omega`` is the body rate.  A
    call with one state and a compiled reference (constant attitude, polynomial-rate integrated
    reference) is one compiled kernel; the tracker keeps the controller's warm start between
    calls, so one tracker instance serves one loop (it is not meant to be shared by threads).
    """

    def __init__(self, controller: Controller, inertia, reference, torque_limit=None, *, quaternion_order=None):
        if quaternion_order is not None and quaternion_order not in QUATERNION_ORDERS:
            raise ValueError(f"quaternion_order must be 'wxyz' (scalar first), 'xyzw' (scalar last) or None (rotation "
                             f"matrices), got {quaternion_order!r}")
        self.quaternion_order = quaternion_order
        if not isinstance(controller, Controller):
            raise TypeError("controller must be a homatt Controller (u_hom, u_fxt, u_1, u_2, ...)")
        if not hasattr(reference, "evaluate"):
            raise TypeError("reference must have evaluate(t) -> (R_d, omega_d, domega_d)")
        self.controller = controller
        self.inertia = validate_inertia(inertia)
        if self.inertia.shape != (3, 3):
            raise ValueError(f"inertia must be one 3x3 matrix, got shape {self.inertia.shape}")
        self.reference = reference
        self.torque_limit = None if torque_limit is None else validate_torque_limit(torque_limit)
        self._limit = validate_torque_limit(torque_limit)
        self._record = controller.record()
        self._reference_record = reference.record() if isinstance(reference, Reference) else None
        self._memory = np.full(MEMORY, np.nan)
        self._buffers = tuple(np.empty(n) for n in (3, 6, 3, 3, 3)) + (np.empty((3, 3)), np.empty((3, 3)))

    def reset(self) -> None:
        """Forget the controller's warm start and state (e.g. after a jump in time; a homogeneous
        PID's integral restarts at zero)."""
        self._memory[:] = np.nan

    def load_memory(self, memory) -> None:
        """Replace the controller's memory between calls by ``memory`` (MEMORY,), e.g. a state the
        host integrates itself (:meth:`HomogeneousIntegralController.set_integral`)."""
        memory = np.asarray(memory, dtype=np.float64)
        if memory.shape != self._memory.shape:
            raise ValueError(f"memory must have shape {self._memory.shape}, got {memory.shape}")
        self._memory[:] = memory

    @property
    def memory(self) -> np.ndarray:
        """A copy of the controller's memory between calls (its warm start, or the state of a
        law with one, e.g. :meth:`HomogeneousIntegralController.integral` reads the integral)."""
        return self._memory.copy()

    def _single(self, t: float, R, omega, h=None) -> TrackerOutput:
        M, xi, u, wd, dwd, Rd, Re = self._buffers
        if h is None:
            status = _track_once(self._record, self._reference_record, self._memory, self.inertia, self._limit,
                                 t, R, omega, M, xi, u, Rd, wd, dwd, Re)
        else:
            status = _track_wheels(self._record, self._reference_record, self._memory, self.inertia, self._limit,
                                   t, R, omega, h, M, xi, u, Rd, wd, dwd, Re, _NO_LIMIT)
        if status == _NEEDS_FIX:
            return self._single(t, validate_rotation(R, "R"), omega, h)
        return self._output(status, t, R, xi)

    def _attitude(self, q, name: str):
        """A quaternion argument (``quaternion_order``) as its rotation matrix."""
        return attitude_from_quaternion(q, self.quaternion_order, name)

    def step_with_reference(self, R, omega, R_d, omega_d, domega_d, wheel_momentum=None) -> TrackerOutput:
        """One control period for a reference sample the host already has (e.g. tabulated);
        one compiled call, with the same checks as :meth:`step` (``wheel_momentum`` as there).
        With ``quaternion_order``, ``R`` and ``R_d`` are quaternions."""
        if self.quaternion_order is not None:
            R, R_d = self._attitude(R, "q"), self._attitude(R_d, "q_d")
        R = np.ascontiguousarray(R, dtype=np.float64)
        omega = np.ascontiguousarray(omega, dtype=np.float64)
        if R.shape != (3, 3) or omega.shape != (3,):
            raise ValueError(f"step_with_reference takes one state: R (3, 3), omega (3,); got {R.shape}, {omega.shape}")
        M, xi, u, _, _, _, Re = self._buffers
        args = tuple(np.ascontiguousarray(a, dtype=np.float64) for a in (R_d, omega_d, domega_d))
        h = None if wheel_momentum is None else validate_vectors(wheel_momentum, "wheel_momentum")
        if h is not None and h.shape != (3,):
            raise ValueError(f"wheel_momentum must be (3,) here, got {h.shape}")
        limit = self._limit if h is None else _NO_LIMIT
        status = _track_given(self._record, self._memory, self.inertia, limit, R, omega, *args, M, xi, u, Re)
        if status == _NEEDS_FIX:
            return self.step_with_reference(validate_rotation(R, "R"), omega, R_d, omega_d, domega_d, wheel_momentum)
        if status == _OK and h is not None:
            add_wheel_momentum(M, omega, h[0], h[1], h[2], self._limit)
        return self._output(status, math.nan, R, xi)

    def _output(self, status: int, t: float, R, xi) -> TrackerOutput:
        M, xi, u = self._buffers[:3]
        if status == _OK:
            return TrackerOutput(M.copy(), xi.copy(), u.copy())
        if status == _NOT_ROTATION:
            validate_rotation(R, "R")  # raises with the details
        if status == _BAD_RATE:
            raise ValueError("omega contains NaN or inf")
        if status == _BAD_TIME:
            self.reference.evaluate(np.asarray(t))  # raises with the reference's own message
            raise ValueError(f"t = {t!r} is not a valid time for this reference")
        raise ValueError(f"the controller returned a non-finite torque at t = {t:g} (xi = {xi.tolist()})")

    def step(self, t, R, omega, wheel_momentum=None) -> TrackerOutput:
        """Validated evaluation at time ``t`` (scalar, or a batch matching R's leading shape).

        ``wheel_momentum``: the reaction wheels' total angular momentum ``h_w`` in body axes
        (N m s; (3,) or matching the batch), whose gyroscopic term ``omega x h_w`` joins eq. (23)
        before the saturation (:func:`add_wheel_momentum`), as Basilisk's wheel messages give it.
        With ``quaternion_order``, ``R`` is the attitude's quaternion ``(..., 4)``."""
        if self.quaternion_order is not None:
            R = self._attitude(R, "q")
        if wheel_momentum is not None:
            h = validate_vectors(wheel_momentum, "wheel_momentum")
            R = validate_rotation(R, "R")
            omega = validate_vectors(omega, "omega")
            if h.shape not in ((3,), omega.shape):
                raise ValueError(f"wheel_momentum must be (3,) or shaped like omega {omega.shape}, got {h.shape}")
            if R.shape == (3, 3) and omega.shape == (3,) and self._reference_record is not None \
                    and isinstance(t, (float, int)) and not isinstance(t, bool):
                return self._single(float(t), np.ascontiguousarray(R), np.ascontiguousarray(omega),
                                    np.ascontiguousarray(h, dtype=np.float64))
            out = self._evaluate(t, R, omega, _NO_LIMIT)  # eq. (23) unsaturated, then the wheels' term
            shape = omega.shape
            M = np.ascontiguousarray(out.torque.reshape(-1, 3))
            _wheel_rows(M, np.ascontiguousarray(omega.reshape(-1, 3), dtype=np.float64),
                        np.ascontiguousarray(np.broadcast_to(h, shape).reshape(-1, 3), dtype=np.float64),
                        self._limit)
            return TrackerOutput(M.reshape(shape), out.xi, out.u)
        if (self._reference_record is not None and isinstance(R, np.ndarray) and R.shape == (3, 3)
                and R.dtype == np.float64 and isinstance(omega, np.ndarray) and omega.shape == (3,)
                and omega.dtype == np.float64 and isinstance(t, (float, int)) and not isinstance(t, bool)):
            return self._single(float(t), np.ascontiguousarray(R), np.ascontiguousarray(omega))
        return self._evaluate(t, R, omega, self._limit)

    def _evaluate(self, t, R, omega, limit) -> TrackerOutput:
        """The validated general evaluation (batches, or a reference without a compiled record),
        saturated at ``limit``."""
        R = validate_rotation(R, "R")
        omega = validate_vectors(omega, "omega")
        if R.shape[:-2] != omega.shape[:-1]:
            raise ValueError(f"R {R.shape} and omega {omega.shape} have different batch shapes")
        t = as_float_array(t, "t")
        if not np.isfinite(t).all():
            raise ValueError("t must be finite, got NaN or inf")
        if t.shape not in ((), R.shape[:-2]):
            raise ValueError(f"t has shape {t.shape}, expected () or R's batch shape {R.shape[:-2]}")
        R_d, omega_d, domega_d = sample_reference(self.reference, t)
        shape = R.shape[:-2]
        flat = [np.ascontiguousarray(np.broadcast_to(a, shape + a.shape[a.ndim - k:]).reshape((-1,) + a.shape[a.ndim - k:]))
                for a, k in ((R, 2), (omega, 1), (R_d, 2), (omega_d, 1), (domega_d, 1))]
        n = len(flat[0])
        M, xi, u, V = np.empty((n, 3)), np.empty((n, 6)), np.empty((n, 3)), np.empty(n)
        if not shape:  # one state: keep the warm start of this tracker
            tracker_step(self._record, self._memory, self.inertia, limit, flat[0][0], flat[1][0],
                         flat[2][0], flat[3][0], flat[4][0], M[0], xi[0], u[0], self._buffers[-1])
        else:
            _track_rows(self._record, self.inertia, limit, *flat, M, xi, u, V, np.empty(MEMORY), np.empty((3, 3)))
        if not np.isfinite(M).all():
            raise ValueError("the controller returned a non-finite torque")
        return TrackerOutput(M.reshape(shape + (3,)), xi.reshape(shape + (6,)), u.reshape(shape + (3,)))

    def __call__(self, t, R, omega, wheel_momentum=None) -> np.ndarray:
        """Torque ``M`` (body frame) for measured ``(R, omega)`` at time ``t`` (and the wheels'
        momentum ``h_w``, see :meth:`step`)."""
        return self.step(t, R, omega, wheel_momentum).torque
