"""The C99 flight library against homatt: strict-warning builds, sanitizers, no libc beyond <math.h>,
10^5 states against AttitudeTracker, the closed loop driven by the C law, bad input, make test of
an export (issue 19).  Rotations for the homatt side come from scipy, not from the C code's own
quaternion conversion."""

import math
import shutil
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import homatt
from homatt.experiments import constants as C
from homatt.integrations.c_export import CParams, build_shared, export_c

CC = shutil.which("cc") or shutil.which("gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")  # CI machines have one
DESIGN = homatt.design_attitude(C.MU, C.K1, C.K2, C.EPSILON)
N = 100_000


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    out = tmp_path_factory.mktemp("flight")
    return {"double": build_shared(out), "float": build_shared(out, single=True)}


def _states(rng, n):
    """q, omega, q_d, omega_d, domega_d: random; |theta_e| within 1e-9 of pi; |xi| ~ 1e-12;
    fast bodies; q_d = -q (the same attitude)."""
    q_d = Rotation.random(n, random_state=rng).as_quat(scalar_first=True)
    k = n // 10
    theta = rng.normal(size=(n, 3))
    theta /= np.linalg.norm(theta, axis=1, keepdims=True)
    mag = np.pi * rng.random(n) ** (1 / 3)
    mag[:k] = np.pi - 10.0 ** rng.uniform(-12, -9, k)           # near pi
    mag[k:2 * k] = 10.0 ** rng.uniform(-13, -11, k)            # tiny errors
    q_e = Rotation.from_rotvec(theta * mag[:, None]).as_quat(scalar_first=True)
    R_d = Rotation.from_quat(q_d, scalar_first=True)
    q = (Rotation.from_quat(q_e, scalar_first=True) * R_d).as_quat(scalar_first=True)
    q[2 * k:3 * k] = -q_d[2 * k:3 * k]                          # antipodal quaternions
    w_d = rng.normal(size=(n, 3))
    w_e = rng.normal(size=(n, 3))
    w_e[k:2 * k] *= 1e-12
    w_e[3 * k:4 * k] *= 50.0                                    # large rates
    w = w_d + R_d.inv().apply(w_e)
    w[2 * k:3 * k] = w_d[2 * k:3 * k]
    return q, w, q_d, w_d, rng.normal(size=(n, 3)) * 0.3


