"""SO(3) maps: agreement with scipy, identities, accuracy near 0 and pi, validation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from homatt import so3

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
vec3 = arrays(np.float64, 3, elements=finite)


def random_vectors(n, seed=0, max_angle=np.pi):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * rng.uniform(0, max_angle, size=(n, 1))


def test_hat_vee_roundtrip_and_cross_product():
    x = random_vectors(50)
    y = random_vectors(50, seed=1)
    np.testing.assert_allclose(so3.vee(so3.hat(x)), x, atol=0)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", so3.hat(x), y), np.cross(x, y), atol=1e-15)


def test_exp_matches_scipy_batched():
    x = random_vectors(500).reshape(10, 50, 3)
    R = so3.exp(x)
    assert R.shape == (10, 50, 3, 3)
    ref = Rotation.from_rotvec(x.reshape(-1, 3)).as_matrix().reshape(R.shape)
    np.testing.assert_allclose(R, ref, atol=1e-15)


def test_log_matches_scipy_and_inverts_exp():
    x = random_vectors(2000, seed=3)
    R = Rotation.from_rotvec(x).as_matrix()
    th = so3.log(R)
    np.testing.assert_allclose(th, x, atol=2e-15)
    np.testing.assert_allclose(th, Rotation.from_matrix(R).as_rotvec(), atol=1e-14)
    np.testing.assert_allclose(so3.exp(th), R, atol=1e-15)


@pytest.mark.parametrize("delta", [1e-6, 1e-9, 1e-12, 1e-14])
def test_log_accurate_just_below_pi(delta):
    rng = np.random.default_rng(7)
    axis = rng.normal(size=(200, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    x = axis * (np.pi - delta)
    th = so3.log(so3.exp(x))
    # sign ambiguity only at exactly pi: below pi the vector itself is recovered
    assert np.abs(th - x).max() < 4e-15
    assert np.all(np.linalg.norm(th, axis=1) <= np.pi)


def test_log_exactly_pi_is_deterministic_and_valid():
    for axis in np.eye(3).tolist() + [[1, 1, 0], [0.3, -0.5, 0.81], [-1, 0, 0]]:
        n = np.array(axis, float) / np.linalg.norm(axis)
        R = 2 * np.outer(n, n) - np.eye(3)  # rotation by exactly pi about n
        th = so3.log(R)
        assert abs(np.linalg.norm(th) - np.pi) < 1e-15
        np.testing.assert_allclose(so3.exp(th), R, atol=1e-15)
        # documented rule: largest-magnitude component positive
        assert th[np.argmax(np.abs(th))] > 0
        np.testing.assert_array_equal(so3.log(R), th)


@pytest.mark.parametrize("angle", [1e-300, 1e-200, 1e-100, 1e-30, 1e-16, 1e-8, 1e-4, 3e-3, 1e-2, 0.3])
def test_log_small_angle_relative_accuracy(angle):
    rng = np.random.default_rng(11)
    axis = rng.normal(size=(50, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    x = axis * angle
    th = so3.log(so3.exp(x))
    rel = so3.rotation_angle((th - x) / angle)  # scale first: squares of 1e-300 underflow
    assert rel.max() < 1e-15
    assert np.all(so3.rotation_angle(th) > 0)


def test_log_of_identity_is_zero():
    np.testing.assert_array_equal(so3.log(np.eye(3)), np.zeros(3))


@given(vec3)
@settings(max_examples=300, deadline=None)
def test_exp_log_property(x):
    R = so3.exp(x)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert abs(np.linalg.det(R) - 1) < 1e-14
    th = so3.log(R)
    assert np.linalg.norm(th) <= np.pi + 1e-15
    np.testing.assert_allclose(so3.exp(th), R, atol=1e-14)


@given(vec3)
@settings(max_examples=200, deadline=None)
def test_right_jacobian_times_inverse_is_identity(x):
    t = np.linalg.norm(x)
    if t > np.pi:  # J_r^{-1} is used on the ball |theta| <= pi
        x = x * (np.pi / t)
    np.testing.assert_allclose(so3.right_jacobian(x) @ so3.right_jacobian_inv(x), np.eye(3), atol=1e-13)


def test_scalar_jr_inv_times_equals_the_matrix():
    """``so3.jr_inv_times`` (the scalar kernel of RKMK4's stages and of u_1) against
    ``right_jacobian_inv(s) @ w``, itself checked against the inverse of ``right_jacobian``."""
    rng = np.random.default_rng(11)
    s = rng.normal(size=(300, 3))
    s *= (np.concatenate([rng.uniform(0, 1e-3, 100), rng.uniform(0, 0.3, 100), rng.uniform(0, 3.1, 100)])
          / np.linalg.norm(s, axis=1))[:, None]
    w = rng.normal(size=(300, 3))
    want = np.einsum("kab,kb->ka", so3.right_jacobian_inv(s), w)
    got = np.array([so3.jr_inv_times(*a, *b) for a, b in zip(s, w)])
    assert np.abs(got - want).max() < 1e-14 * np.abs(want).max()


def test_right_jacobian_inv_finite_and_accurate_on_closed_ball():
    t = np.concatenate([[0.0, 1e-300, 1e-10, 1e-3, 1e-2, 0.5, 3.0], np.pi - np.logspace(-16, -1, 16), [np.pi]])
    x = np.stack([np.zeros_like(t), np.zeros_like(t), t], axis=-1)
    Ji = so3.right_jacobian_inv(x)
    assert np.all(np.isfinite(Ji))
    # reference: inverse of J_r computed by numpy
    np.testing.assert_allclose(Ji, np.linalg.inv(so3.right_jacobian(x)), atol=1e-13)
    # coefficient at pi is 1/pi^2 exactly in exact arithmetic
    c = so3.jr_inv_coefficient(np.pi)
    assert abs(c - 1 / np.pi**2) < 1e-16


def test_right_jacobian_series_branch_is_continuous():
    for edge, fs in [
        (so3.SMALL_ANGLE, (so3.sinc,)),
        (so3.CANCELLATION_ANGLE, (so3.t_minus_sin_over_t3, so3.jr_inv_coefficient)),
    ]:
        for f in fs:
            a, b = f(edge * (1 - 1e-12)), f(edge * (1 + 1e-12))
            assert abs(a - b) < 1e-13 * abs(a)


def test_right_jacobian_kinematics_finite_difference():
    """d/dt Log(Exp(theta) Exp(h omega)) at h = 0 equals J_r^{-1}(theta) omega."""
    rng = np.random.default_rng(5)
    theta = random_vectors(20, seed=5, max_angle=3.0)
    omega = rng.normal(size=(20, 3))
    h = 1e-6
    plus = so3.log(so3.exp(theta) @ so3.exp(h * omega))
    minus = so3.log(so3.exp(theta) @ so3.exp(-h * omega))
    fd = (plus - minus) / (2 * h)
    expected = np.einsum("kij,kj->ki", so3.right_jacobian_inv(theta), omega)
    np.testing.assert_allclose(fd, expected, atol=1e-7)


def test_quaternion_and_scipy_conversions():
    x = random_vectors(100, seed=9)
    rot = Rotation.from_rotvec(x)
    R = so3.from_scipy(rot)
    np.testing.assert_allclose(so3.quaternion_to_matrix(rot.as_quat(), order="xyzw"), R, atol=1e-15)
    q = so3.matrix_to_quaternion(R, order="xyzw")
    ref = rot.as_quat()
    ref = np.where(ref[:, 3:] < 0, -ref, ref)
    np.testing.assert_allclose(q, ref, atol=1e-15)
    wxyz = so3.matrix_to_quaternion(R, order="wxyz")
    np.testing.assert_array_equal(wxyz, so3.matrix_to_quaternion(R, scalar_first=True))
    np.testing.assert_allclose(wxyz, np.roll(ref, 1, axis=-1), atol=1e-15)
    np.testing.assert_allclose(so3.quaternion_to_matrix(wxyz, order="wxyz"), R, atol=1e-15)
    np.testing.assert_allclose(so3.to_scipy(R).as_matrix(), R, atol=1e-15)


def test_the_quaternion_order_is_explicit():
    """Without an order: scipy's (x, y, z, w) with a FutureWarning; a wrong or contradicting order
    is refused naming both."""
    R = so3.exp(np.array([0.3, -0.2, 0.1]))
    with pytest.warns(FutureWarning, match="give the quaternion order"):
        q = so3.matrix_to_quaternion(R)
    np.testing.assert_array_equal(q, so3.matrix_to_quaternion(R, order="xyzw"))
    with pytest.warns(FutureWarning, match="give the quaternion order"):
        so3.quaternion_to_matrix(q)
    with pytest.raises(ValueError, match="order must be 'wxyz'"):
        so3.matrix_to_quaternion(R, order="wxzy")
    with pytest.raises(ValueError, match="disagree"):
        so3.quaternion_to_matrix(q, order="xyzw", scalar_first=True)


def test_validation_errors():
    with pytest.raises(ValueError, match="shape"):
        so3.log(np.eye(2))
    with pytest.raises(ValueError, match="NaN"):
        so3.log(np.full((3, 3), np.nan))
    with pytest.raises(ValueError, match="not a rotation"):
        so3.log(np.diag([1.0, 1.0, -1.0]))  # reflection
    with pytest.raises(ValueError, match="not a rotation"):
        so3.log(2 * np.eye(3))
    with pytest.raises(TypeError):
        so3.log("eye")
    with pytest.raises(ValueError, match="zero quaternion"):
        so3.quaternion_to_matrix(np.zeros(4), order="wxyz")
    with pytest.raises(TypeError):
        so3.from_scipy(np.eye(3))


def test_small_defect_is_reorthonormalised():
    R = so3.exp(np.array([0.3, -0.2, 0.1]))
    noisy = R + 1e-8 * np.random.default_rng(0).normal(size=(3, 3))
    fixed = so3.validate_rotation(noisy)
    np.testing.assert_allclose(fixed.T @ fixed, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(fixed, R, atol=1e-7)


@pytest.mark.parametrize("old, new", [("matrix_of_quaternion", "quaternion_to_matrix_into"),
                                      ("matrix_of_mrp", "mrp_to_matrix_into"), ("mrp_of_matrix_into", "matrix_to_mrp_into"),
                                      ("quaternion_of", "matrix_to_quaternion_parts"),
                                      ("quaternion_of_unnormalised", "matrix_to_quaternion_parts_unnormalised")])
def test_the_kernels_former_names_warn_and_give_the_renamed_kernel(old, new):
    import warnings

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        kernel = getattr(so3, old)
    assert kernel is getattr(so3, new)
    assert [w.category for w in seen] == [FutureWarning] and new in str(seen[0].message)
    with pytest.raises(AttributeError, match="no attribute"):
        so3.matrix_of_nothing
