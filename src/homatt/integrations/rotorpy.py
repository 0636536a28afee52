"""homatt inside RotorPy (multirotor simulator, ``pip install 'homatt[rotorpy]'``).

:class:`HomogeneousControl` is a RotorPy controller, built as RotorPy's own are
(``HomogeneousControl(quad_params, abstraction=...)``) and passed to its ``Multirotor`` /
``Environment`` with the same ``control_abstraction``:

* **position loop** (Lee, Leok, McClamroch, CDC 2010, as RotorPy's ``SE3Control`` has it, written
  here): ``F_des = m (-k_x e_x - k_v e_v + x_ddot_ref + g e3)``, collective thrust
  ``F_des . b3``, desired attitude the thrust attitude of ``F_des / m`` and the reference's yaw
  (:func:`homatt.multirotor.thrust_attitude`), with the reference's rate and angular acceleration
  from the same map driven by the reference's jerk and snap;
* **attitude loop**, ``"cmd_ctbm"``: a homatt controller (default: u_hom of Theorem 3 with the
  vehicle's own ``kp_att``, ``kd_att`` as its unit-sphere PD, degree ``mu``) through eq. (23),
  ``M = J [R_d^T u - omega_d x omega + domega_d] + omega x J omega``, saturated per axis at the
  largest moments the rotors give (:func:`homatt.multirotor.moment_limits` of the vehicle's rotor
  geometry and thrust range at the mid-range collective) and mixed at the commanded collective
  (below);
* ``"cmd_ctbr"``, sized to the vehicle's rate loop ``d omega/dt = k_w (omega_sp - omega)`` (RotorPy's
  ``k_w``) and motors (``tau_m``), whose bandwidth is ``b = min(k_w, 1/tau_m)``: where
  ``b / 3`` leaves room for it, the kinematic rate setpoint of
  :class:`homatt.controllers.rate_setpoint.HomogeneousRateLaw` (PX4's cascade; default gain
  ``min(4, b / 3)``); where the rate loop is slower than that (the Hummingbird's ``k_w = 1``), the
  rate loop inverted: ``omega_sp = omega + J^-1 M / k_w`` makes RotorPy's rate loop give the
  torque law's moment ``M`` (``rate_mode``);
* the collective: at least ``thrust_floor`` times the weight (an inverted body's position loop asks
  for a negative thrust, which leaves the rotors no moment), then attitude before thrust
  (:func:`homatt.multirotor.mix_attitude_first_into`, PX4's airmode idea): the collective moves into
  the range where the rotors give the moment at that collective, the yaw moment (then roll and
  pitch) given up only where no collective fits it;
* ``yaw_weight < 1``: tilt before yaw (:func:`homatt.multirotor.tilt_priority_attitude`).

Conventions: RotorPy's state has ``q = [i, j, k, w]`` (scalar last, scipy's order) of the body to
world rotation and ``w`` the body rates, the same as homatt's ``R`` and ``omega``; world z points
up.  ``tests/test_rotorpy.py`` checks the map (a scalar-first reading fails the flight).
"""

from __future__ import annotations

import importlib
import math

import numpy as np

from .._checks import as_float_array, number_in
from ..controllers.base import Controller
from ..controllers.homogeneous import HomogeneousController
from ..controllers.rate_setpoint import HomogeneousRateLaw
from ..design.theorem3 import design_attitude
from ..design.vehicle_design import DesignInfeasibleError, design_for_vehicle
from ..loop.tracker import AttitudeTracker
from ..loop.trajectories import ConstantAttitude
from ..multirotor import (allocation_matrix, mix_attitude_first_into, moment_limits, thrust_attitude_into,
                          tilt_priority_into)
from ..so3 import matrix_to_quaternion_parts, quaternion_to_matrix_into
from ..studies.saved_designs import flown_controller
from ..studies.slew_plan import PlannedSlew

__all__ = ["HomogeneousControl", "vehicle_inertia", "vehicle_moment_limits", "ABSTRACTIONS", "GRAVITY"]

#: RotorPy's gravity (m/s^2), as its SE3Control and Multirotor use it
GRAVITY = 9.81
ABSTRACTIONS = ("cmd_ctbm", "cmd_ctbr")
_REQUIRED = ("mass", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz", "num_rotors", "rotor_pos", "rotor_directions",
             "k_eta", "k_m", "rotor_speed_min", "rotor_speed_max")


