"""A gravity-gradient torque as a disturbance
==========================================

A gravity-gradient torque as a homatt disturbance: one file, no edits in homatt.

``M = 3 mu / r^3  c x (J c)`` with ``c = R^T n`` the unit nadir direction in the body frame
(``n`` in the inertial frame, R body to inertial; Wie, *Space Vehicle Dynamics and Control*,
eq. (7.32)).  The orbit is not propagated: ``n`` is fixed, which is the torque seen over a
slew much shorter than the orbital period.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from homatt import jit
from homatt.loop.parts import DISTURBANCE_LAWS, Disturbance

EARTH_MU = 3.986004418e14  # m^3 / s^2


class GravityGradientRecord(NamedTuple):
    inertia: np.ndarray  # (N, 3, 3) kg m^2
    rate: np.ndarray  # (N,) 3 mu / r^3 (1/s^2); 0 where none acts
    nadir: np.ndarray  # (N, 3) unit vector, inertial frame


@dataclass(frozen=True)
class GravityGradient(Disturbance):
    """Gravity-gradient torque on a body of inertia ``inertia`` at orbit radius ``radius`` (m)."""

    inertia: Any
    radius: float = 6.778e6
    nadir: Any = (0.0, 0.0, -1.0)
    mu: float = EARTH_MU
    needs_attitude = True  # the law reads the stage's attitude R

    def describe(self) -> str:
        return f"gravity gradient at r = {self.radius:g} m"

    @classmethod
    def batch_records(cls, acting, seeds):
        n = len(acting)
        record = GravityGradientRecord(np.zeros((n, 3, 3)), np.zeros(n), np.zeros((n, 3)))
        for i, items in enumerate(acting):
            if len(items) > 1:
                raise ValueError(f"trajectory {i}: one GravityGradient per trajectory")
            for g in items:
                record.inertia[i] = np.asarray(g.inertia, dtype=float).reshape(3, 3)
                record.rate[i] = 3.0 * g.mu / g.radius ** 3
                record.nadir[i] = np.asarray(g.nadir, dtype=float) / np.linalg.norm(g.nadir)
        return [record]


@DISTURBANCE_LAWS.register(GravityGradientRecord)
@jit
def _gravity_gradient(p, i, t, R, w, reference, torque, acceleration):
    k = p.rate[i]
    if k == 0.0:
        return None
    n = p.nadir[i]
    c0 = R[0, 0] * n[0] + R[1, 0] * n[1] + R[2, 0] * n[2]  # c = R^T n
    c1 = R[0, 1] * n[0] + R[1, 1] * n[1] + R[2, 1] * n[2]
    c2 = R[0, 2] * n[0] + R[1, 2] * n[1] + R[2, 2] * n[2]
    J = p.inertia[i]
    j0 = J[0, 0] * c0 + J[0, 1] * c1 + J[0, 2] * c2
    j1 = J[1, 0] * c0 + J[1, 1] * c1 + J[1, 2] * c2
    j2 = J[2, 0] * c0 + J[2, 1] * c1 + J[2, 2] * c2
    torque[0] += k * (c1 * j2 - c2 * j1)
    torque[1] += k * (c2 * j0 - c0 * j2)
    torque[2] += k * (c0 * j1 - c1 * j0)
    return None


