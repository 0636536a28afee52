"""homatt's flight module in Basilisk: the MRP mapping, the torque, and closed loops against homatt.

Oracles: Basilisk's own RigidBodyKinematics (MRP <-> DCM), Basilisk's attTrackingError (the
guidance message built from navigation and reference messages), the torque law transcribed here
from the paper's eq. (23) with the PD u = -K1 theta_e - k2 omega_e, and homatt's
simulator for the closed loop (an independent integrator: RKMK4 on SO(3) against Basilisk's RK4
on MRPs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("Basilisk", reason="needs the basilisk extra: pip install 'homatt[basilisk]'")

from Basilisk.architecture import messaging  # noqa: E402
from Basilisk.fswAlgorithms import attTrackingError  # noqa: E402
from Basilisk.utilities import RigidBodyKinematics as rbk  # noqa: E402

from scipy.spatial.transform import Rotation  # noqa: E402

import homatt  # noqa: E402
from homatt import simulate, so3  # noqa: E402
from homatt.integrations.c_export import CParams, build_shared  # noqa: E402
from homatt.controllers import HomogeneousController  # noqa: E402
from homatt.design import design_attitude  # noqa: E402
from homatt.experiments import constants as C  # noqa: E402
from homatt.experiments.paper import paper_controllers  # noqa: E402
from homatt.integrations.basilisk import AttitudeControl, _invariant_law, guidance_to_state_into  # noqa: E402
from homatt.integrations.basilisk_runs import Wheels, fly, mrp_feedback_gains  # noqa: E402
from homatt.loop.tracking_error import tracking_error  # noqa: E402
from homatt.loop.trajectories import ConstantAttitude  # noqa: E402
from homatt.experiments.constants import paper_reference  # noqa: E402


def _random_states(rng, n):
    """Random (R, R_d, w, wd, dwd), a third of them with |theta_e| within 1e-3..1e-9 of pi."""
    R_d = so3.exp(rng.normal(size=(n, 3)) * 2.0)
    theta = rng.normal(size=(n, 3))
    theta *= (rng.uniform(0.0, math.pi, size=(n, 1)) / np.linalg.norm(theta, axis=1, keepdims=True))
    near = np.arange(n) % 3 == 0
    gap = 10.0 ** -rng.uniform(3, 9, size=n)
    theta[near] *= ((math.pi - gap[near]) / np.linalg.norm(theta[near], axis=1))[:, None]
    R = so3.exp(theta) @ R_d  # R_e = R R_d^T = Exp(theta)
    w, wd, dwd = (rng.normal(size=(n, 3)) for _ in range(3))
    return R, R_d, w, wd, dwd, theta


def test_mrp_maps_agree_with_basilisk_kinematics():
    rng = np.random.default_rng(1)
    sigma = rng.normal(size=(400, 3)) * rng.uniform(0.0, 3.0, size=(400, 1))  # short and shadow sets
    sigma[:20] *= (1.0 / np.linalg.norm(sigma[:20], axis=1))[:, None] * (1 + rng.uniform(-1e-9, 1e-9, (20, 1)))
    R = so3.mrp_to_matrix(sigma)
    C_BN = np.array([rbk.MRP2C(s) for s in sigma])
    assert np.abs(R - np.swapaxes(C_BN, -1, -2)).max() < 2e-15  # measured 6.7e-16
    short = so3.matrix_to_mrp(R)
    assert np.linalg.norm(short, axis=1).max() <= 1.0 + 1e-15
    n = np.linalg.norm(sigma, axis=1, keepdims=True)
    expected = np.where(n > 1.0, -sigma / n**2, sigma)  # Basilisk's shadow-set switch
    far = np.abs(n[:, 0] - 1.0) > 1e-6  # at |sigma| = 1 both sets are the same rotation
    assert np.abs(short - expected)[far].max() < 2e-15
    assert np.abs(so3.mrp_to_matrix(expected) - R).max() < 2e-15
    # |sigma| = tan(|theta|/4)
    assert np.abs(np.linalg.norm(short, axis=1) - np.tan(np.linalg.norm(so3.log(R), axis=1) / 4)).max() < 2e-15


def _guidance(R, R_d, w, wd, dwd, shadow):
    """attTrackingError's output for homatt's state and reference, built with Basilisk's own
    kinematics (optionally handing it the shadow-set MRPs)."""
    def mrp(Rm):
        s = np.asarray(rbk.C2MRP(Rm.T))  # [BN] = R^T
        return -s / (s @ s) if shadow else s

    nav = messaging.NavAttMsgPayload()
    nav.sigma_BN, nav.omega_BN_B = mrp(R).tolist(), w.tolist()
    ref = messaging.AttRefMsgPayload()
    ref.sigma_RN = mrp(R_d).tolist()
    ref.omega_RN_N, ref.domega_RN_N = (R_d @ wd).tolist(), (R_d @ dwd).tolist()
    nav_msg, ref_msg = messaging.NavAttMsg().write(nav), messaging.AttRefMsg().write(ref)
    module = attTrackingError.attTrackingError()
    module.attNavInMsg.subscribeTo(nav_msg)
    module.attRefInMsg.subscribeTo(ref_msg)
    module.SelfInit()  # a C module's output message exists after SelfInit (InitializeSimulation's first step)
    module.Reset(0)
    module.UpdateState(0)
    g = module.attGuidOutMsg.read()
    return [np.array(v, dtype=np.float64) for v in (g.sigma_BR, g.omega_BR_B, g.omega_RN_B, g.domega_RN_B)], \
        np.array(ref.sigma_RN)


@pytest.mark.parametrize("shadow", [False, True])
def test_guidance_maps_onto_homatt_error(shadow):
    rng = np.random.default_rng(2 + shadow)
    R, R_d, w, wd, dwd, theta = _random_states(rng, 60)
    out = [np.empty((3, 3)), np.empty(3), np.empty((3, 3)), np.empty(3), np.empty(3), np.empty((3, 3))]
    for k in range(len(R)):
        (s_BR, w_BR, w_RN, dw_RN), s_RN = _guidance(R[k], R_d[k], w[k], wd[k], dwd[k], shadow)
        # with the reference's attitude: homatt's state and reference exactly
        guidance_to_state_into(s_BR, w_BR, w_RN, dw_RN, s_RN, True, *out)
        Rm, wm, Rdm, wdm, dwdm, _ = out
        for got, want in ((Rm, R[k]), (wm, w[k]), (Rdm, R_d[k]), (wdm, wd[k]), (dwdm, dwd[k])):
            assert np.abs(got - want).max() < 2e-13  # measured ~1e-14
        xi = tracking_error(Rm, wm, Rdm, wdm)
        want = tracking_error(R[k], w[k], R_d[k], wd[k])
        assert np.abs(xi[:3] - theta[k]).max() < 1e-8 * (1 + 1 / (math.pi - np.linalg.norm(theta[k])))
        assert np.abs(xi - want).max() < 1e-8 * (1 + 1 / (math.pi - np.linalg.norm(theta[k])))
        # without it (reference frame as inertial frame): xi in reference-frame components
        guidance_to_state_into(s_BR, w_BR, w_RN, dw_RN, s_RN, False, *out)
        xi_r = tracking_error(out[0], out[1], out[2], out[3])
        rotated = np.concatenate([R_d[k].T @ want[:3], R_d[k].T @ want[3:]])
        assert np.abs(xi_r - rotated).max() < 1e-8 * (1 + 1 / (math.pi - np.linalg.norm(theta[k])))


def _module_torque(controller, guidance, inertia, wheels=None):
    """One period of AttitudeControl on stand-alone messages."""
    s_BR, w_BR, w_RN, dw_RN = guidance
    g = messaging.AttGuidMsgPayload()
    g.sigma_BR, g.omega_BR_B, g.omega_RN_B, g.domega_RN_B = (v.tolist() for v in guidance)
    v = messaging.VehicleConfigMsgPayload()
    v.ISCPntB_B = inertia.ravel().tolist()
    msgs = [messaging.AttGuidMsg().write(g), messaging.VehicleConfigMsg().write(v)]
    module = AttitudeControl(controller)
    module.guidInMsg.subscribeTo(msgs[0])
    module.vehConfigInMsg.subscribeTo(msgs[1])
    if wheels is not None:
        axes, js, speeds = wheels
        p = messaging.RWArrayConfigMsgPayload()
        gs = np.zeros(108)
        gs[:axes.size] = axes.ravel()
        p.GsMatrix_B, p.numRW = gs.tolist(), len(axes)
        jl = np.zeros(36)
        jl[:len(js)] = js
        p.JsList = jl.tolist()
        s = messaging.RWSpeedMsgPayload()
        sp = np.zeros(36)
        sp[:len(speeds)] = speeds
        s.wheelSpeeds = sp.tolist()
        msgs += [messaging.RWArrayConfigMsg().write(p), messaging.RWSpeedMsg().write(s)]
        module.rwParamsInMsg.subscribeTo(msgs[2])
        module.rwSpeedsInMsg.subscribeTo(msgs[3])
    module.Reset(0)
    module.UpdateState(0)
    return np.array(module.cmdTorqueOutMsg.read().torqueRequestBody)


def test_mu0_torque_equals_the_published_pd_torque():
    """u_hom with mu = 0 is the PD u = -K1 theta_e - k2 omega_e; the torque written here from the
    paper's eq. (23) in reference-frame components, plus the wheels' gyroscopic term."""
    rng = np.random.default_rng(4)
    controller = HomogeneousController(design_attitude(0.0, 12.0, 6.0))
    J = np.array([[0.012, 0.001, -0.0005], [0.001, 0.009, 0.0003], [-0.0005, 0.0003, 0.015]])
    for k in range(16):
        sigma = rng.normal(size=3)
        sigma *= rng.uniform(0.05, 2.0) / np.linalg.norm(sigma)  # short and shadow sets
        w_BR, w_RN, dw_RN = rng.normal(size=(3, 3))
        wheels = None
        if k % 2:
            axes = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 1.0, 1.0] / np.sqrt(3)])
            wheels = (axes, rng.uniform(1e-5, 3e-5, 4), rng.uniform(-500, 500, 4))
        M = _module_torque(controller, (sigma, w_BR, w_RN, dw_RN), J, wheels)
        # oracle: theta_R = 4 atan|sigma| sigma/|sigma| (principal axis and angle of [RB]),
        # omega = w_BR + w_RN (body), omega_d = [RB] w_RN, domega_d = [RB] dw_RN, R_d = I
        short = sigma if sigma @ sigma <= 1 else -sigma / (sigma @ sigma)  # the shadow-set switch
        s = np.linalg.norm(short)
        theta = 4 * math.atan(s) * short / s
        RB = np.array(rbk.MRP2C(sigma)).T
        w = w_BR + w_RN
        wd, dwd = RB @ w_RN, RB @ dw_RN
        u = -12.0 * theta - 6.0 * (w - wd)
        h = np.zeros(3)
        if wheels is not None:
            for g, js, om in zip(*wheels):
                h += g * js * (om + g @ w)
        want = J @ (u - np.cross(wd, w) + dwd) + np.cross(w, J @ w + h)
        assert np.abs(M - want).max() < 1e-12 * max(1.0, np.abs(want).max())


def test_tracker_and_c_library_take_the_wheel_momentum_as_the_module_does(tmp_path):
    """The reaction wheels' gyroscopic term: AttitudeTracker(wheel_momentum=h) and the C library's
    homatt_torque_wheels against the Basilisk module fed the same wheels (rwParamsInMsg,
    rwSpeedsInMsg), with h = sum g J_s (Omega + g . omega) as Basilisk defines the wheel momentum."""
    rng = np.random.default_rng(8)
    design = design_attitude(-1.0 / 3.0, 12.0, 6.0, 0.05)
    controller = HomogeneousController(design)
    J = np.array([[0.012, 0.001, -0.0005], [0.001, 0.009, 0.0003], [-0.0005, 0.0003, 0.015]])
    tracker = homatt.AttitudeTracker(controller, J, homatt.ConstantAttitude())
    lib = CParams(build_shared(tmp_path), design, J)
    axes = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 1.0, 1.0] / np.sqrt(3)])
    for k in range(12):
        sigma = rng.normal(size=3)
        sigma *= rng.uniform(0.05, 0.9) / np.linalg.norm(sigma)
        w_BR, w_RN, dw_RN = rng.normal(size=(3, 3))
        wheels = (axes, rng.uniform(1e-5, 3e-5, 4), rng.uniform(-500, 500, 4))
        M = _module_torque(controller, (sigma, w_BR, w_RN, dw_RN), J, wheels)
        s = np.linalg.norm(sigma)
        R = homatt.so3.exp(4 * math.atan(s) * sigma / s)  # R_d = I: R = R_e
        RB = np.array(rbk.MRP2C(sigma)).T
        w = w_BR + w_RN
        wd, dwd = RB @ w_RN, RB @ dw_RN
        h = sum(g * js * (om + g @ w) for g, js, om in zip(*wheels))
        assert np.linalg.norm(np.cross(w, h)) > 1e-4 * np.linalg.norm(M)  # the wheels' term matters here
        out = tracker.step_with_reference(R, w, np.eye(3), wd, dwd, wheel_momentum=h)
        assert np.abs(out.torque - M).max() < 1e-12 * max(1.0, np.abs(M).max())
        q = Rotation.from_matrix(R).as_quat(scalar_first=True)
        code, Mc = lib.torque_wheels(q, w, [1.0, 0, 0, 0], wd, dwd, h)
        assert code == 0 and np.abs(Mc - M).max() < 1e-12 * max(1.0, np.abs(M).max())
        code, M0 = lib.torque(q, w, [1.0, 0, 0, 0], wd, dwd)  # no wheels: the rigid body's torque
        assert code == 0 and np.abs(M0 + np.cross(w, h) - M).max() < 1e-12 * max(1.0, np.abs(M).max())


def test_rotation_invariance_check():
    ctrls, _, _ = paper_controllers()
    assert _invariant_law(ctrls["u_hom"], C.INERTIA)
    assert _invariant_law(ctrls["lee"], C.INERTIA)
    skewed = HomogeneousController(design_attitude(-1.0 / 3.0, np.diag([12.0, 1.0, 1.0]), 1.0))
    assert not _invariant_law(skewed, C.INERTIA)


def test_rigid_case1_agrees_with_homatt_simulate():
    """The paper's Case 1 (u_hom, its reference through ReferenceGenerator, control at 1 ms):
    |xi| agrees with homatt.simulate to 1.4e-13 (measured) until |xi| < 1e-3, the same jump."""
    ctrls, _, _ = paper_controllers()
    ref = paper_reference()
    run = fly(ctrls["u_hom"], C.INERTIA, ref, C.R0, C.OMEGA0, 3.0)
    res = simulate(ctrls["u_hom"], C.INERTIA, ref, C.R0, C.OMEGA0, 3.0)
    n = np.linalg.norm(np.concatenate([res.theta_e, res.omega_e], axis=1), axis=1)
    active = n > 1e-3
    assert active.sum() > 1800  # |xi| reaches 1e-3 at 1.91 s
    assert np.abs(run.error_norm - n)[active].max() < 1e-12
    assert np.abs(run.torque - res.torque)[active].max() < 1e-12
    assert np.allclose(run.jump_times(), [j.time for j in res.jumps]) and len(res.jumps) == 1


def test_wheel_slew_converges_within_the_wheel_limits():
    """A 90-degree slew from rest on three BCT RWP015 wheels: Basilisk's wheels follow homatt's
    closed loop (the flight inertia I_s = J - sum J_s g g^T: measured 1.4e-7 from the rigid run of
    homatt.simulate, limited by the wheel speeds the flight software reads one period late), every
    wheel torque and speed within its limit, and the pointing error below 0.01 deg."""
    J = np.diag([0.02, 0.025, 0.03])
    Js = 0.015 / (6000 * 2 * math.pi / 60)
    J_s = J - Js * np.eye(3)
    controller = HomogeneousController(design_attitude(-1.0 / 3.0, 0.06, 0.35))
    target = ConstantAttitude(so3.exp(np.array([2.0, -1.0, 2.0]) / 3 * math.radians(90)))
    run = fly(controller, J, target, None, None, 25.0, wheels=Wheels("BCT_RWP015"), flight_inertia=J_s)
    res = simulate(controller, J_s, target, np.eye(3), np.zeros(3), 25.0)
    n = np.linalg.norm(np.concatenate([res.theta_e, res.omega_e], axis=1), axis=1)
    assert np.abs(run.error_norm - n).max() < 1e-6
    assert np.abs(run.wheel_torques).max() <= 0.004 + 1e-15
    assert 0.5e-3 < np.abs(run.wheel_torques).max()
    assert np.abs(run.wheel_speeds).max() < 6000 * 2 * math.pi / 60
    assert run.time_to(math.radians(0.01)) < 25.0
    assert run.error_angle[-1] < 1e-8


def test_mrp_feedback_baseline_and_gains():
    gains = mrp_feedback_gains(12.0, 6.0, C.INERTIA)
    j = np.trace(C.INERTIA) / 3
    assert gains.K == pytest.approx(48.0 * j, rel=1e-15) and gains.P == pytest.approx(6.0 * j, rel=1e-15)
    target = ConstantAttitude(so3.exp(np.array([0.3, -0.2, 0.1])))
    run = fly(gains, C.INERTIA, target, None, None, 4.0)
    assert run.settings["controller"] == "mrpFeedback"
    assert run.error_angle[-1] < 1e-3 * run.error_angle[0]


def test_bad_inputs_are_named():
    with pytest.raises(TypeError, match="controller must be a homatt Controller"):
        AttitudeControl("u_hom")
    from homatt.controllers import PythonController

    with pytest.raises(TypeError, match="PythonController calls Python"):
        AttitudeControl(PythonController(lambda xi: -xi[:3] - xi[3:]))
    ctrls, _, _ = paper_controllers()
    with pytest.raises(ValueError, match="control_period must be a positive whole multiple"):
        fly(ctrls["u_2"], C.INERTIA, ConstantAttitude(), None, None, 1.0, control_period=0.0015)
    with pytest.raises(ValueError, match="torque_limit"):
        AttitudeControl(ctrls["u_2"], torque_limit=-1.0)


def test_slews_fly_mrp_feedback_in_basilisk():
    """homatt.studies.slews with basilisk=True: mrpFeedback with the budget PD's gains, in
    Basilisk, on the same slews; slower than homatt's design (docs/slews.md)."""
    import math as _m

    from homatt.studies.slews import compare_slews

    vd = homatt.design_for_vehicle(C.INERTIA, 0.5, _m.radians(90), 1.0, certify=False)
    rows = compare_slews(vd, control_period=1e-3, axes={"x": np.array([1.0, 0.0, 0.0])}, basilisk=True,
                         planned=False)
    mrp = [r for r in rows if r["controller"].startswith("mrpFeedback")]
    ours = [r for r in rows if r["controller"] == "homatt"]
    assert len(mrp) == 2 and len(ours) == 2
    for m, o in zip(mrp, ours):
        assert np.isfinite(m["time"]) and m["time"] > 2 * o["time"]
        assert m["peak_share"] < 1.0


