"""u_2, the linear PD of Section 5: ``u = -k_p theta_e - k_d omega_e`` (Theorem 3 with mu = 0)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..design.theorem3 import gain_matrix
from .base import CONTROL_LAWS, Controller
from .kinds import ControllerKind, Parameter, register_controller_kind

__all__ = ["LinearPD", "LinearRecord"]


class LinearRecord(NamedTuple):
    K: np.ndarray  # (3, 6): [-kp, -kd]


@CONTROL_LAWS.register(LinearRecord)
@jit
def _law(p, xi, u, memory):
    for a in range(3):
        acc = 0.0
        for j in range(6):
            acc += p.K[a, j] * xi[j]
        u[a] = acc
    return math.nan


class LinearPD(Controller):
    """``u_2 = -k_p theta_e - k_d omega_e`` (Section 5; Theorem 3 with mu = 0)."""

    name = "u_2"

    def __init__(self, kp=12.0, kd=6.0):
        self.kp = gain_matrix(kp, "kp")
        self.kd = gain_matrix(kd, "kd")
        self._record = LinearRecord(np.ascontiguousarray(np.hstack([-self.kp, -self.kd])))

    def record(self) -> LinearRecord:
        return self._record


register_controller_kind(ControllerKind(
    "u_2", "the linear PD u = -kp theta_e - kd omega_e (Section 5)",
    {"kp": Parameter(12.0, "gain", help="attitude gain"), "kd": Parameter(6.0, "gain", help="rate gain")},
    lambda p, context: (LinearPD(p["kp"], p["kd"]), None)))
