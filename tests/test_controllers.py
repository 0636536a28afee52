"""Controllers and the torque law: homogeneity, special cases, continuity, validation."""

import numpy as np
import pytest

from homatt import design_attitude, design_fixed_time, so3
from homatt.controllers import FixedTimeController, HomogeneousController, LinearPD, ShiFiniteTime
from homatt.loop.plant import RigidBody
from homatt.loop.tracker import AttitudeTracker, torque_law
from homatt.loop.trajectories import ConstantAttitude
from homatt.experiments.constants import paper_reference
from homatt.experiments import constants as C


@pytest.fixture(scope="module")
def design():
    return design_attitude(C.MU, C.K1, C.K2, C.EPSILON)


def rand_xi(n, seed=0):
    rng = np.random.default_rng(seed)
    xi = rng.normal(size=(n, 6))
    xi[:, :3] *= 0.8
    return xi


def test_u_hom_zero_at_origin_and_homogeneous(design):
    u = HomogeneousController(design)
    np.testing.assert_array_equal(u(np.zeros(6)), np.zeros(3))
    xi = rand_xi(50)
    for s in (-3.0, -0.5, 0.7, 2.0):
        # d-homogeneity of degree mu: u(d(s) xi) = e^{(1 + mu) s} u(xi)
        lhs = u(design.norm.dilate(s, xi))
        rhs = np.exp((1 + design.mu) * s) * u(xi)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-14 * np.abs(rhs).max())


def test_u_hom_equals_linear_pd_for_mu_zero():
    d0 = design_attitude(0.0, 12, 6, 0.05)
    xi = rand_xi(40, 1)
    np.testing.assert_allclose(HomogeneousController(d0)(xi), LinearPD(12, 6)(xi), rtol=1e-13, atol=1e-14)


def test_u_hom_closed_form(design):
    """u_hom = -||xi||^{2 mu} K1 theta - ||xi||^{mu} k2 omega for G_d = diag((1-mu) I, I)."""
    xi = rand_xi(20, 2)
    r = design.norm(xi)[:, None]
    mu = design.mu
    expected = -(r ** (2 * mu)) * 12 * xi[:, :3] - (r**mu) * 6 * xi[:, 3:]
    np.testing.assert_allclose(HomogeneousController(design)(xi), expected, rtol=1e-12)


def test_u_hom_single_and_batch_agree(design):
    u = HomogeneousController(design)
    xi = rand_xi(30, 3)
    np.testing.assert_allclose(np.stack([u(x) for x in xi]), u(xi), rtol=1e-14, atol=1e-15)


def test_u_fxt_continuous_across_unit_sphere():
    fx = design_fixed_time(None, -1 / 3, 12, 6, 0.05)
    u = FixedTimeController(fx)
    y = fx.inner.norm.project(rand_xi(30, 4))  # on xi^T P xi = 1
    for scale in (1 - 1e-9, 1 + 1e-9):
        np.testing.assert_allclose(u(y * scale), y @ fx.K.T, rtol=1e-7, atol=1e-7)
    xi = rand_xi(30, 5) * 5
    np.testing.assert_allclose(np.stack([u(x) for x in xi]), u(xi), rtol=1e-13)


def test_shi_controller_components_and_jacobian_option():
    xi = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.0])
    u = ShiFiniteTime(12, 6, 0.5)
    th, w = xi[:3], xi[3:]
    sig = np.sign(th) * np.abs(th) ** 0.5  # interpretation item 1: componentwise
    expected = -so3.right_jacobian_inv(th).T @ (12 * sig) - 6 * np.sign(w) * np.abs(w) ** (2 / 3)
    np.testing.assert_allclose(u(xi), expected, rtol=1e-14)
    u_inv = ShiFiniteTime(12, 6, 0.5, jacobian="inv")
    assert not np.allclose(u_inv(xi), u(xi))
    np.testing.assert_array_equal(u(np.zeros(6)), np.zeros(3))


@pytest.mark.parametrize(
    "factory, match",
    [
        (lambda: ShiFiniteTime(12, 6, 1.5), "alpha"),
        (lambda: ShiFiniteTime(12, 6, 0.5, jacobian="left"), "jacobian"),
        (lambda: LinearPD(-1, 6), "kp"),
        (lambda: LinearPD(12, np.ones((3, 3)) * -1), "kd"),
    ],
)
def test_controller_parameter_validation(factory, match):
    with pytest.raises(ValueError, match=match):
        factory()


