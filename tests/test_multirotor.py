"""The multirotor geometry (homatt.multirotor) and the rate-setpoint law
(homatt.controllers.rate_setpoint), against independent oracles: finite differences of the
thrust-attitude construction, a plain ODE solve of the rotation kinematics, the closed-form moment
limits of a symmetric X quadrotor, scipy's rotations; and the C library's port of both."""

import math
import shutil

import numpy as np
import pytest
import scipy.integrate
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from homatt.controllers.rate_setpoint import HomogeneousRateLaw
from homatt.integrations.c_export import CRateLaw, build_shared
from homatt.multirotor import allocation_matrix, moment_limits, thrust_attitude, tilt_priority_attitude


def _construct(a, psi):
    """The thrust attitude of Lee et al., written out (the oracle's own copy of eq. (4)-(6))."""
    b3 = a / np.linalg.norm(a)
    c1 = np.array([math.cos(psi), math.sin(psi), 0.0])
    b2 = np.cross(b3, c1)
    b2 /= np.linalg.norm(b2)
    return np.stack([np.cross(b2, b3), b2, b3], axis=1)


finite = st.floats(-3.0, 3.0)


@settings(max_examples=40, deadline=None)
@given(st.lists(finite, min_size=12, max_size=12))
def test_thrust_attitude_rates_are_the_derivatives_of_the_construction(v):
    """omega_d = vee(R_d^T dR_d/dt) and its derivative, by central differences of the construction
    along a(t) = a + jerk t + snap t^2/2, psi(t) likewise (step 1e-4 s: truncation ~1e-8)."""
    a = np.array(v[:3]) + [0.0, 0.0, 9.81]
    da, dda, (psi, dpsi, ddpsi) = np.array(v[3:6]), np.array(v[6:9]), v[9:]
    R, w, dw = thrust_attitude(a, da, dda, psi, dpsi, ddpsi)

    def Rt(t):
        return _construct(a + da * t + dda * t * t / 2, psi + dpsi * t + ddpsi * t * t / 2)

    h = 1e-4

    def rate(t):
        W = Rt(t).T @ (Rt(t + h) - Rt(t - h)) / (2 * h)
        return np.array([W[2, 1], W[0, 2], W[1, 0]])

    scale = 1.0 + np.abs(rate(0.0)).max()
    assert np.allclose(R, Rt(0.0), atol=1e-15)
    assert np.abs(w - rate(0.0)).max() <= 1e-7 * scale
    assert np.abs(dw - (rate(h) - rate(-h)) / (2 * h)).max() <= 1e-5 * scale ** 2


def test_thrust_attitude_batched_and_its_errors():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(4, 5, 3)) + [0, 0, 9.81]
    R, w, dw = thrust_attitude(a, yaw=0.3)
    assert R.shape == (4, 5, 3, 3) and w.shape == dw.shape == (4, 5, 3)
    assert np.allclose(R[2, 3], _construct(a[2, 3], 0.3), atol=1e-15)
    assert np.allclose(R[..., :, 2], a / np.linalg.norm(a, axis=-1, keepdims=True), atol=1e-15)
    with pytest.raises(ValueError, match="undefined at item 1"):
        thrust_attitude(np.array([[0, 0, 9.81], [0, 0, 0.0]]))
    with pytest.raises(ValueError, match="heading lies along"):
        thrust_attitude(np.array([1.0, 0, 0]), yaw=0.0)


