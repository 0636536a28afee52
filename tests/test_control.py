"""python-control bridge: the closed loop as a NonlinearIOSystem against homatt's own simulator,
and the linearized error dynamics against LinearPD's closed loop."""

import numpy as np
import pytest

control = pytest.importorskip("control")

import homatt  # noqa: E402
from homatt.experiments import constants as C  # noqa: E402
from homatt.integrations.control import initial_state, linearized_error_system, tracking_system  # noqa: E402

T_FINAL = 1.5  # through the jump at t = 0.043 s, before the finite-time convergence stiffens the ODE solver
GRID = np.arange(0.0, T_FINAL + 1e-9, 1e-3)


def _case1():
    ctrl = homatt.HomogeneousController(homatt.design_attitude(C.MU, C.K1, C.K2))
    return ctrl, homatt.paper_reference()


@pytest.fixture(scope="module")
def case1_response():
    ctrl, ref = _case1()
    system = tracking_system(homatt.AttitudeTracker(ctrl, C.INERTIA, ref))
    resp = control.input_output_response(system, GRID, 0.0, initial_state(C.R0, C.OMEGA0),
                                         solve_ivp_method="DOP853", solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
    return resp


def test_case1_input_output_response_agrees_with_simulate(case1_response):
    """Before the jump the two integrations agree to rounding; after it homatt's fixed 1 ms step
    across the discontinuity of u at |theta_e| = pi leaves an O(h) difference (0.5 % of |xi| at
    1 ms) that shrinks with the step (< 1e-4 relative at 0.1 ms), while DOP853 resolves the
    switch adaptively."""
    ctrl, ref = _case1()
    xi_ctl = case1_response.outputs[:6].T
    n_ctl = np.linalg.norm(xi_ctl, axis=1)
    torque = case1_response.outputs[6:].T
    assert case1_response.outputs.shape == (9, len(GRID))
    worst = {}
    for dt in (1e-3, 1e-4):
        res = homatt.simulate(ctrl, C.INERTIA, ref, C.R0, C.OMEGA0, T_FINAL, dt=dt, sampling="stage")
        every = int(round(1e-3 / dt))
        n_h = res.xi_norm[::every]
        jump = int(np.floor(res.jumps[0].time / 1e-3))
        # |theta_e| reaches pi in (0.04268, 0.04269] s (dt = 1e-5); logged at the end of the step
        # that crosses it
        assert res.jumps and 0.04268 < res.jumps[0].time <= 0.04269 + dt + 1e-12
        assert np.abs(n_ctl[:jump] - n_h[:jump]).max() < 1e-10
        worst[dt] = (np.abs(n_ctl - n_h) / n_h).max()
        if dt == 1e-3:
            assert np.abs(xi_ctl[:jump] - res.xi[:jump]).max() < 1e-10
            assert np.abs(torque[:jump] - res.torque[:jump]).max() < 1e-8
    assert worst[1e-3] < 1e-2
    assert worst[1e-4] < 1e-4
    assert worst[1e-4] < worst[1e-3] / 10


def test_linearization_mu0_has_linear_pd_poles():
    lin_hom = linearized_error_system(homatt.HomogeneousController(homatt.design_attitude(0.0, C.K1, C.K2)), C.INERTIA)
    lin_pd = linearized_error_system(homatt.LinearPD(C.K1, C.K2), C.INERTIA)
    expected = np.sort_complex(np.repeat(np.roots([1.0, C.K2, C.K1]), 3))
    # measured 1.2e-15: the six poles are those of three decoupled, identical second-order blocks
    assert np.allclose(np.sort_complex(lin_hom.poles()), expected, rtol=0, atol=1e-12)
    assert np.allclose(np.sort_complex(lin_pd.poles()), expected, rtol=0, atol=1e-12)
    assert np.allclose(lin_hom.A, lin_pd.A, atol=1e-8)
    assert np.allclose(lin_hom.B[3:], np.linalg.inv(C.INERTIA))
    assert lin_hom.ninputs == 3 and lin_hom.noutputs == 6


def test_linearization_refused_for_finite_time_law():
    ctrl, _ = _case1()
    with pytest.raises(ValueError, match="not differentiable at xi = 0"):
        linearized_error_system(ctrl, C.INERTIA)
    with pytest.raises(TypeError, match="Controller"):
        linearized_error_system("u_hom", C.INERTIA)


def test_constant_torque_offset_matches_dc_gain():
    """A constant external torque on u_2 and a constant reference: the nonlinear system settles at
    the offset the linearization's DC gain predicts (second order in the small offset)."""
    pd = homatt.LinearPD(C.K1, C.K2)
    ref = homatt.ConstantAttitude(np.eye(3))
    tau = np.array([1e-4, -2e-4, 5e-5])
    system = tracking_system(homatt.AttitudeTracker(pd, C.INERTIA, ref))
    t = np.linspace(0.0, 12.0, 121)
    resp = control.input_output_response(system, t, np.tile(tau[:, None], (1, len(t))),
                                         initial_state(np.eye(3), np.zeros(3)),
                                         solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-13))
    theta_final = resp.outputs[:3, -1]
    predicted = (control.dcgain(linearized_error_system(pd, C.INERTIA)) @ tau)[:3]
    assert np.allclose(predicted, np.linalg.solve(C.K1 * C.INERTIA, tau), rtol=1e-9)
    assert np.abs(theta_final - predicted).max() < 1e-3 * np.abs(predicted).max()


