"""Law registries: compiled laws keyed by the ``NamedTuple`` class of their parameter record, and
the numba overload that makes a registry's generic function dispatch on it at compile time."""

from __future__ import annotations

import inspect

from numba import types
from numba.extending import overload

from .options import JIT_OPTIONS

__all__ = ["LawRegistry", "overload_type_test"]


class LawRegistry:
    """Compiled laws keyed by the ``NamedTuple`` class of their parameter record.

    ``registry.register(RecordClass)`` decorates the law of that record: a function with the
    registry's parameter names (e.g. ``(p, xi, u, memory)`` for control laws), compiled by
    :func:`jit` (no allocation; ``python_objects=True`` if it calls back into Python) or a plain
    ``numba.njit`` function (then compiled with reference counting, so it may allocate).
    ``registry[type(record)]`` returns it for a Python record (the ``NUMBA_DISABLE_JIT`` path).
    """

    #: every registry, for the cache keys of :class:`HomattCache`
    instances: list = []

    def __init__(self, what: str, parameters: tuple):
        LawRegistry.instances.append(self)
        self.what = what
        self.parameters = tuple(parameters)
        self._laws: dict = {}

    def register(self, record_class):
        def decorate(law):
            py = getattr(law, "py_func", law)
            names = tuple(inspect.signature(py).parameters)
            if names != self.parameters:
                raise TypeError(f"a {self.what} takes the parameters {self.parameters}, "
                                f"{py.__name__} takes {names}")
            self._laws[record_class] = law
            return law

        return decorate

    def __getitem__(self, record_class):
        try:
            return self._laws[record_class]
        except KeyError:
            raise TypeError(
                f"no compiled {self.what} is registered for {record_class.__name__}"
            ) from None

    def lookup(self, numba_type, reference_counted: bool):
        """The Python function of the law for a numba record type, if its kind of compilation
        is ``reference_counted`` (else None: then that overload does not apply)."""
        if not isinstance(numba_type, types.BaseNamedTuple):
            return None
        law = self._laws.get(numba_type.instance_class)
        if law is None:
            return None
        counted = getattr(law, "targetoptions", {}).get("_nrt", True) is not False
        return getattr(law, "py_func", law) if counted == reference_counted else None

    def overload(self, generic):
        """Make ``generic(p, ...)`` dispatch, in compiled code, to the law registered for the
        class of ``p``: the law's own function becomes the implementation (one compiled function
        per record type, no forwarding layer)."""
        names = list(inspect.signature(generic).parameters)
        if tuple(names) != self.parameters:
            raise TypeError(f"{generic.__name__} must take {self.parameters}")
        args = ", ".join(names)
        for counted in (False, True):
            scope = {"lookup": self.lookup}
            # numba checks that the typer has generic's exact signature
            exec(f"def typer({args}):\n    return lookup({names[0]}, {counted})\n", scope)
            overload(generic, jit_options=dict(JIT_OPTIONS, _nrt=counted))(scope["typer"])
        return generic


def overload_type_test(function, test) -> None:
    """Make ``function(p)`` a compile-time constant in compiled code: ``test(numba type of p)``
    (True or False), so a branch on it costs nothing.  Not cached on its own: numba's plain cache
    would index it with users' record types, which other processes cannot unpickle; it is inlined
    into its cached callers."""

    @overload(function, jit_options=dict(JIT_OPTIONS, cache=False))
    def _constant(p):
        if test(p):
            return lambda p: True
        return lambda p: False
