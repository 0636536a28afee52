"""Theorem 3 / Corollary 2 design: parameters, bounds, the paper's printed numbers, rejections."""

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from homatt import design_attitude, design_fixed_time
from homatt.design import convergence_rate, epsilon_bounds, jacobian_bound
from homatt.experiments import constants as paper


@pytest.fixture(scope="module")
def d():
    return design_attitude(paper.MU, paper.K1, paper.K2, paper.EPSILON)


def test_paper_matrices(d):
    I3 = np.eye(3)
    np.testing.assert_allclose(d.G_d, np.block([[4 / 3 * I3, 0 * I3], [0 * I3, I3]]))
    # interpretation item 3: lower-right block is K1^{-1} = I/12, not the printed 0.083 I
    np.testing.assert_allclose(d.P, np.block([[I3, 0.05 * I3], [0.05 * I3, I3 / 12]]), atol=1e-16)
    np.testing.assert_allclose(d.K, np.hstack([-12 * I3, -6 * I3]))


def test_jacobian_bound_is_two():
    assert abs(jacobian_bound() - 2.0) < 1e-12


def test_epsilon_bounds_closed_form(d):
    # eps_mu = 2 sqrt(4/3) / (7/3 sqrt(12)) = 2/7 ; eps_tilde = 24 / (2*2*12 + 36) = 2/7
    assert abs(d.epsilon_mu - 2 / 7) < 1e-15
    assert abs(d.epsilon_tilde - 2 / 7) < 1e-15


def test_rho_from_first_principles(d):
    """rho computed independently: min over the P-unit sphere of y^T(-W)y divided by the max of
    y^T (P G + G^T P) y, by sampling, must bracket the pencil eigenvalue formula."""
    P, G = d.P, d.G_d
    eps, c, k2 = d.epsilon, d.c, d.k2
    K1 = d.K1
    mW = np.block([[2 * eps * K1, eps * k2 * np.eye(3)], [eps * k2 * np.eye(3), 2 * k2 * np.linalg.inv(K1) - eps * c * np.eye(3)]])
    L = np.linalg.cholesky(P)
    Li = np.linalg.inv(L)
    A = Li @ mW @ Li.T
    B = Li @ (P @ G + G.T @ P) @ Li.T
    assert abs(np.linalg.eigvalsh(A)[0] / np.linalg.eigvalsh(B)[-1] - d.rho) < 1e-14


def test_paper_printed_rho_and_settling_time_differ_and_why(d):
    """interpretation item 5: the paper prints rho = 0.3865 and T = 10.99 s.

    homatt computes rho = 0.42157 from eq. (22) with the stated parameters.  No
    admissible reading reproduces 0.3865: using the printed 0.083 for K1^{-1} changes rho only in
    the 5th digit, and matching it through c would need c = 10.9 > 2 = max lambda_max(J_r^-1 +
    J_r^-T).  The settling bound is ||xi(0)||_d^(1/3) * 3 / rho = 9.824 s; even with the printed
    rho it would be 10.716 s, not 10.99 s (that would need ||xi(0)||_d = 2.838 instead of 2.631).
    """
    xi0 = paper.initial_error()
    assert abs(d.rho - 0.421568) < 1e-6
    assert abs(d.rho - paper.PRINTED_RHO) / paper.PRINTED_RHO > 0.05
    T = d.settling_time_bound(xi0)
    assert abs(T - 9.8244) < 1e-3
    assert abs(d.norm(xi0) - 2.63122) < 1e-5
    with_printed_rho = d.norm(xi0) ** (1 / 3) * 3 / paper.PRINTED_RHO
    assert abs(with_printed_rho - 10.716) < 1e-3
    # the printed P (0.083 I) barely moves rho
    I3 = np.eye(3)
    P83 = np.block([[I3, 0.05 * I3], [0.05 * I3, 0.083 * I3]])
    mW = np.block([[1.2 * I3, 0.3 * I3], [0.3 * I3, I3 - 0.1 * I3]])
    num = scipy.linalg.eigh(mW, P83, eigvals_only=True)[0]
    den = scipy.linalg.eigh(P83 @ d.G_d + d.G_d.T @ P83, P83, eigvals_only=True)[-1]
    assert abs(num / den - d.rho) < 1e-4
    c_needed = scipy.optimize.brentq(
        lambda c: convergence_rate(paper.MU, paper.K1, paper.K2, 0.05, c) - paper.PRINTED_RHO, 0, 20
    )
    assert c_needed > 10