def test_the_homogeneous_pid_flies_in_basilisk_and_cancels_a_constant_torque():
    """u_hom_pi (its integral in the law's memory) in Basilisk's flight software, with a constant
    torque on the hub: the same settling as homatt's own engine, zero steady error, and the
    commanded torque cancelling the disturbance; mrpFeedback without Ki keeps an error."""
    pytest.importorskip("cvxpy")
    from homatt.controllers import build_controller
    from homatt.integrations.basilisk_runs import MrpFeedbackGains

    J = np.diag([0.02, 0.025, 0.03])
    pi, _ = build_controller("u_hom_pi", {"mu": "-1/3", "kp": 2.38, "kd": 2.357, "ki": 1.403, "integral_limit": 0.01},
                             J, 0.01)
    tau = np.array([4e-5, -8e-5, 2e-5])
    R0 = so3.exp(np.radians(30.0) * np.ones(3) / math.sqrt(3.0))
    ref = homatt.ConstantAttitude(np.eye(3))
    run = fly(pi, J, ref, R0, np.zeros(3), 40.0, dt=0.01, control_period=0.01, disturbance_torque=tau)
    own = simulate(pi, J, ref, R0, np.zeros(3), 40.0, dt=0.01, disturbances=homatt.ConstantTorque(tau))
    accuracy = math.radians(0.01)
    from homatt.loop.results import stays_below_from

    own_time = stays_below_from(own.time, np.linalg.norm(own.theta_e, axis=1), accuracy)
    assert math.isfinite(own_time) and abs(run.time_to(accuracy) - own_time) <= 0.02  # two hosts, one law
    assert run.error_angle[-1] < 1e-12
    assert np.allclose(run.torque[-1], -tau, rtol=1e-6, atol=1e-14)
    plain = fly(MrpFeedbackGains(0.238, 0.0589), J, ref, R0, np.zeros(3), 40.0, dt=0.01, disturbance_torque=tau)
    assert plain.error_angle[-1] > 1e-4


