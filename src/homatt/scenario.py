"""``homatt simulate SCENARIO.toml``: one's own closed loop without writing Python.

A scenario is a TOML file (:data:`TEMPLATE`, printed by ``homatt simulate --template``): the
plant's inertia, the initial attitude (rotation vector, quaternion w-x-y-z or matrix) and body
rate, the reference (a constant attitude, or ``omega_d(t)`` as a polynomial in t from an initial
attitude), the controller (u_hom / u_fxt designed from mu, K1, k2, epsilon; u_1; u_2),
measurement noise, the paper's ``delta_2`` perturbation, torque disturbances, saturation,
sampling, ``t_final`` and seeds.  :func:`load_scenario` checks every key and value and names the
offending key in its error; :func:`run_scenario` runs one closed loop per seed and writes, per
seed, the result (``.npz``, and ``.csv``, plus ``.parquet`` when pyarrow is installed), a figure
(``|xi|`` on a log scale, theta_e, omega_e, the torque with its limits) and a summary (energy, time to
1e-3 and 1e-6, jumps, max ``|M_i|``, the Theorem 3 / Corollary 2 bound) as ``summary.json``.
Conventions as everywhere in homatt: R maps body to inertial frame, omega in the body frame, SI.
"""

from __future__ import annotations

import math
import shutil
import tomllib
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from ._checks import import_object
from .controllers import FixedTimeController, GeometricController, HomogeneousController, LinearPD, ShiFiniteTime
from .controllers.base import load_controller
from .design.theorem3 import design_attitude, design_fixed_time
from .design.vehicle_design import VehicleDesign, design_for_vehicle
from .files import atomic_write_text, output_dir, strict_json
from .loop.disturbances import ConstantTorque, MeasurementNoise, RandomTorque, RatePerturbation, TorqueDisturbance
from .loop.plant import validate_inertia
from .loop.sensors import ComputationDelay
from .loop.simulate import simulate
from .loop.trajectories import ConstantAttitude, IntegratedReference, PolynomialRate
from .studies.real_loop import digital_controller, judge_run
from .so3 import exp, quaternion_to_matrix, validate_rotation

__all__ = ["TEMPLATE", "Scenario", "load_scenario", "run_scenario", "ScenarioError", "scenario_summary_lines"]

TEMPLATE = """\
# homatt scenario: `homatt simulate THIS.toml --out DIR`.  SI units; R maps body to inertial
# frame, omega is the body rate.  Every key is optional unless marked; defaults are shown.

t_final = 10.0            # simulated time [s] (required)
dt = 0.001                # integrator step [s] (RKMK4)
control_period = 0.001    # controller period [s], a whole multiple of dt
# delay = 1                 # one control period of computation delay (default 0)
sampling = "zoh"          # "zoh" (held each period) or "stage" (every RK stage)
seeds = [0]               # one run per seed (noise and random torque streams)
torque_limit = 0.5        # per-axis saturation |M_i| <= limit [N m]; remove for none

[plant]
inertia = [0.01, 0.0082, 0.0148]     # principal moments [kg m^2], or a full 3x3 matrix

[initial]
rotation_vector = [0.0, 0.0, 0.0]    # or: quaternion = [w, x, y, z]   or: matrix = [[...], [...], [...]]
omega = [0.0, -1.0, 0.0]             # body rate [rad/s]

[reference]
type = "polynomial_rate"             # "constant" (R_d fixed, omega_d = 0) or "polynomial_rate"
rotation_vector = [-0.3141592653589793, 2.9845130209103035, 0.0]   # R_d(0) (or quaternion / matrix)
omega_coefficients = [[0.0, 3.0, 0.0], [-0.2, -0.2, 1.0]]         # omega_d(t) = c0 + c1 t + c2 t^2 ...

[controller]
# design = "sat.json"                # a saved design (homatt design --save): its gains, inertia, guarantees
# design = "specs"                   # u_hom / u_fxt gains from specs (replaces mu, K1, k2, epsilon):
# max_angle = 180.0                  #   with these: initial set |theta_e(0)| <= max_angle [deg]
# max_rate = 1.0                     #   and |omega_e(0)| <= max_rate [rad/s]; optional settling_time [s]
type = "u_hom"                       # "u_hom", "u_fxt" (Corollary 2), "u_1" (Shi et al.), "u_2" (PD), "lee",
                                     # or one's own: "package.module:Name" (the other keys its parameters)
mu = "-1/3"                          # u_hom: degree in [-1, 1); u_fxt: mu2 in [-1, 0)
K1 = 12.0                            # a number, 3 numbers (diagonal) or a 3x3 matrix
k2 = 6.0
epsilon = 0.05                       # remove to let homatt choose the one maximising rho
# mu1 = "1/3"                        # u_fxt: outer degree in (0, 1) (default -mu2)
# kp = 12.0                          # u_1 / u_2 gains (u_2: kp, kd)
# kd = 6.0
# alpha = 0.5                        # u_1: exponent in (0, 1)
# kR = 0.12                          # lee: Lee et al.'s torque gains [N m], [N m s] (default: kp J, kd J)
# kOmega = 0.06

[noise]                              # uniform measurement noise, redrawn every control period
attitude = 0.0                       # amplitude of each component of the attitude noise [rad]
rate = 0.0                           # amplitude of each component of the rate noise [rad/s]

[perturbation]                       # the paper's delta_2 = [0; G omega]
factor = 0.0                         # G = factor * 0.01 diag(2, 2, 1)
mode = "acceleration"                # "acceleration" or "torque" (docs/interpretation.md item 10)

[disturbance]
constant_torque = [0.0, 0.0, 0.0]    # body torque [N m]
random_torque = 0.0                  # norm of a body torque redrawn every control period [N m]
# torque = "package.module:f"        # one's own body torque f(t, R, omega) -> (3,) [N m], numba-jitted or not
"""

