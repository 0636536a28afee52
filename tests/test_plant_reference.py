"""Plant integrator (RKMK4 on SO(3)) and reference trajectories."""

import numpy as np
import pytest
import scipy.integrate

from typing import NamedTuple

from homatt import so3
import numba
from homatt.controllers.base import CONTROL_LAWS, Controller
from homatt.experiments import constants as C
from homatt.loop.plant import validate_inertia
from homatt.loop.simulate import simulate
from homatt.loop.trajectories import ConstantAttitude, FunctionReference, IntegratedReference
from homatt.experiments.constants import paper_reference


class _FreeRecord(NamedTuple):
    J: np.ndarray
    J_inv: np.ndarray


@CONTROL_LAWS.register(_FreeRecord)
@numba.njit
def _free_law(p, xi, u, memory):  # a plain numba function (it may allocate)
    # with R_d = I and omega_d = 0, omega_e = omega: u = -J^{-1}(omega x J omega) makes the torque of
    # eq. (23) zero, so the engine integrates the torque-free body
    w = xi[3:6]
    Jw = p.J @ w
    c = np.array([w[1] * Jw[2] - w[2] * Jw[1], w[2] * Jw[0] - w[0] * Jw[2], w[0] * Jw[1] - w[1] * Jw[0]])
    for a in range(3):
        u[a] = -(p.J_inv[a, 0] * c[0] + p.J_inv[a, 1] * c[1] + p.J_inv[a, 2] * c[2])
    return np.nan


class TorqueFree(Controller):
    """A controller written outside homatt: its record and compiled law are all it takes."""

    name = "torque-free"

    def __init__(self, J):
        self._record = _FreeRecord(np.array(J), np.linalg.inv(J))

    def record(self):
        return self._record


def free_body_run(h, T, J=C.INERTIA, w0=(1.0, -3.0, 2.0)):
    r = simulate(TorqueFree(J), J, ConstantAttitude(), np.eye(3), np.array(w0, float), T, dt=h, monitor=None)
    assert np.abs(r.torque).max() < 1e-15  # the engine saw (to rounding) no torque
    return r.R[-1], r.omega[-1]


def test_rkmk4_is_fourth_order():
    R_ref, w_ref = free_body_run(1e-4, 0.5)
    errs = []
    for h in (4e-3, 2e-3, 1e-3):
        R, w = free_body_run(h, 0.5)
        errs.append(np.abs(so3.log(R @ R_ref.T)).max() + np.abs(w - w_ref).max())
    ratios = [errs[i] / errs[i + 1] for i in range(2)]
    assert all(12 < r < 20 for r in ratios), ratios  # 2^4 = 16


def test_random_torque_changes_the_momentum_by_its_impulse():
    """The torque-free body plus RandomTorque(a): over each 1 ms step the inertial angular momentum
    R J omega changes by the impulse of a body torque of norm a held over the step (dH/dt = R M):
    |dH| = a h to O(|omega| h), and the directions are spread over the sphere."""
    from homatt import RandomTorque

    J, a, h = C.INERTIA, 0.02, 1e-3
    r = simulate(TorqueFree(J), J, ConstantAttitude(), np.eye(3), np.array([1.0, -3.0, 2.0]), 0.2, dt=h, monitor=None,
                 disturbances=RandomTorque(a), seed=3)
    H = np.einsum("kab,bc,kc->ka", r.R, J, r.omega)
    dH = np.diff(H, axis=0)
    ratio = np.linalg.norm(dH, axis=1) / (a * h)
    assert np.abs(ratio - 1).max() < 0.01, (ratio.min(), ratio.max())
    directions = dH / np.linalg.norm(dH, axis=1, keepdims=True)
    assert np.linalg.norm(directions.mean(axis=0)) < 0.2  # 200 draws uniform on the sphere: ~0.04


def test_rotation_stays_on_so3_and_momentum_conserved():
    J = C.INERTIA
    R, w = free_body_run(1e-3, 10.0)
    assert np.abs(R.T @ R - np.eye(3)).max() < 1e-12
    # torque-free: inertial angular momentum R J w and kinetic energy are invariants
    w0 = np.array([1.0, -3.0, 2.0])
    np.testing.assert_allclose(R @ J @ w, J @ w0, rtol=1e-9)
    assert abs(w @ J @ w - w0 @ J @ w0) < 1e-9 * (w0 @ J @ w0)


