"""What a part of the closed loop is, besides the controller: disturbances, sensors, monitors
and stop events.

Each part is, like a controller (:mod:`homatt.controllers.base`), a Python object that builds a
``typing.NamedTuple`` *record* of float64 arrays and numbers, plus compiled *laws* registered for
that record's class.  The engine (:mod:`homatt.loop.engine`) composes them generically: it receives a
:class:`Parts` record (three groups -- :class:`Acting`, :class:`Sensing`, :class:`Watching` -- of
tuples of records) and loops over each tuple (``numba.literal_unroll``), calling the law
registered for each record's class.  It never names a part.

A batch of ``N`` trajectories holds *one record per part class* (a class may build several, e.g.
one per distinct compiled function); its arrays carry one row per trajectory, and row ``i`` of a
record is what the part does on trajectory ``i`` (a row where it does not act is inactive, e.g.
zero).  A part's per-trajectory state (a random stream, a held draw) lives in its record's rows:
the engine runs each row on one thread, so rows never race, and a run cut into segments carries
its state along.

Laws (``i``: the trajectory's row; ``t`` the time; ``R`` (3, 3), ``w`` (3,) the body's attitude
and rate in homatt's conventions, ``reference`` (5, 3) the sample ``[R_d; omega_d; domega_d]``):

* :data:`DISTURBANCE_LAWS` ``(p, i, t, R, w, reference, torque, acceleration)`` -- at every
  integrator stage, add the body torque to ``torque (3,)`` (before Euler's equation, eq. (1b))
  and/or a body-frame angular acceleration to ``acceleration (3,)`` (after it).  ``R`` is the
  stage's attitude only if the part's class says ``needs_attitude = True``.
* :data:`SENSOR_LAWS` ``(p, i, R, w, E) -> bool`` -- turn the state into the measured state in
  place (``E``: 3x3 scratch); True if row ``i`` is measured differently from the truth.
  Sensors of one trajectory apply in the order given.
* :data:`DRAW_LAWS` ``(p, i)`` -- at every control instant, before the tracker runs (a new noise
  draw, a new random torque), for disturbances and sensors alike; optional (only the records
  with one are called, :attr:`Sensing.drawing`).
* :data:`MONITOR_LAWS` ``(p, xi, y, work) -> V`` -- the monitored Lyapunov function at ``xi (6,)``
  (``y (6,)`` and ``work`` are scratch; ``work`` is the trajectory's row of a warm-start array of
  ``monitor_work_size()`` doubles, NaN at its start).
* :data:`EVENT_LAWS` ``(p, i, t, xi, V) -> bool`` -- after each step: True ends trajectory ``i``
  at ``t`` (its ``converged_time``).

The Python side of a part is a subclass of :class:`Disturbance`, :class:`Sensor`,
:class:`Monitor` or :class:`StopEvent`.  Classes marked ``standard=True`` (homatt's built-ins)
are always in the engine's tuples, inactive when unused, so every built-in combination runs one
compiled engine; any other class (a user's, or a built-in that calls back into Python) is added
when it acts.  ``docs/architecture.md`` ("Adding a part") walks through one of each.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple

from .._jit import LawRegistry

__all__ = ["Parts", "Acting", "Sensing", "Watching", "Disturbance", "Sensor", "Monitor", "StopEvent",
           "DISTURBANCE_LAWS", "SENSOR_LAWS", "DRAW_LAWS", "MONITOR_LAWS", "EVENT_LAWS", "disturbance_law",
           "sensor_law", "draw_law", "monitor_law", "event_law", "compose", "drawing_records", "check_record",
           "standard_classes", "ScenarioPart", "SCENARIO_PARTS", "register_scenario_part", "scenario_sections"]

DISTURBANCE_LAWS = LawRegistry("disturbance law", ("p", "i", "t", "R", "w", "reference", "torque", "acceleration"))
SENSOR_LAWS = LawRegistry("sensor law", ("p", "i", "R", "w", "E"))
DRAW_LAWS = LawRegistry("draw law", ("p", "i"))
MONITOR_LAWS = LawRegistry("monitor law", ("p", "xi", "y", "work"))
EVENT_LAWS = LawRegistry("event law", ("p", "i", "t", "xi", "V"))


def disturbance_law(p, i, t, R, w, reference, torque, acceleration):
    """Add part ``p``'s torque and acceleration on trajectory ``i`` (see module doc)."""
    return DISTURBANCE_LAWS[type(p)](p, i, t, R, w, reference, torque, acceleration)


def sensor_law(p, i, R, w, E):
    """Measure ``(R, w)`` in place with sensor ``p`` on trajectory ``i``; True if it changed them."""
    return SENSOR_LAWS[type(p)](p, i, R, w, E)


