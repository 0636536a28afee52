"""Close homatt's loop in MuJoCo: an independent physics engine for the rigid body.

:class:`MujocoRigidBody` builds an MJCF model of a free-floating rigid body with inertia J (zero
gravity, no contacts), with three site motors whose ``gear`` rows ``0 0 0 1 0 0``, ``0 0 0 0 1 0``,
``0 0 0 0 0 1`` apply a *body-frame* torque (``xfrc_applied`` would be a world-frame torque).
R is read from the free joint's quaternion (MuJoCo stores ``w, x, y, z``) and omega from
``qvel[3:6]`` (body frame).  :meth:`MujocoRigidBody.run` runs an
:class:`~homatt.loop.tracker.AttitudeTracker` every control period inside MuJoCo's own stepping
(timestep 1 ms or finer, its RK4 integrator) and returns a :class:`~homatt.loop.results.SimulationResult`.

Needs ``pip install homatt[mujoco]``.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import positive_number
from ..homogeneous import lyapunov_values
from ..loop.engine import STATUS, check_state, hold_energy
from ..loop.plant import validate_inertia
from ..loop.results import SimulationResult, jumps_from_samples
from ..loop.simulate import SimulationDivergedError
from ..so3 import matrix_to_quaternion, quaternion_to_matrix, validate_rotation, validate_vectors

__all__ = ["MujocoRigidBody", "rigid_body_mjcf"]


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:
        raise ImportError("homatt.integrations.mujoco needs MuJoCo: pip install 'homatt[mujoco]'") from exc
    return mujoco


def rigid_body_mjcf(inertia, timestep: float = 1e-3, integrator: str = "RK4", mass: float = 1.0) -> str:
    """MJCF text of a free rigid body with inertia ``inertia`` (about its centre of mass, body frame)."""
    J = validate_inertia(inertia)
    if J.shape != (3, 3):
        raise ValueError("rigid_body_mjcf takes one 3x3 inertia")
    if not (0 < timestep <= 1e-3):
        raise ValueError("timestep must lie in (0, 1e-3] s")
    if integrator not in ("RK4", "Euler", "implicit", "implicitfast"):
        raise ValueError(f"unknown MuJoCo integrator {integrator!r}")
    full = " ".join(f"{float(v):.17g}" for v in (J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]))
    return f"""<mujoco model="homatt_rigid_body">
  <option timestep="{float(timestep):.17g}" integrator="{integrator}" gravity="0 0 0"/>
  <worldbody>
    <body name="body">
      <freejoint name="free"/>
      <inertial pos="0 0 0" mass="{float(mass):.17g}" fullinertia="{full}"/>
      <site name="torque_site"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque_x" site="torque_site" gear="0 0 0 1 0 0"/>
    <motor name="torque_y" site="torque_site" gear="0 0 0 0 1 0"/>
    <motor name="torque_z" site="torque_site" gear="0 0 0 0 0 1"/>
  </actuator>
</mujoco>
"""


class MujocoRigidBody:
    """A MuJoCo rigid body driven by body-frame torques."""

    def __init__(self, inertia, timestep: float = 1e-3, integrator: str = "RK4"):
        mujoco = _mujoco()
        self._mj = mujoco
        self.inertia = validate_inertia(inertia)
        self.integrator = integrator
        self.mjcf = rigid_body_mjcf(self.inertia, timestep, integrator)
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        self.data = mujoco.MjData(self.model)
        self.timestep = float(self.model.opt.timestep)

    def set_state(self, R, omega) -> None:
        """Put the body at attitude R (body to inertial) and body rate omega."""
        R = validate_rotation(R, "R")
        omega = validate_vectors(omega, "omega")
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[3:7] = matrix_to_quaternion(R, scalar_first=True)
        self.data.qvel[3:6] = omega
        self._mj.mj_forward(self.model, self.data)

    def state(self):
        """``(R, omega)``: attitude from the free-joint quaternion (w, x, y, z), body rate qvel[3:6]."""
        return quaternion_to_matrix(self.data.qpos[3:7].copy(), scalar_first=True), self.data.qvel[3:6].copy()

    def run(self, tracker, R0, omega0, t_final: float, control_period: float = 1e-3, norm="controller",
            max_step_angle: float = math.pi) -> SimulationResult:
        """Closed loop in MuJoCo: every control period read (R, omega), set ``ctrl`` to the tracker's
        torque (:meth:`AttitudeTracker.step_with_reference`, one compiled call), then take
        ``control_period / timestep`` MuJoCo steps.  Divergence is tested as in homatt's engine
        (:func:`homatt.loop.engine.check_state`) on every state read."""
        mj = self._mj

        t_final = positive_number(t_final, "t_final")
        control_period = positive_number(control_period, "control_period")
        if t_final / control_period > 1e8:
            raise ValueError(f"t_final / control_period = {t_final / control_period:.3g} control periods: at most 1e8 "
                             "in one MuJoCo run (shorten t_final)")
        per = int(round(control_period / self.timestep))
        if per < 1 or abs(per * self.timestep - control_period) > 1e-9 * control_period:
            raise ValueError("control_period must be a whole multiple of the MuJoCo timestep")
        designed = getattr(tracker.controller, "control_period", None)
        if designed is not None and abs(designed - control_period) > 1e-9 * control_period:
            raise ValueError(f"{tracker.controller.name} is designed for control_period = {designed:g} s, "
                             f"this run has {control_period:g} s")
        n = int(round(t_final / control_period))
        if n < 1:
            raise ValueError("t_final must be at least one control period")
        self.set_state(R0, omega0)
        times = np.arange(n + 1) * control_period
        R_d, w_d, dw_d = tracker.reference.tabulate(times)
        Rs = np.empty((n + 1, 3, 3))
        ws = np.empty((n + 1, 3))
        Ms = np.empty((n + 1, 3))
        xi = np.empty((n + 1, 6))
        energy = np.zeros(n + 1)
        tracker.reset()
        for k in range(n + 1):
            R, w = self.state()
            code = check_state(R, w, self.timestep, max_step_angle)
            if code:
                raise SimulationDivergedError(
                    f"the closed loop diverged in MuJoCo: {STATUS[code]} at t = {times[k]:.6g} s "
                    f"(|omega| = {np.linalg.norm(w):.3g} rad/s, timestep {self.timestep:g} s)")
            Rs[k], ws[k] = R, w
            out = tracker.step_with_reference(R, w, R_d[k], w_d[k], dw_d[k])
            Ms[k], xi[k] = out.torque, out.xi
            if k == n:
                break
            energy[k + 1] = energy[k] + hold_energy(Ms[k], control_period)
            self.data.ctrl[:] = Ms[k]
            for _ in range(per):
                mj.mj_step(self.model, self.data)
        if norm == "controller":
            norm = tracker.controller.norm
        V = lyapunov_values(norm.lyapunov_record(), xi) if norm is not None else np.full(n + 1, np.nan)
        return SimulationResult(
            time=times, R=Rs, omega=ws, R_d=R_d, omega_d=w_d, theta_e=xi[:, :3], omega_e=xi[:, 3:], torque=Ms,
            homogeneous_norm=V, energy_sq=energy, jumps=jumps_from_samples(times, xi, V),
            settings={"engine": f"MuJoCo {mj.__version__}", "integrator": f"MuJoCo {self.integrator}",
                      "timestep": self.timestep, "control_period": control_period,
                      "controller": tracker.controller.name},
        )
