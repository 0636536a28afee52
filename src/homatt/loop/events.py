"""Stop events: conditions that end a trajectory before ``t_final`` (its ``converged_time``).

:class:`ConvergedBelow` is ``stop_tolerance`` of :func:`homatt.solve`: the run of a trajectory
ends at the first sample where ``|xi| < tolerance`` (``xi = [theta_e; omega_e]``, the true
error).  A :class:`homatt.loop.parts.StopEvent` of one's own is a record and a law registered in
:data:`homatt.loop.parts.EVENT_LAWS`, passed in ``events=``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._checks import positive_number
from .._jit import jit
from .parts import EVENT_LAWS, StopEvent
from .tracking_error import xi_norms

__all__ = ["ConvergedBelow", "BelowRecord"]


class BelowRecord(NamedTuple):
    """Rows of :class:`ConvergedBelow`: the tolerance on ``|xi|`` (<= 0: no stop)."""

    tolerance: np.ndarray  # (N,)


@dataclass(frozen=True)
class ConvergedBelow(StopEvent, standard=True):
    """End a trajectory at the first sample with ``|xi| < tolerance``."""

    tolerance: float

    def __post_init__(self):
        object.__setattr__(self, "tolerance", positive_number(self.tolerance, "stop_tolerance"))

    def describe(self) -> str:
        """One line saying when the run stops."""
        return f"stop once |xi| < {self.tolerance:g}"

    @classmethod
    def batch_records(cls, acting, seeds):
        """One :class:`BelowRecord`; with several on one trajectory, the largest tolerance acts."""
        return [BelowRecord(np.array([max((e.tolerance for e in items), default=-1.0) for items in acting]))]


@EVENT_LAWS.register(BelowRecord)
@jit(hot=True)
def _below_law(p, i, t, xi, V):
    tol = p.tolerance[i]
    return tol > 0.0 and xi_norms(xi)[0] < tol
