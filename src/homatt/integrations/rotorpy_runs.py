"""RotorPy flights and what they are judged by (``docs/multirotor.md``, ``bench/multirotor.py``).

:func:`fly` runs one RotorPy simulation (its ``Multirotor`` with the controller's abstraction, its
``Environment`` at ``sim_rate``, the true state fed back: no mocap noise) from a given start and
returns a :class:`Flight` with the trajectory and the measures of the comparison: position RMS after
a settling window, attitude error RMS against the controller's own commanded attitude, the time
after which the tilt stays below a bound (upset recovery), the share of steps with a motor command
outside the motors' range (saturated), and the controller's cost per call.

Needs ``pip install 'homatt[rotorpy]'``.
"""

from __future__ import annotations

import importlib
import math
import time as _time
from dataclasses import dataclass

import numpy as np

from ..loop.results import stays_below_from
from ..so3 import exp, log, matrix_to_quaternion, quaternion_to_matrix, rotation_angle
from .rotorpy import GRAVITY, _rotorpy

__all__ = ["fly", "Flight", "hover_start", "upset_start", "scenario_trajectory", "SCENARIOS"]


def _module(name):
    _rotorpy()
    return importlib.import_module(name)


class _Timed:
    """The controller with its calls timed (RotorPy calls ``update`` once per step)."""

    def __init__(self, controller):
        self.controller, self.seconds = controller, []

    def update(self, t, state, flat_output):
        t0 = _time.perf_counter()
        out = self.controller.update(t, state, flat_output)
        self.seconds.append(_time.perf_counter() - t0)
        return out