def _rotorpy():
    try:
        return importlib.import_module("rotorpy")
    except ImportError as exc:
        raise ImportError("homatt.integrations.rotorpy flies RotorPy's vehicles: pip install 'homatt[rotorpy]'") from exc


def _check_params(quad_params) -> dict:
    if not isinstance(quad_params, dict):
        raise TypeError(f"quad_params must be RotorPy's vehicle parameter dict, got {type(quad_params).__name__}")
    missing = [k for k in _REQUIRED if k not in quad_params]
    if missing:
        raise ValueError(f"quad_params: missing {', '.join(missing)} (RotorPy's vehicle parameters, e.g. "
                         "rotorpy.vehicles.crazyflie_params.quad_params)")
    return quad_params


def vehicle_inertia(quad_params) -> np.ndarray:
    """The vehicle's inertia J (3, 3) about its centre of mass, body axes, from RotorPy's parameters."""
    p = _check_params(quad_params)
    return np.array([[p["Ixx"], p["Ixy"], p["Ixz"]], [p["Ixy"], p["Iyy"], p["Iyz"]],
                     [p["Ixz"], p["Iyz"], p["Izz"]]], dtype=float)


def _allocation(p) -> np.ndarray:
    pos = np.array([p["rotor_pos"][k] for k in p["rotor_pos"]], dtype=float)
    return allocation_matrix(pos, p["rotor_directions"], p["k_m"] / p["k_eta"])


def vehicle_moment_limits(quad_params, collective=None) -> np.ndarray:
    """Per-axis body moments (N m) the rotors give with the collective thrust at ``collective``
    (default: hover, ``m g``) and the other moments zero: :func:`homatt.multirotor.moment_limits`
    with each rotor's thrust in ``k_eta [speed_min^2, speed_max^2]``."""
    p = _check_params(quad_params)
    T = p["mass"] * GRAVITY if collective is None else collective
    return moment_limits(_allocation(p), p["k_eta"] * p["rotor_speed_max"] ** 2, T,
                         p["k_eta"] * p["rotor_speed_min"] ** 2)


