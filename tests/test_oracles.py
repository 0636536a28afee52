"""Oracles written from the paper, for formulas whose earlier tests a planted bug survived
(issue 22): the torque law with a full inertia, Theorem 3's epsilon bounds for a non-scalar K1,
where delta_2 enters under the acceleration reading, and the jump log against the jump condition
of interpretation item "jumps", each computed here without homatt's own formula."""

import math

import numpy as np
from scipy.spatial.transform import Rotation

import homatt
from homatt.design import epsilon_bounds
from homatt.experiments import constants as C


def test_torque_law_is_eq_att_control_with_a_full_inertia():
    """M = J [R_d^T u - omega_d^ omega + domega_d] + omega x J omega, typed from eq. (23)
    (a planted drop of omega x J omega, or R_d in place of R_d^T, changes M by O(1))."""
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 3))
    J = A @ A.T + 0.5 * np.eye(3)  # not diagonal: every coupling term matters
    for _ in range(50):
        u, w, wd, dwd = (rng.normal(size=3) for _ in range(4))
        Rd = Rotation.random(random_state=rng).as_matrix()
        hat_wd = np.array([[0, -wd[2], wd[1]], [wd[2], 0, -wd[0]], [-wd[1], wd[0], 0]])
        expected = J @ (Rd.T @ u - hat_wd @ w + dwd) + np.cross(w, J @ w)
        np.testing.assert_allclose(homatt.torque_law(u, Rd, w, wd, dwd, J), expected, rtol=1e-13, atol=1e-13)


def test_saturation_clips_each_axis_at_both_signs():
    """Per-axis saturation |M_i| <= limit_i: the torque of eq. (23) clipped componentwise,
    on torques that exceed the limit in both directions (a planted +limit for the lower side, or a
    clip of the norm instead of the components, is caught)."""
    rng = np.random.default_rng(1)
    J = np.diag([0.01, 0.0082, 0.0148])
    limit = np.array([0.05, 0.02, 0.08])
    hits = np.zeros((3, 2), dtype=int)
    for _ in range(200):
        u, w, wd, dwd = (rng.normal(size=3) * 4 for _ in range(4))
        Rd = Rotation.random(random_state=rng).as_matrix()
        hat_wd = np.array([[0, -wd[2], wd[1]], [wd[2], 0, -wd[0]], [-wd[1], wd[0], 0]])
        free = J @ (Rd.T @ u - hat_wd @ w + dwd) + np.cross(w, J @ w)
        got = homatt.torque_law(u, Rd, w, wd, dwd, J, torque_limit=limit)
        np.testing.assert_allclose(got, np.clip(free, -limit, limit), rtol=1e-13, atol=1e-15)
        hits[:, 0] += free > limit
        hits[:, 1] += free < -limit
    assert (hits > 10).all(), hits  # every axis saturated often on both sides


def test_epsilon_bounds_of_a_non_scalar_K1_by_hand():
    """K1 = diag(12, 1, 1), k2 = 1, mu = -1/3, c = 2: eps_tilde = 4 k2/(2 c lambda_max(K1) + k2^2)
    = 4/49 and eps_mu = 2 sqrt(4/3)/((7/3) sqrt(12)) = 2/7 (lambda_max, not lambda_min: the
    planted lambda_min gives 4/5 and 2 sqrt(4/3)/(7/3))."""
    eps_mu, eps_tilde = epsilon_bounds(-1 / 3, np.diag([12.0, 1.0, 1.0]), 1.0, 2.0)
    assert abs(eps_tilde - 4 / 49) < 1e-15
    assert abs(eps_mu - 2 / 7) < 1e-15
    d = homatt.design_attitude(-1 / 3, np.diag([12.0, 1.0, 1.0]), 1.0)
    assert d.epsilon < 4 / 49 and abs(d.epsilon_tilde - 4 / 49) < 1e-15


def test_delta2_as_acceleration_adds_G_omega_to_domega_e():
    """Interpretation item 10, acceleration reading: d omega_e/dt = u + G omega.  With u = 0 (a
    zero controller), a constant R_d != I and omega_d = 0, the torque law cancels the body's
    dynamics and d omega_e/dt must equal G omega, checked by central differences of the recorded
    omega_e (R_d in place of R_d^T in the reading gives R_d R_d G omega instead)."""
    Rd = Rotation.from_rotvec([0.4, -1.1, 0.7]).as_matrix()
    G = 0.3 * np.array([[2.0, 0.5, 0.0], [0.1, 2.0, 0.3], [0.0, -0.2, 1.0]])
    zero = homatt.PythonController(lambda xi: np.zeros(3), name="zero")
    res = homatt.simulate(zero, C.INERTIA, homatt.ConstantAttitude(Rd), np.eye(3), np.array([0.3, -0.2, 0.5]), 0.2,
                          dt=1e-4, sampling="stage", disturbances=homatt.RatePerturbation(G, mode="acceleration"),
                          monitor=None)
    dt = res.time[1] - res.time[0]
    d_omega_e = (res.omega_e[2:] - res.omega_e[:-2]) / (2 * dt)
    omega = res.omega_e[1:-1] @ Rd  # omega = R_d^T omega_e, row-wise
    expected = omega @ G.T
    err = np.abs(d_omega_e - expected).max() / np.abs(expected).max()
    assert err < 1e-6, err  # central differences at 0.1 ms: O(dt^2)


def test_jump_log_against_the_jump_condition():
    """Every jump homatt logs is a sample pair where theta_e (scipy's Log of R R_d^T) flips, and every
    flip |theta_e(t_k+1) - theta_e(t_k)| > pi is logged -- including fast ones whose step is far below
    2 pi (a planted test '> 1.99 pi' misses them)."""
    design = homatt.design_fixed_time(None, -1 / 3, 12.0, 6.0, 0.05)
    ctrl = homatt.FixedTimeController(design)
    rng = np.random.default_rng(3)
    Rd = Rotation.from_rotvec([0.2, 0.1, -0.3]).as_matrix()
    smallest_step = 2 * math.pi
    logged_total = 0
    for _ in range(6):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        theta0 = (math.pi - 0.05) * axis
        R0 = Rotation.from_rotvec(theta0).as_matrix() @ Rd
        omega0 = Rd.T @ (rng.uniform(20.0, 60.0) * axis + rng.normal(size=3))  # driven across pi, fast
        res = homatt.simulate(ctrl, C.INERTIA, homatt.ConstantAttitude(Rd), R0, omega0, 0.5)
        # theta_e from scipy's Log of the recorded R R_d^T (rotation vectors have |theta| <= pi)
        theta = Rotation.from_matrix(res.R @ Rd.T).as_rotvec()
        np.testing.assert_allclose(theta, res.theta_e, atol=1e-9)
        step = np.linalg.norm(np.diff(theta, axis=0), axis=1)
        flips = np.flatnonzero(step > math.pi)
        logged = np.array([j.time for j in res.jumps])
        np.testing.assert_allclose(np.sort(logged), res.time[flips + 1], atol=1e-12)
        if len(flips):
            smallest_step = min(smallest_step, step[flips].min())
        logged_total += len(logged)
    assert logged_total >= 6
    assert smallest_step < 1.99 * math.pi, smallest_step / math.pi