def test_strict_builds_no_libc_and_sanitized_comparison(tmp_path, libs):
    """-std=c99 -pedantic -Wall -Wextra -Werror -Wconversion -Wdouble-promotion -Wshadow in both real
    types (build_shared uses them); nm shows only <math.h> symbols; an address/UB-sanitized build
    gives the same torques as the plain one on 2000 states."""
    for lib in libs.values():
        undefined = subprocess.run(["nm", "-u", str(lib)], capture_output=True, text=True).stdout
        names = {line.split()[-1].split("@")[0] for line in undefined.splitlines() if line.strip()}
        assert not names & {"malloc", "free", "calloc", "realloc", "printf", "fprintf", "puts"}, names
        assert names <= {"atan2", "atan2f", "exp", "expf", "log", "logf", "sqrt", "sqrtf", "tan", "tanf", "hypot", "hypotf",
                         "cos", "cosf", "sin", "sinf", "sincos", "sincosf",
                         "__cxa_finalize",
                         "_ITM_deregisterTMCloneTable", "_ITM_registerTMCloneTable", "__gmon_start__"}, names
    export = export_c(DESIGN, tmp_path / "asan", C.INERTIA, 0.5, cases=2000)
    proc = subprocess.run(["make", "-s", "-C", str(export), "test",
                           "CFLAGS=-std=c99 -pedantic -Wall -Wextra -Werror -O1 -g -fsanitize=address,undefined "
                           "-fno-sanitize-recover=all"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "2005 passed, 0 failed" in proc.stdout
    assert "runtime error" not in proc.stderr and "AddressSanitizer" not in proc.stderr


def test_double_equals_the_tracker_on_1e5_states(libs):
    """Random, near-pi and fast states: torques within 1e-12 relative (measured 1.3e-14).  Tiny and
    antipodal ones (|xi| <= 1e-11, or exactly 0): the two error maps (the same route, but homatt is
    given scipy's matrices of the quaternions and C makes its own) differ by rounding, ~6e-16 rad,
    and u_hom's Hoelder exponent (1 + mu)/(1 - mu) = 1/2 at the origin amplifies that (measured up
    to 7e-8 relative in the torque, whose feed-forward part is ~1e-4 N m there); so there the
    error maps are compared (1e-15 absolute) and the laws at the same xi (1e-12 relative)."""
    lib = CParams(libs["double"], DESIGN, C.INERTIA)
    ctrl = homatt.HomogeneousController(DESIGN)
    import ctypes

    xi_c = (ctypes.c_double * 6)()
    tracker = homatt.AttitudeTracker(homatt.HomogeneousController(DESIGN), C.INERTIA, homatt.ConstantAttitude())
    rng = np.random.default_rng(1)
    q, w, q_d, w_d, dw_d = _states(rng, N)
    R = Rotation.from_quat(q, scalar_first=True).as_matrix()
    R_d = Rotation.from_quat(q_d, scalar_first=True).as_matrix()
    worst, worst_small, worst_u, worst_xi, iterations = 0.0, 0.0, 0.0, 0.0, []
    k = N // 10
    for i in range(N):
        code, M = lib.torque(q[i], w[i], q_d[i], w_d[i], dw_d[i])
        assert code == 0
        iterations.append(lib.iterations)
        out = tracker.step_with_reference(R[i], w[i], R_d[i], w_d[i], dw_d[i])
        rel = np.abs(M - out.torque).max() / max(np.abs(out.torque).max(), 1e-300)
        if k <= i < 3 * k:  # tiny errors and antipodal quaternions
            worst_small = max(worst_small, rel)
            lib.lib.homatt_tracking_error(lib._arr(q[i], 4), lib._arr(w[i], 3), lib._arr(q_d[i], 4),
                                          lib._arr(w_d[i], 3), xi_c)
            xc = np.array(xi_c[:])
            worst_xi = max(worst_xi, np.abs(xc - out.xi).max())
            if np.any(xc != 0):
                u_h = ctrl.evaluate(xc)
                worst_u = max(worst_u, np.abs(lib.control(xc)[1] - u_h).max() / np.abs(u_h).max())
        else:
            worst = max(worst, rel)
    print(f"double: worst relative torque difference {worst:.3g} (tiny/antipodal {worst_small:.3g}; their error "
          f"maps differ by {worst_xi:.3g}, the laws at the same xi by {worst_u:.3g}); Newton iterations max "
          f"{max(iterations)}, mean {np.mean(iterations):.2f}")
    assert worst < 1e-12, worst  # measured 1.3e-14
    assert worst_xi < 1e-15 and worst_u < 1e-12, (worst_xi, worst_u)
    assert worst_small < 1e-4  # measured 7e-8: the law's square-root amplification of 6e-16
    assert max(iterations) <= 30


def test_float_precision_stated(libs):
    """float: relative error of u away from the origin, and the smallest |xi| it resolves (u within
    1e-3 relative), stated by the test's output."""
    lib = CParams(libs["float"], DESIGN, C.INERTIA, single=True)
    ctrl = homatt.HomogeneousController(DESIGN)
    rng = np.random.default_rng(2)
    worst_far, resolved = 0.0, math.inf
    for exponent in np.linspace(-12, 0.5, 26):
        level_worst = 0.0
        for _ in range(40):
            xi = rng.normal(size=6)
            xi *= 10.0 ** exponent / np.linalg.norm(xi)
            xi32 = xi.astype(np.float32).astype(float)
            code, u = lib.control(xi32)
            ref = ctrl.evaluate(xi32)
            err = np.abs(u - ref).max() / np.abs(ref).max()
            level_worst = max(level_worst, err)
            if 10.0 ** exponent >= 1e-3:
                worst_far = max(worst_far, err)
        if level_worst < 1e-3:
            resolved = min(resolved, 10.0 ** exponent)
    print(f"float: worst relative error of u for |xi| >= 1e-3: {worst_far:.3g}; resolves |xi| down to {resolved:.3g}")
    assert worst_far < 1e-5  # measured ~1e-6: a few float rounding errors
    assert resolved <= 1e-10


def test_closed_loop_driven_by_the_c_law(libs):
    """homatt's simulator with the C library's u(xi) (a PythonController calling it) on the paper's
    Case 1: the same energy and time to 1e-3 as homatt's own u_hom (double), float converges."""
    ref = homatt.paper_reference(horizon=12.0)
    own = homatt.simulate(homatt.HomogeneousController(DESIGN), C.INERTIA, ref, C.R0, C.OMEGA0, 6.0)
    out = {}
    for kind in ("double", "float"):
        lib = CParams(libs[kind], DESIGN, C.INERTIA, single=kind == "float")
        ctrl = homatt.PythonController(lambda xi, lib=lib: lib.control(xi)[1], name=f"c-{kind}")
        out[kind] = homatt.simulate(ctrl, C.INERTIA, ref, C.R0, C.OMEGA0, 6.0, monitor=None)
    d = out["double"]
    assert abs(d.control_energy(4.0) - own.control_energy(4.0)) <= 1e-10 * own.control_energy(4.0)
    assert d.first_time_below(1e-3) == own.first_time_below(1e-3)
    f = out["float"]
    floor = f.xi_norm[-1000:].max()
    print(f"float closed loop: energy {f.control_energy(4.0):.6g} (double {d.control_energy(4.0):.6g}), "
          f"floor {floor:.3g} (double {d.xi_norm[-1000:].max():.3g})")
    assert abs(f.control_energy(4.0) / d.control_energy(4.0) - 1) < 1e-4
    assert floor < 1e-5


def test_bad_input_codes_leave_the_state_usable(libs):
    lib = CParams(libs["double"], DESIGN, C.INERTIA)
    good = ([1.0, 0, 0, 0], [0.1, -0.2, 0.3], [0.0, 1.0, 0, 0], [0, 0, 1.0], [0, 0, 0])
    ok_code, M0 = lib.torque(*good)
    assert ok_code == 0
    for q, code in (([np.nan, 0, 0, 0], -1), ([np.inf, 0, 0, 0], -1), ([0, 0, 0, 0], -2), ([1.5, 0, 0, 0], -2)):
        c, M = lib.torque(q, *good[1:])
        assert c == code and np.all(M == 0)
    c, _ = lib.torque(good[0], [np.nan, 0, 0], *good[2:])
    assert c == -1
    c, M = lib.torque(*good)
    assert c == 0 and np.array_equal(M, M0)


def test_export_c_cli_and_make_test(tmp_path):
    out = tmp_path / "flight"
    proc = subprocess.run([sys.executable, "-m", "homatt.cli", "export-c", "--out", str(out), "--fixed-time",
                           "--torque-limit", "0.5"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for name in ("homatt.h", "homatt.c", "homatt_params.h", "homatt_cases.h", "Makefile", "README.md"):
        assert (out / name).exists()
    made = subprocess.run(["make", "-s", "-C", str(out), "test"], capture_output=True, text=True, timeout=300)
    assert made.returncode == 0 and "69 passed, 0 failed" in made.stdout, made.stdout + made.stderr
    bad = subprocess.run([sys.executable, "-m", "homatt.cli", "export-c", "--out", str(out), "--k2", "-1"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "k2" in bad.stderr


def test_exported_readme_names_the_designs_control_period(tmp_path):
    """A 5 Hz design exported from its saved file: the README's example loop runs every 0.2 s (not
    the 1 ms of the paper's loop); gains given alone: once per control period."""
    from homatt.cli import main
    vd = homatt.design_for_vehicle(np.diag([0.35, 0.42, 0.21]), 0.004, math.radians(120), 0.02, control_period=0.2,
                                   certify=False)
    vd.save(tmp_path / "d.json")
    assert main(["export-c", "--design", str(tmp_path / "d.json"), "--out", str(tmp_path / "a")]) == 0
    text = (tmp_path / "a" / "README.md").read_text()
    assert "called every 0.2 s" in text and "5 Hz" in text and "1 ms" not in text and "1 kHz" not in text
    assert main(["export-c", "--out", str(tmp_path / "b")]) == 0
    assert "called once per control period" in (tmp_path / "b" / "README.md").read_text()


def test_the_homogeneous_pid_in_c_equals_the_tracker_call_by_call(libs):
    """homatt_pi_torque against AttitudeTracker with u_hom_pi over a sequence of calls (the integral
    carried in both states), with the integral clamp and the conditional integration acting: the
    torques within 1e-10 of their size (double), 1e-4 (float), and the integrals alike."""
    pytest.importorskip("cvxpy")
    from homatt.controllers import build_controller
    from homatt.integrations.c_export import CIntegralParams

    J = np.array([[0.02, 0.001, 0.0], [0.001, 0.025, 0.0], [0.0, 0.0, 0.03]])
    rng = np.random.default_rng(7)
    for params in ({}, {"mu": "-1/3", "integral_limit": 0.002, "windup_limit": 2.0}):
        ctrl, _ = build_controller("u_hom_pi", params, J, 0.01)
        for kind, tol in (("double", 1e-10), ("float", 1e-4)):
            tracker = homatt.AttitudeTracker(ctrl, J, homatt.ConstantAttitude(), 0.05)
            lib = CIntegralParams(libs[kind], ctrl, J, 0.05, single=kind == "float")
            theta = rng.normal(size=3) * 0.3
            for k in range(60):
                theta = 0.93 * theta + rng.normal(size=3) * 0.01  # an error that shrinks, as in a loop
                q = Rotation.from_rotvec(theta).as_quat(scalar_first=True)
                w, wd, dwd = rng.normal(size=3) * 0.05, np.zeros(3), np.zeros(3)
                if kind == "float":
                    q, w = (np.asarray(x, np.float32).astype(float) for x in (q, w))
                R = Rotation.from_quat(q, scalar_first=True).as_matrix()
                M = tracker.step_with_reference(R, w, np.eye(3), wd, dwd).torque
                code, Mc = lib.torque(q, w, [1.0, 0.0, 0.0, 0.0], wd, dwd)
                assert code == 0
                assert np.abs(Mc - M).max() <= tol * max(np.abs(M).max(), 1e-3), (kind, k, M, Mc)
            assert np.allclose(lib.integral, ctrl.integral(tracker.memory), rtol=tol, atol=1e-12)
            if params:
                assert np.abs(lib.integral).max() <= 0.002 * (1 + tol)  # the clamp (in the real type)


def test_export_c_of_the_homogeneous_pid_and_make_test(tmp_path):
    """`homatt export-c --integral`: the parameter header of the homogeneous PID and a make test that
    replays 64 calls in order (the integral carried from each to the next) against the tracker."""
    pytest.importorskip("cvxpy")
    out = tmp_path / "pi"
    proc = subprocess.run([sys.executable, "-m", "homatt.cli", "export-c", "--out", str(out), "--integral",
                           "--from-pid", "2.38,1.403,2.357", "--mu", "-1/3", "--inertia", "0.02,0.025,0.03",
                           "--torque-limit", "0.01", "--integral-limit", "0.01", "--control-period", "0.01"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    header = (out / "homatt_params.h").read_text()
    assert "#define HOMATT_PI 1" in header and "homatt_pi_params HOMATT_PI_PARAMS" in header
    made = subprocess.run(["make", "-s", "-C", str(out), "test"], capture_output=True, text=True, timeout=300)
    assert made.returncode == 0 and "69 passed, 0 failed" in made.stdout, made.stdout + made.stderr


def test_the_tracker_takes_quaternions_in_an_explicit_order_as_the_c_library_does(libs):
    """AttitudeTracker(quaternion_order="wxyz") gives the C library's torque for the same (w, x, y, z)
    inputs, "xyzw" the same for scipy's order; both refuse a quaternion off unit norm beyond 1e-3
    (the C code with HOMATT_ERR_QUATERNION, the tracker with a ValueError naming it), and the
    tracker refuses a matrix where it takes a quaternion."""
    J = np.array([[0.05, 0.002, 0.0], [0.002, 0.07, 0.001], [0.0, 0.001, 0.09]])
    c = CParams(libs["double"], DESIGN, J, 0.02)
    ctl = homatt.HomogeneousController(DESIGN)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q, qd = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        w, wd, dwd = rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.05
        code, M_c = c.torque(q.as_quat(scalar_first=True), w, qd.as_quat(scalar_first=True), wd, dwd)
        assert code == 0
        for order, first in (("wxyz", True), ("xyzw", False)):
            t = homatt.AttitudeTracker(ctl, J, homatt.ConstantAttitude(), 0.02, quaternion_order=order)
            M = t.step_with_reference(q.as_quat(scalar_first=first), w, qd.as_quat(scalar_first=first), wd, dwd).torque
            np.testing.assert_allclose(M, M_c, rtol=1e-12, atol=1e-15)
    scaled = 1.01 * np.array([1.0, 0.0, 0.0, 0.0])
    assert c.torque(scaled, np.zeros(3), [1.0, 0, 0, 0], np.zeros(3), np.zeros(3))[0] == -2
    t = homatt.AttitudeTracker(ctl, J, homatt.ConstantAttitude(), quaternion_order="wxyz")
    with pytest.raises(ValueError, match=r"q must be a unit quaternion \(wxyz.*got \|q\| = 1.01"):
        t(0.0, scaled, np.zeros(3))
    with pytest.raises(ValueError, match="q"):
        t(0.0, np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="quaternion_order must be"):
        homatt.AttitudeTracker(ctl, J, homatt.ConstantAttitude(), quaternion_order="scalar_first")
