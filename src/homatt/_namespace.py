"""Array namespaces that let one kernel run on NumPy arrays and on plain Python floats.

The homogeneous-norm solver is written once against a tiny namespace (``exp``, ``log``,
``where``, ``maximum``, ``minimum``, ``abs``, ``all``, ``any``, ``absmax``, ``maxof``).  With :data:`NUMPY` it is vectorised over a
batch; with :data:`SCALAR` the very same code runs on Python floats, which is ~10x faster than
NumPy for a single 6-vector (each NumPy call costs ~1 us of overhead, a ``math`` call ~50 ns).
"""

from __future__ import annotations

import math

import numpy as np


class _Scalar:
    """Python-float namespace (``math`` functions; ``log(0) = -inf`` like NumPy)."""

    name = "scalar"

    @staticmethod
    def exp(v: float) -> float:
        try:
            return math.exp(v)
        except OverflowError:
            return math.inf

    @staticmethod
    def log(v: float) -> float:
        return math.log(v) if v > 0.0 else -math.inf

    @staticmethod
    def power(v: float, p: float) -> float:
        try:
            return v**p
        except OverflowError:
            return math.inf

    @staticmethod
    def where(cond, a, b):
        return a if cond else b

    maximum = staticmethod(max)
    minimum = staticmethod(min)
    abs = staticmethod(abs)

    @staticmethod
    def all(v) -> bool:
        return bool(v)

    any = all

    @staticmethod
    def absmax(values):
        return max(map(abs, values))

    maxof = staticmethod(max)


class _Numpy:
    """NumPy namespace (elementwise, broadcasting)."""

    name = "numpy"
    exp = staticmethod(np.exp)
    where = staticmethod(np.where)
    maximum = staticmethod(np.maximum)
    minimum = staticmethod(np.minimum)
    abs = staticmethod(np.abs)
    all = staticmethod(np.all)
    any = staticmethod(np.any)

    # log(0) = -inf and power overflow = inf are wanted: callers run kernels inside
    # ``np.errstate(divide="ignore", over="ignore")`` (see NUMPY_ERRSTATE).
    log = staticmethod(np.log)
    power = staticmethod(np.power)

    @staticmethod
    def absmax(values):
        out = np.abs(values[0])
        for v in values[1:]:
            np.maximum(out, np.abs(v), out=out)
        return out

    @staticmethod
    def maxof(values):
        out = values[0]
        for v in values[1:]:
            out = np.maximum(out, v)
        return out


SCALAR = _Scalar()
NUMPY = _Numpy()

#: floating-point error state under which NUMPY kernels run
NUMPY_ERRSTATE = {"divide": "ignore", "over": "ignore"}