def test_tilt_priority_keeps_the_thrust_axis_and_shares_the_yaw():
    rng = np.random.default_rng(1)
    R = Rotation.random(200, random_state=rng).as_matrix()
    Rd = Rotation.random(200, random_state=rng).as_matrix()
    for w in (0.0, 0.3, 1.0):
        Rw = tilt_priority_attitude(R, Rd, w)
        assert np.allclose(Rw[..., :, 2], Rd[..., :, 2], atol=1e-13)  # the desired thrust axis, always
        assert np.allclose(np.einsum("nji,njk->nik", Rw, Rw), np.eye(3), atol=1e-13)
    assert np.allclose(tilt_priority_attitude(R, Rd, 1.0), Rd, atol=1e-12)
    # the yaw shares: R_red^T R_w = Rz(w alpha) with R_red^T R_d = Rz(alpha)
    red = tilt_priority_attitude(R, Rd, 0.0)
    alpha = np.arctan2(np.einsum("nj,nj->n", red[..., :, 1], Rd[..., :, 0]),
                       np.einsum("nj,nj->n", red[..., :, 0], Rd[..., :, 0]))
    half = tilt_priority_attitude(R, Rd, 0.5)
    beta = np.arctan2(np.einsum("nj,nj->n", red[..., :, 1], half[..., :, 0]),
                      np.einsum("nj,nj->n", red[..., :, 0], half[..., :, 0]))
    assert np.allclose(beta, 0.5 * alpha, atol=1e-12)
    # the tilt-only reference is the shortest arc: R_red R^T rotates about an axis normal to b3
    axis = Rotation.from_matrix(np.einsum("nij,nkj->nik", red, R)).as_rotvec()
    assert np.abs(np.einsum("ni,ni->n", axis, R[..., :, 2])).max() < 1e-12
    # opposite thrust axes: the half turn about the body's x axis
    flip = tilt_priority_attitude(np.eye(3), Rotation.from_rotvec([math.pi, 0, 0]).as_matrix(), 0.0)
    assert np.allclose(flip, Rotation.from_rotvec([math.pi, 0, 0]).as_matrix(), atol=1e-12)
    with pytest.raises(ValueError, match="yaw_weight must lie in"):
        tilt_priority_attitude(R[0], Rd[0], 1.5)


def _segment_limits(B, lo, hi, T):
    """An oracle without linear programming: with the collective and two moments fixed, four rotor
    thrusts leave a segment f = f0 + s v (v spans the null space of those three rows); the moment
    about the free axis is affine in s, so its extremes are at the segment's ends inside the box.
    The limit in both signs is min(max M, -min M)."""
    out = []
    for axis in range(3):
        rows = B[[0] + [1 + j for j in range(3) if j != axis]]
        f0 = np.linalg.lstsq(rows, [T, 0.0, 0.0], rcond=None)[0]
        v = np.linalg.svd(rows)[2][-1]
        s_lo, s_hi = -np.inf, np.inf
        for i in range(4):
            if abs(v[i]) > 1e-15:
                a, b = sorted(((lo[i] - f0[i]) / v[i], (hi[i] - f0[i]) / v[i]))
                s_lo, s_hi = max(s_lo, a), min(s_hi, b)
        m = [B[1 + axis] @ (f0 + s * v) for s in (s_lo, s_hi)]
        out.append(min(max(m), -min(m)))
    return np.array(out)


@pytest.mark.parametrize("thrust_max", [[0.14375] * 4, [0.14375, 0.14375, 0.10, 0.14375], [0.12, 0.14375, 0.13, 0.09]])
def test_moment_limits_of_unequal_rotors_against_the_segment_oracle(thrust_max):
    """Rotors of unequal strength (a weaker one, the API accepts per-rotor limits): each axis's
    limit is the weaker sign's -- a planted one-sign solve (the positive moment only) gives a roll
    limit far above this oracle on the second case."""
    d, k, T = 0.043, 0.0339, 0.2943
    s = d / math.sqrt(2)
    pos = np.array([[s, s, 0], [s, -s, 0], [-s, -s, 0], [-s, s, 0]])
    B = allocation_matrix(pos, [1, -1, 1, -1], k)
    hi = np.array(thrust_max)
    expected = _segment_limits(B, np.zeros(4), hi, T)
    assert np.allclose(moment_limits(B, hi, T), expected, rtol=1e-9, atol=1e-15)


def test_moment_limits_of_a_symmetric_x_quadrotor():
    """Closed form for an X of arm d at hover thrust T, rotor thrust in [0, f]: rolling pairs give
    (d/sqrt 2) 2 (a - b) with a = min(f, T/2), b = T/2 - a; yaw pairs k 2 (a - b)."""
    d, k, f, T = 0.043, 0.0339, 0.14375, 0.2943
    s = d / math.sqrt(2)
    pos = np.array([[s, s, 0], [s, -s, 0], [-s, -s, 0], [-s, s, 0]])
    B = allocation_matrix(pos, [1, -1, 1, -1], k)
    a = min(f, T / 2)
    b = T / 2 - a
    expected = [s * 2 * (a - b), s * 2 * (a - b), k * 2 * (a - b)]
    assert np.allclose(moment_limits(B, f, T), expected, rtol=1e-9)
    with pytest.raises(ValueError, match="cannot give"):
        moment_limits(B, f, 5 * f)
    with pytest.raises(ValueError, match="rotor_directions"):
        allocation_matrix(pos, [1, 1, 0, -1], k)


