"""Basilisk scenarios with homatt's flight module: a rigid spacecraft or one with reaction wheels.

:func:`fly` builds and runs one Basilisk simulation: the spacecraft (``spacecraft.Spacecraft``),
either an external body torque (``extForceTorque``) or reaction wheels (``rwFactory`` models in a
``reactionWheelStateEffector``, commanded through ``rwMotorTorque``), navigation (``simpleNav``,
optionally with its noise), a homatt reference (:class:`~homatt.integrations.basilisk.ReferenceGenerator`),
``attTrackingError`` and the controller: homatt's :class:`~homatt.integrations.basilisk.AttitudeControl`
or Basilisk's own ``mrpFeedback``.  Dynamics run in one task at ``dt``, flight software in another
at ``control_period``; the dynamics task has the higher priority, so at a common instant the
state is propagated first and the torque computed from it is held over the next period (the
zero-order hold of ``homatt.simulate``).  The actuator modules (``extForceTorque``, the wheel
effector) read their command in their own ``UpdateState``, so they sit last in the flight-software
task: placed in the dynamics task they would read it before it is computed, a one-period delay.

Needs ``pip install 'homatt[basilisk]'``.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from ..controllers.base import Controller
from ..loop.engine import held_energy
from ..loop.plant import validate_inertia
from ..loop.results import stays_below_from
from ..so3 import matrix_to_mrp, mrp_to_matrix, validate_rotation, validate_vectors
from ..loop.tracking_error import log_sign_flipped, tracking_error
from .basilisk import INSTALL_HINT, AttitudeControl, ReferenceGenerator

__all__ = ["fly", "SpacecraftRun", "Wheels", "MrpFeedbackGains", "mrp_feedback_gains"]


def _bsk():
    try:
        from Basilisk.architecture import messaging
        from Basilisk.fswAlgorithms import attTrackingError, mrpFeedback, rwMotorTorque
        from Basilisk.simulation import extForceTorque, reactionWheelStateEffector, simpleNav, spacecraft
        from Basilisk.utilities import SimulationBaseClass, macros, simIncludeRW
    except ImportError as exc:
        raise ImportError(INSTALL_HINT) from exc
    return dict(messaging=messaging, attTrackingError=attTrackingError, mrpFeedback=mrpFeedback,
                rwMotorTorque=rwMotorTorque, extForceTorque=extForceTorque, rw=reactionWheelStateEffector,
                simpleNav=simpleNav, spacecraft=spacecraft, SimulationBaseClass=SimulationBaseClass, macros=macros,
                simIncludeRW=simIncludeRW)


@dataclass(frozen=True)
class Wheels:
    """Reaction wheels from Basilisk's ``rwFactory``: ``model`` (e.g. ``"BCT_RWP015"``: 4 mN m,
    15 mN m s, 6000 rpm), one spin axis per wheel (body frame), initial speeds (rad/s).
    Basilisk enforces each wheel's torque limit (``useMaxTorque``) and its speed limit."""

    model: str = "BCT_RWP015"
    axes: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    speeds: tuple | None = None


@dataclass(frozen=True)
class MrpFeedbackGains:
    """``mrpFeedback``'s K, P (and its integral gain Ki, -1: off, and ``integral_limit``, its
    ``integralLimit``: the clamp of each component of its integral term, N m)."""

    K: float
    P: float
    Ki: float = -1.0
    integral_limit: float = 0.0


def mrp_feedback_gains(k1: float, k2: float, inertia) -> MrpFeedbackGains:
    """``mrpFeedback`` gains with the linearization of ``u = -k1 theta_e - k2 omega_e`` on a body
    of mean inertia ``j = trace(J)/3``: near the target ``sigma ~ theta/4``, so ``K = 4 k1 j``,
    ``P = k2 j`` (mrpFeedback's gains are scalars; the match is exact for an isotropic body)."""
    j = float(np.trace(validate_inertia(inertia))) / 3.0
    return MrpFeedbackGains(4.0 * k1 * j, k2 * j)


