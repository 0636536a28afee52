"""Compiled (numba) kernels against the NumPy paths: agreement to 1e-12 (skipped without numba)."""

import numpy as np
import pytest

from homatt import _kernels, design_attitude, design_fixed_time, so3
from homatt.controllers import FixedTimeController, HomogeneousController, LinearPD, ShiFiniteTime
from homatt.experiments import constants as C
from homatt.plant import RigidBody, rkmk4_step
from homatt.simulate import simulate_batch
from homatt.trajectories import paper_reference

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba is not installed (pip install homatt[fast])")


@pytest.fixture(scope="module")
def design():
    return design_attitude(C.MU, C.K1, C.K2, C.EPSILON)


def test_exp_log_kernels_match_numpy():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2000, 3))
    x[:10] *= 1e-12
    x[10:20] *= np.pi / np.linalg.norm(x[10:20], axis=1, keepdims=True) * (1 - 1e-13)
    np.testing.assert_allclose(so3.exp(x), so3._exp_numpy(x), rtol=0, atol=1e-14)
    R = so3._exp_numpy(x)
    np.testing.assert_allclose(so3._log_unchecked(R), so3._log_numpy(R), rtol=0, atol=1e-14)


def test_norm_kernel_matches_numpy(design):
    rng = np.random.default_rng(1)
    X = rng.normal(size=(3000, 6)) * np.exp(rng.uniform(-30, 30, size=(3000, 1)))
    X[0] = 0.0
    X[1, :3] = 0.0
    s_c, r_c, y_c = design.norm.solve(X)
    s_n, r_n, y_n = design.norm.solve_numpy(X)
    finite = np.isfinite(s_n)
    assert np.all(np.abs(s_c[finite] - s_n[finite]) <= 1e-12 * (1 + np.abs(s_n[finite])))
    np.testing.assert_allclose(r_c, r_n, rtol=1e-12, atol=0)
    np.testing.assert_allclose(y_c, y_n, rtol=0, atol=1e-12)
    # single-vector call
    s1, r1, y1 = design.norm.solve(X[5])
    assert abs(r1 - r_n[5]) <= 1e-12 * r_n[5]


@pytest.mark.parametrize("name", ["u_hom", "u_fxt", "u_1", "u_1_inv", "u_2"])
def test_controller_kernels_match_numpy(design, name):
    fx = design_fixed_time(None, -1 / 3, 12, 6, 0.05)
    ctrl = {
        "u_hom": HomogeneousController(design),
        "u_fxt": FixedTimeController(fx),
        "u_1": ShiFiniteTime(12, 6, 0.5),
        "u_1_inv": ShiFiniteTime(12, 6, 0.5, jacobian="inv"),
        "u_2": LinearPD(12, 6),
    }[name]
    rng = np.random.default_rng(2)
    X = rng.normal(size=(500, 6)) * np.exp(rng.uniform(-3, 3, size=(500, 1)))
    X[:, :3] *= np.minimum(1.0, 3.0 / np.linalg.norm(X[:, :3], axis=1, keepdims=True))
    np.testing.assert_allclose(ctrl.evaluate(X), ctrl.evaluate_numpy(X), rtol=1e-12, atol=1e-12)


def test_integrator_step_kernel_matches_numpy():
    body = RigidBody(C.INERTIA)
    R = so3.exp(np.array([0.3, -1.2, 2.0]))
    w = np.array([1.0, -4.0, 3.0])
    M = np.array([0.01, -0.02, 0.03])
    R_np, w_np, _ = rkmk4_step(R, w, 0.0, 1e-3, lambda t, Rs, ws, st: (body.angular_acceleration(ws, M), None), False)
    R_c, w_c = np.empty((3, 3)), np.empty(3)
    _kernels.rkmk4_zoh_step(R, w, M, body.inertia, body.inertia_inv, 1e-3, R_c, w_c, np.empty(64))
    np.testing.assert_allclose(R_c, R_np, rtol=0, atol=1e-15)
    np.testing.assert_allclose(w_c, w_np, rtol=0, atol=1e-14)


@pytest.mark.parametrize("controller", ["u_hom", "u_2", "u_fxt"])
def test_compiled_batch_simulation_matches_numpy(design, controller, monkeypatch):
    ctrl = {"u_hom": HomogeneousController(design), "u_2": LinearPD(12, 6),
            "u_fxt": FixedTimeController(design_fixed_time(None, -1 / 3, 12, 6, 0.05))}[controller]
    rng = np.random.default_rng(3)
    N = 12
    R0 = so3.exp(rng.normal(size=(N, 3)))
    w0 = rng.normal(size=(N, 3)) * 2
    ref = paper_reference(horizon=1.0)
    kw = dict(store="summary", norm=design.norm, stop_tolerance=1e-3)
    fast = simulate_batch(ctrl, C.INERTIA, ref, R0, w0, 0.6, **kw)
    assert fast.settings["engine"] == "numba"
    monkeypatch.setattr(_kernels, "AVAILABLE", False)
    slow = simulate_batch(ctrl, C.INERTIA, ref, R0, w0, 0.6, **kw)
    assert slow.settings["engine"] == "numpy"
    a, b = fast.summary, slow.summary
    np.testing.assert_allclose(a.final_xi, b.final_xi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.energy_sq, b.energy_sq, rtol=1e-12)
    np.testing.assert_allclose(a.initial_norm, b.initial_norm, rtol=1e-12)
    np.testing.assert_allclose(a.max_norm_increase, b.max_norm_increase, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.jump_count, b.jump_count)
    np.testing.assert_array_equal(a.converged_time, b.converged_time)


def test_compiled_switched_lyapunov_monitor_matches_numpy(monkeypatch):
    """u_fxt monitored with Corollary 2's switched norm (its default), compiled vs NumPy."""
    fx = design_fixed_time(None, -1 / 3, 12, 6, 0.05)
    ctrl = FixedTimeController(fx)
    rng = np.random.default_rng(4)
    N = 8
    R0 = so3.exp(rng.normal(size=(N, 3)))
    w0 = rng.normal(size=(N, 3)) * 4
    ref = paper_reference(horizon=1.0)
    fast = simulate_batch(ctrl, C.INERTIA, ref, R0, w0, 0.5, store="summary")
    monkeypatch.setattr(_kernels, "AVAILABLE", False)
    slow = simulate_batch(ctrl, C.INERTIA, ref, R0, w0, 0.5, store="summary")
    assert fast.settings["engine"] == "numba" and slow.settings["engine"] == "numpy"
    np.testing.assert_allclose(fast.summary.initial_norm, slow.summary.initial_norm, rtol=1e-12)
    np.testing.assert_allclose(fast.summary.max_norm_increase, slow.summary.max_norm_increase, rtol=0, atol=1e-12)
    assert np.all(fast.summary.max_norm_increase <= 1e-9)  # Corollary 2: the switched norm decreases
    np.testing.assert_allclose(fast.summary.final_xi, slow.summary.final_xi, rtol=0, atol=1e-12)