def test_the_homogeneous_pid_on_reaction_wheels_under_a_constant_torque():
    """u_hom_pi on three BCT RWP015 wheels (the wheels' momentum in its torque law, their limits in
    Basilisk) under a constant torque on the hub: the pointing error goes to zero while the wheels
    absorb the disturbance's momentum (their speeds keep growing), every wheel torque within 4 mN m."""
    pytest.importorskip("cvxpy")
    from homatt.controllers import build_controller

    J = np.diag([0.02, 0.025, 0.03])
    Js = 0.015 / (6000 * 2 * math.pi / 60)
    J_s = J - Js * np.eye(3)
    pi, _ = build_controller("u_hom_pi", {"mu": "-1/3", "kp": 2.38, "kd": 2.357, "ki": 1.403, "integral_limit": 0.01,
                                          "windup_limit": 0.004 / 0.03}, J_s, 0.01)
    tau = np.array([4e-5, -8e-5, 2e-5])
    target = ConstantAttitude(so3.exp(np.array([0.3, -0.2, 0.25])))
    run = fly(pi, J, target, None, None, 40.0, dt=0.01, control_period=0.01, wheels=Wheels("BCT_RWP015"),
              flight_inertia=J_s, disturbance_torque=tau)
    assert run.error_angle[-1] < 1e-10 and run.time_to(math.radians(0.01)) < 30.0
    assert np.abs(run.wheel_torques).max() <= 0.004 + 1e-15
    late = run.time >= 30.0
    # at rest the wheels' torque carries the disturbance: their momentum grows at |tau| per second
    h = run.wheel_speeds * Js
    rate = (h[late][-1] - h[late][0]) / (run.time[late][-1] - run.time[late][0])
    assert np.allclose(np.abs(rate), np.abs(tau), rtol=1e-3)


def test_a_saved_design_becomes_the_module_through_load_design(tmp_path):
    """AttitudeControl.from_design(homatt.load_design(path)): the controller the file's guarantee is
    for (the implicit law of a design verified with it, at its period) and the design's torque limit."""
    import homatt
    from homatt.cli import main
    from homatt.controllers import HomogeneousController, ImplicitHomogeneousController
    plain, implicit = tmp_path / "d.json", tmp_path / "i.json"
    base = ["design", "--inertia", "0.02,0.03,0.04", "--torque-limit", "0.05", "--max-angle", "90", "--check", "8",
            "--adversary", "0"]
    assert main(base + ["--save", str(plain)]) == 0
    assert main(base + ["--digital-law", "implicit", "--control-period", "0.02", "--save", str(implicit)]) == 0
    m = AttitudeControl.from_design(homatt.load_design(plain))
    assert type(m.controller) is HomogeneousController
    np.testing.assert_array_equal(m._ws.limit, [0.05] * 3)
    assert isinstance(AttitudeControl.from_design(homatt.load_design(implicit)).controller,
                      ImplicitHomogeneousController)
