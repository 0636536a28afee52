"""The built-in controllers by name: one registry read by every command.

A *kind* is a named way to build a controller from parameters given as text or numbers (a TOML
table, a command line): ``homatt simulate``'s ``[controller] type = "NAME"`` and its keys,
``homatt verify --controller NAME``, the paper's experiment (``homatt reproduce``) and ``homatt
compile`` (the warm-up) all read :data:`CONTROLLER_KINDS` and nothing else, so a built-in
controller is its own module -- its record, its compiled law, its :class:`Controller` class and
one :func:`register_controller_kind` call -- plus its test.  ``homatt.controllers`` imports every
module of its package, so a new file is found without an edit elsewhere; a package of one's own
registers its kinds the same way (a scenario's top-level ``import = ["PACKAGE"]``).

Each kind carries its parameters (name, default, what they are: a number, a gain -- a scalar,
3 diagonal entries or a 3x3 matrix -- or one of a few words), its builder ``build(params,
context)`` returning ``(controller, design)`` (``design``: the object holding the kind's
guarantee, or None), and, where the paper proves one, the guarantee ``verify`` checks:
``guarantee(design)`` returning ``(monitor, bound_of)`` -- the Lyapunov function that must not
increase and the settling-time bound of an initial error ``xi0 (N, 6)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .._checks import parse_number
from .base import Controller

__all__ = ["Parameter", "ControllerKind", "BuildContext", "CONTROLLER_KINDS", "register_controller_kind",
           "controller_kind", "build_controller", "parse_parameters"]


@dataclass(frozen=True)
class Parameter:
    """One parameter of a controller kind.

    ``kind`` is ``"number"`` (a finite number, or a fraction written ``"-1/3"``), ``"limit"`` (a
    number > 0, or ``inf`` for none), ``"gain"`` (a number, 3 numbers for a diagonal matrix or a
    3x3 matrix; given as a list it arrives as a float array) or ``"choice"`` (one of ``choices``).  ``default`` None means "not given" (the builder
    decides)."""

    default: object = None
    kind: str = "number"
    choices: tuple = ()
    help: str = ""


@dataclass(frozen=True)
class BuildContext:
    """What a builder may need besides its parameters: the plant's ``inertia`` (3x3, kg m^2; Lee's
    gains matching a PD scale with it) and the ``control_period`` (s; a digital law's period)."""

    inertia: np.ndarray
    control_period: float = 1e-3


@dataclass(frozen=True)
class ControllerKind:
    """A built-in controller as the commands name it (see module doc)."""

    name: str
    summary: str
    parameters: dict
    build: Callable
    guarantee: Callable | None = None
    #: extra parameter sets ``homatt compile`` builds besides the defaults (a law whose compiled
    #: code depends on a parameter's value type, e.g. a gain given as a matrix)
    warmup: tuple = field(default=())

    def __post_init__(self):
        for key, p in self.parameters.items():
            if not isinstance(p, Parameter) or p.kind not in ("number", "limit", "gain", "choice"):
                raise TypeError(f"controller kind {self.name!r}: parameter {key!r} must be a Parameter of kind "
                                f"'number', 'limit', 'gain' or 'choice'")


#: name -> ControllerKind, in registration order
CONTROLLER_KINDS: dict = {}


def register_controller_kind(kind: ControllerKind) -> ControllerKind:
    """Add ``kind`` to :data:`CONTROLLER_KINDS` (its name must be new); returns it."""
    if not isinstance(kind, ControllerKind):
        raise TypeError(f"register_controller_kind takes a ControllerKind, got {type(kind).__name__}")
    if kind.name in CONTROLLER_KINDS:
        raise ValueError(f"a controller kind named {kind.name!r} is already registered")
    if ":" in kind.name:
        raise ValueError(f"controller kind names cannot contain ':' (that is an import path), got {kind.name!r}")
    CONTROLLER_KINDS[kind.name] = kind
    return kind


def controller_kind(name, what: str = "controller.type") -> ControllerKind:
    """The registered kind ``name``; ValueError naming ``what`` and the registered names otherwise."""
    kind = CONTROLLER_KINDS.get(name) if isinstance(name, str) else None
    if kind is None:
        raise ValueError(f"{what}: one of {', '.join(CONTROLLER_KINDS)} or an import path 'package.module:Name' of "
                         f"one's own controller, got {name!r}")
    return kind


def _gain(value, key: str):
    if isinstance(value, (list, tuple, np.ndarray)):
        try:
            arr = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{key}: expected numbers, got {value!r}") from None
        if arr.shape not in ((3,), (3, 3)):
            raise ValueError(f"{key}: expected shape (3,) or (3, 3), got {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{key}: contains NaN or inf")
        return arr
    return _number(value, key)


def _number(value, key: str) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{key}: expected a number, got {value!r}")
    try:
        return parse_number(value, key)
    except (TypeError, ValueError):
        raise ValueError(f"{key}: expected a finite number (or a fraction such as \"-1/3\"), got {value!r}") from None


def _limit(value, key: str) -> float:
    if isinstance(value, (float, str)) and str(value).strip().lower() in ("inf", "+inf", "infinity"):
        return math.inf
    out = _number(value, key)
    if not out > 0:
        raise ValueError(f"{key}: must be > 0 (or inf for none), got {out:g}")
    return out


def parse_parameters(kind: ControllerKind, raw: dict, where: str = "controller") -> dict:
    """``raw`` (a TOML table's keys other than ``type``) checked against ``kind``'s parameters,
    with the defaults filled in.  Unknown keys are one ValueError naming all of them."""
    extra = sorted(set(raw) - set(kind.parameters))
    if extra:
        keys = ", ".join(f"{where}.{k}" for k in extra)
        raise ValueError(f"{keys}: not parameters of {kind.name} (allowed: {', '.join(sorted(kind.parameters))})")
    out = {}
    for key, p in kind.parameters.items():
        value = raw.get(key, p.default)
        if value is None:
            out[key] = None
        elif p.kind == "number":
            out[key] = _number(value, f"{where}.{key}")
        elif p.kind == "limit":
            out[key] = _limit(value, f"{where}.{key}")
        elif p.kind == "gain":
            out[key] = _gain(value, f"{where}.{key}")
        elif value not in p.choices:
            raise ValueError(f"{where}.{key}: one of {', '.join(map(repr, p.choices))}, got {value!r}")
        else:
            out[key] = value
    return out


def build_controller(name: str, raw: dict | None, inertia, control_period: float = 1e-3,
                     where: str = "controller") -> tuple:
    """``(controller, design)`` of the registered kind ``name`` from raw parameters; the plant's
    ``inertia`` (3x3, kg m^2) and ``control_period`` (s) go to the builder.  Bad parameters are
    ValueErrors naming ``where.key``."""
    kind = controller_kind(name, f"{where}.type")
    params = parse_parameters(kind, dict(raw or {}), where)
    J = np.asarray(inertia, dtype=np.float64)
    controller, design = kind.build(params, BuildContext(J, float(control_period)))
    if not isinstance(controller, Controller):
        raise TypeError(f"controller kind {name!r} built a {type(controller).__name__}, not a homatt Controller")
    return controller, design
