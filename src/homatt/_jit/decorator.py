"""The ``jit`` decorator: ``numba.njit`` with homatt's options and cache."""

from __future__ import annotations

from numba import njit

from . import cache
from .options import JIT_DISABLED, JIT_OPTIONS, SPECIALISED_PARAMETERS

__all__ = ["jit"]


def _inline_unless_specialised(expr, caller_ir, callee_ir) -> bool:
    """numba inlining cost model of ``hot`` kernels: inline into every caller except those
    compiled once per controller type (a parameter named ``ctrl``/``controller``), where the
    copy would be compiled again for every controller."""
    return not any(name in SPECIALISED_PARAMETERS for name in caller_ir.arg_names)


def jit(function=None, *, python_objects: bool = False, internal: bool = False, hot: bool = False,
        **options):
    """``numba.njit`` with homatt's options (:data:`JIT_OPTIONS`), usable bare or with options.

    ``python_objects=True`` keeps numba's reference counting, for the few kernels that call back
    into Python (object mode) or allocate.  ``internal=True`` marks a function only compiled code
    calls: numba then builds no CPython wrapper for it, which for functions taking the engine's
    large records is most of their compile time.  ``hot=True`` marks a small kernel of the inner
    loop: numba inlines it at the call site (LLVM rarely does across numba functions, and a
    numba call passes every array as 7-11 separate words, which costs more than the work of a
    small kernel), except into functions compiled per controller type."""
    opts = dict(JIT_OPTIONS, **options)
    if hot and not JIT_DISABLED:
        opts["inline"] = _inline_unless_specialised
    if python_objects:
        opts["_nrt"] = True
    if internal and not JIT_DISABLED:
        opts["no_cpython_wrapper"] = True
        opts["no_cfunc_wrapper"] = True

    def make(f):
        try:
            dispatcher = njit(**opts)(f)
        except RuntimeError as exc:  # defined where numba keeps no cache (exec, a bare REPL)
            if "cannot cache" not in str(exc):
                raise
            dispatcher = njit(**dict(opts, cache=False))(f)
            return dispatcher
        if opts.get("cache") and cache.HomattCache is not None:
            dispatcher._cache = cache.HomattCache(dispatcher.py_func)
        return dispatcher

    return make if function is None else make(function)