@pytest.mark.parametrize("mu,limit", [(-0.2, math.inf), (-0.5, 2.0), (0.0, 1.5), (-1.0 / 3.0, 0.8)])
def test_rate_law_closes_the_angle_as_stated_with_an_ideal_rate_loop(mu, limit):
    """dR/dt = R hat(omega_sp) solved by DOP853 with a rotating reference
    (``R_d(t) = R_d0 Exp(t omega_d)``, body rate omega_d): |theta_e(t)| follows the closed
    form of HomogeneousRateLaw.time_to (d|theta|/dt = -min(k |theta|^(1+mu), w_max)) to 1e-7."""
    law = HomogeneousRateLaw(3.0, mu, limit)
    rng = np.random.default_rng(2)
    Rd0 = Rotation.random(random_state=rng).as_matrix()
    wd = np.array([0.4, -0.2, 0.3])  # body rate of the reference: R_d(t) = R_d0 Exp(t wd)
    theta0 = 2.5 * np.array([0.6, 0.0, 0.8])
    R0 = Rotation.from_rotvec(theta0).as_matrix() @ Rd0

    def Rd(t):
        return Rd0 @ Rotation.from_rotvec(t * wd).as_matrix()

    def f(t, y):
        R = y.reshape(3, 3)
        U, _, Vt = np.linalg.svd(R)  # the solver's trial stages leave SO(3) by its tolerance
        w = law.body_rate(U @ Vt, Rd(t), wd)
        return (R @ np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])).ravel()

    T = 0.9 * law.time_to(2.5) if mu < 0 else 2.0
    ts = np.linspace(0, T, 9)
    sol = scipy.integrate.solve_ivp(f, (0, T), R0.ravel(), method="DOP853", rtol=1e-11, atol=1e-12, t_eval=ts)
    angles = [np.linalg.norm(Rotation.from_matrix(sol.y[:, i].reshape(3, 3) @ Rd(t).T).as_rotvec())
              for i, t in enumerate(ts)]
    # the closed form, inverted: the angle at time t is where time_to(2.5, angle) = t
    predicted = [scipy.optimize.brentq(lambda a: law.time_to(2.5, a) - t, 1e-300, 2.5) if t > 0 else 2.5
                 for t in ts]
    assert np.allclose(angles, predicted, atol=1e-7)


def test_rate_law_homogeneity_limit_and_errors():
    law = HomogeneousRateLaw(2.0, -0.25)
    th = np.random.default_rng(3).normal(size=(50, 3)) * 0.3
    for lam in (0.1, 3.0):
        assert np.allclose(law.error_rate(lam * th), lam ** 0.75 * law.error_rate(th), rtol=1e-13)
    capped = HomogeneousRateLaw(2.0, -0.25, 0.5)
    assert np.linalg.norm(capped.error_rate(th * 10), axis=-1).max() <= 0.5 * (1 + 1e-15)
    assert capped.knee == pytest.approx((0.5 / 2.0) ** (1 / 0.75))
    assert np.array_equal(law.error_rate(np.zeros(3)), np.zeros(3))
    assert HomogeneousRateLaw(2.0, 0.0).time_to(1.0) == math.inf
    assert HomogeneousRateLaw(2.0, 0.0).time_to(1.0, 0.1) == pytest.approx(math.log(10) / 2)
    for bad, match in [(dict(gain=0.0), "gain"), (dict(gain=1.0, mu=0.5), "mu must lie"),
                       (dict(gain=1.0, rate_limit=-1.0), "rate_limit")]:
        with pytest.raises(ValueError, match=match):
            HomogeneousRateLaw(**bad)


CC = shutil.which("cc") or shutil.which("gcc")


