"""u_hom of Theorem 3, eq. (20): ``u = ||xi||_d^{1+mu} K d(-ln ||xi||_d) xi``.

Its record and law also carry the degree switch of Corollary 2 (u_fxt,
:mod:`homatt.controllers.fixed_time`): one law for the homogeneous family, one compiled engine
for both controllers."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..design.theorem3 import CONTROLLER_OF_DESIGN, AttitudeDesign, design_attitude
from ..homogeneous import NormTables, norm_solve, norm_work_size, quadratic_form
from .base import CONTROL_LAWS, MEMORY, Controller
from .kinds import ControllerKind, Parameter, register_controller_kind

__all__ = ["HomogeneousController", "HomogeneousRecord", "homogeneous_control", "homogeneous_law", "DESIGN_PARAMETERS", "attitude_design_of",
           "theorem3_guarantee"]


class HomogeneousRecord(NamedTuple):
    """``K = [-K1, -k2 I]`` (3, 6); degree ``mu`` with the canonical norm ``norm``; if ``switched``,
    degree ``mu_outer`` with ``outer`` where ``xi^T P xi >= 1`` (Corollary 2)."""

    K: np.ndarray
    mu: float
    norm: NormTables
    switched: bool
    mu_outer: float
    outer: NormTables


@jit(hot=True)
def homogeneous_law(K, mu, norm, x, u, y, work):
    """``u <- ||x||_d^{1+mu} K pi_d(x)`` for a state ``x`` of any size (``K`` is (3, n)); returns
    ``||x||_d`` (0 and u = 0 at x = 0).  ``y`` (n,) receives the projection ``pi_d(x)``, ``work``
    is the norm solver's (:func:`homatt.homogeneous.norm_solve`: its first three slots the warm
    start).  ``d(-ln||x||_d) x = pi_d(x)`` lies on ``||y||_P = 1``, so the evaluation stays bounded
    for every size of x.  The one implementation of eq. (20)'s law: u_hom and u_fxt on
    ``xi`` (:func:`homogeneous_control`), the homogeneous PID on ``[z; xi]``."""
    s, r = norm_solve(norm, x, y, work)
    scale = math.exp((1.0 + mu) * s) if r > 0.0 else 0.0 ** (1.0 + mu)  # r^{1+mu}
    for a in range(3):
        acc = 0.0
        for j in range(K.shape[1]):
            acc += K[a, j] * y[j]
        u[a] = scale * acc
    return r


@jit(hot=True)
def homogeneous_control(K, mu, norm, xi, u, memory):
    """``u <- ||xi||_d^{1+mu} K pi_d(xi)`` (eq. (20)); returns ``||xi||_d``.  ``memory[0:3]`` carry
    the last three ``ln||xi||_d`` as the solver's warm start (:func:`homatt.homogeneous.warm_start`);
    ``memory[MEMORY - 6:]`` holds the projection (:func:`homogeneous_law`)."""
    return homogeneous_law(K, mu, norm, xi, u, memory[MEMORY - 6:MEMORY], memory)


@CONTROL_LAWS.register(HomogeneousRecord)
@jit
def _law(p, xi, u, memory):
    # switched: returns the switched norm of Corollary 2 (the value of whichever norm acts here)
    if p.switched and quadratic_form(p.norm, xi) >= 1.0:
        return homogeneous_control(p.K, p.mu_outer, p.outer, xi, u, memory)
    return homogeneous_control(p.K, p.mu, p.norm, xi, u, memory)


class HomogeneousController(Controller):
    """``u_hom = ||xi||_d^{1+mu} K d(-ln ||xi||_d) xi`` (Theorem 3, eq. (20)).

    With ``mu = 0`` and the paper's ``P`` it equals the linear PD ``K xi`` exactly.  The
    controller's Lyapunov function (:attr:`norm`) is the design's canonical homogeneous norm.
    """

    name = "u_hom"

    def __init__(self, design: AttitudeDesign):
        if not isinstance(design, AttitudeDesign):
            raise TypeError("HomogeneousController needs an AttitudeDesign (see design_attitude)")
        self.design = design
        self.norm = design.norm
        assert norm_work_size(design.norm.tables) <= MEMORY - 6
        self._record = HomogeneousRecord(np.array(design.K), float(design.mu), design.norm.tables, False,
                                         float(design.mu), design.norm.tables)

    def record(self) -> HomogeneousRecord:
        return self._record


CONTROLLER_OF_DESIGN[AttitudeDesign] = HomogeneousController


#: Theorem 3's parameters as a scenario or a command gives them (the paper's gains by default)
DESIGN_PARAMETERS = {
    "mu": Parameter("-1/3", help="homogeneity degree in [-1, 1)"),
    "K1": Parameter(12.0, "gain", help="K1 > 0 (a number, 3 diagonal entries or 3x3)"),
    "k2": Parameter(6.0, "gain", help="k2 > 0"),
    "epsilon": Parameter(None, help="P's epsilon (default: the one that maximises rho-tilde)"),
}


def attitude_design_of(p: dict) -> AttitudeDesign:
    """Theorem 3's design from parsed :data:`DESIGN_PARAMETERS`."""
    return design_attitude(p["mu"], p["K1"], p["k2"], p["epsilon"])


def theorem3_guarantee(design: AttitudeDesign) -> tuple:
    """What ``homatt verify`` checks of u_hom: the canonical homogeneous norm never increases and
    every initial error ``xi0`` settles by ``||xi0||_d^{-mu} / (-mu rho)`` (Theorem 3)."""
    return design.norm, (lambda xi0: np.asarray(design.settling_time_bound(xi0)))


def _build(p: dict, context) -> tuple:
    design = attitude_design_of(p)
    return HomogeneousController(design), design


register_controller_kind(ControllerKind("u_hom", "Theorem 3's homogeneous controller, eq. (20)", DESIGN_PARAMETERS,
                                        _build, guarantee=theorem3_guarantee))
