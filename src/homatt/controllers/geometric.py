"""Lee's geometric attitude controller (Lee, Leok, McClamroch, "Geometric tracking control of a
quadrotor UAV on SE(3)", CDC 2010, eq. (11)-(16) for the attitude), the baseline users expect
beside u_1 and u_2, exactly as published:

    e_R = (R_d^T R - R^T R_d)^vee / 2,     e_Omega = Omega - R^T R_d Omega_d,
    M = -k_R e_R - k_Omega e_Omega + Omega x J Omega - J (hat(Omega) R^T R_d Omega_d - R^T R_d dOmega_d).

Its torque needs the reference and the inertia, so it is a torque law (``TORQUE_LAWS``), not a
u(xi): from homatt's error ``theta_e`` (``R = Exp(theta_e) R_d``), ``R_d^T R = Exp(phi)`` with
``phi = R_d^T theta_e``, so ``e_R = (sin|phi|/|phi|) phi`` and ``R^T R_d v = Exp(-phi) v`` (Rodrigues).
The law also writes the equivalent virtual control
``u = R_d [J^{-1}(M - Omega x J Omega) + Omega_d x Omega - dOmega_d]``, for which eq. (23)
gives this same M.  Conventions as homatt's: R body to inertial, Omega in the body frame.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._checks import validate_inertia
from .._jit import jit
from ..design.theorem3 import gain_matrix
from .base import CONTROL_LAWS, TORQUE_LAWS, Controller
from .kinds import ControllerKind, Parameter, register_controller_kind

__all__ = ["GeometricController", "GeometricRecord"]


class GeometricRecord(NamedTuple):
    kR: np.ndarray      # (3, 3), N m per unit of e_R
    kOmega: np.ndarray  # (3, 3), N m s


@jit(hot=True)
def _rotate_back(p0, p1, p2, s1, c1, v0, v1, v2):
    """``Exp(-phi) v = v - (sin t/t) phi x v + ((1 - cos t)/t^2) phi x (phi x v)``."""
    x0 = p1 * v2 - p2 * v1
    x1 = p2 * v0 - p0 * v2
    x2 = p0 * v1 - p1 * v0
    y0 = p1 * x2 - p2 * x1
    y1 = p2 * x0 - p0 * x2
    y2 = p0 * x1 - p1 * x0
    return v0 - s1 * x0 + c1 * y0, v1 - s1 * x1 + c1 * y1, v2 - s1 * x2 + c1 * y2


@TORQUE_LAWS.register(GeometricRecord)
@jit
def _law(p, xi, w, Rd, wd, dwd, J, M, u, memory):
    p0 = Rd[0, 0] * xi[0] + Rd[1, 0] * xi[1] + Rd[2, 0] * xi[2]  # phi = R_d^T theta_e
    p1 = Rd[0, 1] * xi[0] + Rd[1, 1] * xi[1] + Rd[2, 1] * xi[2]
    p2 = Rd[0, 2] * xi[0] + Rd[1, 2] * xi[1] + Rd[2, 2] * xi[2]
    t2 = p0 * p0 + p1 * p1 + p2 * p2
    t = math.sqrt(t2)
    if t < 1e-4:  # series: sin t/t and (1 - cos t)/t^2
        s1 = 1.0 - t2 / 6.0
        c1 = 0.5 - t2 / 24.0
    else:
        s1 = math.sin(t) / t
        c1 = (1.0 - math.cos(t)) / t2
    a0, a1, a2 = _rotate_back(p0, p1, p2, s1, c1, wd[0], wd[1], wd[2])     # R^T R_d Omega_d
    b0, b1, b2 = _rotate_back(p0, p1, p2, s1, c1, dwd[0], dwd[1], dwd[2])  # R^T R_d dOmega_d
    eR0, eR1, eR2 = s1 * p0, s1 * p1, s1 * p2
    eW0, eW1, eW2 = w[0] - a0, w[1] - a1, w[2] - a2
    Jw0 = J[0, 0] * w[0] + J[0, 1] * w[1] + J[0, 2] * w[2]
    Jw1 = J[1, 0] * w[0] + J[1, 1] * w[1] + J[1, 2] * w[2]
    Jw2 = J[2, 0] * w[0] + J[2, 1] * w[1] + J[2, 2] * w[2]
    g0 = w[1] * Jw2 - w[2] * Jw1  # Omega x J Omega
    g1 = w[2] * Jw0 - w[0] * Jw2
    g2 = w[0] * Jw1 - w[1] * Jw0
    q0 = (w[1] * a2 - w[2] * a1) - b0  # hat(Omega) R^T R_d Omega_d - R^T R_d dOmega_d
    q1 = (w[2] * a0 - w[0] * a2) - b1
    q2 = (w[0] * a1 - w[1] * a0) - b2
    for i in range(3):
        M[i] = (-(p.kR[i, 0] * eR0 + p.kR[i, 1] * eR1 + p.kR[i, 2] * eR2)
                - (p.kOmega[i, 0] * eW0 + p.kOmega[i, 1] * eW1 + p.kOmega[i, 2] * eW2)
                - (J[i, 0] * q0 + J[i, 1] * q1 + J[i, 2] * q2))
    M[0] += g0
    M[1] += g1
    M[2] += g2
    # the equivalent virtual control: J^{-1}(M - Omega x J Omega) by cofactors, then eq. (23) inverted
    r0, r1, r2 = M[0] - g0, M[1] - g1, M[2] - g2
    det = (J[0, 0] * (J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]) - J[0, 1] * (J[1, 0] * J[2, 2] - J[1, 2] * J[2, 0])
           + J[0, 2] * (J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]))
    z0 = ((J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]) * r0 - (J[0, 1] * J[2, 2] - J[0, 2] * J[2, 1]) * r1
          + (J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]) * r2) / det
    z1 = (-(J[1, 0] * J[2, 2] - J[1, 2] * J[2, 0]) * r0 + (J[0, 0] * J[2, 2] - J[0, 2] * J[2, 0]) * r1
          - (J[0, 0] * J[1, 2] - J[0, 2] * J[1, 0]) * r2) / det
    z2 = ((J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]) * r0 - (J[0, 0] * J[2, 1] - J[0, 1] * J[2, 0]) * r1
          + (J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) * r2) / det
    z0 += (wd[1] * w[2] - wd[2] * w[1]) - dwd[0]
    z1 += (wd[2] * w[0] - wd[0] * w[2]) - dwd[1]
    z2 += (wd[0] * w[1] - wd[1] * w[0]) - dwd[2]
    for i in range(3):
        u[i] = Rd[i, 0] * z0 + Rd[i, 1] * z1 + Rd[i, 2] * z2
    return math.nan


@CONTROL_LAWS.register(GeometricRecord)
@jit
def _no_virtual_law(p, xi, u, memory):
    """Never runs (control_torque takes the torque law for this record); it exists so that the
    virtual-control branch type-checks for every record."""
    for i in range(3):
        u[i] = math.nan
    return math.nan


class GeometricController(Controller):
    """Lee's geometric controller with gains ``kR`` (N m) and ``kOmega`` (N m s): positive scalars or
    3x3 SPD matrices.  ``GeometricController.matching(kp, kd, J)`` gives the gains whose
    linearization is the PD ``u = -kp theta_e - kd omega_e`` (``kR = kp J``, ``kOmega = kd J``),
    for comparing with u_2 at the same linear behaviour."""

    name = "lee"

    def __init__(self, kR, kOmega):
        self.kR = gain_matrix(kR, "kR")
        self.kOmega = gain_matrix(kOmega, "kOmega")
        self._record = GeometricRecord(np.ascontiguousarray(self.kR), np.ascontiguousarray(self.kOmega))

    @classmethod
    def matching(cls, kp, kd, inertia) -> "GeometricController":
        """The controller whose linearization at zero error is the PD ``u = -kp theta_e - kd omega_e``
        on a body of inertia ``inertia`` (3x3): ``kR = kp J``, ``kOmega = kd J``."""
        J = validate_inertia(inertia)
        if J.shape != (3, 3):
            raise ValueError(f"inertia must be one 3x3 matrix, got shape {J.shape}")
        return cls(gain_matrix(kp, "kp") @ J, gain_matrix(kd, "kd") @ J)

    def record(self) -> GeometricRecord:
        return self._record

    def evaluate_with_value(self, xi):
        raise TypeError("Lee's controller gives a torque from the state and the reference, not a u(xi): run it "
                        "through AttitudeTracker, simulate or the hosts")


def _build(p: dict, context) -> tuple:
    if p["kR"] is None and p["kOmega"] is None:  # the gains whose linearization is u_2's (kp = 12, kd = 6)
        return GeometricController.matching(12.0, 6.0, context.inertia), None
    kR, kW = (np.diag(g) if np.ndim(g) == 1 else g for g in (1.0 if p["kR"] is None else p["kR"],
                                                             1.0 if p["kOmega"] is None else p["kOmega"]))
    return GeometricController(kR, kW), None


register_controller_kind(ControllerKind(
    "lee", "Lee, Leok and McClamroch's geometric controller (a torque law)",
    {"kR": Parameter(None, "gain", help="attitude gain, N m (default: 12 J, u_2's linearization)"),
     "kOmega": Parameter(None, "gain", help="rate gain, N m s (default: 6 J)")}, _build))