_SCHEMA = {
    "": {"t_final", "dt", "control_period", "delay", "sampling", "seeds", "torque_limit", "plant", "initial",
         "reference", "controller", "noise", "perturbation", "disturbance"},
    "plant": {"inertia"},
    "initial": {"rotation_vector", "quaternion", "matrix", "omega"},
    "reference": {"type", "rotation_vector", "quaternion", "matrix", "omega_coefficients"},
    "controller": {"type", "mu", "mu1", "K1", "k2", "epsilon", "kp", "kd", "alpha", "design", "max_angle", "max_rate",
                   "settling_time", "torque_margin", "kR", "kOmega"},
    "noise": {"attitude", "rate"},
    "perturbation": {"factor", "mode"},
    "disturbance": {"constant_torque", "random_torque", "torque"},
}
_CONTROLLER_KEYS = {"u_hom": {"mu", "K1", "k2", "epsilon"}, "u_fxt": {"mu", "mu1", "K1", "k2", "epsilon"},
                    "u_1": {"kp", "kd", "alpha"}, "u_2": {"kp", "kd"}, "lee": {"kR", "kOmega"}}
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


def _unknown_keys(data: dict, section: str = "") -> list:
    """Every key of ``data`` (and of its tables) that the schema does not know, as messages."""
    problems = []
    for key, value in data.items():
        name = f"{section}.{key}" if section else key
        if key not in _SCHEMA[section]:
            allowed = ", ".join(sorted(_SCHEMA[section]))
            problems.append(f"unknown key {name!r} (allowed{' in [' + section + ']' if section else ''}: {allowed})")
        elif not section and key in _SCHEMA and key != "":
            if not isinstance(value, dict):
                problems.append(f"key {key}: must be a [{key}] table")
            elif key == "controller" and ":" in str(value.get("type", "")):
                pass  # a user's controller by import path: its other keys are its own parameters
            else:
                problems.extend(_unknown_keys(value, key))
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
    an AttitudeDesign / FixedTimeDesign / VehicleDesign, or None), the plant's ``inertia``, the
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
    _check_keys(data)
    t_final, dt, period, sampling, delay, seeds, limit = _timing(data)
    inertia = _plant(data)
    R0, omega0 = _initial(data)
    reference = _reference(data, t_final)
    ctl = data.get("controller", {}) if design is None else {"design": str(Path(design).resolve())}
    controller, design = _controller(ctl, inertia, limit, period, reference, t_final,
                                     None if path is None else path.parent)
    noise, parts, user_torque = _environment(data)
    options = {"dt": dt, "control_period": period, "sampling": sampling, "disturbance": user_torque,
               "torque_limit": None if limit is None else limit.tolist(), "noise": noise, "delay": int(delay),
               "perturbation": tuple(parts) if parts else None}
    return Scenario(controller, design, inertia, reference, R0, omega0, t_final, options, seeds, data)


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
    """``[controller]``: ``(controller, design)`` -- a built-in law from its parameters, one's own
    by import path, or a design from specs or from a saved file."""
    ctype = ctl.get("type", "u_hom")
    user = isinstance(ctype, str) and ":" in ctype
    if user:  # "package.module:Name" and its parameters (TOML arrays as float arrays)
        params = {k: (np.asarray(v, dtype=np.float64) if isinstance(v, list) else v)
                  for k, v in ctl.items() if k != "type"}
        try:
            controller, design = load_controller(ctype, params, "controller.type"), None
        except ValueError as exc:
            raise ScenarioError(f"scenario key {exc}") from None
        ctype = None
    elif "design" in ctl:
        controller, design = _specs_controller(ctl, ctype, inertia, limit, period, reference, t_final, folder)
        ctype = None
    elif ctype not in _CONTROLLER_KEYS:
        raise ScenarioError(f"scenario key controller.type: one of {', '.join(_CONTROLLER_KEYS)} or an import path "
                            f"'package.module:Name' of one's own controller, got {ctype!r}")
    extra = set() if ctype is None else set(ctl) - _CONTROLLER_KEYS[ctype] - {"type"}
    if extra:
        keys = ", ".join(f"controller.{k}" for k in sorted(extra))
        raise ScenarioError(f"scenario keys {keys}: not parameters of {ctype} "
                            f"(allowed: {', '.join(sorted(_CONTROLLER_KEYS[ctype]))})")

    def gain(key, default):
        v = ctl.get(key, default)
        return _number(v, f"controller.{key}") if not isinstance(v, list) else _array(v, f"controller.{key}",
                                                                                       ((3,), (3, 3)))

    try:
        if ctype is None:
            pass
        elif ctype == "u_hom":
            eps = ctl.get("epsilon")
            design = design_attitude(_number(ctl.get("mu", "-1/3"), "controller.mu"), gain("K1", 12.0),
                                     gain("k2", 6.0), None if eps is None else _number(eps, "controller.epsilon"))
            controller = HomogeneousController(design)
        elif ctype == "u_fxt":
            eps = ctl.get("epsilon")
            mu1 = ctl.get("mu1")
            design = design_fixed_time(None if mu1 is None else _number(mu1, "controller.mu1"),
                                       _number(ctl.get("mu", "-1/3"), "controller.mu"), gain("K1", 12.0),
                                       gain("k2", 6.0), None if eps is None else _number(eps, "controller.epsilon"))
            controller = FixedTimeController(design)
        elif ctype == "u_1":
            design = None
            controller = ShiFiniteTime(gain("kp", 12.0), gain("kd", 6.0), _number(ctl.get("alpha", 0.5),
                                                                                 "controller.alpha"))
        elif ctype == "lee":
            design = None
            if "kR" in ctl or "kOmega" in ctl:
                kR, kW = (np.diag(g) if np.ndim(g) == 1 else g for g in (gain("kR", 1.0), gain("kOmega", 1.0)))
                controller = GeometricController(kR, kW)
            else:  # the gains whose linearization is u_2's (kp = 12, kd = 6)
                controller = GeometricController.matching(12.0, 6.0, inertia)
        else:
            design = None
            controller = LinearPD(gain("kp", 12.0), gain("kd", 6.0))
    except ScenarioError:
        raise
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"scenario section [controller]: {exc}") from None
    return controller, design


