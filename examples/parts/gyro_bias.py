"""A rate-gyro bias as a sensor
============================

A rate-gyro bias as a homatt sensor: one file, no edits in homatt.

The controller sees ``omega~ = omega + b`` (body frame, rad/s).  Listed after a
:class:`homatt.MeasurementNoise` in a tuple, it acts on the noisy measurement.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from homatt import jit
from homatt.loop.parts import SENSOR_LAWS, Sensor


class GyroBiasRecord(NamedTuple):
    bias: np.ndarray  # (N, 3) rad/s
    active: np.ndarray  # (N,) bool


@dataclass(frozen=True)
class GyroBias(Sensor):
    """A constant bias ``bias`` (rad/s, body frame) on the measured rate."""

    bias: Any = (0.0, 0.0, 0.0)

    def describe(self) -> str:
        return f"gyro bias {list(np.asarray(self.bias, dtype=float))} rad/s"

    @classmethod
    def batch_records(cls, acting, seeds):
        bias = np.array([np.sum([np.asarray(s.bias, dtype=float) for s in items], axis=0) if items else np.zeros(3)
                         for items in acting])
        return [GyroBiasRecord(bias, np.array([bool(items) for items in acting]))]


@SENSOR_LAWS.register(GyroBiasRecord)
@jit
def _gyro_bias(p, i, R, w, E):
    if not p.active[i]:
        return False
    for a in range(3):
        w[a] += p.bias[i, a]
    return True
