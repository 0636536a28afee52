"""Canonical homogeneous norm: definition, homogeneity, extreme ranges, gradient, reference solver."""

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from homatt.homogeneous import Dilation, HomogeneousNorm

MU = -1.0 / 3.0
I3, Z3 = np.eye(3), np.zeros((3, 3))
G_ATT = np.block([[(1 - MU) * I3, Z3], [Z3, I3]])
P_ATT = np.block([[I3, 0.05 * I3], [0.05 * I3, I3 / 12]])


@pytest.fixture(scope="module")
def norm():
    return HomogeneousNorm(G_ATT, P_ATT)


def bisection_reference(G, P, x, lo=-60.0, hi=60.0, iters=200):
    """Plain bisection on s with scipy.linalg.expm (independent of homatt's solver)."""
    def f(s):
        y = scipy.linalg.expm(-s * G) @ x
        return y @ P @ y - 1.0

    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if f(mid) > 0:
            lo = mid
        else:
            hi = mid
    return np.exp(0.5 * (lo + hi))


def random_xi(n, seed, spread=3.0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 6)) * np.exp(rng.uniform(-spread, spread, size=(n, 1)))


def test_definition_unit_sphere_and_zero(norm):
    X = random_xi(500, 0)
    Y = norm.project(X)
    np.testing.assert_allclose(np.einsum("ki,ij,kj->k", Y, P_ATT, Y), 1.0, atol=1e-14)
    assert norm(np.zeros(6)) == 0.0
    np.testing.assert_array_equal(norm(np.zeros((4, 6))), 0.0)
    assert np.all(norm(X) > 0)


def test_agrees_with_expm_bisection(norm):
    X = random_xi(60, 1)
    ref = np.array([bisection_reference(G_ATT, P_ATT, x) for x in X])
    np.testing.assert_allclose(norm(X), ref, rtol=1e-13)


def test_general_generator_path_agrees_with_bisection():
    rng = np.random.default_rng(2)
    G = G_ATT + 0.05 * np.triu(rng.normal(size=(6, 6)), 1)
    N = HomogeneousNorm(G, P_ATT)
    assert not N.dilation.is_diagonal
    X = random_xi(20, 3, spread=1.0)
    ref = np.array([bisection_reference(G, P_ATT, x) for x in X])
    np.testing.assert_allclose(N(X), ref, rtol=1e-12)
    Y = N.project(X)
    np.testing.assert_allclose(np.einsum("ki,ij,kj->k", Y, P_ATT, Y), 1.0, atol=1e-13)


def test_single_and_batched_paths_agree(norm):
    X = random_xi(300, 4, spread=20)
    batched = norm.log_norm(X)
    single = np.array([norm.log_norm(x) for x in X])
    assert np.all(np.abs(single - batched) <= 4e-15 * (1 + np.abs(batched)))


def test_batch_shapes(norm):
    X = random_xi(24, 5).reshape(2, 3, 4, 6)
    assert norm(X).shape == (2, 3, 4)
    assert norm.project(X).shape == X.shape
    assert norm.gradient(X).shape == X.shape


@pytest.mark.parametrize("j", [-66, -40, -13, -1, 1, 7, 31, 66])
def test_homogeneity_exact_binary_scaling(norm, j):
    """With e^s = 2^(3j): d(s) xi = [2^(4j) theta; 2^(3j) omega] exactly in floating point,
    so ||d(s) xi||_d = 2^(3j) ||xi||_d can be checked to the last bits, up to ||x|| ~ 1e+-200+."""
    X = random_xi(200, 6, spread=1.0)
    scaled = X.copy()
    scaled[:, :3] *= 2.0 ** (4 * j)
    scaled[:, 3:] *= 2.0 ** (3 * j)
    ratio = norm(scaled) / (norm(X) * 2.0 ** (3 * j))
    assert np.abs(ratio - 1).max() <= 1e-13
    assert np.isfinite(norm(scaled)).all()


@pytest.mark.parametrize("magnitude", [1e-200, 1e-100, 1e-10, 1.0, 1e10, 1e100, 1e200])
def test_extreme_magnitudes_uniform_case_exact(magnitude):
    """For G = g I the norm is ||x||_P^(1/g): an exact reference at any magnitude."""
    g = 0.75
    P = P_ATT
    N = HomogeneousNorm(g * np.eye(6), P)
    X = random_xi(100, 8, spread=0.5) * magnitude
    Xs = X / magnitude
    ref_log = (np.log(np.sqrt(np.einsum("ki,ij,kj->k", Xs, P, Xs))) + np.log(magnitude)) / g
    np.testing.assert_allclose(N.log_norm(X), ref_log, rtol=1e-15, atol=1e-13)
    # reference as a product of powers: exp(ref_log) would carry the rounding of ref_log
    ref = np.sqrt(np.einsum("ki,ij,kj->k", Xs, P, Xs)) ** (1 / g) * magnitude ** (1 / g)
    assert np.abs(N(X) / ref - 1).max() <= 1e-13


