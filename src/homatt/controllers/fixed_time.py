"""u_fxt of Corollary 2, eq. (fxt): u_hom of degree mu1 > 0 outside ``xi^T P xi = 1``, of degree
mu2 < 0 inside (the paper's ``d`` read as ``d_1`` and ``d_2``: ``docs/interpretation.md``)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..design import FixedTimeDesign
from ..homogeneous import NormTables, quadratic_form
from .base import CONTROL_LAWS, Controller
from .homogeneous import homogeneous_control

__all__ = ["FixedTimeController", "FixedTimeRecord"]


class FixedTimeRecord(NamedTuple):
    K: np.ndarray
    mu_inner: float
    mu_outer: float
    inner: NormTables
    outer: NormTables


@CONTROL_LAWS.register(FixedTimeRecord)
@jit
def _law(p, xi, u, memory):
    # returns the switched norm of Corollary 2 (the value of whichever norm acts here)
    if quadratic_form(p.inner, xi) >= 1.0:
        return homogeneous_control(p.K, p.mu_outer, p.outer, xi, u, memory)
    return homogeneous_control(p.K, p.mu_inner, p.inner, xi, u, memory)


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
        self._record = FixedTimeRecord(np.array(design.K), float(design.mu2), float(design.mu1),
                                       design.inner.norm.tables, design.outer.norm.tables)

    def record(self) -> FixedTimeRecord:
        return self._record
