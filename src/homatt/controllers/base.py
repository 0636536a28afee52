"""What a controller is: a frozen parameter record and one compiled law.

A controller maps ``xi = [theta_e; omega_e]`` to the virtual control ``u = d omega_e/dt`` of the
error system (paper eq. (att_err)).  In homatt it is a :class:`Controller` subclass that

1. builds its parameter record once, a ``typing.NamedTuple`` of float64 arrays and numbers
   (:meth:`Controller.record`), and
2. registers its compiled law for that record class::

       @CONTROL_LAWS.register(MyRecord)
       @jit
       def my_law(p, xi, u, memory):   # u (3,) <- u(xi); returns V(xi) or NaN
           ...

``memory`` (length :data:`MEMORY`, NaN at the start of every trajectory) belongs to the law: a
warm start for an iterative solve, or the state of a discrete-time law.  The return value is the
law's own Lyapunov function at ``xi`` (the canonical homogeneous norm for u_hom), or NaN.

The engine (:mod:`homatt.engine`), the tracker (:mod:`homatt.tracker`), ``homatt verify`` and the
MuJoCo host reach the law only through :func:`control_law`, so a new controller runs compiled
everywhere without edits outside its own module.  ``docs/architecture.md`` walks through one.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import LawRegistry, jit, run_chunked
from ..so3 import validate_vectors

__all__ = ["Controller", "CONTROL_LAWS", "control_law", "MEMORY", "control_rows"]

#: doubles of per-trajectory memory every law may use
MEMORY = 32

CONTROL_LAWS = LawRegistry("control law", ("p", "xi", "u", "memory"))


def control_law(p, xi, u, memory):
    """``u <- u(xi)`` for the controller whose parameter record is ``record``; returns the value
    of its Lyapunov function at ``xi`` (NaN if it has none).  Compiled code dispatches on the
    record's class at compile time; plain Python (``NUMBA_DISABLE_JIT=1``) looks the law up."""
    return CONTROL_LAWS[type(p)](p, xi, u, memory)


CONTROL_LAWS.overload(control_law)


@jit
def control_rows(record, X, U, V, memory):
    """``U[k] <- u(X[k])``, ``V[k] <- V(X[k])``, each row with fresh memory."""
    for k in range(X.shape[0]):
        for j in range(MEMORY):
            memory[j] = math.nan
        V[k] = control_law(record, X[k], U[k], memory)


class Controller:
    """Base class: ``u = controller(xi)``, xi ``(..., 6)`` -> u ``(..., 3)``.

    Subclasses set :attr:`name`, build :meth:`record` and register a law (see module doc).
    :attr:`norm` is the Lyapunov function a simulation monitors by default (None if none).
    """

    name = "controller"
    norm = None

    def record(self):  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__} must define record()")

    def evaluate(self, xi) -> np.ndarray:
        """``u(xi)`` without input checks, batched over leading dimensions."""
        return self.evaluate_with_value(xi)[0]

    def evaluate_with_value(self, xi):
        """``(u(xi), V(xi))``: the control and the law's Lyapunov value (NaN if none)."""
        xi = np.asarray(xi, dtype=np.float64)
        X = np.ascontiguousarray(xi.reshape(-1, 6))
        U = np.empty((len(X), 3))
        V = np.empty(len(X))
        record = self.record()

        def run(a, b):
            control_rows(record, X[a:b], U[a:b], V[a:b], np.empty(MEMORY))

        run_chunked(run, len(X), 1 << 14)
        return U.reshape(xi.shape[:-1] + (3,)), V.reshape(xi.shape[:-1])

    def __call__(self, xi) -> np.ndarray:
        return self.evaluate(validate_vectors(xi, "xi", size=6))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name})"
