"""python-control bridge: homatt's closed loop as a ``control.NonlinearIOSystem``, and the error
dynamics linearized at ``xi = 0`` as a ``control.StateSpace``.

Needs the ``control`` extra (``pip install "homatt[control]"``).

Conventions (as everywhere in homatt): ``R`` maps body to inertial frame, ``omega`` is the body
rate (rad/s), ``R_e = R R_d^T = Exp(theta_e)``, ``omega_e = R_d (omega - omega_d)``,
``xi = [theta_e; omega_e]``, SI units.

* :func:`tracking_system` -- the rigid body (paper eq. (1)) closed by an
  :class:`~homatt.loop.tracker.AttitudeTracker`.  State ``x = [q_w, q_x, q_y, q_z, omega]`` (unit
  quaternion, scalar first, of R; body rate), input an external body torque ``tau_ext`` (N m)
  added to the tracker's torque, outputs ``[xi, M]`` (the tracking error and the tracker's
  torque).  The tracker is evaluated wherever the ODE solver evaluates the vector field, i.e. the
  continuous-time closed loop; homatt's own ``simulate(..., sampling="stage")`` integrates the
  same loop with RKMK4 (``tests/test_control.py`` compares the two).
* :func:`linearized_error_system` -- ``d theta_e/dt = J_r^{-1}(theta_e) omega_e``,
  ``d omega_e/dt = u(xi) + R_d J^{-1} tau_ext`` (the error system under eq. (23))
  linearized at ``xi = 0``: ``A = [[0, I], [du/dtheta_e, du/domega_e]]``,
  ``B = [[0], [R_d J^{-1}]]``, ``C = I``.  It exists only for a controller differentiable at 0:
  u_2 (LinearPD) and u_hom with ``mu = 0``; for ``mu < 0`` the law is not Lipschitz at the
  origin (that is what makes it finite-time) and the function says so.
"""

from __future__ import annotations

import numpy as np

from .._checks import as_float_array
from ..controllers.base import Controller
from ..loop.plant import RigidBody, validate_inertia
from ..so3 import matrix_to_quaternion, quaternion_to_matrix, validate_rotation, validate_vectors
from ..loop.tracker import AttitudeTracker
from ..loop.trajectories import quaternion_rate

__all__ = ["tracking_system", "initial_state", "linearized_error_system", "STATE_NAMES", "OUTPUT_NAMES",
           "INPUT_NAMES", "INTEGRAL_NAMES"]

STATE_NAMES = ["q_w", "q_x", "q_y", "q_z", "omega_x", "omega_y", "omega_z"]
INPUT_NAMES = ["tau_ext_x", "tau_ext_y", "tau_ext_z"]
OUTPUT_NAMES = [f"theta_e_{a}" for a in "xyz"] + [f"omega_e_{a}" for a in "xyz"] + [f"M_{a}" for a in "xyz"]
ERROR_NAMES = OUTPUT_NAMES[:6]
INTEGRAL_NAMES = [f"z_{a}" for a in "xyz"]


def _control():
    try:
        import control
    except ImportError as exc:
        raise ImportError('homatt.integrations.control needs python-control: pip install "homatt[control]"') from exc
    return control


def initial_state(R0, omega0, z0=None) -> np.ndarray:
    """The bridge's state ``[q_w, q_x, q_y, q_z, omega]`` (7,) for attitude ``R0`` and body rate
    ``omega0``; with ``z0`` (3,), the integral of a controller that has one (10,)."""
    R0 = validate_rotation(R0, "R0")
    omega0 = validate_vectors(omega0, "omega0")
    if R0.shape != (3, 3) or omega0.shape != (3,):
        raise ValueError(f"initial_state takes one state: R0 (3, 3) and omega0 (3,), got {R0.shape} and {omega0.shape}")
    x = np.concatenate([matrix_to_quaternion(R0, scalar_first=True), omega0])
    if z0 is None:
        return x
    z0 = validate_vectors(z0, "z0")
    if z0.shape != (3,):
        raise ValueError(f"z0 must be one integral (3,), got shape {z0.shape}")
    return np.concatenate([x, z0])


def _attitude(x) -> np.ndarray:
    q = np.asarray(x[:4], dtype=np.float64)
    n = np.linalg.norm(q)
    if not np.isfinite(n) or n < 0.5:
        raise ValueError(f"the bridge's quaternion state has norm {n:.3g}: the integration left the unit sphere")
    # the solver does not keep |q| = 1 exactly; R is the rotation of the normalised quaternion
    return quaternion_to_matrix(q / n, scalar_first=True)


