"""u_fxt of Corollary 2, eq. (30): u_hom of degree mu1 > 0 outside ``xi^T P xi = 1``, of degree
mu2 < 0 inside (the paper's ``d`` read as ``d_1`` and ``d_2``: ``docs/interpretation.md`` item 7).

The law is u_hom's with its degree switch on (:mod:`homatt.controllers.homogeneous`)."""

from __future__ import annotations

import numpy as np

from ..design.theorem3 import CONTROLLER_OF_DESIGN, FixedTimeDesign, design_fixed_time
from .base import Controller
from .homogeneous import DESIGN_PARAMETERS, HomogeneousRecord
from .kinds import ControllerKind, Parameter, register_controller_kind

__all__ = ["FixedTimeController", "FIXED_TIME_PARAMETERS", "fixed_time_design_of", "corollary2_guarantee"]


class FixedTimeController(Controller):
    """``u_fxt`` of Corollary 2: the ``mu1 > 0`` controller where ``xi^T P xi >= 1``, the
    ``mu2 < 0`` one inside.  Continuous across ``xi^T P xi = 1``, where both equal ``K xi``.
    Its Lyapunov function (:attr:`norm`) is the switched norm of Corollary 2."""

    name = "u_fxt"

    def __init__(self, design: FixedTimeDesign):
        if not isinstance(design, FixedTimeDesign):
            raise TypeError("FixedTimeController needs a FixedTimeDesign (see design_fixed_time)")
        self.design = design
        self.norm = design.lyapunov_function
        self._record = HomogeneousRecord(np.array(design.K), float(design.mu2), design.inner.norm.tables, True,
                                         float(design.mu1), design.outer.norm.tables)

    def record(self) -> HomogeneousRecord:
        return self._record


CONTROLLER_OF_DESIGN[FixedTimeDesign] = FixedTimeController


#: Corollary 2's parameters: Theorem 3's (``mu`` is the inner degree mu2) and the outer degree
FIXED_TIME_PARAMETERS = dict(DESIGN_PARAMETERS, mu=Parameter("-1/3", help="inner degree mu2 in [-1, 0)"),
                             mu1=Parameter(None, help="outer degree mu1 in (0, 1) (default: -mu2)"))


def fixed_time_design_of(p: dict) -> FixedTimeDesign:
    """Corollary 2's design from parsed :data:`FIXED_TIME_PARAMETERS`."""
    return design_fixed_time(p["mu1"], p["mu"], p["K1"], p["k2"], p["epsilon"])


def corollary2_guarantee(design: FixedTimeDesign) -> tuple:
    """What ``homatt verify`` checks of u_fxt: the switched norm never increases and every initial
    error settles by Corollary 2's fixed-time bound."""
    return design.lyapunov_function, (lambda xi0: np.full(len(xi0), design.fixed_time_bound))


def _build(p: dict, context) -> tuple:
    design = fixed_time_design_of(p)
    return FixedTimeController(design), design


register_controller_kind(ControllerKind("u_fxt", "Corollary 2's fixed-time controller, eq. (30)", FIXED_TIME_PARAMETERS,
                                        _build, guarantee=corollary2_guarantee))