class HomogeneousControl:
    """A RotorPy controller whose attitude loop is homatt's (module docstring).

    Parameters
    ----------
    quad_params : dict
        RotorPy's vehicle parameters (``rotorpy.vehicles.crazyflie_params.quad_params``, ...).
    abstraction : "cmd_ctbm" or "cmd_ctbr"
        The vehicle's ``control_abstraction``: thrust and body moments from homatt's torque law, or
        thrust and a body-rate setpoint from ``rate_law`` for RotorPy's rate loop.
    controller : homatt Controller, optional
        The attitude law for ``cmd_ctbm``; default u_hom (Theorem 3) with ``K1 = kp_att``,
        ``k2 = kd_att`` of ``quad_params`` (RotorPy's defaults 310 and 57 if absent) and degree ``mu``:
        the vehicle's own attitude PD on the unit level set, finite-time inside it.
    mu : float
        The default controller's degree in [-1, 0] (0: the PD itself).
    rate_law : HomogeneousRateLaw, optional
        The ``cmd_ctbr`` kinematic law; default ``HomogeneousRateLaw(min(4, b/3), mu=-0.2, rate_limit=10)``
        with ``b = min(k_w, 1/tau_m)`` (gain 4 tuned on the Crazyflie, ``k_w = 200``:
        ``docs/multirotor.md``).  A law whose gain exceeds ``b / 3`` is refused, naming ``k_w`` and
        ``tau_m``.
    rate_mode : "auto", "kinematic" or "inverse"
        ``cmd_ctbr``: the kinematic rate law, the inverted rate loop (``omega + J^-1 M / k_w``, the
        torque law's moment through RotorPy's rate loop), or ``"auto"``: kinematic where
        ``b / 3 >= 4`` rad/s (or a ``rate_law`` is given), inverse otherwise.
    thrust_floor : float
        The least collective thrust commanded, as a share of the weight (>= 0).
    attitude_first : bool
        Mix the moment before the collective (module docstring); False: the collective as the
        position loop asks, the rotors clipped by the vehicle.
    yaw_weight : float
        In [0, 1]: the share of the yaw error corrected together with the tilt (1: the full
        attitude error, Theorem 3's setting).
    kp_pos, kd_pos : (3,)
        The position loop's gains (1/s^2, 1/s), SE3Control's ``(6.5, 6.5, 15)`` and ``(4, 4, 9)``.
    ki_pos : (3,)
        Integral gain of the position loop (1/s^3; 0: none, SE3Control's loop), for a steady wind.
    moment_limit : "rotors", None or (3,)
        The per-axis saturation of the commanded moment: the rotors' largest (at the mid-range
        collective, :func:`vehicle_moment_limits`), none, or given (N m).
    drag_compensation : bool
        Add the vehicle's own drag model at the reference velocity to the thrust vector (RotorPy's
        rotor drag ``-sum_i speed_i diag(k_d, k_d, k_z) v_b`` and parasitic drag
        ``-|v_b| diag(c_Dx, c_Dy, c_Dz) v_b``, ``v_b = R^T v_ref``, rotor speeds at the commanded
        thrust; Faessler et al., RA-L 2018): a feed-forward, no wind estimate.
    """

    def __init__(self, quad_params, abstraction: str = "cmd_ctbm", *, controller: Controller | None = None,
                 mu: float = -0.2, rate_law: HomogeneousRateLaw | None = None, yaw_weight: float = 1.0,
                 kp_pos=(6.5, 6.5, 15.0), kd_pos=(4.0, 4.0, 9.0), ki_pos=0.0, moment_limit="rotors",
                 drag_compensation: bool = True, rate_mode: str = "auto", thrust_floor: float = 0.2,
                 attitude_first: bool = True):
        p = _check_params(quad_params)
        if abstraction not in ABSTRACTIONS:
            raise ValueError(f"abstraction must be one of {', '.join(ABSTRACTIONS)}, got {abstraction!r}")
        self.abstraction = abstraction
        self.mass = float(p["mass"])
        self.inertia = vehicle_inertia(p)
        self.k_eta = float(p["k_eta"])
        self.kp_pos = self._gains(kp_pos, "kp_pos")
        self.kd_pos = self._gains(kd_pos, "kd_pos")
        self.ki_pos = self._gains(ki_pos, "ki_pos", zero=True)
        self.drag_compensation = bool(drag_compensation)
        self.rotors = int(p["num_rotors"])
        self._rotor_drag = np.array([p.get("k_d", 0.0), p.get("k_d", 0.0), p.get("k_z", 0.0)], dtype=float)
        self._parasitic = np.array([p.get("c_Dx", 0.0), p.get("c_Dy", 0.0), p.get("c_Dz", 0.0)], dtype=float)
        self._integral = np.zeros(3)
        self._t_prev = None
        self.yaw_weight = number_in(yaw_weight, "yaw_weight", 0.0, 1.0)
        lo, hi = p["k_eta"] * p["rotor_speed_min"] ** 2, p["k_eta"] * p["rotor_speed_max"] ** 2
        if isinstance(moment_limit, str):
            if moment_limit != "rotors":
                raise ValueError(f"moment_limit must be 'rotors', None or 3 numbers, got {moment_limit!r}")
            moment_limit = vehicle_moment_limits(p, collective=0.5 * self.rotors * (lo + hi))
        self.thrust_floor = number_in(thrust_floor, "thrust_floor", 0.0, 1.0) * self.mass * GRAVITY
        self.attitude_first = bool(attitude_first)
        self._Binv = np.ascontiguousarray(np.linalg.pinv(_allocation(p)))
        self._lo, self._hi = np.full(self.rotors, float(lo)), np.full(self.rotors, float(hi))
        self._mixed = np.empty(4)
        self.rate_loop_gain = float(p.get("k_w", math.nan))
        self.motor_time_constant = float(p.get("tau_m", 0.0))
        tau = self.motor_time_constant
        self.rate_bandwidth = min(self.rate_loop_gain if self.rate_loop_gain > 0 else math.inf,
                                  1.0 / tau if tau > 0 else math.inf)
        self.rate_mode = self._rate_mode(abstraction, rate_mode, rate_law)
        self.moment_limit = None if moment_limit is None else self._gains(moment_limit, "moment_limit")
        if controller is None:
            mu = number_in(mu, "mu", -1.0, 0.0)
            controller = HomogeneousController(design_attitude(mu, float(p.get("kp_att", 310.0)),
                                                               float(p.get("kd_att", 57.0))))
        if not isinstance(controller, Controller):
            raise TypeError(f"controller must be a homatt Controller, got {type(controller).__name__}")
        self.controller = controller
        self.design = None  # the VehicleDesign when built by from_specs
        self.rate_law = HomogeneousRateLaw(min(4.0, self.rate_bandwidth / 3.0), -0.2, 10.0) if rate_law is None \
            else rate_law
        self.tracker = AttitudeTracker(controller, self.inertia, ConstantAttitude(), torque_limit=self.moment_limit)
        self._J_inv = np.linalg.inv(self.inertia)
        self._thrust_to_rotors = np.linalg.inv(_allocation(p)) if p["num_rotors"] == 4 else np.linalg.pinv(_allocation(p))
        self._R, self._Rd, self._Rw = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
        self._wd, self._dwd, self._wsp = np.empty(3), np.empty(3), np.empty(3)
        self._work = np.empty((12, 3))
        self._tilt_work = np.empty((4, 3))
        self._rate_work = np.empty((5, 3))
        # the last defined thrust attitude, kept through a free-fall command (R_d, omega_d, domega_d)
        self._last = (np.eye(3), np.zeros(3), np.zeros(3))

    @classmethod
    def from_specs(cls, quad_params, abstraction: str = "cmd_ctbm", *, max_angle: float = math.pi / 3,
                   max_rate: float = 2.0, settling_time: float | None = None, control_period: float = 1 / 500,
                   certify: bool = True, **options) -> "HomogeneousControl":
        """The controller whose attitude law is homatt's design from the vehicle's specs
        (:func:`homatt.design.vehicle_design.design_for_vehicle`): its inertia, the rotors' moment
        limits at hover (:func:`vehicle_moment_limits`), the initial set ``|theta_e| <= max_angle``,
        ``|omega_e| <= max_rate`` and the settling target; the design is in ``self.design``,
        certified in interval arithmetic (python-flint, ``homatt[certify]``) unless
        ``certify=False`` (``self.design.certified`` says which).  ``settling_time``: a target (s),
        ``"fastest"`` (the fastest certified design), or None (the default ``12 tau_m`` below, or the
        fastest certified design where the limits cannot reach that; ``self.design.notes`` says so).

        The certificate is for the attitude loop with the moment applied at once; RotorPy's motors
        follow their command with the time constant ``tau_m`` (72 ms on the Crazyflie), which it does
        not cover.  Hence the default target ``settling_time = 12 tau_m`` (0.86 s on the Crazyflie):
        the fastest certified design (0.43 s there, for 60 degrees and 2 rad/s) oscillates behind those
        motors, 0.6 s flies with a chattering attitude, and from 1.5 s on the attitude loop is too slow
        for the position loop to recover a 60 degree upset within 4 s (``python bench/multirotor.py
        --from-specs``, ``docs/multirotor.md``)."""
        p = _check_params(quad_params)
        default = settling_time is None
        if isinstance(settling_time, str):
            if settling_time != "fastest":
                raise ValueError(f"settling_time must be a number of seconds, 'fastest' or None, got {settling_time!r}")
            settling_time = None
        elif default:
            settling_time = 12.0 * float(p.get("tau_m", 0.0)) or None
        args = (vehicle_inertia(p), vehicle_moment_limits(p), max_angle, max_rate)
        try:
            vd = design_for_vehicle(*args, settling_time=settling_time, control_period=control_period,
                                    certify=certify)
        except DesignInfeasibleError:
            if not (default and settling_time is not None):
                raise
            # the default target is below what these limits allow: the fastest certified design
            vd = design_for_vehicle(*args, settling_time=None, control_period=control_period, certify=certify)
            vd.notes["settling_time_default"] = (f"12 tau_m = {settling_time:g} s is below what the moment limits "
                                                 "allow: the fastest certified design")
        out = cls(p, abstraction, controller=vd.controller(), **options)
        out.design = vd
        return out

    def _rate_mode(self, abstraction, rate_mode, rate_law) -> str:
        """The ``cmd_ctbr`` law for this vehicle's rate loop (class docstring), or a ValueError
        naming ``k_w`` and ``tau_m`` when the one asked for cannot work on it."""
        if rate_mode not in ("auto", "kinematic", "inverse"):
            raise ValueError(f"rate_mode must be 'auto', 'kinematic' or 'inverse', got {rate_mode!r}")
        if rate_law is not None and not isinstance(rate_law, HomogeneousRateLaw):
            raise TypeError(f"rate_law must be a HomogeneousRateLaw, got {type(rate_law).__name__}")
        if abstraction != "cmd_ctbr":
            return "none"
        b = self.rate_bandwidth
        where = f"k_w = {self.rate_loop_gain:g} 1/s, tau_m = {self.motor_time_constant:g} s: bandwidth {b:.4g} rad/s"
        if rate_law is not None:
            if rate_mode == "inverse":
                raise ValueError("rate_law is the kinematic law: give rate_mode='kinematic' or 'auto' with it")
            if rate_law.gain > b / 3.0:
                raise ValueError(f"rate_law: its gain {rate_law.gain:g} exceeds a third of this vehicle's rate loop "
                                 f"({where}): the cascade would oscillate; use rate_mode='inverse' or a gain <= "
                                 f"{b / 3.0:.4g}")
            return "kinematic"
        if rate_mode == "auto":
            rate_mode = "kinematic" if b / 3.0 >= 4.0 else "inverse"
        if rate_mode == "inverse" and not self.rate_loop_gain > 0:
            raise ValueError("cmd_ctbr with rate_mode 'inverse' needs the rate loop's gain: quad_params has no k_w > 0")
        return rate_mode

    @classmethod
    def from_design(cls, quad_params, saved, abstraction: str = "cmd_ctbm", **options) -> "HomogeneousControl":
        """The controller whose attitude law is a saved design's (what :func:`homatt.load_design`
        returns): the controller its guarantee is for (:func:`~homatt.studies.saved_designs.flown_controller`),
        kept in ``self.design`` when it is a vehicle design (a plan's tracking design)."""
        out = cls(quad_params, abstraction, controller=flown_controller(saved), **options)
        vd = saved.design if isinstance(saved, PlannedSlew) else saved
        out.design = vd if hasattr(vd, "specs") else None
        return out

    @staticmethod
    def _gains(value, name, zero: bool = False) -> np.ndarray:
        arr = np.broadcast_to(as_float_array(value, name), (3,)).astype(float)
        if not np.isfinite(arr).all() or (arr < 0).any() or (not zero and (arr == 0).any()):
            raise ValueError(f"{name} must be one number or 3, finite and {'>=' if zero else '>'} 0, got {arr.tolist()}")
        return arr

    def reset(self) -> None:
        """Forget the attitude law's warm start and the last thrust attitude (a new flight)."""
        self.tracker.reset()
        for a, v in zip(self._last, (np.eye(3), 0.0, 0.0)):
            a[...] = v
        self._integral[:] = 0.0
        self._t_prev = None

    def update(self, t, state, flat_output) -> dict:
        """RotorPy's controller call: the commands for ``state`` (``x, v, q [i, j, k, w], w``) and
        the reference's ``flat_output`` (``x, x_dot, x_ddot, x_dddot, x_ddddot, yaw, yaw_dot``,
        optional ``yaw_ddot``).  Returns every key RotorPy's abstractions read (``cmd_thrust``,
        ``cmd_moment``, ``cmd_w``, ``cmd_q``, ``cmd_motor_thrusts``, ``cmd_motor_speeds``,
        ``cmd_acc``, ``cmd_v``)."""
        x, v, q, w = (np.asarray(state[k], dtype=float) for k in ("x", "v", "q", "w"))
        ex = x - np.asarray(flat_output["x"], dtype=float)
        ev = v - np.asarray(flat_output["x_dot"], dtype=float)
        t = float(t)
        if self._t_prev is not None and t > self._t_prev:
            self._integral += (t - self._t_prev) * ex
        self._t_prev = t
        acc = (-self.kp_pos * ex - self.kd_pos * ev - self.ki_pos * self._integral
               + np.asarray(flat_output["x_ddot"], dtype=float))
        acc[2] += GRAVITY
        jerk = np.asarray(flat_output.get("x_dddot", np.zeros(3)), dtype=float)
        snap = np.asarray(flat_output.get("x_ddddot", np.zeros(3)), dtype=float)
        yaw = float(flat_output.get("yaw", 0.0))
        R = self._R
        quaternion_to_matrix_into(float(q[3]), float(q[0]), float(q[1]), float(q[2]), R)
        if self.drag_compensation:
            vb = R.T @ np.asarray(flat_output["x_dot"], dtype=float)
            speeds = self.rotors * math.sqrt(max(self.mass * float(np.linalg.norm(acc)), 0.0) / (self.rotors * self.k_eta))
            drag = -speeds * self._rotor_drag * vb - float(np.linalg.norm(vb)) * self._parasitic * vb
            acc -= (R @ drag) / self.mass
        status = thrust_attitude_into(acc, jerk, snap, yaw, float(flat_output.get("yaw_dot", 0.0)),
                                      float(flat_output.get("yaw_ddot", 0.0)), self._Rd, self._wd, self._dwd,
                                      self._work)
        # free fall or a heading along the thrust axis: keep the last attitude (level before any);
        # in place, no arrays made per call
        for mine, last in zip((self._Rd, self._wd, self._dwd), self._last):
            if status != 0:
                mine[...] = last
            else:
                last[...] = mine
        Rd = self._Rd
        if self.yaw_weight < 1.0:
            tilt_priority_into(R, self._Rd, self.yaw_weight, self._Rw, self._tilt_work)
            Rd = self._Rw
        thrust = max(self.mass * float(acc @ R[:, 2]), self.thrust_floor)
        if self.rate_mode == "kinematic":
            law = self.rate_law
            law.setpoint_into(R, Rd, self._wd, self._wsp, self._rate_work)
            rate = self._wsp.copy()
            moment = np.zeros(3)
            if self.attitude_first and self.rate_loop_gain > 0:
                # the moment RotorPy's rate loop will ask for, J k_w (omega_sp - omega), mixed first:
                # the collective makes room for it, and a rate step the rotors cannot give is shortened
                ask = self.inertia @ (self.rate_loop_gain * (rate - w))
                mix_attitude_first_into(self._Binv, self._lo, self._hi, thrust, ask, self._mixed)
                thrust = float(self._mixed[0])
                rate = w + (self._J_inv @ self._mixed[1:]) / self.rate_loop_gain
        else:
            moment = self.tracker.step_with_reference(R, w, Rd, self._wd, self._dwd).torque
            if self.attitude_first:
                mix_attitude_first_into(self._Binv, self._lo, self._hi, thrust, moment, self._mixed)
                thrust, moment = float(self._mixed[0]), self._mixed[1:].copy()
            # cmd_ctbr, inverted: RotorPy's rate loop J k_w (omega_sp - omega) gives this moment
            rate = np.asarray(w, dtype=float) + (self._J_inv @ moment) / self.rate_loop_gain \
                if self.rate_mode == "inverse" else np.asarray(w, dtype=float).copy()
        rotor = self._thrust_to_rotors @ np.concatenate([[thrust], moment])
        if self.attitude_first:  # mixed within the range: what is left outside is rounding (1e-17 N)
            np.clip(rotor, self._lo, self._hi, out=rotor)
        speeds = np.sign(rotor) * np.sqrt(np.abs(rotor) / self.k_eta)
        qd = _quaternion_of(Rd)
        return {"cmd_thrust": thrust, "cmd_moment": moment, "cmd_w": rate, "cmd_q": qd,
                "cmd_motor_thrusts": rotor, "cmd_motor_speeds": speeds, "cmd_acc": acc,
                "cmd_v": -0.1 * self.kp_pos * ex + np.asarray(flat_output["x_dot"], dtype=float)}


def _quaternion_of(R) -> np.ndarray:
    x, y, z, w = matrix_to_quaternion_parts(R)
    return np.array([x, y, z, w])