def draw_law(p, i):
    """Part ``p``'s new draw for trajectory ``i`` at a control instant."""
    return DRAW_LAWS[type(p)](p, i)


def monitor_law(p, xi, y, work):
    """The monitored function ``V(xi)`` of monitor record ``p``."""
    return MONITOR_LAWS[type(p)](p, xi, y, work)


def event_law(p, i, t, xi, V):
    """True if stop event ``p`` ends trajectory ``i`` at time ``t``."""
    return EVENT_LAWS[type(p)](p, i, t, xi, V)


for _registry, _generic in ((DISTURBANCE_LAWS, disturbance_law), (SENSOR_LAWS, sensor_law), (DRAW_LAWS, draw_law),
                            (MONITOR_LAWS, monitor_law), (EVENT_LAWS, event_law)):
    _registry.overload(_generic)


_NAMES = {id(DISTURBANCE_LAWS): "DISTURBANCE_LAWS", id(SENSOR_LAWS): "SENSOR_LAWS", id(DRAW_LAWS): "DRAW_LAWS",
          id(MONITOR_LAWS): "MONITOR_LAWS", id(EVENT_LAWS): "EVENT_LAWS"}


class Acting(NamedTuple):
    """What acts on the plant: the disturbances' records."""

    disturbances: tuple


class Sensing(NamedTuple):
    """What the controller sees: the sensors' records, and every record with a draw law (the same
    objects as in ``disturbances`` and ``sensors``)."""

    drawing: tuple
    sensors: tuple


class Watching(NamedTuple):
    """What is watched along the run: the monitor's record and the stop events' records."""

    monitor: object
    events: tuple


class Parts(NamedTuple):
    """The composed parts of one batch, as the engine receives them: three groups, so that each
    compiled step depends only on the group it uses (a new disturbance recompiles the stages, not
    the monitor)."""

    acting: Acting
    sensing: Sensing
    watching: Watching

    @classmethod
    def of(cls, disturbances: tuple, sensors: tuple, monitor, events: tuple) -> "Parts":
        """The parts from the records of each kind (:func:`compose`) and the monitor's record."""
        return cls(Acting(disturbances), Sensing(drawing_records(disturbances, sensors), sensors),
                   Watching(monitor, events))


class _Part:
    """Common to every part class: the class registry that composes a batch."""

    #: the part's classes, in the order they were defined; ``standard`` ones always compiled in
    _classes: list = []
    standard = False

    def __init_subclass__(cls, standard: bool = False, **kwargs):
        super().__init_subclass__(**kwargs)
        cls.standard = standard
        if standard:
            _Part._classes.append(cls)

    def describe(self) -> str:
        """One line saying what the part does (for summaries)."""
        return type(self).__name__

    @classmethod
    def batch_records(cls, acting: list, seeds: list) -> list:
        """The records of this class for a batch: ``acting[i]`` lists its instances acting on
        trajectory ``i`` (maybe none), ``seeds[i]`` is the trajectory's seed.  A standard class
        returns its records even when nothing acts (all rows inactive)."""
        raise NotImplementedError(f"{cls.__name__} must define the classmethod batch_records(acting, seeds)")


class Disturbance(_Part):
    """A part acting on the plant (a torque or an acceleration): subclass it, define
    ``batch_records`` and register a law in :data:`DISTURBANCE_LAWS` for each record class
    (and in :data:`DRAW_LAWS` if it draws at control instants).  ``needs_attitude = True`` if
    the law reads the stage's attitude ``R``."""

    needs_attitude = False


class Sensor(_Part):
    """What the controller sees: subclass it, define ``batch_records`` and register a law in
    :data:`SENSOR_LAWS` (and :data:`DRAW_LAWS` for draws held over a control period)."""


class StopEvent(_Part):
    """A condition ending a trajectory early: subclass it, define ``batch_records`` and register a
    law in :data:`EVENT_LAWS`."""


class Monitor:
    """A Lyapunov function the engine evaluates along each trajectory (``summary.max_norm_increase``,
    the records' ``homogeneous_norm``): an object with ``monitor_record()`` (a record whose class
    has a law in :data:`MONITOR_LAWS`) and ``monitor_work_size()`` (doubles of per-trajectory warm
    start).  :class:`~homatt.homogeneous.HomogeneousNorm` and
    :class:`~homatt.homogeneous.SwitchedNorm` are monitors; subclassing is optional."""

    #: the dimension of the monitored state (xi)
    n = 6

    def monitor_record(self):
        """The record the engine passes to the law registered in :data:`MONITOR_LAWS`."""
        raise NotImplementedError(f"{type(self).__name__} must define monitor_record()")

    def monitor_work_size(self) -> int:
        """Doubles of per-trajectory work the law gets (``work``; NaN at each trajectory's start)."""
        return 0