@dataclass
class SpacecraftRun:
    """One Basilisk run, sampled every ``dt``: ``time`` (s), ``R`` (body to inertial, from
    ``sigma_BN``), ``omega`` (body, rad/s), homatt's ``xi`` against the reference, the commanded
    body torque ``torque`` (N m), and with wheels their ``wheel_speeds`` (rad/s) and applied motor
    torques ``wheel_torques`` (N m, after Basilisk's limits); the last three are read at the control
    instants and held over each control period.  ``wall_time``:
    seconds inside ``ExecuteSimulation``."""

    time: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    xi: np.ndarray
    torque: np.ndarray
    wheel_speeds: np.ndarray
    wheel_torques: np.ndarray
    wall_time: float
    settings: dict = field(default_factory=dict)

    @property
    def error_norm(self) -> np.ndarray:
        """``|xi|`` at every sample."""
        return np.linalg.norm(self.xi, axis=-1)

    @property
    def error_angle(self) -> np.ndarray:
        """``|theta_e|`` (rad)."""
        return np.linalg.norm(self.xi[:, :3], axis=-1)

    def jump_times(self) -> np.ndarray:
        """Times at which ``theta_e`` jumped (Log's sign flip at ``|theta_e| = pi``)."""
        flips = log_sign_flipped(self.xi[:-1, :3], self.xi[1:, :3])
        return self.time[1:][flips]

    def time_to(self, angle: float) -> float:
        """First time after which ``|theta_e|`` stays below ``angle`` (rad); inf if never."""
        return stays_below_from(self.time, self.error_angle, angle)

    def energy(self) -> float:
        """``int |M|^2 dt`` of the commanded torque (N^2 m^2 s), held over each sample."""
        return float(held_energy(np.ascontiguousarray(self.torque[:-1]), np.ascontiguousarray(np.diff(self.time))))