def test_paper_reference_accuracy_against_independent_integration():
    """R_d of the compiled Magnus integration vs an independent DOP853 solve of the 9-entry
    matrix ODE dR/dt = R hat(w_d): agreement below 1e-12 over 10 s (measured 1.7e-13)."""
    ref = paper_reference(horizon=10.0)
    R0 = so3.exp(C.THETA_D0)

    def rhs(t, y):
        return (y.reshape(3, 3) @ so3.hat(C.omega_d(t))).ravel()

    t_eval = np.linspace(0, 10, 101)
    sol = scipy.integrate.solve_ivp(rhs, (0, 10), R0.ravel(), method="DOP853", rtol=2.5e-14, atol=1e-14, t_eval=t_eval)
    R_ind = sol.y.T.reshape(-1, 3, 3)
    R_d, w_d, dw_d = ref.evaluate(t_eval)
    assert np.abs(R_d - R_ind).max() < 1e-12
    assert np.abs(np.swapaxes(R_d, 1, 2) @ R_d - np.eye(3)).max() < 1e-14
    np.testing.assert_allclose(w_d[-1], [-2.0, 1.0, 10.0])
    np.testing.assert_allclose(dw_d, np.broadcast_to([-0.2, -0.2, 1.0], (101, 3)))
    # kinematics: R_d^T dR_d/dt = hat(omega_d), by central differences of the dense output
    h = 1e-5
    for t in (0.5, 5.0, 9.5):
        Rp, Rm = ref.evaluate(np.array([t + h, t - h]))[0]
        Rc = ref.evaluate(np.array(t))[0]
        np.testing.assert_allclose(so3.vee(Rc.T @ (Rp - Rm) / (2 * h)), C.omega_d(t), atol=1e-7)


def test_callable_reference_against_independent_integration():
    """A non-polynomial omega_d (a vectorised callable): the Magnus table within 1e-11 of DOP853 on
    the matrix ODE over 20 s (measured 3e-13), its rate and acceleration returned as given."""
    w = lambda t: np.stack([np.sin(t), 2 * np.cos(2 * t), 0.5 + 0 * t], -1)  # noqa: E731
    dw = lambda t: np.stack([np.cos(t), -4 * np.sin(2 * t), 0 * t], -1)  # noqa: E731
    R0 = so3.exp(np.array([0.3, -1.0, 2.0]))
    ref = IntegratedReference(w, dw, R0, horizon=20.0)
    t_eval = np.linspace(0, 20, 201)
    sol = scipy.integrate.solve_ivp(lambda t, y: (y.reshape(3, 3) @ so3.hat(w(np.asarray(t)))).ravel(), (0, 20),
                                    R0.ravel(), method="DOP853", rtol=2.5e-14, atol=1e-14, t_eval=t_eval)
    R_d, w_d, dw_d = ref.evaluate(t_eval)
    assert np.abs(R_d - sol.y.T.reshape(-1, 3, 3)).max() < 1e-11
    np.testing.assert_allclose(w_d, w(t_eval), atol=1e-15)
    np.testing.assert_allclose(dw_d, dw(t_eval), atol=1e-15)


def test_reference_types_and_validation():
    R, w, dw = ConstantAttitude(so3.exp(np.array([0.1, 0.2, 0.3]))).evaluate(np.array([0.0, 1.0]))
    assert R.shape == (2, 3, 3) and np.all(w == 0) and np.all(dw == 0)
    f = FunctionReference(lambda t: so3.exp(np.stack([t, 0 * t, 0 * t], -1)),
                          lambda t: np.stack([np.ones_like(t), 0 * t, 0 * t], -1),
                          lambda t: np.zeros(np.shape(t) + (3,)))
    R, w, _ = f.evaluate(np.array([0.5]))
    np.testing.assert_allclose(R[0], so3.exp(np.array([0.5, 0, 0])))
    ref = IntegratedReference(lambda t: np.stack([0 * t, 0 * t, np.ones_like(t)], -1),
                              lambda t: np.zeros(np.shape(t) + (3,)), horizon=2.0)
    np.testing.assert_allclose(ref.evaluate(np.array(1.0))[0], so3.exp(np.array([0, 0, 1.0])), atol=1e-12)
    with pytest.raises(ValueError, match="horizon"):
        ref.evaluate(np.array(3.0))
    with pytest.raises(ValueError, match="horizon"):
        IntegratedReference(lambda t: t, lambda t: t, horizon=-1)
    with pytest.raises(TypeError):
        FunctionReference(1, 2, 3)


@pytest.mark.parametrize("J, match", [
    (np.diag([1.0, -1.0, 1.0]), "positive definite"),
    (np.ones((2, 2)), "shape"),
    (np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "symmetric"),
    (np.full((3, 3), np.nan), "NaN"),
])
def test_inertia_validation(J, match):
    with pytest.raises(ValueError, match=match):
        validate_inertia(J)


def test_reference_table_is_kept_for_its_grid_only():
    """``reference_table`` is the reference's ``evaluate`` in the engine's layout; a reference with a
    compiled record keeps its last table for the same grid key (the same array, not a recomputed
    one), recomputes for another, and carries nothing of it when pickled."""
    import pickle

    from homatt.loop.trajectories import reference_table

    ref = paper_reference(horizon=2.0)
    pickled = len(pickle.dumps(ref))
    t = np.arange(2001) * 5e-4
    table = reference_table(ref, t, key=(2, 1000, 1e-3))
    R, w, dw = ref.evaluate(t)
    np.testing.assert_array_equal(table[:, 0:3], R)
    np.testing.assert_array_equal(table[:, 3], w)
    np.testing.assert_array_equal(table[:, 4], dw)
    assert reference_table(ref, t, key=(2, 1000, 1e-3)) is table
    other = reference_table(ref, t[:1001], key=(2, 500, 1e-3))
    assert other is not table and np.array_equal(other, table[:1001])
    assert reference_table(ref, t, key=None) is not table  # no key: no cache
    assert len(pickle.dumps(ref)) == pickled