def _environment(data: dict) -> tuple:
    """``(noise, perturbations and torques, a user torque)`` from ``[noise]``, ``[perturbation]``
    and ``[disturbance]``."""
    noise_t = data.get("noise", {})
    na, nr = (_number(noise_t.get(k, 0.0), f"noise.{k}") for k in ("attitude", "rate"))
    if na < 0 or nr < 0:
        raise ScenarioError("scenario keys noise.attitude / noise.rate: amplitudes must be >= 0")
    noise = MeasurementNoise(na, nr) if (na > 0 or nr > 0) else None

    parts = []
    pert = data.get("perturbation", {})
    factor = _number(pert.get("factor", 0.0), "perturbation.factor")
    mode = pert.get("mode", "acceleration")
    if mode not in ("acceleration", "torque"):
        raise ScenarioError(f"scenario key perturbation.mode: 'acceleration' or 'torque', got {mode!r}")
    if factor != 0.0:
        parts.append(RatePerturbation(factor * 0.01 * np.diag([2.0, 2.0, 1.0]), mode=mode))
    dist = data.get("disturbance", {})
    ct = _array(dist.get("constant_torque", [0.0, 0.0, 0.0]), "disturbance.constant_torque", ((3,),))
    if np.any(ct != 0.0):
        parts.append(ConstantTorque(ct))
    rt = _number(dist.get("random_torque", 0.0), "disturbance.random_torque")
    if rt < 0:
        raise ScenarioError(f"scenario key disturbance.random_torque: must be >= 0, got {rt:g}")
    if rt > 0:
        parts.append(RandomTorque(rt))
    user_torque = None
    if "torque" in dist:
        try:
            f = import_object(dist["torque"], "disturbance.torque")
            user_torque = TorqueDisturbance(f)
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"scenario key {exc}" if str(exc).startswith("disturbance.torque")
                                else f"scenario key disturbance.torque: {exc}") from None
    return noise, parts, user_torque


