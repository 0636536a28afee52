"""u_1 of Shi et al. (paper Section 5): ``-J_r^{-T}(theta_e) k_p sig(theta_e)^a1 - k_d sig(omega_e)^a2``."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..design.theorem3 import gain_matrix, parse_number
from ..so3 import jr_inv_times
from .base import CONTROL_LAWS, Controller
from .kinds import ControllerKind, Parameter, register_controller_kind

__all__ = ["ShiFiniteTime", "ShiRecord", "JACOBIAN_OPTIONS"]

JACOBIAN_OPTIONS = ("inv_transpose", "inv")


class ShiRecord(NamedTuple):
    kp: np.ndarray
    kd: np.ndarray
    alpha1: float
    alpha2: float
    transpose: bool


@jit
def sig(v, a):
    """``|v|^a sign(v)`` (the paper's ``sig(x)^alpha`` componentwise: interpretation item 1)."""
    if v > 0.0:
        return v ** a
    if v < 0.0:
        return -((-v) ** a)
    return 0.0


@CONTROL_LAWS.register(ShiRecord)
@jit
def _law(p, xi, u, memory):
    s0 = sig(xi[0], p.alpha1)
    s1 = sig(xi[1], p.alpha1)
    s2 = sig(xi[2], p.alpha1)
    q0 = p.kp[0, 0] * s0 + p.kp[0, 1] * s1 + p.kp[0, 2] * s2
    q1 = p.kp[1, 0] * s0 + p.kp[1, 1] * s1 + p.kp[1, 2] * s2
    q2 = p.kp[2, 0] * s0 + p.kp[2, 1] * s1 + p.kp[2, 2] * s2
    # J_r^{-T}(theta) = J_r^{-1}(-theta)
    sgn = -1.0 if p.transpose else 1.0
    j0, j1, j2 = jr_inv_times(sgn * xi[0], sgn * xi[1], sgn * xi[2], q0, q1, q2)
    d0 = sig(xi[3], p.alpha2)
    d1 = sig(xi[4], p.alpha2)
    d2 = sig(xi[5], p.alpha2)
    u[0] = -j0 - (p.kd[0, 0] * d0 + p.kd[0, 1] * d1 + p.kd[0, 2] * d2)
    u[1] = -j1 - (p.kd[1, 0] * d0 + p.kd[1, 1] * d1 + p.kd[1, 2] * d2)
    u[2] = -j2 - (p.kd[2, 0] * d0 + p.kd[2, 1] * d1 + p.kd[2, 2] * d2)
    return math.nan


class ShiFiniteTime(Controller):
    """``u_1 = -J_r^{-T}(theta_e) k_p sig(theta_e)^{a1} - k_d sig(omega_e)^{a2}`` (Section 5).

    ``a1 = alpha``, ``a2 = 2 alpha/(1 + alpha)``, ``alpha in (0, 1)``; the closed loop is
    homogeneous of degree ``(alpha - 1)/(alpha + 1)`` (-1/3 for alpha = 1/2).
    ``jacobian="inv_transpose"`` (default, as printed) or ``"inv"`` (interpretation item 2).
    """

    name = "u_1"

    def __init__(self, kp=12.0, kd=6.0, alpha=0.5, jacobian: str = "inv_transpose"):
        self.kp = gain_matrix(kp, "kp")
        self.kd = gain_matrix(kd, "kd")
        alpha = parse_number(alpha, "alpha")
        if not 0.0 < alpha < 1.0:
            raise ValueError(f"alpha must lie in (0, 1), got {alpha:g}")
        if jacobian not in JACOBIAN_OPTIONS:
            raise ValueError(f"jacobian must be one of {JACOBIAN_OPTIONS}, got {jacobian!r}")
        self.alpha = alpha
        self.alpha2 = 2.0 * alpha / (1.0 + alpha)
        self.jacobian = jacobian
        self._record = ShiRecord(np.array(self.kp), np.array(self.kd), alpha, self.alpha2,
                                 jacobian == "inv_transpose")

    def record(self) -> ShiRecord:
        return self._record


register_controller_kind(ControllerKind(
    "u_1", "Shi et al.'s finite-time controller (Section 5)",
    {"kp": Parameter(12.0, "gain", help="attitude gain"), "kd": Parameter(6.0, "gain", help="rate gain"),
     "alpha": Parameter(0.5, help="exponent in (0, 1)"),
     "jacobian": Parameter("inv_transpose", "choice", ("inv_transpose", "inv"),
                           help="J_r^{-T} as printed, or J_r^{-1} (interpretation item 2)")},
    lambda p, context: (ShiFiniteTime(p["kp"], p["kd"], p["alpha"], jacobian=p["jacobian"]), None)))
