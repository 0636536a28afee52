"""What a controller is: a frozen parameter record and one compiled law.

A controller maps ``xi = [theta_e; omega_e]`` to the virtual control ``u = d omega_e/dt`` of the
error system (paper eq. (19)).  In homatt it is a :class:`Controller` subclass that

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

The engine (:mod:`homatt.loop.engine`), the tracker (:mod:`homatt.loop.tracker`), ``homatt verify`` and the
MuJoCo host reach the law only through :func:`control_law`, so a new controller runs compiled
everywhere without edits outside its own module.  ``docs/architecture.md`` walks through one.
"""

from __future__ import annotations

import math

import numpy as np
from numba.core import types
from numba.extending import overload

from .._checks import import_object
from .._jit import JIT_OPTIONS, LawRegistry, jit, overload_type_test, run_chunked
from ..so3 import validate_vectors

__all__ = ["Controller", "load_controller", "CONTROL_LAWS", "control_law", "MEMORY", "control_rows", "TORQUE_LAWS", "is_torque_law",
           "torque_law_of"]

#: doubles of per-trajectory memory every law may use (the homogeneous PID's state and its
#: 9-dimensional norm solve need 42)
MEMORY = 48

CONTROL_LAWS = LawRegistry("control law", ("p", "xi", "u", "memory"))


def control_law(p, xi, u, memory):
    """``u <- u(xi)`` for the controller whose parameter record is ``record``; returns the value
    of its Lyapunov function at ``xi`` (NaN if it has none).  Compiled code dispatches on the
    record's class at compile time; plain Python (``NUMBA_DISABLE_JIT=1``) looks the law up."""
    return CONTROL_LAWS[type(p)](p, xi, u, memory)


CONTROL_LAWS.overload(control_law)

#: laws that give the body torque themselves (a published torque law such as Lee's geometric
#: controller, which needs the reference and the inertia, not only xi): ``M`` (and the equivalent
#: virtual control ``u``) from ``xi``, the measured rate and the reference sample
TORQUE_LAWS = LawRegistry("torque law", ("p", "xi", "w", "Rd", "wd", "dwd", "J", "M", "u", "memory"))


def is_torque_law(p) -> bool:
    """True for a controller whose law gives the torque (``TORQUE_LAWS``); a compile-time
    constant in compiled code, so the branch on it costs nothing."""
    return type(p) in TORQUE_LAWS._laws


def torque_law_of(p, xi, w, Rd, wd, dwd, J, M, u, memory):
    """The registered torque law of ``p`` (plain Python path)."""
    return TORQUE_LAWS[type(p)](p, xi, w, Rd, wd, dwd, J, M, u, memory)


def _no_torque_law(p, xi, w, Rd, wd, dwd, J, M, u, memory):  # never called: is_torque_law is False
    return math.nan


def _install_torque_overloads():
    def registered(p):
        return isinstance(p, types.BaseNamedTuple) and p.instance_class in TORQUE_LAWS._laws

    # not cached on their own: numba's plain cache would index them with users' record types, which
    # other processes (without the user's module) cannot unpickle; they are inlined into the cached
    # callers anyway
    options = dict(JIT_OPTIONS, cache=False)

    overload_type_test(is_torque_law, registered)

    @overload(torque_law_of, jit_options=options)
    def _of(p, xi, w, Rd, wd, dwd, J, M, u, memory):
        if registered(p):
            law = TORQUE_LAWS._laws[p.instance_class]
            return getattr(law, "py_func", law)
        return _no_torque_law


_install_torque_overloads()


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
        """The controller's parameter record: a NamedTuple of arrays and numbers that its compiled
        law (registered in :data:`CONTROL_LAWS`) reads."""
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


def load_controller(spec: str, parameters: dict | None = None, name: str = "controller") -> Controller:
    """A user's controller named by import path ``"package.module:Name"``: a :class:`Controller`
    instance, or a class or factory called with ``parameters`` that returns one (``homatt simulate``'s
    ``[controller] type = "..."``, ``homatt verify --controller ...``).  ``ValueError`` naming
    ``name`` otherwise."""
    obj = import_object(spec, name)
    parameters = dict(parameters or {})
    if isinstance(obj, Controller):
        if parameters:
            raise ValueError(f"{name}: {spec} is a controller instance; it takes no parameters "
                             f"(got {', '.join(sorted(parameters))})")
        return obj
    if not callable(obj):
        raise ValueError(f"{name}: {spec} is neither a homatt Controller nor a class or function making one")
    try:
        made = obj(**parameters)
    except Exception as exc:  # noqa: BLE001 - whatever one's own constructor raises is reported in one line
        raise ValueError(f"{name}: {spec}({', '.join(sorted(parameters))}) failed: {type(exc).__name__}: {exc}") from None
    if not isinstance(made, Controller):
        raise ValueError(f"{name}: {spec}(...) returned a {type(made).__name__}, not a homatt Controller")
    return made