def saved_design_controller(path, period: float):
    """The controller of a saved design (``homatt design --save``): its digital law when the design
    carries a practical guarantee for this control period, else u_hom / u_fxt."""
    try:
        vd = VehicleDesign.load(path)
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"scenario key controller.design: {exc}") from None
    g = vd.practical
    if g is not None and abs(g.loop.control_period - period) <= 1e-9 * period:
        return digital_controller(vd, g.loop), vd
    return vd.controller(), vd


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


def _bound(scn: dict, xi0) -> float | None:
    design = scn["design"]
    if design is None:
        return None
    if hasattr(design, "guarantee"):  # a design from specs: its bound holds over its initial set
        return float(design.guarantee.settling_time_bound)
    if hasattr(design, "fixed_time_bound"):
        return float(design.fixed_time_bound)
    try:
        return float(design.settling_time_bound(xi0))
    except (ValueError, TypeError):
        return None


def _figure(res, limit, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(7.0, 9.0), sharex=True, layout="constrained")
    axes[0].semilogy(res.time, np.maximum(res.xi_norm, 1e-300), "C3")
    axes[0].set_ylabel(r"$|\xi|$")
    for i, ax_name in enumerate("xyz"):
        axes[1].plot(res.time, res.theta_e[:, i], label=ax_name)
        axes[2].plot(res.time, res.omega_e[:, i], label=ax_name)
        axes[3].plot(res.time, res.torque[:, i], label=ax_name)
    axes[1].set_ylabel(r"$\theta_e$ [rad]")
    axes[2].set_ylabel(r"$\omega_e$ [rad/s]")
    axes[3].set_ylabel("M [N m]")
    if limit is not None:
        lim = np.broadcast_to(np.asarray(limit, dtype=float), (3,))
        for j, v in enumerate(np.unique(lim)):
            axes[3].axhline(v, color="k", lw=0.8, ls="--", label=f"torque limit +-{v:g} N m" if j == 0 else None)
            axes[3].axhline(-v, color="k", lw=0.8, ls="--")
        axes[3].legend(ncol=4, fontsize=8)
    axes[3].set_xlabel("t [s]")
    axes[1].legend(ncol=3, fontsize=8)
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def run_scenario(source, out="scenario-out", progress: bool = False, design=None) -> dict:
    """Run a scenario (path or TOML text), one closed loop per seed; write results, figures and
    ``summary.json`` to ``out``; returns the summary.  A scenario that is rejected or a run that
    fails leaves no output folder behind (an existing folder is left as it was found).
    ``design``: a saved design (``homatt design --save``) flown in place of ``[controller]``."""
    scn = load_scenario(source, design)  # a rejected scenario stops here, before any folder exists
    existed = Path(out).exists()
    try:
        return _run_loaded(scn, source, output_dir(out, "scenario output folder"), progress)
    except BaseException:
        if not existed:  # no half-written output folder of a run that failed

            shutil.rmtree(out, ignore_errors=True)
        raise


