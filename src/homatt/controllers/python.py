"""A controller given as a Python function, run from compiled code through numba's object mode.

For prototyping a law before writing it compiled: ``PythonController(lambda xi: -xi[:3] - xi[3:])``
runs everywhere a compiled controller does (tracker, simulator, verify, MuJoCo); each evaluation
crosses into the interpreter (a few microseconds), and holds the GIL while it runs.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numpy as np
from numba import objmode

from .._jit import call_python, jit, python_callback
from .base import CONTROL_LAWS, Controller

__all__ = ["PythonController", "PythonRecord"]


class PythonRecord(NamedTuple):
    callback: int  # index in homatt._jit's callback table


def _evaluate(function, xi, u):
    value = np.asarray(function(xi.copy()), dtype=np.float64)
    if value.shape != (3,):
        raise ValueError(f"the controller function must return 3 numbers, got shape {value.shape}")
    u[:] = value


@CONTROL_LAWS.register(PythonRecord)
@jit(python_objects=True)
def _law(p, xi, u, memory):
    with objmode():
        call_python(p.callback, xi, u)
    return math.nan


class PythonController(Controller):
    """``u = function(xi)`` for a Python callable ``function((6,) array) -> (3,) array``."""

    def __init__(self, function: Callable, name: str = "python"):
        if not callable(function):
            raise TypeError("PythonController needs a callable xi -> u")
        self.function = function
        self.name = name
        self._record = PythonRecord(python_callback(lambda xi, u: _evaluate(function, xi, u)))

    def record(self) -> PythonRecord:
        return self._record
