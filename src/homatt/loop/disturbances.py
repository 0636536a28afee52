"""Perturbations acting on the plant (paper Section 4.5 and Section 5, Case 2).

Each is a :class:`homatt.loop.parts.Disturbance`: a record of per-trajectory rows and a compiled law
registered for it (:data:`homatt.loop.parts.DISTURBANCE_LAWS`), composed by the engine with any other.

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

Several act together on one trajectory by listing them (a tuple); the measurement noise model
lives in :mod:`homatt.loop.sensors`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, NamedTuple

import numpy as np
from numba import objmode
from numba.core.registry import CPUDispatcher

from .._checks import as_float_array, import_object, real_number
from .._jit import call_python, jit, python_callback
from .parts import DISTURBANCE_LAWS, DRAW_LAWS, Disturbance, register_scenario_part
from .sensors import MeasurementNoise, draw_direction, next_row, pcg64_state, sequence_rows

__all__ = [
    "MeasurementNoise",
    "RatePerturbation",
    "ConstantTorque",
    "RandomTorque",
    "TorqueSequence",
    "TorqueDisturbance",
    "PERTURBATION_MODES",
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


class RateRecord(NamedTuple):
    """Rows of :class:`RatePerturbation`: the gain as an error acceleration and as a body torque."""

    acceleration: np.ndarray  # (N, 3, 3)
    torque: np.ndarray  # (N, 3, 3)
    kind: np.ndarray  # (N,) int64: bit 0 acceleration acts, bit 1 torque acts


@dataclass(frozen=True)
class RatePerturbation(Disturbance, standard=True):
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

    @classmethod
    def batch_records(cls, acting, seeds):
        """One :class:`RateRecord`; several on one trajectory add their gains."""
        n = len(acting)
        record = RateRecord(np.zeros((n, 3, 3)), np.zeros((n, 3, 3)), np.zeros(n, dtype=np.int64))
        for i, items in enumerate(acting):
            for d in items:
                torque = d.mode == "torque"
                (record.torque if torque else record.acceleration)[i] += d.gain
                record.kind[i] |= 2 if torque else 1
        return [record]


@DISTURBANCE_LAWS.register(RateRecord)
@jit(hot=True)
def _rate_law(p, i, t, R, w, reference, torque, acceleration):
    kind = p.kind[i]
    w0, w1, w2 = w[0], w[1], w[2]
    if kind & 2:
        G = p.torque[i]
        for a in range(3):
            torque[a] += G[a, 0] * w0 + G[a, 1] * w1 + G[a, 2] * w2
    if kind & 1:
        # delta_2 adds G omega to d omega_e/dt = R_d (... + d omega/dt): body frame R_d^T G omega
        G = p.acceleration[i]
        g0 = G[0, 0] * w0 + G[0, 1] * w1 + G[0, 2] * w2
        g1 = G[1, 0] * w0 + G[1, 1] * w1 + G[1, 2] * w2
        g2 = G[2, 0] * w0 + G[2, 1] * w1 + G[2, 2] * w2
        Rd = reference
        acceleration[0] += Rd[0, 0] * g0 + Rd[1, 0] * g1 + Rd[2, 0] * g2
        acceleration[1] += Rd[0, 1] * g0 + Rd[1, 1] * g1 + Rd[2, 1] * g2
        acceleration[2] += Rd[0, 2] * g0 + Rd[1, 2] * g1 + Rd[2, 2] * g2
    return None


class ConstantRecord(NamedTuple):
    """Rows of :class:`ConstantTorque`: the body torque (zero where none acts)."""

    torque: np.ndarray  # (N, 3)
    active: np.ndarray  # (N,) bool


@dataclass(frozen=True)
class ConstantTorque(Disturbance, standard=True):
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

    @classmethod
    def batch_records(cls, acting, seeds):
        """One :class:`ConstantRecord`; several on one trajectory add up."""
        n = len(acting)
        record = ConstantRecord(np.zeros((n, 3)), np.zeros(n, dtype=np.bool_))
        for i, items in enumerate(acting):
            for d in items:
                record.torque[i] += d.torque
                record.active[i] = True
        return [record]


@DISTURBANCE_LAWS.register(ConstantRecord)
@jit(hot=True)
def _constant_law(p, i, t, R, w, reference, torque, acceleration):
    if p.active[i]:
        for a in range(3):
            torque[a] += p.torque[i, a]
    return None


class RandomRecord(NamedTuple):
    """Rows of :class:`RandomTorque`: amplitude, the held torque and its random stream."""

    amplitude: np.ndarray  # (N,)
    held: np.ndarray  # (N, 3)
    stream: np.ndarray  # (N, 4) uint64: PCG64 (the trajectory's seed, stream 1)


@dataclass(frozen=True)
class RandomTorque(Disturbance, standard=True):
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

    @classmethod
    def batch_records(cls, acting, seeds):
        """One :class:`RandomRecord`; several on one trajectory add their amplitudes (one
        direction)."""
        n = len(acting)
        record = RandomRecord(np.zeros(n), np.zeros((n, 3)), np.zeros((n, 4), dtype=np.uint64))
        for i, items in enumerate(acting):
            record.amplitude[i] = sum(d.amplitude for d in items)
            if record.amplitude[i] > 0:
                record.stream[i] = pcg64_state(seeds[i], stream=1)
        return [record]


@DRAW_LAWS.register(RandomRecord)
@jit(hot=True)
def _random_draw(p, i):
    if p.amplitude[i] > 0.0:
        draw_direction(p.stream[i], p.amplitude[i], p.held[i])
    return None


@DISTURBANCE_LAWS.register(RandomRecord)
@jit(hot=True)
def _random_law(p, i, t, R, w, reference, torque, acceleration):
    if p.amplitude[i] > 0.0:
        for a in range(3):
            torque[a] += p.held[i, a]
    return None


class TorqueTableRecord(NamedTuple):
    """Rows of :class:`TorqueSequence`: the table and ``[active, rows, current row, cyclic,
    inertial]``."""

    table: np.ndarray  # (N, K, 3)
    state: np.ndarray  # (N, 5)


TORQUE_FRAMES = ("body", "inertial")


@dataclass(frozen=True)
class TorqueSequence(Disturbance, standard=True):
    """A torque given control period by control period: ``torque`` ``(K, 3)`` (N m), row ``k``
    acting over period ``k``, in the body frame (``frame="body"``: it turns with the body) or
    fixed in the inertial frame (``"inertial"``: the body feels ``R^T tau``, R body to inertial).
    After the last row the table starts again (``cyclic``) or its last row is held.  The
    falsifier (:mod:`homatt.studies.falsify`) writes switching and rotating disturbances this way."""

    torque: Any = ((0.0, 0.0, 0.0),)
    frame: str = "body"
    cyclic: bool = False
    needs_attitude = True

    def __post_init__(self):
        t = np.array(self.torque, dtype=np.float64)
        if t.shape == (3,):
            t = t[None, :]
        if t.ndim != 2 or t.shape[1] != 3 or t.shape[0] == 0 or not np.isfinite(t).all():
            raise ValueError(f"TorqueSequence.torque must be a (K, 3) table of finite numbers (N m, one row per "
                             f"control period), got shape {t.shape}")
        if self.frame not in TORQUE_FRAMES:
            raise ValueError(f"TorqueSequence.frame must be 'body' or 'inertial', got {self.frame!r}")
        t.setflags(write=False)
        object.__setattr__(self, "torque", t)
        object.__setattr__(self, "cyclic", bool(self.cyclic))

    @property
    def bound(self) -> float:
        """The largest torque norm in the table (N m)."""
        return float(np.linalg.norm(self.torque, axis=1).max())

    def describe(self) -> str:
        """One line saying what acts (for summaries)."""
        return (f"{self.frame}-frame torque sequence of {len(self.torque)} periods, norm <= {self.bound:g} N m"
                f"{' (cyclic)' if self.cyclic else ''}")

    @classmethod
    def batch_records(cls, acting, seeds):
        """One :class:`TorqueTableRecord`; at most one TorqueSequence per trajectory."""
        table, state = sequence_rows(acting, "TorqueSequence disturbances", lambda d: d.torque, 3,
                                     lambda d: (1.0 if d is not None and d.frame == "inertial" else 0.0,))
        return [TorqueTableRecord(table, state)]


@DRAW_LAWS.register(TorqueTableRecord)
@jit(hot=True)
def _torque_table_draw(p, i):
    if p.state[i, 0] != 0.0:
        next_row(p.state[i])
    return None


@DISTURBANCE_LAWS.register(TorqueTableRecord)
@jit(hot=True)
def _torque_table_law(p, i, t, R, w, reference, torque, acceleration):
    if p.state[i, 0] != 0.0:
        row = p.table[i, int(p.state[i, 2])]
        if p.state[i, 4] != 0.0:
            for a in range(3):  # R^T tau: the inertial torque in the body frame
                torque[a] += R[0, a] * row[0] + R[1, a] * row[1] + R[2, a] * row[2]
        else:
            for a in range(3):
                torque[a] += row[a]
    return None


# ----------------------------------------------------------------------- user torque functions
class PythonTorque(NamedTuple):
    """Rows of one Python :class:`TorqueDisturbance` function."""

    callback: int  # index of the checked call (homatt._jit.python_callback)
    active: np.ndarray  # (N,) bool


class JitTorque(NamedTuple):
    """Rows of one numba-jitted :class:`TorqueDisturbance` function."""

    function: Any
    active: np.ndarray  # (N,) bool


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
def _python_law(p, i, t, R, w, reference, torque, acceleration):
    if p.active[i]:
        with objmode():
            call_python(p.callback, t, R, w, torque)
    return None


@DISTURBANCE_LAWS.register(JitTorque)
@jit(python_objects=True)  # the user's function may allocate its result
def _jitted_law(p, i, t, R, w, reference, torque, acceleration):
    if p.active[i]:
        v = p.function(t, R, w)
        for a in range(3):
            if not math.isfinite(v[a]):
                raise ValueError("the TorqueDisturbance function returned NaN or inf")
            torque[a] += v[a]
    return None


@dataclass(frozen=True)
class TorqueDisturbance(Disturbance):
    """External body-frame torque ``f(t, R, omega) -> (3,)`` (see module doc)."""

    function: Callable
    needs_attitude = True

    def __post_init__(self):
        if not callable(self.function):
            raise TypeError("TorqueDisturbance needs a callable f(t, R, omega) -> torque")
        # one call now, at rest at the identity: a function returning NaN or the wrong shape is
        # named here, not after the engine's compilation (half a minute on an empty kernel cache)
        _python_torque(self.function, 0.0, np.eye(3), np.zeros(3), np.zeros(3))
        if not self.compiled:
            function = self.function
            object.__setattr__(self, "_callback", python_callback(
                lambda t, R, w, out: _python_torque(function, t, R, w, out)))

    @property
    def compiled(self) -> bool:
        """True if the torque function is numba-compiled (it then runs inside the engine)."""
        return isinstance(self.function, CPUDispatcher)

    def describe(self) -> str:
        """One line saying what acts (for summaries)."""
        kind = "numba-jitted" if self.compiled else "Python"
        return f"user torque f(t, R, omega) ({kind})"

    @classmethod
    def batch_records(cls, acting, seeds):
        """One record per distinct function, active on the rows it acts on."""
        n = len(acting)
        rows: dict = {}
        for i, items in enumerate(acting):
            for d in items:
                rows.setdefault(id(d.function), (d, []))[1].append(i)
        records = []
        for d, where in rows.values():
            active = np.zeros(n, dtype=np.bool_)
            active[where] = True
            if d.compiled:
                records.append(JitTorque(d.function, active))
            else:
                records.append(PythonTorque(d._callback, active))
        return records


# how a scenario names these parts (homatt simulate; homatt.scenario reads the registry)

def _perturbation_of(values: dict):
    """``[perturbation] factor, mode``: ``factor`` times the paper's delta_2 in either reading."""
    factor = real_number(values.get("factor", 0.0), "perturbation.factor", text=True)
    mode = values.get("mode", "acceleration")
    if mode not in ("acceleration", "torque"):
        raise ValueError(f"perturbation.mode: 'acceleration' or 'torque', got {mode!r}")
    return RatePerturbation(factor * 0.01 * np.diag([2.0, 2.0, 1.0]), mode=mode) if factor != 0.0 else None


