"""Property-based tests (hypothesis) over the public API.

For random valid inputs the documented identities hold; for random invalid inputs (NaN, inf,
wrong shapes, wrong types, out-of-range numbers, non-rotations) a ValueError or TypeError is
raised and nothing else.  The boundary probe (tests/boundary_probe.py) adds the hand-picked cases.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import homatt
from homatt import so3
from homatt.experiments import constants as C

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
reals = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
vec3 = arrays(np.float64, 3, elements=reals)
vec6 = arrays(np.float64, 6, elements=st.floats(-50, 50, allow_nan=False, allow_infinity=False))
angles = st.floats(0.0, np.pi * (1 - 1e-9))
unit = arrays(np.float64, 3, elements=st.floats(-1, 1)).filter(lambda v: np.linalg.norm(v) > 1e-3).map(
    lambda v: v / np.linalg.norm(v))


@pytest.fixture(scope="module")
def design():
    return homatt.design_attitude(C.MU, C.K1, C.K2, C.EPSILON)


# ------------------------------------------------------------------------- identities
@given(unit, angles)
@FAST
def test_log_inverts_exp_inside_the_ball(n, t):
    x = n * t
    np.testing.assert_allclose(so3.log(so3.exp(x)), x, atol=4e-15 * max(1.0, t))


@given(vec3)
@FAST
def test_exp_is_a_rotation_and_exp_log_exp(x):
    R = so3.exp(x)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert abs(np.linalg.det(R) - 1.0) < 1e-13
    np.testing.assert_allclose(so3.exp(so3.log(R)), R, atol=1e-14)


@given(vec3, vec3)
@FAST
def test_hat_is_the_cross_product_and_vee_inverts_it(x, y):
    np.testing.assert_allclose(so3.hat(x) @ y, np.cross(x, y), rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(so3.vee(so3.hat(x)), x)


@given(unit, st.floats(0.0, 3.0))
@FAST
def test_right_jacobian_times_its_inverse(n, t):
    x = n * t
    np.testing.assert_allclose(so3.right_jacobian(x) @ so3.right_jacobian_inv(x), np.eye(3), atol=1e-13)


@given(vec6.filter(lambda v: np.abs(v).max() > 1e-6), st.floats(-20, 20))
@FAST
def test_norm_is_homogeneous(design, xi, s):
    """||d(s) x||_d = e^s ||x||_d (Definition 1)."""
    r = design.norm(xi)
    np.testing.assert_allclose(design.norm(design.norm.dilate(s, xi)), np.exp(s) * r, rtol=1e-12)


@given(vec6.filter(lambda v: np.abs(v).max() > 1e-6))
@FAST
def test_projection_is_on_the_unit_sphere_and_gradient_matches_differences(design, xi):
    y = design.norm.project(xi)
    assert abs(y @ design.P @ y - 1.0) < 1e-12
    g = design.norm.gradient(xi)
    h = 1e-6 * np.abs(xi).max()  # relative: the norm is not smooth on the scale of |xi| near 0
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        fd = (design.norm(xi + e) - design.norm(xi - e)) / (2 * h)
        assert abs(fd - g[i]) <= 1e-5 * max(1.0, np.abs(g).max())


@given(st.floats(-1.0, 0.95), st.floats(0.5, 50), st.floats(0.5, 20), vec6, st.floats(-3, 3))
@FAST
def test_u_hom_is_homogeneous_of_degree_mu(mu, k1, k2, xi, s):
    """u(d(s) xi) = e^{(1 + mu) s} u(xi) for every admissible design (Theorem 3)."""
    d = homatt.design_attitude(mu, k1, k2)
    u = homatt.HomogeneousController(d)
    lhs = u(d.norm.dilate(s, xi))
    rhs = np.exp((1 + mu) * s) * u(xi)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(rhs).max()))


@given(st.floats(-1.0, 0.95), st.floats(0.5, 50), st.floats(0.5, 20))
@FAST
def test_every_admissible_design_has_a_positive_rate(mu, k1, k2):
    d = homatt.design_attitude(mu, k1, k2)
    assert 0 < d.epsilon < min(d.epsilon_mu, d.epsilon_tilde) and d.rho > 0
    assert homatt.Dilation(d.G_d).is_monotone(d.P)


@given(arrays(np.float64, 3, elements=st.floats(-3, 3)), vec3, vec3, vec3, vec3)
@FAST
def test_torque_law_makes_domega_e_equal_u(theta_d, w, w_d, dw_d, u):
    """Proof of Theorem 3: with M of eq. (23), d omega_e/dt = u exactly."""
    R_d = so3.exp(theta_d)
    M = homatt.torque_law(u, R_d, w, w_d, dw_d, C.INERTIA)
    dw = homatt.RigidBody(C.INERTIA).angular_acceleration(w, M)
    dwe = R_d @ (np.cross(w_d, w - w_d) + dw - dw_d)
    np.testing.assert_allclose(dwe, u, atol=1e-9 * max(1.0, np.abs(u).max(), np.abs(w).max() ** 2))


@given(arrays(np.float64, 3, elements=st.floats(-3, 3)), arrays(np.float64, 3, elements=st.floats(-5, 5)))
@settings(max_examples=10, deadline=None)
def test_lyapunov_function_never_increases_along_a_run(design, theta0, omega0):
    """Theorem 3 along simulated trajectories from random initial errors (1 ms hold), above the
    error floor the hold leaves (~1e-7; below it the sampled loop chatters): the run stops at
    |xi| < 1e-5, as ``homatt verify`` does."""
    res = homatt.simulate_batch(homatt.HomogeneousController(design), C.INERTIA, homatt.ConstantAttitude(),
                                so3.exp(theta0)[None], omega0[None], 10.0, saveat=homatt.SaveAt.summary(), stop_tolerance=1e-5)
    assert np.isfinite(res.summary.converged_time[0])
    assert res.summary.max_norm_increase[0] <= 1e-9
    assert res.summary.max_jump_ratio[0] <= 1.0


# ------------------------------------------------------------------- invalid inputs
def _is_number_text(text: str) -> bool:
    try:
        homatt.design.parse_number(text, "x")
    except (ValueError, TypeError):
        return False
    return True


# strings such as "12" or "-1/3" are numbers for the design parameters (the paper writes fractions)
bad_text = st.text(max_size=3).filter(lambda s: not _is_number_text(s))
bad_numbers = st.one_of(st.just(np.nan), st.just(np.inf), st.just(-np.inf), bad_text, st.none(),
                        st.just(1j), st.lists(st.integers(), max_size=2))
bad_arrays = st.one_of(
    arrays(np.float64, st.integers(0, 5), elements=st.floats(allow_nan=True, allow_infinity=True)).filter(
        lambda a: a.shape != (3,) or not np.isfinite(a).all()),
    arrays(np.float64, (3,), elements=st.floats(allow_nan=True, allow_infinity=True)).filter(lambda a: not np.isfinite(a).all()),
    st.text(max_size=4), st.none(), st.just(np.array([1j, 0, 0])), st.just(np.zeros((2, 2))),
)


def _clear_error(fn, *args, **kw):
    with pytest.raises((ValueError, TypeError)):
        fn(*args, **kw)


@given(bad_arrays)
@FAST
def test_vector_functions_reject_garbage(value):
    for fn in (so3.exp, so3.right_jacobian, so3.right_jacobian_inv, so3.hat):
        _clear_error(fn, value)


@given(st.one_of(arrays(np.float64, (3, 3), elements=st.floats(-2, 2)).filter(
    lambda R: np.abs(R.T @ R - np.eye(3)).max() > 1e-3), bad_arrays))
@FAST
def test_rotation_functions_reject_non_rotations(R):
    for fn in (so3.log, lambda R: so3.matrix_to_quaternion(R, order="xyzw"), so3.validate_rotation):
        _clear_error(fn, R)


@given(bad_numbers)
@FAST
def test_design_rejects_bad_numbers(value):
    _clear_error(homatt.design_attitude, value, 12, 6)
    _clear_error(homatt.design_attitude, -1 / 3, value, 6)
    _clear_error(homatt.design_attitude, -1 / 3, 12, value)
    if value is not None:  # epsilon=None: homatt chooses epsilon (documented)
        _clear_error(homatt.design_attitude, -1 / 3, 12, 6, value)


@given(st.floats(allow_nan=False).filter(lambda m: not (-1.0 <= m < 1.0)))
@FAST
def test_design_rejects_degrees_out_of_range(mu):
    _clear_error(homatt.design_attitude, mu, 12, 6)


@given(bad_arrays)
@FAST
def test_controllers_and_norm_reject_garbage_errors(design, value):
    for fn in (homatt.HomogeneousController(design), homatt.LinearPD(), homatt.ShiFiniteTime(), design.norm):
        _clear_error(fn, value)


@given(bad_numbers, st.sampled_from(["dt", "t_final", "control_period", "stop_tolerance"]))
@settings(max_examples=25, deadline=None)
def test_simulate_rejects_bad_times(value, name):
    assume(not (value is None and name in ("control_period", "stop_tolerance")))  # None: documented defaults
    args = dict(controller=homatt.LinearPD(), inertia=C.INERTIA, reference=homatt.ConstantAttitude(), R0=np.eye(3),
                omega0=np.zeros(3), t_final=0.01)
    fn = homatt.simulate_batch if name == "stop_tolerance" else homatt.simulate
    if fn is homatt.simulate_batch:
        args.update(R0=np.eye(3)[None], omega0=np.zeros((1, 3)))
    args[name] = value
    _clear_error(fn, **args)


@given(bad_numbers)
@FAST
def test_noise_and_disturbances_reject_bad_amplitudes(value):
    assume(not isinstance(value, list) or value)
    _clear_error(homatt.MeasurementNoise, value, 0.05)
    _clear_error(homatt.RandomTorque, value)