def test_bad_arguments():
    with pytest.raises(TypeError, match="AttitudeTracker"):
        tracking_system(homatt.LinearPD())
    with pytest.raises(ValueError, match="rotation"):
        initial_state(2 * np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="R_d"):
        linearized_error_system(homatt.LinearPD(), C.INERTIA, R_d=np.ones((3, 3)))


def test_example_script_runs():
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "examples" / "control_bridge.py"
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "poles, LinearPD" in proc.stdout and "before the jump" in proc.stdout


def test_the_homogeneous_pid_in_python_control_cancels_a_constant_torque():
    """u_hom_pi's bridge carries the integral as three states (its continuous-time limit): under a
    constant external torque the response settles at zero error with the tracker's torque
    cancelling it, and it follows homatt's own sampled loop (1 ms) to the period's order."""
    pytest.importorskip("cvxpy")
    from homatt.controllers import build_controller
    from homatt.integrations.control import INTEGRAL_NAMES

    J = np.diag([0.02, 0.025, 0.03])
    pi, _ = build_controller("u_hom_pi", {"mu": "-1/3", "kp": 2.38, "kd": 2.357, "ki": 1.403}, J, 1e-3)
    ref = homatt.ConstantAttitude(np.eye(3))
    system = tracking_system(homatt.AttitudeTracker(pi, J, ref))
    assert system.state_labels[-3:] == INTEGRAL_NAMES
    tau = np.array([4e-5, -8e-5, 2e-5])
    R0 = homatt.so3.exp(np.array([0.2, -0.1, 0.15]))
    t = np.arange(0.0, 20.0 + 1e-9, 0.01)
    response = control.input_output_response(system, t, np.tile(tau[:, None], len(t)), initial_state(R0, np.zeros(3),
                                             np.zeros(3)), solve_ivp_method="DOP853",
                                             solve_ivp_kwargs=dict(rtol=1e-9, atol=1e-12))
    theta = np.linalg.norm(response.outputs[:3], axis=0)
    own = homatt.simulate(pi, J, ref, R0, np.zeros(3), 20.0, dt=1e-3, disturbances=homatt.ConstantTorque(tau))
    ours = np.linalg.norm(own.theta_e[::10], axis=1)
    # both converge to zero error (1e-8 rad by 20 s, from 0.27) with the torque cancelling tau, and the
    # 1 ms hold follows the continuous law to the period's order all the way down
    assert theta[-1] < 1e-7 * theta[0] and np.allclose(response.outputs[6:9, -1], -tau, rtol=1e-4, atol=1e-12)
    assert abs(theta[-1] - ours[-1]) < 0.05 * ours[-1]
    assert np.abs(theta - ours).max() < 2e-3 * theta[0]