@pytest.mark.skipif(CC is None, reason="no C compiler")  # CI machines have one
def test_c_rate_setpoint_equals_homatt(tmp_path):
    """homatt_rate_setpoint (double: 1e-12, float: 2e-5 relative) against HomogeneousRateLaw with
    tilt_priority_attitude, on random attitudes (scipy's quaternions), rates and yaw weights."""
    libs = {"double": build_shared(tmp_path), "float": build_shared(tmp_path, single=True)}
    rng = np.random.default_rng(4)
    q = Rotation.random(300, random_state=rng)
    qd = Rotation.random(300, random_state=rng)
    wd = rng.normal(size=(300, 3))
    for weight in (1.0, 0.4, 0.0):
        law = HomogeneousRateLaw(5.0, -0.2, 6.0)
        Rw = tilt_priority_attitude(q.as_matrix(), qd.as_matrix(), weight)
        expected = law.body_rate(q.as_matrix(), Rw, wd)
        for kind, tol in (("double", 1e-12), ("float", 2e-5)):
            c = CRateLaw(libs[kind], law, weight, single=kind == "float")
            got = np.array([c.rate_setpoint(q[i].as_quat(scalar_first=True), qd[i].as_quat(scalar_first=True),
                                            wd[i]) for i in range(300)], dtype=object)
            assert all(code == 0 for code in got[:, 0])
            out = np.stack(got[:, 1])
            assert np.abs(out - expected).max() <= tol * (1 + np.abs(expected).max()), (kind, weight)
    c = CRateLaw(libs["double"], HomogeneousRateLaw(5.0, -0.2), 1.0)
    assert c.rate_setpoint([1, 0, 0, 0], [1, 0, 0, 0.0], [math.nan, 0, 0])[0] == -1
    assert c.rate_setpoint([2, 0, 0, 0], [1, 0, 0, 0.0], [0, 0, 0])[0] == -2
    c.params.mu = 0.5
    assert c.rate_setpoint([1, 0, 0, 0], [1, 0, 0, 0.0], [0, 0, 0])[0] == -3


@pytest.mark.skipif(CC is None, reason="no C compiler")
def test_c_and_python_turn_the_same_way_at_exactly_a_half_turn(tmp_path):
    """R R_d^T a half turn (theta and -theta are one rotation): homatt_rate_setpoint and
    homatt_torque take Log by the package's own route (the matrices of the quaternions, R R_d^T,
    the largest-pivot quaternion), so they pick the same theta_e as HomogeneousRateLaw and
    AttitudeTracker on 100 random half turns; by a quaternion product they disagreed on 14-20."""
    import homatt
    from homatt import so3
    from homatt.experiments import constants as C
    from homatt.integrations.c_export import CParams
    lib = build_shared(tmp_path)
    rng = np.random.default_rng(7)
    q = Rotation.random(100, random_state=rng)
    e = rng.normal(size=(100, 3))
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    qd = Rotation.from_rotvec(-math.pi * e) * q
    Q, QD = q.as_quat(scalar_first=True), qd.as_quat(scalar_first=True)
    R, Rd = so3.quaternion_to_matrix(Q, scalar_first=True), so3.quaternion_to_matrix(QD, scalar_first=True)
    assert np.allclose(np.linalg.norm(so3.log(np.einsum("nij,nkj->nik", R, Rd)), axis=1), math.pi, atol=1e-7)
    law = HomogeneousRateLaw(5.0, -0.2, 6.0)
    expected = law.body_rate(R, tilt_priority_attitude(R, Rd, 1.0), np.zeros((100, 3)))
    c = CRateLaw(lib, law, 1.0)
    got = np.array([c.rate_setpoint(Q[i], QD[i], np.zeros(3))[1] for i in range(100)])
    assert np.abs(got - expected).max() <= 1e-12 * (1 + np.abs(expected).max())
    design = homatt.design_attitude(-1 / 3, 2.0 * np.eye(3), 3.0)
    cp = CParams(lib, design, C.INERTIA)
    for i in range(100):
        tr = homatt.AttitudeTracker(homatt.HomogeneousController(design), C.INERTIA, homatt.ConstantAttitude(Rd[i]))
        M = tr(0.0, R[i], np.zeros(3))
        code, Mc = cp.torque(Q[i], np.zeros(3), QD[i], np.zeros(3), np.zeros(3))
        assert code == 0 and np.abs(Mc - M).max() <= 1e-12 * (1 + np.abs(M).max()), i


