"""A stop event of one's own
=========================

A stop event of one's own: one file, no edits in homatt.

End a trajectory at the first sample where the attitude error ``|theta_e|`` is below ``angle``
(rad), whatever the rate -- a pointing requirement rather than convergence of the whole error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from homatt import jit
from homatt.loop.parts import EVENT_LAWS, StopEvent


class AttitudeWithinRecord(NamedTuple):
    angle: np.ndarray  # (N,) rad; <= 0: never


@dataclass(frozen=True)
class AttitudeWithin(StopEvent):
    """Stop once ``|theta_e| < angle`` (rad)."""

    angle: float

    def describe(self) -> str:
        return f"stop once |theta_e| < {self.angle:g} rad"

    @classmethod
    def batch_records(cls, acting, seeds):
        return [AttitudeWithinRecord(np.array([max((e.angle for e in items), default=-1.0) for items in acting]))]


@EVENT_LAWS.register(AttitudeWithinRecord)
@jit
def _attitude_within(p, i, t, xi, V):
    return math.sqrt(xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2]) < p.angle[i]