def _constant_torque_of(values: dict):
    """``[disturbance] constant_torque = [x, y, z]`` (N m, body frame)."""
    ct = as_float_array(values["constant_torque"], "disturbance.constant_torque")
    if ct.shape != (3,) or not np.isfinite(ct).all():
        raise ValueError(f"disturbance.constant_torque: expected 3 finite numbers, got {values['constant_torque']!r}")
    return ConstantTorque(ct) if np.any(ct != 0.0) else None


def _random_torque_of(values: dict):
    """``[disturbance] random_torque = norm`` (N m, redrawn every control period)."""
    rt = real_number(values["random_torque"], "disturbance.random_torque", text=True)
    if rt < 0:
        raise ValueError(f"disturbance.random_torque: must be >= 0, got {rt:g}")
    return RandomTorque(rt) if rt > 0 else None


def _torque_function_of(values: dict):
    """``[disturbance] torque = "package.module:f"``: one's own body torque ``f(t, R, omega)``."""
    return TorqueDisturbance(import_object(values["torque"], "disturbance.torque"))


register_scenario_part("perturbation", ("factor", "mode"), _perturbation_of, warmup={"factor": 1.0})
register_scenario_part("disturbance", ("constant_torque",), _constant_torque_of,
                       warmup={"constant_torque": [0.01, 0.0, 0.0]})
register_scenario_part("disturbance", ("random_torque",), _random_torque_of, warmup={"random_torque": 0.01})
register_scenario_part("disturbance", ("torque",), _torque_function_of, slot="disturbance")
