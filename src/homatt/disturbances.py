"""Measurement noise and perturbations (paper Section 4.5 and Section 5, Case 2).

* :class:`MeasurementNoise` -- SPEC-NOTES item 9: ``R~ = Exp(n_R) R`` and ``omega~ = omega + n_w``
  with every component of ``n_R``, ``n_w`` uniform on ``[-a, a]``, drawn anew every control
  period and held in between.  Draws come from ``numpy.random.Generator(PCG64(seed))``, one
  generator per trajectory, all of a trajectory's draws made up front: the same seed gives the
  same noise bit for bit, in a single run or inside a batch.
* :class:`RatePerturbation` -- ``delta_2 = [0; G omega]`` (paper: ``G = 0.01 diag(2, 2, 1)``),
  SPEC-NOTES item 10: ``mode="acceleration"`` adds ``G omega`` to ``d omega_e/dt`` (literal eq.
  (att_err_pert)); ``mode="torque"`` adds ``G omega`` to the torque applied to the body.
* :class:`TorqueDisturbance` -- a user callable ``f(t, R, omega) -> torque`` (body frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["MeasurementNoise", "RatePerturbation", "TorqueDisturbance", "PERTURBATION_MODES"]

PERTURBATION_MODES = ("acceleration", "torque")


@dataclass(frozen=True)
class MeasurementNoise:
    """Uniform measurement noise: attitude (rad, per component of n_R) and rate (rad/s)."""

    attitude: float = 0.05
    rate: float = 0.05

    def __post_init__(self):
        for name in ("attitude", "rate"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v < 0:
                raise ValueError(f"noise amplitude {name} must be a finite number >= 0, got {v!r}")

    def draw(self, seed, count: int) -> np.ndarray:
        """``count`` draws ``[n_R, n_w]`` of shape ``(count, 6)`` from a generator seeded by ``seed``."""
        rng = np.random.default_rng(seed)
        u = rng.uniform(-1.0, 1.0, size=(count, 6))
        u[:, :3] *= self.attitude
        u[:, 3:] *= self.rate
        return u


@dataclass(frozen=True)
class RatePerturbation:
    """``delta_2 = [0; gain @ omega]`` entering as an error-acceleration or as a body torque."""

    gain: np.ndarray = field(default_factory=lambda: 0.01 * np.diag([2.0, 2.0, 1.0]))
    mode: str = "acceleration"

    def __post_init__(self):
        g = np.asarray(self.gain, dtype=np.float64)
        if g.shape != (3, 3) or not np.all(np.isfinite(g)):
            raise ValueError("RatePerturbation.gain must be a finite 3x3 matrix")
        if self.mode not in PERTURBATION_MODES:
            raise ValueError(f"RatePerturbation.mode must be one of {PERTURBATION_MODES}, got {self.mode!r}")
        object.__setattr__(self, "gain", g)


@dataclass(frozen=True)
class TorqueDisturbance:
    """External body-frame torque ``f(t, R, omega)`` (vectorised over the batch)."""

    function: Callable

    def __post_init__(self):
        if not callable(self.function):
            raise TypeError("TorqueDisturbance needs a callable f(t, R, omega) -> torque")