def test_controller_input_validation(design):
    u = HomogeneousController(design)
    with pytest.raises(ValueError, match="shape"):
        u(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        u(np.full(6, np.nan))
    with pytest.raises(TypeError):
        HomogeneousController("design")


def test_torque_law_gives_domega_e_equal_u(design):
    """Proof of Theorem 3: with M of eq. (23), d omega_e/dt = u exactly."""
    rng = np.random.default_rng(6)
    n = 20
    R_d = so3.exp(rng.normal(size=(n, 3)))
    w, w_d, dw_d = rng.normal(size=(3, n, 3))
    u = rng.normal(size=(n, 3))
    M = torque_law(u, R_d, w, w_d, dw_d, C.INERTIA)
    dw = RigidBody(C.INERTIA).angular_acceleration(w, M)
    # omega_e = R_d (w - w_d), dR_d/dt = R_d hat(w_d):  d omega_e/dt = R_d (hat(w_d)(w - w_d) + dw - dw_d)
    dwe = np.einsum("kij,kj->ki", R_d, np.cross(w_d, w - w_d) + dw - dw_d)
    np.testing.assert_allclose(dwe, u, atol=1e-12)


def test_tracker_call_and_validation(design):
    tr = AttitudeTracker(HomogeneousController(design), C.INERTIA, paper_reference(5.0))
    M = tr(0.0, np.eye(3), np.array([0.0, -1.0, 0.0]))
    assert M.shape == (3,) and np.all(np.isfinite(M))
    out = tr.step(0.0, np.eye(3), np.array([0.0, -1.0, 0.0]))
    np.testing.assert_allclose(out.xi, C.initial_error(), atol=1e-12)
    # batched
    Mb = tr(np.zeros(4), np.broadcast_to(np.eye(3), (4, 3, 3)), np.zeros((4, 3)))
    assert Mb.shape == (4, 3)
    with pytest.raises(ValueError, match="rotation"):
        tr(0.0, 2 * np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        tr(0.0, np.eye(3), np.array([np.nan, 0, 0]))
    with pytest.raises(ValueError, match="inertia"):
        AttitudeTracker(HomogeneousController(design), -np.eye(3), ConstantAttitude())
    with pytest.raises(ValueError, match="horizon"):
        tr(100.0, np.eye(3), np.zeros(3))
    sat = AttitudeTracker(LinearPD(), C.INERTIA, ConstantAttitude(), torque_limit=1e-3)
    assert np.all(np.abs(sat(0.0, so3.exp(np.array([2.0, 0, 0])), np.zeros(3))) <= 1e-3)


def test_u_fxt_switches_degree_on_the_unit_level_set():
    """Corollary 2: u_fxt is u_hom of degree mu2 inside xi^T P xi < 1 and of degree mu1 outside;
    checked on both sides of the switch (xi^T P xi = 0.6, 1.5, 4) against eq. (20) with the
    canonical norm solved here by brentq on Definition 1 (an oracle independent of homatt's solver)."""
    import math

    import scipy.linalg
    import scipy.optimize

    fx = design_fixed_time(None, C.MU, C.K1, C.K2, C.EPSILON)
    ctrl = FixedTimeController(fx)
    P = fx.inner.P
    rng = np.random.default_rng(8)
    for level in (0.6, 1.5, 4.0):
        for _ in range(4):
            xi = rng.normal(size=6)
            xi *= math.sqrt(level / (xi @ P @ xi))
            d = fx.inner if level < 1 else fx.outer

            def f(s):
                y = scipy.linalg.expm(-s * d.G_d) @ xi
                return math.log(y @ d.P @ y) / 2

            r = math.exp(scipy.optimize.brentq(f, -60, 60, xtol=1e-14))
            want = r ** (1 + d.mu) * d.K @ scipy.linalg.expm(-math.log(r) * d.G_d) @ xi
            np.testing.assert_allclose(ctrl(xi), want, rtol=1e-10, atol=1e-12)
