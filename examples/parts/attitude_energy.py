"""A monitored Lyapunov function of one's own
==========================================

A monitored Lyapunov function of one's own: one file, no edits in homatt.

``V(xi) = k (1 - cos|theta_e|) + |omega_e|^2 / 2`` -- the energy of the PD u = -k theta_e -
c omega_e's pendulum analogue.  Pass it as ``monitor=AttitudeEnergy(k)``: the records'
``homogeneous_norm`` column and ``summary.max_norm_increase`` then follow V.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from homatt import jit
from homatt.loop.parts import MONITOR_LAWS, Monitor


class AttitudeEnergyRecord(NamedTuple):
    stiffness: float


class AttitudeEnergy(Monitor):
    """``V = stiffness (1 - cos|theta_e|) + |omega_e|^2 / 2``."""

    def __init__(self, stiffness: float):
        self.stiffness = float(stiffness)

    def monitor_record(self):
        return AttitudeEnergyRecord(self.stiffness)

    def monitor_work_size(self) -> int:
        return 0

    def __call__(self, xi):
        """V on rows ``xi (..., 6)`` (NumPy; for checking the engine's values)."""
        xi = np.asarray(xi, dtype=float)
        theta = np.linalg.norm(xi[..., :3], axis=-1)
        return self.stiffness * (1.0 - np.cos(theta)) + 0.5 * np.sum(xi[..., 3:] ** 2, axis=-1)


@MONITOR_LAWS.register(AttitudeEnergyRecord)
@jit
def _attitude_energy(p, xi, y, work):
    theta = math.sqrt(xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2])
    return p.stiffness * (1.0 - math.cos(theta)) + 0.5 * (xi[3] * xi[3] + xi[4] * xi[4] + xi[5] * xi[5])
