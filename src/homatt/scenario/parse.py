"""A scenario's TOML to a checked :class:`Scenario`: one parser per section, each error naming its
key (:class:`ScenarioError`).  Controllers come from :data:`homatt.controllers.CONTROLLER_KINDS`,
the noise, perturbations and disturbances from :data:`homatt.loop.parts.SCENARIO_PARTS`, so a
registered kind or part is read here without an edit."""

from __future__ import annotations

import importlib
import math
import sys
import tomllib
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..controllers import build_controller
from ..files import read_json
from ..controllers.base import load_controller
from ..design.vehicle_design import design_for_vehicle
from ..loop.parts import SCENARIO_PARTS, scenario_sections
from ..loop.plant import validate_inertia
from ..loop.trajectories import ConstantAttitude, IntegratedReference, PolynomialRate
from ..studies.saved_designs import SavedIntegralDesign, flown_controller, load_design
from ..studies.slew_plan import PlannedSlew, plan_reference
from ..so3 import exp, quaternion_to_matrix, validate_rotation

__all__ = ["Scenario", "ScenarioError", "load_scenario", "saved_design_controller"]

_TOP = {"t_final", "dt", "control_period", "delay", "sampling", "seeds", "torque_limit", "import"}
_SECTIONS = {
    "plant": {"inertia"},
    "initial": {"rotation_vector", "quaternion", "matrix", "omega"},
    "reference": {"type", "rotation_vector", "quaternion", "matrix", "omega_coefficients"},
}
# [controller] design = "specs": the gains come from homatt.design_for_vehicle (plant.inertia, the
# top-level torque_limit and control_period, the reference itself when it moves)
_SPEC_KEYS = {"design", "type", "mu", "mu1", "max_angle", "max_rate", "settling_time", "torque_margin"}


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the key."""


def _number(value, key: str) -> float:
    if isinstance(value, bool):
        raise ScenarioError(f"scenario key {key}: expected a number, got {value!r}")
    if isinstance(value, str):
        try:
            value = float(Fraction(value.strip()))
        except (ValueError, ZeroDivisionError):
            raise ScenarioError(f"scenario key {key}: expected a number (or a fraction such as \"-1/3\"), "
                                f"got {value!r}") from None
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"scenario key {key}: expected a finite number, got {value!r}")
    return float(value)


def _array(value, key: str, shapes: tuple) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ScenarioError(f"scenario key {key}: expected numbers, got {value!r}") from None
    if arr.shape not in shapes:
        raise ScenarioError(f"scenario key {key}: expected shape {' or '.join(map(str, shapes))}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ScenarioError(f"scenario key {key}: contains NaN or inf")
    return arr


def _attitude(section: dict, where: str) -> np.ndarray:
    given = [k for k in ("rotation_vector", "quaternion", "matrix") if k in section]
    if len(given) > 1:
        raise ScenarioError(f"scenario section [{where}]: give one of rotation_vector, quaternion, matrix, "
                            f"not {', '.join(given)}")
    if not given or given[0] == "rotation_vector":
        return exp(_array(section.get("rotation_vector", [0.0, 0.0, 0.0]), f"{where}.rotation_vector", ((3,),)))
    if given[0] == "quaternion":
        q = _array(section["quaternion"], f"{where}.quaternion", ((4,),))
        n = np.linalg.norm(q)
        if abs(n - 1.0) > 1e-6:
            raise ScenarioError(f"scenario key {where}.quaternion: must have norm 1 (w, x, y, z), got norm {n:.6g}")
        return quaternion_to_matrix(q / n, scalar_first=True)
    try:
        return validate_rotation(_array(section["matrix"], f"{where}.matrix", ((3, 3),)), f"{where}.matrix")
    except ValueError as exc:
        raise ScenarioError(f"scenario key {where}.matrix: {exc}") from None


def _schema() -> dict:
    """The keys a scenario may have: the fixed sections and those of the registered parts
    (``[controller]`` is checked against its kind's parameters instead)."""
    sections = dict(_SECTIONS)
    for section, keys in scenario_sections().items():
        sections[section] = sections.get(section, set()) | keys
    return {"": _TOP | set(sections) | {"controller"}, **sections}


def _unknown_keys(data: dict, section: str = "", schema: dict | None = None) -> list:
    """Every key of ``data`` (and of its tables) that the schema does not know, as messages."""
    schema = _schema() if schema is None else schema
    problems = []
    for key, value in data.items():
        name = f"{section}.{key}" if section else key
        if key not in schema[section]:
            allowed = ", ".join(sorted(schema[section]))
            problems.append(f"unknown key {name!r} (allowed{' in [' + section + ']' if section else ''}: {allowed})")
        elif not section and (key in schema or key == "controller") and key != "":
            if not isinstance(value, dict):
                problems.append(f"key {key}: must be a [{key}] table")
            elif key != "controller":  # the controller's keys are its kind's parameters (_controller)
                problems.extend(_unknown_keys(value, key, schema))
    return problems


def _check_keys(data: dict):
    """All unknown keys at once (one message, one line per key)."""
    problems = _unknown_keys(data)
    if problems:
        raise ScenarioError("scenario: " + "; ".join(problems))


def _scenario_path(source):
    """A scenario given as a file: a Path, or a string naming an existing file or ending in .toml
    (anything else is TOML text)."""
    if isinstance(source, Path):
        return source
    if isinstance(source, str) and "\n" not in source and (source.endswith(".toml") or Path(source).is_file()):
        return Path(source)
    return None


@dataclass(frozen=True)
class Scenario:
    """A checked scenario, what :func:`run_scenario` runs: the ``controller`` (and its ``design``:
    an AttitudeDesign / FixedTimeDesign / VehicleDesign / PlannedSlew, or None), the plant's ``inertia``, the
    ``reference``, the initial state ``R0``, ``omega0``, ``t_final``, the run's ``options`` (dt,
    control_period, sampling, delay, torque_limit, noise, perturbation, disturbance), the
    ``seeds`` and the parsed TOML ``data``.  ``scn["R0"]`` reads a field too (the dict of 0.2)."""

    controller: object
    design: object
    inertia: np.ndarray
    reference: object
    R0: np.ndarray
    omega0: np.ndarray
    t_final: float
    options: dict
    seeds: list
    data: dict

    def __getitem__(self, name: str):
        return getattr(self, name)


def load_scenario(source, design=None) -> Scenario:
    """Parse and check a scenario (a path, or TOML text) into a :class:`Scenario`; every key and
    value is checked, each error names its key.  ``design``: a saved design's path, in place of
    the scenario's ``[controller]`` section."""
    data, path = _read(source)
    folder = None if path is None else path.parent
    _imports(data, folder)  # before the keys are checked: an imported package may add kinds and keys
    _check_keys(data)
    t_final, dt, period, sampling, delay, seeds, limit = _timing(data)
    inertia = _plant(data)
    R0, omega0 = _initial(data)
    reference = _reference(data, t_final)
    ctl = data.get("controller", {}) if design is None else {"design": str(Path(design).resolve())}
    controller, design = _controller(ctl, inertia, limit, period, reference, t_final, folder)
    plan = _saved_slew(ctl, folder, data)
    if plan is not None:  # a saved slew plan flies its own profile from the profile's start
        reference, R0, omega0 = plan
    env = _environment(data)
    options = {"dt": dt, "control_period": period, "sampling": sampling, "disturbance": env["disturbance"],
               "torque_limit": None if limit is None else limit.tolist(), "noise": env["noise"], "delay": int(delay),
               "sensors": env["sensors"], "perturbation": env["perturbation"] or None}
    return Scenario(controller, design, inertia, reference, R0, omega0, t_final, options, seeds, data)


def _saved_slew(ctl: dict, folder, data: dict):
    """``(reference, R0, omega0)`` of a saved slew plan (``homatt design --objective slew --save``)
    named by ``[controller] design``: its eigenaxis profile from the profile's start.  A scenario's
    own ``[reference]`` or ``[initial]`` that disagrees with the plan (another target, start or
    start rate) is a ScenarioError; None for any other design."""
    name = ctl.get("design")
    if not isinstance(name, str) or not name.endswith(".json"):
        return None
    path = Path(name)
    if folder is not None and not path.is_absolute():
        path = folder / path
    try:
        ref = plan_reference(read_json(path, "design file"), str(path))
    except ValueError as exc:
        raise ScenarioError(f"scenario key controller.design: {exc}") from None
    if ref is None:
        return None
    R0, omega0 = ref.R_start.copy(), ref.start_rate * ref.axis
    if "initial" in data:
        R_given, w_given = _initial(data)
        if np.abs(R_given - R0).max() > 1e-9 or np.abs(w_given - omega0).max() > 1e-9:
            raise ScenarioError(f"scenario section [initial]: the slew plan {path} starts at its own R_start with "
                                f"omega = {omega0.tolist()} rad/s; remove [initial] (or give the plan's start) to fly it")
    if "reference" in data:
        given = _reference(data, ref.duration)
        ok = isinstance(given, ConstantAttitude)
        if ok:
            Rd = given.evaluate(np.asarray(0.0))[0]
            ok = float(np.abs(Rd - ref.R_target).max()) <= 1e-9
        if not ok:
            raise ScenarioError(f"scenario section [reference]: the slew plan {path} flies its own profile to its "
                                f"R_target; remove [reference] (or hold the plan's target) to fly it")
    return ref, R0, omega0


def _imports(data: dict, folder) -> None:
    """``import = ["package", ...]``: modules imported first (from the scenario's folder too), so
    the controller kinds and scenario parts they register can be named."""
    names = data.get("import", [])
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
        raise ScenarioError(f"scenario key import: a list of module names, got {names!r}")
    added = folder is not None and str(folder) not in sys.path
    if added:
        sys.path.insert(0, str(folder))
    try:
        for name in names:
            try:
                importlib.import_module(name)
            except Exception as exc:  # noqa: BLE001 - whatever one's own module raises is one line
                raise ScenarioError(f"scenario key import: cannot import {name!r}: {type(exc).__name__}: {exc}") from None
    finally:
        if added:
            sys.path.remove(str(folder))


def _read(source) -> tuple:
    """``(data, path)``: the parsed TOML of a path or a text (``path`` None for a text)."""
    path = _scenario_path(source)
    if path is not None:
        try:
            text = path.read_text()
        except OSError as exc:
            raise ScenarioError(f"cannot read scenario {path}: {exc.strerror or exc}") from None
    else:
        text = str(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario is not valid TOML: {exc}") from None
    return data, path


def _timing(data: dict) -> tuple:
    """``(t_final, dt, control_period, sampling, delay, seeds, torque_limit)``."""
    if "t_final" not in data:
        raise ScenarioError("scenario key t_final: required (simulated time in s)")
    t_final = _number(data["t_final"], "t_final")
    dt = _number(data.get("dt", 1e-3), "dt")
    period = _number(data.get("control_period", dt), "control_period")
    for key, v in (("t_final", t_final), ("dt", dt), ("control_period", period)):
        if v <= 0:
            raise ScenarioError(f"scenario key {key}: must be > 0, got {v:g}")
    sampling = data.get("sampling", "zoh")
    if sampling not in ("zoh", "stage"):
        raise ScenarioError(f"scenario key sampling: 'zoh' or 'stage', got {sampling!r}")
    delay = data.get("delay", 0)
    if isinstance(delay, bool) or delay not in (0, 1):
        raise ScenarioError(f"scenario key delay: 0 or 1 (control periods of computation delay), got {delay!r}")
    if delay and sampling != "zoh":
        raise ScenarioError("scenario key delay: a computation delay needs sampling = \"zoh\"")
    seeds = data.get("seeds", [0])
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        seeds = [seeds]
    if (not isinstance(seeds, list) or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
        raise ScenarioError(f"scenario key seeds: a list of integers >= 0, got {seeds!r}")
    limit = data.get("torque_limit")
    if limit is not None:
        limit = _array(limit, "torque_limit", ((), (3,)))
        if not (limit > 0).all():
            raise ScenarioError(f"scenario key torque_limit: must be > 0, got {limit.tolist()}")
    return t_final, dt, period, sampling, delay, seeds, limit


def _plant(data: dict) -> np.ndarray:
    """``[plant] inertia``: 3 moments or a 3x3 (the paper's body by default)."""
    plant = data.get("plant", {})
    inertia = _array(plant.get("inertia", [0.01, 0.0082, 0.0148]), "plant.inertia", ((3,), (3, 3)))
    if inertia.shape == (3,):
        inertia = np.diag(inertia)
    try:
        inertia = validate_inertia(inertia, "plant.inertia")
    except ValueError as exc:
        raise ScenarioError(f"scenario key plant.inertia: {exc}") from None
    return inertia


def _initial(data: dict) -> tuple:
    """``[initial]``: the attitude (rotation vector, quaternion or matrix) and the body rate."""
    initial = data.get("initial", {})
    R0 = _attitude(initial, "initial")
    omega0 = _array(initial.get("omega", [0.0, 0.0, 0.0]), "initial.omega", ((3,),))
    return R0, omega0


def _reference(data: dict, t_final: float):
    """``[reference]``: a constant attitude, or omega_d(t) as a polynomial integrated from R_d(0)."""
    ref = data.get("reference", {})
    kind = ref.get("type", "constant")
    Rd0 = _attitude(ref, "reference")
    if kind == "constant":
        if "omega_coefficients" in ref:
            raise ScenarioError("scenario key reference.omega_coefficients: only for type = \"polynomial_rate\"")
        reference = ConstantAttitude(Rd0)
    elif kind == "polynomial_rate":
        coeffs = ref.get("omega_coefficients")
        if coeffs is None:
            raise ScenarioError("scenario key reference.omega_coefficients: required for type = \"polynomial_rate\"")
        try:
            c = np.array(coeffs, dtype=np.float64)
        except (TypeError, ValueError):
            raise ScenarioError(f"scenario key reference.omega_coefficients: expected rows of 3 numbers, "
                                f"got {coeffs!r}") from None
        if c.ndim != 2 or c.shape[1] != 3 or not np.isfinite(c).all():
            raise ScenarioError(f"scenario key reference.omega_coefficients: expected finite rows of 3 numbers "
                                f"(c0, c1, ...), got shape {c.shape}")
        reference = IntegratedReference(PolynomialRate(c), None, Rd0, t_final + 1.0)
    else:
        raise ScenarioError(f"scenario key reference.type: 'constant' or 'polynomial_rate', got {kind!r}")
    return reference


def _controller(ctl: dict, inertia, limit, period, reference, t_final, folder) -> tuple:
    """``[controller]``: ``(controller, design)`` -- a registered kind from its parameters
    (:data:`homatt.controllers.CONTROLLER_KINDS`), one's own by import path, or a design from specs
    or from a saved file."""
    ctype = ctl.get("type", "u_hom")
    if isinstance(ctype, str) and ":" in ctype:  # "package.module:Name" and its parameters (arrays as floats)
        params = {k: (np.asarray(v, dtype=np.float64) if isinstance(v, list) else v)
                  for k, v in ctl.items() if k != "type"}
        try:
            return load_controller(ctype, params, "controller.type"), None
        except ValueError as exc:
            raise ScenarioError(f"scenario key {exc}") from None
    if "design" in ctl:
        return _specs_controller(ctl, ctype, inertia, limit, period, reference, t_final, folder)
    try:
        return build_controller(ctype, {k: v for k, v in ctl.items() if k != "type"}, inertia, period)
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        if msg.startswith("controller."):  # a key's own error ("controller.kp, controller.mu: not parameters of")
            raise ScenarioError(f"scenario key{'s' if ', controller.' in msg.split(':')[0] else ''} {msg}") from None
        raise ScenarioError(f"scenario section [controller]: {msg}") from None


def _environment(data: dict) -> dict:
    """The parts the scenario's tables name (:data:`homatt.loop.parts.SCENARIO_PARTS`, e.g.
    ``[noise]``, ``[perturbation]``, ``[disturbance]``), by slot: ``noise`` (or None),
    ``sensors``, ``perturbation`` (tuples) and ``disturbance`` (one's own torque, or None)."""
    slots = {"noise": None, "sensors": [], "perturbation": [], "disturbance": None}
    for entry in SCENARIO_PARTS:
        table = data.get(entry.section, {})
        values = {k: table[k] for k in entry.keys if k in table}
        if not values:
            continue
        try:
            part = entry.build(values)
        except (ValueError, TypeError) as exc:
            msg = str(exc)
            raise ScenarioError(f"scenario key {msg}" if msg.startswith(f"{entry.section}.")
                                else f"scenario key {entry.section}.{entry.keys[0]}: {msg}") from None
        if part is None:
            continue
        if entry.slot in ("noise", "disturbance"):
            slots[entry.slot] = part
        else:
            slots[entry.slot].append(part)
    return {k: tuple(v) if isinstance(v, list) else v for k, v in slots.items()}


def saved_design_controller(path, period: float):
    """``(controller, design)`` of a saved design (:func:`homatt.studies.saved_designs.load_design`):
    the controller its guarantee is for at this control period (the practical guarantee's digital
    law when the period is its own, else u_hom / u_fxt; a plan's tracking design), judged by its
    design (a plan by its completion bound); an integral design (``homatt design --integral --save``) flies the homogeneous PID at its
    own control period (which must be the scenario's), with no design to judge the run by."""
    try:
        saved = load_design(path)
        controller = flown_controller(saved, period)
    except (OSError, ValueError, TypeError) as exc:
        raise ScenarioError(f"scenario key controller.design: {exc}") from None
    if isinstance(saved, SavedIntegralDesign):
        return controller, None
    return controller, saved


def _specs_controller(ctl: dict, ctype, inertia, limit, period, reference, t_final, folder=None):
    """``[controller] design = "specs"``: a certified design for this plant, limit and reference;
    ``design = "FILE.json"``: a saved design (relative to the scenario's folder)."""
    if ctl["design"] != "specs":
        if not isinstance(ctl["design"], str) or not ctl["design"].endswith(".json"):
            raise ScenarioError(f"scenario key controller.design: \"specs\" or a saved design \"FILE.json\" "
                                f"(homatt design --save), got {ctl['design']!r}")
        extra = set(ctl) - {"design", "type"}
        if extra:
            raise ScenarioError(f"scenario keys {', '.join(f'controller.{k}' for k in sorted(extra))}: a saved "
                                "design carries its own gains and specs (only controller.design)")
        path = Path(ctl["design"])
        if folder is not None and not path.is_absolute():
            path = folder / path
        return saved_design_controller(path, period)
    if ctype not in ("u_hom", "u_fxt"):
        raise ScenarioError(f"scenario key controller.type: a design from specs is u_hom or u_fxt, got {ctype!r}")
    extra = set(ctl) - _SPEC_KEYS
    if extra:
        keys = ", ".join(f"controller.{k}" for k in sorted(extra))
        raise ScenarioError(f"scenario keys {keys}: not specs of a design from specs "
                            f"(allowed: {', '.join(sorted(_SPEC_KEYS - {'design', 'type'}))})")
    if limit is None:
        raise ScenarioError("scenario key torque_limit: a design from specs needs the torque limit")
    if "max_angle" not in ctl:
        raise ScenarioError("scenario key controller.max_angle: a design from specs needs the initial set's "
                            "largest |theta_e(0)| [deg]")
    specs = {"max_angle": math.radians(_number(ctl["max_angle"], "controller.max_angle")),
             "max_rate": _number(ctl.get("max_rate", 0.0), "controller.max_rate")}
    for key in ("settling_time", "mu", "mu1"):
        if key in ctl:
            specs[key] = _number(ctl[key], f"controller.{key}")
    if "torque_margin" in ctl:
        specs["torque_margin"] = _number(ctl["torque_margin"], "controller.torque_margin")
    moving = not isinstance(reference, ConstantAttitude)
    try:
        vd = design_for_vehicle(inertia, limit, control_period=period, fixed_time=ctype == "u_fxt",
                                reference=reference if moving else None,
                                reference_horizon=t_final if moving else None, **specs)
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"scenario section [controller] (design from specs): {exc}") from None
    return vd.controller(), vd