def hover_start(quad_params, position=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0), R=None) -> dict:
    """RotorPy's initial state: at ``position`` with ``velocity``, attitude ``R`` (default level),
    rotors at hover speed."""
    q = np.array([0.0, 0.0, 0.0, 1.0]) if R is None else matrix_to_quaternion(R, order="xyzw")
    hover = math.sqrt(quad_params["mass"] * GRAVITY / (quad_params["num_rotors"] * quad_params["k_eta"]))
    return {"x": np.array(position, dtype=float), "v": np.array(velocity, dtype=float), "q": q,
            "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(quad_params["num_rotors"], hover)}


def upset_start(quad_params, roll_degrees: float = 60.0) -> dict:
    """At hover at the origin, rolled by ``roll_degrees`` about the body x axis."""
    return hover_start(quad_params, R=exp(np.array([math.radians(roll_degrees), 0.0, 0.0])))


@dataclass
class Flight:
    """One RotorPy flight: ``time`` (n,), ``position``, ``reference`` (n, 3), ``R`` (n, 3, 3),
    ``R_cmd`` (the controller's commanded attitude), ``rotor_speeds`` and ``motor_commands``
    (n, rotors), the motors' ``speed_range``, ``seconds_per_call`` of the controller (the median
    call: a first call that compiles a kernel does not count) and RotorPy's exit status."""

    time: np.ndarray
    position: np.ndarray
    reference: np.ndarray
    R: np.ndarray
    R_cmd: np.ndarray
    motor_commands: np.ndarray
    speed_range: tuple
    seconds_per_call: float
    exit: str

    def position_rms(self, after: float = 2.0) -> float:
        """RMS of ``|x - x_ref|`` (m) over ``t >= after``."""
        e = np.linalg.norm(self.position - self.reference, axis=1)
        m = self.time >= after
        return float(np.sqrt(np.mean(e[m] ** 2)))

    def attitude_rms(self, after: float = 2.0) -> float:
        """RMS of the angle between the attitude and the commanded one (rad) over ``t >= after``."""
        ang = rotation_angle(log(np.einsum("nji,njk->nik", self.R_cmd, self.R)))  # |Log(R_cmd^T R)|
        m = self.time >= after
        return float(np.sqrt(np.mean(ang[m] ** 2)))

    def thrust_axis_rms(self) -> float:
        """RMS over the flight of the angle between the body's thrust axis and the commanded one (rad)."""
        c = np.einsum("ni,ni->n", self.R[:, :, 2], self.R_cmd[:, :, 2])
        return float(np.sqrt(np.mean(np.arccos(np.clip(c, -1.0, 1.0)) ** 2)))

    @property
    def tilt(self) -> np.ndarray:
        """The angle between the body's thrust axis and world up (rad)."""
        return np.arccos(np.clip(self.R[:, 2, 2], -1.0, 1.0))

    def tilt_settled(self, bound_degrees: float = 5.0) -> float:
        """The time after which the tilt stays below ``bound_degrees`` (inf if it ends above)."""
        return float(stays_below_from(self.time, self.tilt, math.radians(bound_degrees)))

    def motor_saturation_share(self) -> float:
        """Share of steps with a motor command outside the motors' speed range (clipped by RotorPy)."""
        lo, hi = self.speed_range
        out = (self.motor_commands > hi * (1 + 1e-9)) | (self.motor_commands < lo - 1e-9 * max(hi, 1.0))
        return float(out.any(axis=1).mean())


def fly(controller, abstraction: str, quad_params, trajectory, t_final: float, *, initial_state=None,
        wind=None, sim_rate: float = 500.0, aero: bool = True) -> Flight:
    """One RotorPy flight of ``controller`` (RotorPy's own or :class:`HomogeneousControl`) on
    ``trajectory`` (a RotorPy trajectory) for ``t_final`` s, started at ``initial_state`` (default:
    on the trajectory at t = 0, level, at hover), in ``wind`` (a RotorPy wind profile; None: calm)."""
    mr = _module("rotorpy.vehicles.multirotor")
    env_mod = _module("rotorpy.environments")
    if initial_state is None:
        f0 = trajectory.update(0.0)
        initial_state = hover_start(quad_params, f0["x"], f0["x_dot"])
    vehicle = mr.Multirotor(quad_params, initial_state=initial_state, control_abstraction=abstraction, aero=aero)
    timed = _Timed(controller)
    env = env_mod.Environment(vehicle=vehicle, controller=timed, trajectory=trajectory, wind_profile=wind,
                              sim_rate=sim_rate)
    r = env.run(t_final=t_final, use_mocap=False, terminate=False, plot=False)
    st, ctl = r["state"], r["control"]
    R = quaternion_to_matrix(st["q"], order="xyzw")
    cmd_q = np.asarray(ctl["cmd_q"], dtype=float)
    ok = np.linalg.norm(cmd_q, axis=1) > 0.5
    R_cmd = np.where(ok[:, None, None], quaternion_to_matrix(np.where(ok[:, None], cmd_q, [0, 0, 0, 1.0]), order="xyzw"), R)
    return Flight(np.asarray(r["time"]), np.asarray(st["x"]), np.asarray(r["flat"]["x"]), R, R_cmd,
                  np.asarray(ctl["cmd_motor_speeds"], dtype=float),
                  (float(quad_params["rotor_speed_min"]), float(quad_params["rotor_speed_max"])),
                  float(np.median(timed.seconds)) if timed.seconds else math.nan, str(r["exit"].value))


#: the comparison's scenarios: name -> (trajectory maker, t_final, wind maker, start)
SCENARIOS = ("hover step", "circle", "circle, constant wind", "circle, gusts", "minimum snap", "60 deg upset")


def scenario_trajectory(name: str, quad_params):
    """``(trajectory, t_final, wind, initial_state)`` of one of :data:`SCENARIOS`:
    a 1 m step from hover (reference at (1, 0, 0)); RotorPy's circle of radius 1 m at 0.2 Hz, 10 s,
    started on it; the same in a constant wind (1.5, -1, 0) m/s and in RotorPy's sinusoidal gusts
    (amplitudes (1.5, 1, 0.3) m/s at (0.3, 0.5, 0.7) Hz; RotorPy's Dryden model needs PyTorch,
    which homatt does not install); a minimum-snap trajectory through five waypoints at
    1 m/s average; hover after a 60 degree roll upset."""
    traj_mod = _module("rotorpy.trajectories.circular_traj")
    hover_mod = _module("rotorpy.trajectories.hover_traj")
    winds = _module("rotorpy.wind.default_winds")
    circle = traj_mod.ThreeDCircularTraj(center=np.zeros(3), radius=np.array([1.0, 1.0, 0.0]),
                                         freq=np.array([0.2, 0.2, 0.0]))
    if name == "hover step":
        return hover_mod.HoverTraj(x0=np.array([1.0, 0.0, 0.0])), 5.0, None, hover_start(quad_params)
    if name == "circle":
        return circle, 10.0, None, None
    if name == "circle, constant wind":
        return circle, 10.0, winds.ConstantWind(1.5, -1.0, 0.0), None
    if name == "circle, gusts":
        return circle, 10.0, winds.SinusoidWind(amplitudes=np.array([1.5, 1.0, 0.3]),
                                                frequencies=np.array([0.3, 0.5, 0.7])), None
    if name == "minimum snap":
        minsnap = _module("rotorpy.trajectories.minsnap")
        points = np.array([[0, 0, 0], [1, 0, 0.5], [1, 1, 1], [0, 1, 0.5], [0, 0, 0.0]])
        traj = minsnap.MinSnap(points, v_avg=1.0, verbose=False)
        return traj, 8.0, None, None
    if name == "60 deg upset":
        return hover_mod.HoverTraj(x0=np.zeros(3)), 4.0, None, upset_start(quad_params, 60.0)
    raise ValueError(f"scenario must be one of {', '.join(SCENARIOS)}, got {name!r}")