def _run_loaded(scn, source, out, progress):
    path = _scenario_path(source)
    atomic_write_text(out / "scenario.toml", path.read_text() if path is not None else str(source))
    runs = []
    opts = scn["options"]
    acting = (opts["perturbation"] or ()) + ((opts["disturbance"],) if opts["disturbance"] is not None else ())
    for seed in scn["seeds"]:
        vd = scn["design"] if isinstance(scn["design"], VehicleDesign) else None
        # a saved design's torque law uses the inertia it was designed for (the plant may differ)
        res = simulate(scn["controller"], scn["inertia"], scn["reference"], scn["R0"], scn["omega0"],
                       scn["t_final"], dt=opts["dt"], control_period=opts["control_period"],
                       sampling=opts["sampling"], torque_limit=opts["torque_limit"], sensor=_sensor(opts),
                       disturbances=acting or None, seed=seed, progress=progress,
                       controller_inertia=None if vd is None else vd.specs.inertia)
        stem = f"seed{seed}"
        res.save(out / f"{stem}.npz")
        _write_table(res, out / stem)
        bound = _bound(scn, res.xi[0])
        below = {f"{thr:g}": res.settling_time(thr) for thr in (1e-3, 1e-6)}
        peak = np.abs(res.torque).max(axis=0)
        saturated = opts["torque_limit"] is not None and bool(
            (peak >= np.broadcast_to(np.asarray(opts["torque_limit"], float), (3,)) * (1 - 1e-12)).any())
        why_not = [w for w, on in (("saturation was active", saturated), ("measurement noise", opts["noise"]),
                                   ("perturbations act", opts["perturbation"]),
                                   ("a torque of one's own acts", opts["disturbance"])) if on]
        runs.append({
            "seed": seed,
            "energy_0_to_end": res.control_energy(scn["t_final"]),
            "energy_0_to_4": res.control_energy(min(4.0, scn["t_final"])),
            # the time after which |xi| stays below the level (None: it never settles there)
            "settling_time": {k: (None if not math.isfinite(v) else v) for k, v in below.items()},
            "jumps": [j.time for j in res.jumps],
            "max_abs_torque": peak.tolist(),
            "saturation_active": saturated,
            "bound_applies": bound is not None and not why_not,
            # the largest errors over the run's last quarter: what a noisy or perturbed loop holds
            "last_quarter": _last_quarter(res),
            "bound_note": None if bound is None else ("; ".join(why_not) + ": the bound does not apply"
                                                      if why_not else "no saturation, noise or perturbation"),
            "final_xi_norm": float(res.xi_norm[-1]),
            "convergence_bound_s": bound,
            # settled below 1e-6 (above the sampling floor) before the Theorem 3 / Corollary 2 bound;
            # None where the bound does not apply (noise, perturbations, saturation)
            "bound_respected": None if (bound is None or why_not) else bool(below["1e-06"] <= bound),
            "practical": None if vd is None or vd.practical is None else judge_run(
                vd, res, plant_inertia=scn["inertia"], control_period=opts["control_period"],
                sampling=opts["sampling"], torque_limit=opts["torque_limit"], sensor=opts["noise"],
                disturbances=acting, constant_reference=isinstance(scn["reference"], ConstantAttitude),
                delay=opts["delay"]),
            "design": None if vd is None else {"gains": {"mu": vd.as_dict()["mu"], "K1": vd.as_dict()["K1"],
                                                         "k2": vd.design.inner.k2 if vd.fixed_time else vd.design.k2,
                                                         "epsilon": vd.design.epsilon},
                                               "settling_time_bound": vd.guarantee.settling_time_bound,
                                               "torque_bound": vd.guarantee.torque_bound.tolist()},
            "files": [f"{stem}.npz", f"{stem}.csv"] + ([f"{stem}.parquet"] if (out / f"{stem}.parquet").exists() else [])
            + [f"{stem}.png"],
        })
        _figure(res, opts["torque_limit"], out / f"{stem}.png",
                f"{scn['controller'].name}, seed {seed}: |xi| < 1e-3 {_settle(below['0.001'])}, "
                f"energy over [0, {scn['t_final']:g}] s {runs[-1]['energy_0_to_end']:.4g}")
    summary = {"controller": scn["controller"].name, "t_final": scn["t_final"], "runs": runs,
               "scenario": scn["data"]}
    atomic_write_text(out / "summary.json", strict_json(summary))
    return summary