def tracking_system(tracker: AttitudeTracker, inertia=None, *, name: str = "homatt_tracking"):
    """The rigid body closed by ``tracker`` as a continuous-time ``control.NonlinearIOSystem``.

    Parameters
    ----------
    tracker : AttitudeTracker
        Controller, reference, the inertia its torque law assumes and the saturation.
    inertia : (3, 3) array, optional
        The plant's inertia J (kg m^2); default the tracker's (no model mismatch).

    Notes
    -----
    States ``STATE_NAMES`` (quaternion scalar first, body rate), inputs ``INPUT_NAMES`` (external
    body torque, N m), outputs ``OUTPUT_NAMES`` (``theta_e``, ``omega_e``, the tracker's torque).
    A controller with an integral (the homogeneous PID, ``integral_rate``) adds its integral ``z``
    as three states ``INTEGRAL_NAMES`` (zero in :func:`initial_state`), integrated by the solver
    in its continuous-time limit ``dz/dt = theta_e`` (with its anti-windup rules) instead of the
    law's once-per-period step.
    ``q`` is renormalised wherever it is read, and its dynamics carry a small pull back to the
    unit sphere, ``dq/dt = q (x) [0, omega] / 2 + (1 - |q|^2) q``, which vanishes on it.
    Use :func:`initial_state` for ``initial_state`` of ``control.input_output_response``.
    """
    control = _control()
    if not isinstance(tracker, AttitudeTracker):
        raise TypeError(f"tracker must be a homatt AttitudeTracker, got {type(tracker).__name__}")
    body = RigidBody(tracker.inertia if inertia is None else validate_inertia(inertia))
    if body.inertia.shape != (3, 3):
        raise ValueError(f"inertia must be one 3x3 matrix, got shape {body.inertia.shape}")

    integral = hasattr(tracker.controller, "integral_rate")

    def evaluate(t, x):
        if integral:  # the law sees the solver's z (its own step of z is discarded at the next call)
            memory = tracker.memory
            tracker.controller.set_integral(memory, x[7:10])
            tracker.load_memory(memory)
        return tracker.step(float(t), _attitude(x), np.asarray(x[4:7], dtype=np.float64))

    def update(t, x, u, params):
        x = np.asarray(x, dtype=np.float64)
        q, w = x[:4], x[4:7]
        out = evaluate(t, x)
        tau_ext = as_float_array(u, "tau_ext").reshape(3)
        dw = body.angular_acceleration(w, out.torque + tau_ext)
        dq = quaternion_rate(q.reshape(1, 4), w.reshape(1, 3))[0]  # dR/dt = R hat(w)
        dq += (1.0 - q @ q) * q
        if not integral:
            return np.concatenate([dq, dw])
        return np.concatenate([dq, dw, tracker.controller.integral_rate(x[7:10], out.xi[:3], out.u)])

    def output(t, x, u, params):
        out = evaluate(t, np.asarray(x, dtype=np.float64))
        return np.concatenate([out.xi, out.torque])

    states = list(STATE_NAMES) + (list(INTEGRAL_NAMES) if integral else [])
    return control.nlsys(update, output, inputs=list(INPUT_NAMES), outputs=list(OUTPUT_NAMES),
                         states=states, name=name, dt=0)


def _law_jacobian(controller: Controller) -> np.ndarray:
    """``du/dxi`` at 0 by central differences at two step sizes; ValueError if they disagree
    (the law is not differentiable at the origin)."""
    def jac(h):
        E = np.eye(6) * h
        return (controller.evaluate(E) - controller.evaluate(-E)).T / (2.0 * h)  # (3, 6)

    coarse, fine = jac(1e-3), jac(1e-6)
    scale = max(1.0, float(np.abs(fine).max()))
    if not np.all(np.isfinite(fine)) or np.abs(coarse - fine).max() > 1e-6 * scale:
        mu = getattr(getattr(controller, "design", None), "mu", None)
        degree = f" (degree mu = {mu:g})" if mu is not None else ""
        raise ValueError(
            f"{controller.name}{degree} is not differentiable at xi = 0, so its error dynamics have no "
            "linearization there; a finite-time law (mu < 0) is not Lipschitz at the origin. Use u_2 "
            "(LinearPD) or u_hom designed with mu = 0")
    return fine


def linearized_error_system(controller: Controller, inertia, R_d=None, *, name: str = "homatt_error_linear"):
    """The error dynamics under eq. (23) linearized at ``xi = 0``, as ``control.StateSpace``.

    ``A = [[0, I], [K_theta, K_omega]]`` with ``[K_theta, K_omega] = du/dxi (0)`` (for u_2 and for
    u_hom with ``mu = 0`` this is ``[-K1, -k2 I]``, so the poles are those of
    ``s^2 + k2 s + K1``), ``B = [[0], [R_d J^{-1}]]`` (an external body torque), ``C = I_6``,
    ``D = 0``.  ``R_d`` (default I) is the desired attitude at the linearization instant.
    """
    control = _control()
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a homatt Controller, got {type(controller).__name__}")
    J = validate_inertia(inertia)
    if J.shape != (3, 3):
        raise ValueError(f"inertia must be one 3x3 matrix, got shape {J.shape}")
    Rd = np.eye(3) if R_d is None else validate_rotation(R_d, "R_d")
    if Rd.shape != (3, 3):
        raise ValueError(f"R_d must be one 3x3 rotation, got shape {Rd.shape}")
    K = _law_jacobian(controller)
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :] = K
    B = np.zeros((6, 3))
    B[3:, :] = Rd @ np.linalg.inv(J)
    return control.ss(A, B, np.eye(6), np.zeros((6, 3)), inputs=list(INPUT_NAMES), outputs=list(ERROR_NAMES),
                      states=list(ERROR_NAMES), name=name)