def fly(controller, inertia, reference, R0=None, omega0=None, t_final: float = 10.0, *, dt: float = 1e-3,
        control_period: float | None = None, wheels: Wheels | None = None, nav_noise: tuple | None = None,
        torque_limit=None, flight_inertia=None, seed: int = 0, disturbance_torque=None) -> SpacecraftRun:
    """Run a spacecraft in Basilisk under ``controller`` and return its :class:`SpacecraftRun`.

    ``controller``: a homatt :class:`~homatt.controllers.base.Controller` (flown by
    :class:`~homatt.integrations.basilisk.AttitudeControl`) or :class:`MrpFeedbackGains`
    (Basilisk's ``mrpFeedback``).  ``inertia``: the hub's (3, 3) about its centre of mass (also
    the flight software's ``ISCPntB_B``); ``reference``: a homatt reference with a compiled record;
    ``R0`` (body to inertial), ``omega0`` (body rate): the initial state.  ``dt``: the dynamics
    step; ``control_period``: the flight software's (a whole multiple of dt, default dt).
    ``wheels``: reaction wheels instead of an external torque.  ``nav_noise``: ``(attitude_sigma
    rad, rate_sigma rad/s)`` of ``simpleNav``'s white noise (its random walk bounded at 3 sigma).
    ``torque_limit``: the controller's per-axis limit of the commanded torque (N m).
    ``flight_inertia``: the flight software's ``ISCPntB_B`` if it differs from the hub's (model
    mismatch).  ``disturbance_torque``: a constant body torque (3,) N m acting on the hub (its own
    ``extForceTorque``, ``extTorquePntB_B``), unknown to the flight software.
    """
    b = _bsk()
    J = validate_inertia(inertia)
    if J.shape != (3, 3):
        raise ValueError(f"inertia must be one 3x3 matrix, got shape {J.shape}")
    R0 = np.eye(3) if R0 is None else validate_rotation(R0, "R0")
    omega0 = np.zeros(3) if omega0 is None else validate_vectors(omega0, "omega0")
    if R0.shape != (3, 3) or omega0.shape != (3,):
        raise ValueError("fly takes one initial state: R0 (3, 3), omega0 (3,)")
    if not (isinstance(t_final, (int, float)) and 0 < t_final < 1e7):
        raise ValueError(f"t_final must be a positive number of seconds, got {t_final!r}")
    if not (isinstance(dt, (int, float)) and 0 < dt <= 0.1):
        raise ValueError(f"dt must lie in (0, 0.1] s, got {dt!r}")
    control_period = dt if control_period is None else control_period
    ratio = control_period / dt if isinstance(control_period, (int, float)) and control_period > 0 else 0.0
    if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
        raise ValueError(f"control_period must be a positive whole multiple of dt = {dt:g} s, got {control_period!r}")
    if not isinstance(controller, (Controller, MrpFeedbackGains)):
        raise TypeError(f"controller must be a homatt Controller or MrpFeedbackGains, got {type(controller).__name__}")
    macros, messaging = b["macros"], b["messaging"]
    nanos = macros.sec2nano
    sim = b["SimulationBaseClass"].SimBaseClass()
    proc = sim.CreateNewProcess("homatt")
    proc.addTask(sim.CreateNewTask("dynamics", nanos(dt)), 200)  # propagated first at a common instant
    proc.addTask(sim.CreateNewTask("fsw", nanos(control_period)), 100)

    sc = b["spacecraft"].Spacecraft()
    sc.ModelTag = "spacecraft"
    sc.hub.IHubPntBc_B = J.tolist()
    sc.hub.sigma_BNInit = [[float(v)] for v in matrix_to_mrp(R0)]
    sc.hub.omega_BN_BInit = [[float(v)] for v in omega0]
    sim.AddModelToTask("dynamics", sc, 100)

    if disturbance_torque is not None:
        tau = validate_vectors(disturbance_torque, "disturbance_torque")
        if tau.shape != (3,):
            raise ValueError(f"disturbance_torque must be one body torque (3,), got shape {tau.shape}")
        disturbance = b["extForceTorque"].ExtForceTorque()
        disturbance.ModelTag = "disturbance"
        disturbance.extTorquePntB_B = [[float(v)] for v in tau]
        sc.addDynamicEffector(disturbance)
        sim.AddModelToTask("dynamics", disturbance, 90)

    n_wheels = 0
    if wheels is not None:
        factory = b["simIncludeRW"].rwFactory()
        speeds = wheels.speeds if wheels.speeds is not None else (0.0,) * len(wheels.axes)
        if len(speeds) != len(wheels.axes):
            raise ValueError(f"wheels.speeds has {len(speeds)} entries for {len(wheels.axes)} axes")
        for axis, speed in zip(wheels.axes, speeds):
            factory.create(wheels.model, list(map(float, axis)), Omega=float(speed) * 60.0 / (2 * math.pi),
                           useMaxTorque=True)
        n_wheels = factory.getNumOfDevices()
        rw_effector = b["rw"].ReactionWheelStateEffector()
        rw_effector.ModelTag = "wheels"
        factory.addToSpacecraft(rw_effector.ModelTag, rw_effector, sc)
        sim.AddModelToTask("fsw", rw_effector, 10)  # reads the motor command after the flight software
        rw_params = factory.getConfigMessage()
    else:
        ext = b["extForceTorque"].ExtForceTorque()
        ext.ModelTag = "torque"
        sc.addDynamicEffector(ext)
        sim.AddModelToTask("fsw", ext, 10)  # reads the command after the flight software

    nav = b["simpleNav"].SimpleNav()
    nav.ModelTag = "navigation"
    nav.scStateInMsg.subscribeTo(sc.scStateOutMsg)
    if nav_noise is not None:
        sa, sr = map(float, nav_noise)
        P = np.zeros((18, 18))
        P[6:9, 6:9] = np.eye(3) * sa
        P[9:12, 9:12] = np.eye(3) * sr
        nav.PMatrix = P.tolist()
        walk = np.zeros(18)
        walk[6:9], walk[9:12] = 3 * sa, 3 * sr
        nav.walkBounds = walk.tolist()
        nav.RNGSeed = int(seed) + 1
    sim.AddModelToTask("dynamics", nav, 80)

    ref = ReferenceGenerator(reference)
    ref.ModelTag = "reference"
    sim.AddModelToTask("fsw", ref, 100)
    guidance = b["attTrackingError"].attTrackingError()
    guidance.ModelTag = "guidance"
    guidance.attNavInMsg.subscribeTo(nav.attOutMsg)
    guidance.attRefInMsg.subscribeTo(ref.attRefOutMsg)
    sim.AddModelToTask("fsw", guidance, 90)
    vehicle = messaging.VehicleConfigMsgPayload()
    J_fsw = J if flight_inertia is None else validate_inertia(flight_inertia, "flight_inertia")
    vehicle.ISCPntB_B = np.asarray(J_fsw, dtype=np.float64).reshape(9).tolist()
    vehicle_msg = messaging.VehicleConfigMsg().write(vehicle)

    if isinstance(controller, MrpFeedbackGains):
        control = b["mrpFeedback"].mrpFeedback()
        control.K, control.P, control.Ki = controller.K, controller.P, controller.Ki
        if controller.integral_limit > 0:
            control.integralLimit = controller.integral_limit
        if torque_limit is not None:
            raise ValueError("torque_limit applies to homatt's module; mrpFeedback has none (the wheels limit it)")
        name = "mrpFeedback"
    else:
        control = AttitudeControl(controller, torque_limit=torque_limit)
        control.attRefInMsg.subscribeTo(ref.attRefOutMsg)
        name = controller.name
    control.ModelTag = "control"
    control.guidInMsg.subscribeTo(guidance.attGuidOutMsg)
    control.vehConfigInMsg.subscribeTo(vehicle_msg)
    sim.AddModelToTask("fsw", control, 80)
    if wheels is not None:
        control.rwParamsInMsg.subscribeTo(rw_params)
        control.rwSpeedsInMsg.subscribeTo(rw_effector.rwSpeedOutMsg)
        motor = b["rwMotorTorque"].rwMotorTorque()
        motor.ModelTag = "motor_torque"
        motor.controlAxes_B = [1, 0, 0, 0, 1, 0, 0, 0, 1]
        motor.rwParamsInMsg.subscribeTo(rw_params)
        motor.vehControlInMsg.subscribeTo(control.cmdTorqueOutMsg)
        rw_effector.rwMotorCmdInMsg.subscribeTo(motor.rwMotorTorqueOutMsg)
        sim.AddModelToTask("fsw", motor, 70)
    else:
        ext.cmdTorqueInMsg.subscribeTo(control.cmdTorqueOutMsg)

    state_log = sc.scStateOutMsg.recorder(nanos(dt))
    sim.AddModelToTask("dynamics", state_log, 10)
    # commands and wheel outputs are recorded in the flight-software task, after they are written
    torque_log = control.cmdTorqueOutMsg.recorder(nanos(control_period))
    sim.AddModelToTask("fsw", torque_log, 5)
    wheel_logs = []
    if wheels is not None:
        speed_log = rw_effector.rwSpeedOutMsg.recorder(nanos(control_period))
        sim.AddModelToTask("fsw", speed_log, 5)
        for i in range(n_wheels):
            wheel_logs.append(rw_effector.rwOutMsgs[i].recorder(nanos(control_period)))
            sim.AddModelToTask("fsw", wheel_logs[-1], 5)

    sim.InitializeSimulation()
    sim.ConfigureStopTime(nanos(t_final))
    start = _time.perf_counter()
    sim.ExecuteSimulation()
    wall = _time.perf_counter() - start

    t = state_log.times() * 1e-9
    R = mrp_to_matrix(np.asarray(state_log.sigma_BN))
    omega = np.asarray(state_log.omega_BN_B, dtype=np.float64)
    Rd, wd, _ = reference.evaluate(t)
    xi = tracking_error(R, omega, Rd, wd)
    # flight-software samples held over their period, on the dynamics grid (zero-order hold)
    hold = np.minimum(np.arange(len(t)) // int(round(ratio)), len(torque_log.times()) - 1)
    torque = np.asarray(torque_log.torqueRequestBody, dtype=np.float64)[hold]
    if wheels is not None:
        speeds = np.asarray(speed_log.wheelSpeeds, dtype=np.float64)[:, :n_wheels][hold]
        applied = np.stack([np.asarray(log.u_current, dtype=np.float64) for log in wheel_logs], axis=1)[hold]
    else:
        speeds = applied = np.zeros((len(t), 0))
    settings = dict(controller=name, dt=dt, control_period=control_period, t_final=t_final,
                    wheels=None if wheels is None else wheels.model, n_wheels=n_wheels, nav_noise=nav_noise,
                    disturbance_torque=None if disturbance_torque is None else tau.tolist())
    return SpacecraftRun(t, R, omega, xi, torque, speeds, applied, wall, settings)
