"""The homogeneous PID: u_hom extended by the integral of theta_e (``docs/integral.md``,
:mod:`homatt.design.integral`).

``u = ||eta||_d^{1+mu} K d(-ln ||eta||_d) eta`` with ``eta = [z; theta_e; omega_e]``.  The integral
``z`` is the law's own state, in its ``memory`` (zero at each trajectory's start), advanced once
per control instant by the forward-Euler step ``z <- z + h theta_e`` over the control period
``h``, after ``u`` is computed from the current ``z``; so the controller runs only as a zero-order
hold with that period (the simulator checks).  Anti-windup: each component of ``z`` is clamped to
``integral_limit`` (as Basilisk's mrpFeedback limits its integral), and no step is taken while
``max_i |u_i|`` exceeds ``windup_limit`` (conditional integration: set it to the virtual control
the actuator can deliver, ``min_i limit_i / |J_i|``, so ``z`` does not grow while the torque is
saturated).

At a jump of theta_e (``theta_e -> -theta_e`` when ``|theta_e|`` reaches pi) ``z`` is kept:
``-k_i z`` is the law's estimate of the disturbance in the error frame, a physical quantity that
does not depend on which of the two rotation vectors of the same attitude error is used.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._checks import positive_number
from .._jit import jit
from ..design.integral import DEFAULT_PID, IntegralDesign, design_integral
from ..homogeneous import NormTables, norm_work_size
from .base import CONTROL_LAWS, MEMORY, Controller
from .homogeneous import homogeneous_law
from .kinds import ControllerKind, Parameter, register_controller_kind

__all__ = ["IntegralRecord", "HomogeneousIntegralController"]

# memory layout: z (3) | eta (9) | the projection y (9) | the norm solver's work (the rest)
_Z, _ETA, _Y, _WORK = 0, 3, 12, 21


class IntegralRecord(NamedTuple):
    K: np.ndarray  # (3, 9)
    mu: float
    norm: NormTables
    period: float  # h, s
    integral_limit: float
    windup_limit: float


@CONTROL_LAWS.register(IntegralRecord)
@jit
def _law(p, xi, u, memory):
    if math.isnan(memory[_Z]):  # a trajectory's start: no integral yet
        for a in range(3):
            memory[_Z + a] = 0.0
    eta = memory[_ETA:_ETA + 9]
    for a in range(3):
        eta[a] = memory[_Z + a]
    for j in range(6):
        eta[3 + j] = xi[j]
    homogeneous_law(p.K, p.mu, p.norm, eta, u, memory[_Y:_Y + 9], memory[_WORK:])
    peak = max(abs(u[0]), abs(u[1]), abs(u[2]))
    if peak <= p.windup_limit:  # conditional integration: not while the law asks for more than it gets
        for a in range(3):
            z = memory[_Z + a] + p.period * xi[a]
            memory[_Z + a] = min(max(z, -p.integral_limit), p.integral_limit)
    return math.nan


class HomogeneousIntegralController(Controller):
    """The homogeneous PID of an :class:`~homatt.design.integral.IntegralDesign` for a zero-order
    hold of ``control_period`` s (module doc).  No Lyapunov function is monitored (the design's
    norm is of the extended state ``eta``, which the engine does not see)."""

    name = "u_hom_pi"

    def __init__(self, design: IntegralDesign, control_period: float):
        if not isinstance(design, IntegralDesign):
            raise TypeError("HomogeneousIntegralController needs an IntegralDesign (see design_integral)")
        self.design = design
        self.control_period = positive_number(control_period, "control_period")
        tables = design.norm.tables
        if _WORK + norm_work_size(tables) > MEMORY:  # pragma: no cover - a layout change would trip it
            raise ValueError("the integral law's memory does not fit MEMORY")
        self._record = IntegralRecord(np.ascontiguousarray(design.K), float(design.mu), tables, self.control_period,
                                      float(design.integral_limit), float(design.windup_limit))

    def record(self) -> IntegralRecord:
        return self._record

    def set_integral(self, memory, z) -> None:
        """Write the integral ``z`` (3,) into a law's ``memory`` (in place)."""
        memory[_Z:_Z + 3] = np.asarray(z, dtype=np.float64).reshape(3)

    def integral_rate(self, z, theta, u) -> np.ndarray:
        """``dz/dt`` of the law's continuous-time limit (a host that integrates ``z`` itself, such as
        the python-control bridge): ``theta_e``, zero while ``max |u_i|`` exceeds ``windup_limit``,
        and zero in a component at its clamp that ``theta_e`` would push further out."""
        z, theta, u = (np.asarray(v, dtype=np.float64).reshape(3) for v in (z, theta, u))
        if np.abs(u).max() > self.design.windup_limit:
            return np.zeros(3)
        held = (np.abs(z) >= self.design.integral_limit) & (np.sign(theta) == np.sign(z))
        return np.where(held, 0.0, theta)

    def integral(self, memory) -> np.ndarray:
        """The integral ``z`` (rad s) held in a law's ``memory`` (e.g. a tracker's), zeros before the
        first call."""
        z = np.asarray(memory, dtype=np.float64)[_Z:_Z + 3]
        return np.where(np.isnan(z), 0.0, z)


def _build(p: dict, context) -> tuple:
    design = design_integral(p["mu"], p["ki"], p["kp"], p["kd"], p["integral_limit"], p["windup_limit"])
    return HomogeneousIntegralController(design, context.control_period), design


register_controller_kind(ControllerKind(
    "u_hom_pi", "the homogeneous PID: u_hom with the integral of theta_e (needs cvxpy for its design)",
    {"mu": Parameter("-1/5", help="degree in [-1, 0]"), "ki": Parameter(DEFAULT_PID[0], help="integral gain"),
     "kp": Parameter(DEFAULT_PID[1], help="attitude gain"), "kd": Parameter(DEFAULT_PID[2], help="rate gain"),
     "integral_limit": Parameter(math.inf, "limit", help="clamp of each integral component, rad s"),
     "windup_limit": Parameter(math.inf, "limit", help="no integration while max |u_i| exceeds it, rad/s^2")},
    _build))