def _sensor(opts: dict):
    """The run's sensor: the noise, then one period of delay if the scenario has it."""
    parts = tuple(p for p in (opts["noise"], ComputationDelay() if opts["delay"] else None) if p is not None)
    return parts or None


def _last_quarter(res) -> dict:
    """``{attitude, rate}``: the largest ``|theta_e|`` (rad) and ``|omega_e|`` (rad/s) over the
    run's last quarter."""
    late = res.time >= 0.75 * res.time[-1]
    return {"attitude": float(np.linalg.norm(res.theta_e[late], axis=1).max()),
            "rate": float(np.linalg.norm(res.omega_e[late], axis=1).max())}


def _practical_line(p: dict) -> str:
    """The practical guarantee's verdict on one run, in words."""
    if p is None:
        return ""
    box = (f"|theta_e| <= {math.degrees(p['attitude_accuracy']):.3g} deg and |omega_e| <= "
           f"{p['rate_accuracy']:.3g} rad/s from {p['time_to_accuracy']:.4g} s")
    if not p["applies"]:
        return f"\n    practical guarantee ({box}) not applicable: {'; '.join(p['why_not'])}"
    seen = "never within it" if p["within_from"] is None else f"within it from {p['within_from']:.4g} s"
    return (f"\n    practical guarantee ({box}, {p['method']}): {'met' if p['met'] else 'NOT met'} "
            f"(this run: {seen})")


def _settle(v) -> str:
    """How the summary says a settling time: 'from 1.914 s' (stays below from then on) or 'never'."""
    return "never (does not stay below)" if v is None or not math.isfinite(v) else f"from {v:.3f} s"


def _write_table(res, stem: Path) -> None:
    cols = res.columns()
    header = ",".join(cols)
    np.savetxt(stem.with_suffix(".csv"), np.column_stack(list(cols.values())), delimiter=",", header=header,
               comments="", fmt="%.17g")
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # Parquet only with the dask extra; CSV always
        return
    pq.write_table(pa.table(cols), stem.with_suffix(".parquet"))


def scenario_summary_lines(summary: dict, out) -> list:
    """The lines ``homatt simulate`` prints at its end, one per seed."""
    lines = [f"homatt simulate: {summary['controller']}, {summary['t_final']:g} s, "
             f"{len(summary['runs'])} run(s) -> {out}"]
    for r in summary["runs"]:
        tb = r["settling_time"]
        bound = ""
        if r["convergence_bound_s"] is not None:
            bound = f"; bound {r['convergence_bound_s']:.3f} s"
            if not r["bound_applies"]:
                bound += f" (not applicable: {r['bound_note'].split(':')[0]})"
        lines.append(
            f"  seed {r['seed']}: |xi| stays < 1e-3 {_settle(tb['0.001'])}, "
            f"< 1e-6 {_settle(tb['1e-06'])}{bound}; energy "
            f"{r['energy_0_to_end']:.4g}"
            + (f" (0-4 s {r['energy_0_to_4']:.4g})" if summary["t_final"] > 4.0 else "")
            + f"; jumps {len(r['jumps'])}; "
            f"max |M_i| {max(r['max_abs_torque']):.3g} N m; final |xi| {r['final_xi_norm']:.3g}; last quarter "
            f"|theta_e| <= {math.degrees(r['last_quarter']['attitude']):.3g} deg, |omega_e| <= "
            f"{r['last_quarter']['rate']:.3g} rad/s" + _practical_line(r.get("practical")))
    return lines