def test_epsilon_none_maximises_rho():
    best = design_attitude(paper.MU, paper.K1, paper.K2)
    assert best.epsilon_chosen
    upper = min(best.epsilon_mu, best.epsilon_tilde)
    assert 0 < best.epsilon < upper
    for e in np.linspace(0.01, 0.99, 30) * upper:
        assert convergence_rate(paper.MU, paper.K1, paper.K2, e) <= best.rho + 1e-9
    assert best.rho > design_attitude(paper.MU, paper.K1, paper.K2, 0.05).rho


@pytest.mark.parametrize("mu", [-1.0, -0.5, -1 / 3, 0.0, 0.4, 0.9])
def test_rho_positive_and_monotone_dilation_across_mu(mu):
    d = design_attitude(mu, np.diag([12.0, 8.0, 5.0]), 6.0)
    assert d.rho > 0
    assert d.norm.dilation.is_monotone(d.P)


def test_settling_time_variants():
    xi0 = paper.initial_error()
    d0 = design_attitude(0.0, 12, 6, 0.05)
    t = d0.time_to_level(xi0, 1e-3)
    assert abs(t - np.log(d0.norm(xi0) / 1e-3) / d0.rho) < 1e-12
    assert d0.exponential_rate == d0.rho
    with pytest.raises(ValueError, match="finite"):
        d0.settling_time_bound(xi0)
    dp = design_attitude(0.5, 12, 6, 0.05)
    t = dp.time_to_level(xi0, 0.1)
    assert 0 < t <= dp.uniform_time_to_level(0.1)
    dn = design_attitude(-1 / 3, 12, 6, 0.05)
    assert dn.time_to_level(xi0, 0.0) > dn.time_to_level(xi0, 0.5) > 0
    assert dn.time_to_level(np.zeros(6), 0.0) == 0.0
    np.testing.assert_allclose(dn.settling_time_bound(np.stack([xi0, xi0])), dn.settling_time_bound(xi0))


def test_fixed_time_design():
    fx = design_fixed_time(None, -1 / 3, 12, 6, 0.05)
    assert fx.mu1 == pytest.approx(1 / 3)
    expected = 1 / (-fx.inner.rho * fx.mu2) + 1 / (fx.outer.rho * fx.mu1)
    assert fx.fixed_time_bound == pytest.approx(expected, rel=1e-14)
    np.testing.assert_array_equal(fx.outer.P, fx.inner.P)
    best = design_fixed_time(None, -1 / 3, 12, 6)
    assert best.fixed_time_bound <= fx.fixed_time_bound
    with pytest.raises(ValueError, match="mu1"):
        design_fixed_time(1.0, -1 / 3, 12, 6)
    with pytest.raises(ValueError, match="mu2"):
        design_fixed_time(0.3, 0.1, 12, 6)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"mu": 1.0}, "mu must lie"),
        ({"mu": -1.5}, "mu must lie"),
        ({"mu": float("nan")}, "finite"),
        ({"K1": -3.0}, "positive definite"),
        ({"K1": np.diag([1.0, -1.0, 1.0])}, "positive definite"),
        ({"K1": np.ones((2, 2))}, "3x3"),
        ({"K1": np.array([[1.0, 2.0, 0], [0, 1, 0], [0, 0, 1]])}, "symmetric"),
        ({"k2": 0.0}, "k2 must be > 0"),
        ({"epsilon": 0.0}, "admissible"),
        ({"epsilon": 0.29}, "admissible"),
        ({"epsilon": -0.1}, "admissible"),
    ],
)
def test_invalid_design_parameters(kwargs, match):
    args = {"mu": -1 / 3, "K1": 12.0, "k2": 6.0, "epsilon": 0.05}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        design_attitude(**args)


def test_string_parameters():
    d = design_attitude("-1/3", "12", "6", "0.05")
    assert d.mu == pytest.approx(-1 / 3)
    with pytest.raises(ValueError):
        design_attitude("minus one", 12, 6)


def test_epsilon_bounds_function():
    assert epsilon_bounds(-1 / 3, 12, 6) == pytest.approx((2 / 7, 2 / 7))