@pytest.mark.parametrize("magnitude", [1e-200, 1e200])
def test_extreme_magnitudes_attitude_no_overflow(norm, magnitude):
    X = random_xi(100, 9, spread=0.0) * magnitude
    r = norm(X)
    assert np.all(np.isfinite(r)) and np.all(r > 0)
    Y = norm.project(X)
    np.testing.assert_allclose(np.einsum("ki,ij,kj->k", Y, P_ATT, Y), 1.0, atol=1e-14)
    # mixed scales: attitude part at this magnitude, rate part at its reciprocal
    X[:, 3:] = X[:, 3:] / magnitude * (1.0 / magnitude)
    r = norm(X)
    assert np.all(np.isfinite(r)) and np.all(r > 0)


@pytest.mark.parametrize("magnitude", [1e-200, 1e-100, 1e-10, 1e10, 1e100, 1e200])
def test_attitude_norm_relative_error_1e13_at_extreme_magnitudes(norm, magnitude):
    """The docstring's accuracy for the attitude generator, from 1e-200 to 1e200: the oracle is the
    expm bisection at a moderate x and homogeneity, ||d(s) x||_d = e^s ||x||_d, with s = 3 m ln 2 so
    that d(s) = diag(2^(4m) I, 2^(3m) I) (weights 4/3 and 1) and e^s = 2^(3m) scale exactly."""
    X = random_xi(12, 21, spread=1.0)
    ref = np.array([bisection_reference(G_ATT, P_ATT, x) for x in X])
    m = round(math.log2(magnitude) / 3)
    Xs = np.hstack([np.ldexp(X[:, :3], 4 * m), np.ldexp(X[:, 3:], 3 * m)])
    rel = np.asarray(norm(Xs)) / np.ldexp(ref, 3 * m) - 1.0
    assert np.abs(rel).max() <= 1e-13, np.abs(rel).max()  # measured: 4.9e-14 at worst (1e200)


def test_one_block_zero(norm):
    x = np.array([0.0, 0.0, 0.0, 1.0, -2.0, 0.5])
    # only omega: ||d(-s) x||_P = e^{-s} sqrt(w^T K1^{-1} w) -> norm = sqrt(w^T w / 12)
    assert abs(norm(x) - np.sqrt(x[3:] @ x[3:] / 12)) < 1e-15
    x = np.array([0.3, -0.4, 0.0, 0.0, 0.0, 0.0])
    assert abs(norm(x) - 0.5 ** (1 / (1 - MU))) < 1e-15


@given(
    arrays(np.float64, 6, elements=st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=False)),
    st.floats(-30, 30, allow_nan=False),
)
@settings(max_examples=300, deadline=None)
def test_homogeneity_property(x, s):
    N = HomogeneousNorm(G_ATT, P_ATT)
    if not np.any(x):
        assert N(x) == 0.0
        return
    y = N.dilate(s, x)
    # where d(s) x is subnormal it has lost digits itself (found by hypothesis: 7.3e-302 at s = -23)
    assume(np.all((y == 0.0) | (np.abs(y) >= np.finfo(np.float64).tiny)))
    lhs = N.log_norm(y)
    rhs = s + N.log_norm(x)
    assert abs(lhs - rhs) <= 1e-13 * (1 + abs(rhs))


def test_subnormal_inputs_give_finite_positive_norm(norm):
    """Subnormal entries (found by hypothesis): no NaN/inf, and the norm of a tiny vector is tiny.
    (Homogeneity is not tested there: d(s) x itself loses digits when it is subnormal.)"""
    for v in (2.2250738585e-313, 5e-324, 1e-310):
        x = np.zeros(6)
        x[0] = v
        r = norm(x)
        assert np.isfinite(r) and 0 < r < 1e-200
        assert abs(r - v ** (1 / (1 - MU))) <= 1e-6 * r  # theta-only: ||x||_d = |theta|^(1/(1-mu))
        x = np.full(6, v)
        assert np.isfinite(norm(x)) and norm(x) > 0


def test_gradient_matches_finite_differences(norm):
    X = random_xi(30, 10, spread=1.0)
    grad = norm.gradient(X)
    h = 1e-6
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        fd = (norm(X + e * np.abs(X).max(1, keepdims=True)) - norm(X - e * np.abs(X).max(1, keepdims=True))) / (
            2 * h * np.abs(X).max(1)
        )
        np.testing.assert_allclose(grad[:, k], fd, rtol=1e-6, atol=1e-8)


