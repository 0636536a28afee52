"""Perturbations acting on the plant (paper Section 4.5 and Section 5, Case 2).

* :class:`RatePerturbation` -- ``delta_2 = [0; G omega]`` (paper: ``G = 0.01 diag(2, 2, 1)``),
  ``docs/interpretation.md`` item 10: ``mode="acceleration"`` adds ``G omega`` to
  ``d omega_e/dt`` (literal eq. (31)); ``mode="torque"`` adds ``G omega`` to the torque
  applied to the body.
* :class:`ConstantTorque` -- a constant body-frame torque (a matched disturbance).
* :class:`RandomTorque` -- a body torque of fixed amplitude whose direction is drawn uniformly on
  the sphere at every control instant and held (seeded per trajectory).
* :class:`TorqueDisturbance` -- a user function ``f(t, R, omega) -> torque`` (body frame), called
  for one trajectory at every integrator stage with that stage's true state.  A numba-jitted
  ``f`` is compiled into the engine; a Python ``f`` is called from the compiled engine through
  numba's object mode (a few microseconds per call, under the GIL), so the same engine runs
  either way.  Its return value is checked at every call (shape (3,), finite).

The measurement noise model lives in :mod:`homatt.sensors`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, NamedTuple

import numpy as np
from numba import objmode
from numba.core.registry import CPUDispatcher

from ._checks import as_float_array, real_number
from ._jit import LawRegistry, call_python, jit, python_callback
from .sensors import MeasurementNoise

__all__ = [
    "MeasurementNoise",
    "RatePerturbation",
    "ConstantTorque",
    "RandomTorque",
    "TorqueDisturbance",
    "PERTURBATION_MODES",
    "DISTURBANCE_LAWS",
    "disturbance_torque",
]

PERTURBATION_MODES = ("acceleration", "torque")


def _matrix3(value, name: str) -> np.ndarray:
    try:
        g = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a 3x3 matrix of numbers") from None
    if g.shape != (3, 3) or not np.isfinite(g).all():
        raise ValueError(f"{name} must be a finite 3x3 matrix, got shape {g.shape}")
    return g


@dataclass(frozen=True)
class RatePerturbation:
    """``delta_2 = [0; gain @ omega]`` entering as an error-acceleration or as a body torque."""

    gain: np.ndarray = field(default_factory=lambda: 0.01 * np.diag([2.0, 2.0, 1.0]))
    mode: str = "acceleration"

    def __post_init__(self):
        if self.mode not in PERTURBATION_MODES:
            raise ValueError(f"RatePerturbation.mode must be one of {PERTURBATION_MODES}, got {self.mode!r}")
        object.__setattr__(self, "gain", _matrix3(self.gain, "RatePerturbation.gain"))

    def describe(self) -> str:
        """One line saying what acts (for summaries)."""
        return f"delta_2 = [0; {np.round(self.gain, 6).tolist()} omega] as {self.mode}"


@dataclass(frozen=True)
class ConstantTorque:
    """A constant body-frame torque ``torque`` (N m) added to the controller's."""

    torque: Any = (0.0, 0.0, 0.0)

    def __post_init__(self):
        t = as_float_array(self.torque, "ConstantTorque.torque", copy=True)
        if t.shape != (3,) or not np.isfinite(t).all():
            raise ValueError(f"ConstantTorque.torque must be 3 finite numbers, got {self.torque!r}")
        object.__setattr__(self, "torque", t)

    def describe(self) -> str:
        """One line saying what acts (for summaries)."""
        return f"constant body torque {self.torque.tolist()} N m"


@dataclass(frozen=True)
class RandomTorque:
    """A body torque of norm ``amplitude`` (N m), direction uniform on the sphere, redrawn at every
    control instant and held in between; the stream is seeded by the trajectory's seed."""

    amplitude: float = 0.0

    def __post_init__(self):
        a = real_number(self.amplitude, "RandomTorque.amplitude")
        if a < 0:
            raise ValueError(f"RandomTorque.amplitude must be a finite number >= 0, got {a:g}")
        object.__setattr__(self, "amplitude", float(a))

    def describe(self) -> str:
        """One line saying what acts (for summaries)."""
        return f"random-direction body torque of norm {self.amplitude:g} N m, held per control period"


# ----------------------------------------------------------------------- user torque hooks
DISTURBANCE_LAWS = LawRegistry("disturbance", ("p", "t", "R", "w", "out"))


def disturbance_torque(p, t, R, w, out):
    """``out (3,) +=`` the torque of a user disturbance record at ``(t, R, w)``."""
    return DISTURBANCE_LAWS[type(p)](p, t, R, w, out)


DISTURBANCE_LAWS.overload(disturbance_torque)


class NoDisturbance(NamedTuple):
    placeholder: int


class PythonTorque(NamedTuple):
    callback: int


class JitTorque(NamedTuple):
    function: Any


@DISTURBANCE_LAWS.register(NoDisturbance)
@jit
def _none(p, t, R, w, out):
    return None


def _python_torque(function, t, R, w, out):
    value = np.asarray(function(float(t), R.copy(), w.copy()), dtype=np.float64)
    if value.shape != (3,) and value.size == 3:
        value = value.reshape(3)
    if value.shape != (3,) or not np.isfinite(value).all():
        raise ValueError(f"the TorqueDisturbance function returned {value!r} at t = {t:g}; "
                         "it must return 3 finite numbers (N m)")
    out += value


@DISTURBANCE_LAWS.register(PythonTorque)
@jit(python_objects=True)
def _python(p, t, R, w, out):
    with objmode():
        call_python(p.callback, t, R, w, out)
    return None


@DISTURBANCE_LAWS.register(JitTorque)
@jit(python_objects=True)  # the user's function may allocate its result
def _jitted(p, t, R, w, out):
    v = p.function(t, R, w)
    for a in range(3):
        if not math.isfinite(v[a]):
            raise ValueError("the TorqueDisturbance function returned NaN or inf")
        out[a] += v[a]
    return None


@dataclass(frozen=True)
class TorqueDisturbance:
    """External body-frame torque ``f(t, R, omega) -> (3,)`` (see module doc)."""

    function: Callable

    def __post_init__(self):
        if not callable(self.function):
            raise TypeError("TorqueDisturbance needs a callable f(t, R, omega) -> torque")
        function = self.function
        record = JitTorque(function) if self.compiled else PythonTorque(
            python_callback(lambda t, R, w, out: _python_torque(function, t, R, w, out)))
        object.__setattr__(self, "_record", record)

    @property
    def compiled(self) -> bool:
        """True if the torque function is numba-compiled (it then runs inside the engine)."""
        return isinstance(self.function, CPUDispatcher)

    def record(self):
        """The compiled-dispatch record of this disturbance (see homatt._jit.LawRegistry)."""
        return self._record

    def describe(self) -> str:
        """One line saying what acts (for summaries)."""
        kind = "numba-jitted" if self.compiled else "Python"
        return f"user torque f(t, R, omega) ({kind})"


NO_DISTURBANCE = NoDisturbance(0)