def test_attitude_first_mixing_against_a_linear_program():
    """mix_attitude_first on a quad with a weaker rotor and an x500-like one: the result is always
    realisable (every rotor thrust in range); it keeps the whole moment exactly when a linear
    program over the rotor thrusts finds some collective that gives it; otherwise the LP confirms
    the full yaw does not fit and the roll and pitch are kept whole whenever they fit with yaw 0;
    the collective is the one asked for when that fits, else the nearest that does."""
    import scipy.optimize
    from homatt.multirotor import allocation_matrix, mix_attitude_first

    r = 0.174
    B = allocation_matrix([[r, -r, 0], [-r, r, 0], [r, r, 0], [-r, -r, 0]], [1, 1, -1, -1], 0.016)
    rng = np.random.default_rng(5)
    for hi in (np.full(4, 8.55), np.array([8.55, 8.55, 6.0, 8.55])):
        for _ in range(200):
            M = rng.normal(size=3) * np.array([1.5, 1.5, 0.15])
            T = rng.uniform(-5.0, 40.0)
            T_out, *M_out = mix_attitude_first(B, hi, T, M)
            f = np.linalg.solve(B, np.concatenate([[T_out], M_out]))
            assert (f >= -1e-9).all() and (f <= hi + 1e-9).all()

            def fits(moment):
                res = scipy.optimize.linprog(np.zeros(4), A_eq=B[1:], b_eq=moment, bounds=list(zip(np.zeros(4), hi)),
                                             method="highs")
                return res.status == 0
            if fits(M):
                np.testing.assert_allclose(M_out, M, rtol=1e-12, atol=1e-12)
                # the collective asked for, or the nearest one that gives the moment
                lo_T = scipy.optimize.linprog(B[0], A_eq=B[1:], b_eq=M, bounds=list(zip(np.zeros(4), hi)), method="highs")
                hi_T = scipy.optimize.linprog(-B[0], A_eq=B[1:], b_eq=M, bounds=list(zip(np.zeros(4), hi)), method="highs")
                assert T_out == pytest.approx(min(max(T, lo_T.fun), -hi_T.fun), abs=1e-7)
            else:
                assert abs(M_out[2]) < abs(M[2])
                if fits(np.array([M[0], M[1], 0.0])):
                    np.testing.assert_allclose(M_out[:2], M[:2], rtol=1e-12, atol=1e-12)
                    assert fits(np.array(M_out))


@pytest.mark.skipif(CC is None or shutil.which("make") is None, reason="no C compiler or make")
def test_export_c_rate_law_writes_its_params_and_make_test_passes(tmp_path, capsys):
    """homatt export-c --rate-law GAIN,MU,LIMIT [--yaw-weight W]: homatt_params.h holds
    HOMATT_RATE_PARAMS with those numbers, make test replays homatt's setpoints (double and float),
    and a torque-law option beside it is one line, exit 2."""
    import subprocess
    from homatt.cli import main
    for extra, name in (([], "d"), (["--float32"], "f")):
        out = tmp_path / name
        assert main(["export-c", "--rate-law", "5,-0.2,6", "--yaw-weight", "0.4", "--out", str(out)] + extra) == 0
        params = (out / "homatt_params.h").read_text()
        assert "#define HOMATT_RATE 1" in params and "HOMATT_RATE_PARAMS" in params and "0.4" in params
        proc = subprocess.run(["make", "-C", str(out), "test"], capture_output=True, text=True)
        assert proc.returncode == 0 and " 0 failed" in proc.stdout, proc.stdout + proc.stderr
        assert "homatt_rate_setpoint" in (out / "README.md").read_text()
    capsys.readouterr()
    assert main(["export-c", "--rate-law", "5,-0.2", "--inertia", "1,2,3", "--out", str(tmp_path / "x")]) == 2
    assert "takes no --inertia" in capsys.readouterr().err