def test_gradient_general_path_matches_diagonal_path():
    G_pert = G_ATT.copy()
    N_diag = HomogeneousNorm(G_ATT, P_ATT)
    N_gen = HomogeneousNorm(G_pert + np.triu(np.full((6, 6), 1e-300), 1), P_ATT)  # forces general path
    assert not N_gen.dilation.is_diagonal
    X = random_xi(10, 11, spread=1.0)
    np.testing.assert_allclose(N_gen.gradient(X), N_diag.gradient(X), rtol=1e-12)


def test_dilation_matrix_and_monotonicity():
    d = Dilation(G_ATT)
    np.testing.assert_allclose(d.matrix(0.7), scipy.linalg.expm(0.7 * G_ATT), rtol=1e-15)
    assert d.is_monotone(P_ATT)
    assert not d.is_monotone(np.eye(6) * -1)
    # G = diag(4 I, I) and a strongly coupled P: P > 0 but P G + G^T P indefinite
    d4 = Dilation(np.diag([4.0] * 3 + [1.0] * 3))
    bad = np.block([[I3, 0.28 * I3], [0.28 * I3, 0.1 * I3]])
    assert np.linalg.eigvalsh(bad)[0] > 0
    assert not d4.is_monotone(bad)


def test_invalid_parameters_raise():
    with pytest.raises(ValueError, match="anti-Hurwitz"):
        Dilation(-np.eye(6))
    with pytest.raises(ValueError, match="anti-Hurwitz"):
        Dilation(np.diag([1, 1, 0.0]))
    with pytest.raises(ValueError, match="square"):
        Dilation(np.ones((2, 3)))
    with pytest.raises(ValueError, match="positive definite"):
        HomogeneousNorm(G_ATT, -P_ATT)
    with pytest.raises(ValueError, match="symmetric"):
        HomogeneousNorm(G_ATT, P_ATT + np.triu(np.ones((6, 6)), 1) * 0.01)
    bad = np.block([[I3, 0.28 * I3], [0.28 * I3, 0.1 * I3]])
    with pytest.raises(ValueError, match="monotone"):
        HomogeneousNorm(np.diag([4.0] * 3 + [1.0] * 3), bad)
    with pytest.raises(ValueError, match="shape"):
        HomogeneousNorm(np.eye(3), P_ATT)


def test_invalid_inputs_raise(norm):
    with pytest.raises(ValueError, match="NaN"):
        norm(np.array([np.nan, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="NaN"):
        norm(np.array([np.inf, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="shape"):
        norm(np.zeros(5))
    with pytest.raises(ValueError, match="x = 0"):
        norm.project(np.zeros(6))
    with pytest.raises(ValueError, match="x = 0"):
        norm.gradient(np.zeros(6))
    with pytest.raises(TypeError):
        norm("abc")


def test_warm_start_extrapolates_smooth_sequences_and_holds_noisy_ones():
    from homatt.homogeneous import warm_start

    s = 0.3 - 1.6e-3 * np.arange(4) + 2e-6 * np.arange(4) ** 2  # a sampled smooth ln||xi||_d
    assert warm_start(s[2], s[1], s[0]) == pytest.approx(s[3], abs=1e-15)  # quadratic: exact to rounding
    assert warm_start(0.5, 0.4, 0.45) == 0.5  # second difference above the first: noise, hold
    assert warm_start(0.5, 0.4995, 0.52) == pytest.approx(0.5005)  # not smooth, but close: linear
    assert warm_start(0.5, math.nan, math.nan) == 0.5 and math.isnan(warm_start(math.nan, 0.5, 0.5))


def test_root_does_not_depend_on_the_warm_start(norm):
    """One caller's work array carried along a smooth sampled trajectory, a noisy one and a
    shuffled one (every branch of warm_start): the same norms as cold solves, to 4 ulp."""
    import numba

    from homatt.homogeneous import norm_solve

    @numba.njit
    def carried(T, X, work):
        y = np.empty(6)
        out = np.empty(X.shape[0])
        for k in range(X.shape[0]):
            out[k] = norm_solve(T, X[k], y, work)[1]
        return out

    t = np.arange(3000) * 1e-3
    smooth = np.stack([np.exp(-t) * np.cos(3 * t + a) * (1 + a) for a in range(6)], axis=1)
    rng = np.random.default_rng(4)
    noisy = smooth + 0.05 * rng.normal(size=smooth.shape)
    for X in (smooth, noisy, rng.permutation(smooth)):
        X = np.ascontiguousarray(X)
        warm = carried(norm.tables, X, np.full(32, np.nan))
        np.testing.assert_allclose(warm, norm(X), rtol=1e-15, atol=0.0)
