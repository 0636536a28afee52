"""homatt's tracker in MuJoCo: agreement with homatt's simulator (skipped only without mujoco)."""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="mujoco is not installed (pip install homatt[mujoco])")

from homatt import so3  # noqa: E402
from homatt.experiments import constants as C  # noqa: E402
from homatt.experiments.paper import paper_controllers  # noqa: E402
from homatt.integrations.mujoco import MujocoRigidBody, rigid_body_mjcf  # noqa: E402
from homatt.loop.simulate import simulate  # noqa: E402
from homatt.loop.tracker import AttitudeTracker  # noqa: E402
from homatt.experiments.constants import paper_reference  # noqa: E402


@pytest.fixture(scope="module")
def setup():
    ctrls, design, _ = paper_controllers()
    return ctrls, design, paper_reference(horizon=5.0)


def test_body_frame_torque_and_state_conventions():
    body = MujocoRigidBody(C.INERTIA)
    R0 = so3.exp(np.array([0.4, -0.3, 1.0]))
    body.set_state(R0, np.zeros(3))
    R, w = body.state()
    np.testing.assert_allclose(R, R0, atol=1e-15)
    body.data.ctrl[:] = [0.0, 0.01, 0.0]  # body-frame torque about y
    mujoco.mj_step(body.model, body.data)
    _, w = body.state()
    np.testing.assert_allclose(w, [0.0, 0.01 / C.INERTIA[1, 1] * 1e-3, 0.0], atol=1e-12)


@pytest.mark.parametrize("name", ["u_hom", "u_1", "u_2"])
def test_case1_mujoco_agrees_with_homatt(setup, name):
    """|xi(t)| of MuJoCo and of homatt agree until |xi| < 1e-3: measured 1.8e-14 (u_hom), 5.4e-11 (u_1,
    whose sig(omega_e)^(2/3) is not Lipschitz at 0 and amplifies rounding), 9.8e-15 (u_2)."""
    ctrls, design, ref = setup
    tr = AttitudeTracker(ctrls[name], C.INERTIA, ref)
    mj = MujocoRigidBody(C.INERTIA).run(tr, C.R0, C.OMEGA0, 4.0, norm=design.norm)
    hm = simulate(ctrls[name], C.INERTIA, ref, C.R0, C.OMEGA0, 4.0, monitor=design.norm)
    until = np.flatnonzero(hm.xi_norm < 1e-3)[0]
    tolerance = {"u_hom": 1e-12, "u_1": 5e-10, "u_2": 1e-12}[name]
    assert np.abs(mj.xi_norm - hm.xi_norm)[:until].max() < tolerance
    assert [round(j.time, 6) for j in mj.jumps] == [round(j.time, 6) for j in hm.jumps]
    if name == "u_hom":
        assert mj.first_time_below(1e-3) < 4.0
        assert mj.jumps and mj.jumps[0].norm_after < mj.jumps[0].norm_before


def test_mjcf_validation():
    with pytest.raises(ValueError, match="positive definite"):
        rigid_body_mjcf(-np.eye(3))
    with pytest.raises(ValueError, match="timestep"):
        rigid_body_mjcf(C.INERTIA, timestep=0.01)
    assert 'gear="0 0 0 1 0 0"' in rigid_body_mjcf(C.INERTIA)


@pytest.mark.parametrize("h", [1e-3, 5e-3])
def test_implicit_tracker_closes_the_loop_in_mujoco(h):
    """The implicit u_hom in MuJoCo: the same run as homatt's simulator (regulation, 1 and 5 ms),
    converging far below the explicit law's limit cycle."""
    from homatt import ConstantAttitude, design_attitude, so3
    from homatt.controllers import ImplicitHomogeneousController

    ctrl = ImplicitHomogeneousController(design_attitude(C.MU, C.K1, C.K2, C.EPSILON), h)
    ref = ConstantAttitude(so3.exp([0.5, -0.3, 0.2]))
    w0 = np.array([0.2, -0.5, 0.1])
    mj = MujocoRigidBody(C.INERTIA).run(AttitudeTracker(ctrl, C.INERTIA, ref), np.eye(3), w0, 4.0, control_period=h)
    hm = simulate(ctrl, C.INERTIA, ref, np.eye(3), w0, 4.0, control_period=h)
    every = int(round(h / 1e-3))
    n_h = hm.xi_norm[::every]
    until = np.flatnonzero(n_h < 1e-3)[0]
    assert np.abs(mj.xi_norm - n_h)[:until].max() < 1e-9
    assert mj.xi_norm[-1] < 1e-11 and n_h[-1] < 1e-11
    with pytest.raises(ValueError, match="designed for control_period"):
        MujocoRigidBody(C.INERTIA).run(AttitudeTracker(ctrl, C.INERTIA, ref), np.eye(3), w0, 0.1,
                                       control_period=2 * h)


def test_the_homogeneous_pid_closes_the_loop_in_mujoco():
    """u_hom_pi (its integral in the tracker's memory) in MuJoCo: the same run as homatt's simulator."""
    pytest.importorskip("cvxpy")
    from homatt import ConstantAttitude, so3
    from homatt.controllers import build_controller

    ctrl, _ = build_controller("u_hom_pi", {}, C.INERTIA, 1e-3)
    ref = ConstantAttitude(so3.exp([0.5, -0.3, 0.2]))
    w0 = np.array([0.2, -0.5, 0.1])
    mj = MujocoRigidBody(C.INERTIA).run(AttitudeTracker(ctrl, C.INERTIA, ref), np.eye(3), w0, 10.0, control_period=1e-3)
    hm = simulate(ctrl, C.INERTIA, ref, np.eye(3), w0, 10.0, control_period=1e-3)
    assert np.abs(mj.xi_norm - hm.xi_norm).max() < 1e-9 * hm.xi_norm[0]
    assert hm.xi_norm[-1] < 1e-4 * hm.xi_norm[0]