def standard_classes(kind: type) -> list:
    """The standard (always compiled-in) part classes of one kind, in definition order."""
    return [c for c in _Part._classes if issubclass(c, kind)]


def compose(kind: type, per_row: list, seeds: list, what: str, drawing: set | None = None) -> tuple:
    """The records of one kind of part for a batch: ``per_row[i]`` is the list of parts acting on
    trajectory ``i``.  Standard classes come first (always), then the others in order of first
    appearance.  A part that is not a ``kind`` is a TypeError naming ``what``.  ``drawing``, if
    given, receives the classes whose records have a draw law (the engine calls draw laws only on
    the rows such a part acts on; :attr:`Sensing.drawing` holds those records)."""
    classes = standard_classes(kind)
    for items in per_row:
        for part in items:
            if not isinstance(part, kind):
                raise TypeError(f"{what} entries must be homatt {kind.__name__} parts (e.g. "
                                f"{', '.join(c.__name__ for c in standard_classes(kind)) or kind.__name__}) or None, "
                                f"got {type(part).__name__}")
            if type(part) not in classes:
                classes.append(type(part))
    registry = {Disturbance: DISTURBANCE_LAWS, Sensor: SENSOR_LAWS, StopEvent: EVENT_LAWS}[kind]
    records = []
    for cls in classes:
        acting = [[p for p in items if type(p) is cls] for items in per_row]
        for record in cls.batch_records(acting, seeds):
            check_record(record, registry, f"{cls.__name__}.batch_records")
            records.append(record)
            if drawing is not None and type(record) in DRAW_LAWS._laws:
                drawing.add(cls)
    return tuple(records)


def check_record(record, registry: LawRegistry, source: str) -> None:
    """A part's record must be a NamedTuple whose class has a law in ``registry`` (else the
    compiled engine would fail deep in numba's typing)."""
    if not (isinstance(record, tuple) and hasattr(type(record), "_fields")):
        raise TypeError(f"{source} must give typing.NamedTuple records, got {type(record).__name__}")
    if type(record) not in registry._laws:
        raise TypeError(f"no compiled {registry.what} is registered for {type(record).__name__} (from {source}): "
                        f"decorate its law with homatt.loop.parts.{_NAMES[id(registry)]}.register({type(record).__name__})")



def drawing_records(*groups: tuple) -> tuple:
    """The records of ``groups`` (tuples of records) that have a draw law, in order."""
    return tuple(r for group in groups for r in group if type(r) in DRAW_LAWS._laws)



@dataclass(frozen=True)
class ScenarioPart:
    """How a scenario (``homatt simulate``) names a part: the keys ``keys`` of its TOML table
    ``[section]``.  ``build(values)`` gets the keys given (a dict, raw TOML values) and returns the
    part, or None when the values make it inactive (an amplitude of 0); a bad value is a
    ValueError whose message starts with ``section.key:``.  ``slot`` says where the part goes:
    ``"noise"`` (the measurement noise, at most one), ``"sensors"`` (further sensors, after the
    noise), ``"perturbation"`` (disturbances) or ``"disturbance"`` (one's own torque function).
    ``warmup``: values ``homatt compile`` builds the part from to compile its laws ahead (None:
    nothing to compile ahead, e.g. a part that imports a user's function)."""

    section: str
    keys: tuple
    build: Callable
    slot: str = "perturbation"
    warmup: dict | None = None


#: every registered scenario part, in registration order (the order of a run's disturbances)
SCENARIO_PARTS: list = []


def register_scenario_part(section: str, keys, build: Callable, slot: str = "perturbation",
                           warmup: dict | None = None) -> ScenarioPart:
    """Let scenarios name a part: ``[section]`` with ``keys`` built by ``build`` (see
    :class:`ScenarioPart`).  A key already taken in that section is a ValueError."""
    if slot not in ("noise", "sensors", "perturbation", "disturbance"):
        raise ValueError(f"slot must be 'noise', 'sensors', 'perturbation' or 'disturbance', got {slot!r}")
    keys = tuple(keys)
    taken = scenario_sections().get(section, set()) & set(keys)
    if taken:
        raise ValueError(f"scenario keys {', '.join(f'{section}.{k}' for k in sorted(taken))} are already taken")
    entry = ScenarioPart(section, keys, build, slot, warmup)
    SCENARIO_PARTS.append(entry)
    return entry


def scenario_sections() -> dict:
    """``{section: set of keys}`` of every registered scenario part."""
    out: dict = {}
    for entry in SCENARIO_PARTS:
        out.setdefault(entry.section, set()).update(entry.keys)
    return out