@pytest.mark.skipif(CC is None, reason="no C compiler")
def test_px4_per_axis_gains_limits_and_yaw_feed_forward_in_python_and_c(tmp_path):
    """HomogeneousRateLaw.from_px4 (MC_ROLL_P ... MC_YAWRATE_MAX): per-axis gains on the error in the
    reference's body axes, equal gains giving the isotropic law; the per-axis limits clip the setpoint
    with the feed-forward inside them; the yaw-rate feed-forward is yaw_rate R^T e3.  The C library
    (homatt_rate_setpoint_yaw) equals it to 1e-12 on random attitudes, rates and yaw weights; an
    export of it passes make test."""
    import subprocess
    from homatt.integrations.c_export import export_c
    px4 = {"MC_ROLL_P": 6.5, "MC_PITCH_P": 6.0, "MC_YAW_P": 2.8, "MC_ROLLRATE_MAX": 220.0,
           "MC_PITCHRATE_MAX": 200.0, "MC_YAWRATE_MAX": 60.0}
    law = HomogeneousRateLaw.from_px4(px4, mu=-0.1)
    np.testing.assert_array_equal(law.axis_gains, [6.5, 6.0, 2.8])
    np.testing.assert_allclose(law.axis_rate_limits, np.radians([220.0, 200.0, 60.0]), rtol=1e-15)
    rng = np.random.default_rng(8)
    q, qd = Rotation.random(200, random_state=rng), Rotation.random(200, random_state=rng)
    R, Rd, wd = q.as_matrix(), qd.as_matrix(), rng.normal(size=(200, 3)) * 0.5
    iso = HomogeneousRateLaw(4.0, -0.2, 6.0)
    np.testing.assert_allclose(HomogeneousRateLaw(4.0, -0.2, 6.0, axis_gains=[4.0] * 3).body_rate(R, Rd, wd),
                               iso.body_rate(R, Rd, wd), rtol=0, atol=1e-13)
    # an independent evaluation: theta_b = R_d^T Log(R R_d^T), v_b = -|theta|^mu K theta_b, then clip
    theta = Rotation.from_matrix(np.einsum("nij,nkj->nik", R, Rd)).as_rotvec()
    tb = np.einsum("nji,nj->ni", Rd, theta)
    v = -np.linalg.norm(theta, axis=1, keepdims=True) ** -0.1 * law.axis_gains * tb
    expected = np.clip(wd + v + 0.7 * R[:, 2, :], -law.axis_rate_limits, law.axis_rate_limits)
    got = law.body_rate(R, Rd, wd, yaw_rate=0.7)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert (np.abs(got[:, 2]) <= law.axis_rate_limits[2] + 1e-15).all() and (np.abs(got[:, 2]) == law.axis_rate_limits[2]).any()
    with pytest.raises(ValueError, match="per-axis"):
        law.time_to(1.0, 0.1)
    with pytest.raises(ValueError, match="missing MC_YAW_P"):
        HomogeneousRateLaw.from_px4({k: v for k, v in px4.items() if k != "MC_YAW_P"})
    with pytest.raises(ValueError, match="axis_gains must be 3 numbers"):
        HomogeneousRateLaw(4.0, axis_gains=[1.0, 0.0, 1.0])
    lib = build_shared(tmp_path)
    for weight in (1.0, 0.4):
        Rw = tilt_priority_attitude(R, Rd, weight)
        for y in (None, 0.7):
            want = law.body_rate(R, Rw, wd, yaw_rate=0.0 if y is None else y)
            c = CRateLaw(lib, law, weight)
            got = np.array([c.rate_setpoint(q[i].as_quat(scalar_first=True), qd[i].as_quat(scalar_first=True), wd[i],
                                            y)[1] for i in range(200)])
            assert np.abs(got - want).max() <= 1e-12 * (1 + np.abs(want).max()), (weight, y)
    out = export_c(law, tmp_path / "px4", yaw_weight=0.5)
    proc = subprocess.run(["make", "-C", str(out), "test"], capture_output=True, text=True)
    assert proc.returncode == 0 and " 0 failed" in proc.stdout, proc.stdout + proc.stderr


def test_attitude_first_mixing_keeps_the_largest_share_of_a_huge_moment():
    """A moment of 1e13 N m is cut to the largest roll the rotors give (the share in closed form),
    not to zero; a NaN collective is refused naming it."""
    from homatt.multirotor import allocation_matrix, mix_attitude_first
    r = 0.174
    B = allocation_matrix([[r, -r, 0], [-r, r, 0], [r, r, 0], [-r, -r, 0]], [1, 1, -1, -1], 0.016)
    big = mix_attitude_first(B, 8.549, 19.62, [1e13, 0.0, 0.0])
    usual = mix_attitude_first(B, 8.549, 19.62, [1e3, 0.0, 0.0])
    np.testing.assert_allclose(big, usual, rtol=1e-9)
    assert big[1] == pytest.approx(2 * r * 8.549, rel=1e-9)  # two rotors at full thrust, two at zero
    with pytest.raises(ValueError, match="thrust must be finite"):
        mix_attitude_first(B, 8.549, float("nan"), [1.0, 0.0, 0.0])
