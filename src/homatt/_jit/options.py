"""The options every homatt kernel is compiled with, and the switches that change them."""

from __future__ import annotations

import os

import numba

__all__ = ["JIT_DISABLED", "CACHE", "JIT_OPTIONS", "SPECIALISED_PARAMETERS"]

JIT_DISABLED = bool(numba.config.DISABLE_JIT)
CACHE = not JIT_DISABLED and os.environ.get("HOMATT_NO_CACHE", "") in ("", "0")

#: options of every homatt kernel: no GIL (the thread pool runs them concurrently), NumPy's
#: floating-point error model (inf/NaN instead of exceptions in the innermost loops), IEEE
#: arithmetic (no fastmath: the solvers rely on exact comparisons and Taylor thresholds), and no
#: reference counting (``_nrt=False``): a kernel never allocates, it works on arrays its caller
#: owns, so the atomic increments and decrements numba would wrap around every array argument
#: of every call (over half the time of a simulation step) are left out.
JIT_OPTIONS = {"cache": CACHE, "nogil": True, "error_model": "numpy", "fastmath": False, "_nrt": False}


#: parameter names of the functions compiled once per controller type (see :func:`jit`, ``hot``)
SPECIALISED_PARAMETERS = ("ctrl", "controller")
