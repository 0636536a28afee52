"""Lee's geometric controller against an independent transcription of the published law (Lee, Leok,
McClamroch 2010) on random states, and in the hosts: the tracker, simulate (single and batch, held
and stage-sampled), MuJoCo, the scenario TOML."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import homatt
from homatt.experiments import constants as C


def vee(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def hat(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def lee_torque(R, Om, Rd, Omd, dOmd, J, kR, kW):
    """The published law, typed from the paper (matrices, no homatt code)."""
    eR = 0.5 * vee(Rd.T @ R - R.T @ Rd)
    eW = Om - R.T @ Rd @ Omd
    return -kR @ eR - kW @ eW + np.cross(Om, J @ Om) - J @ (hat(Om) @ R.T @ Rd @ Omd - R.T @ Rd @ dOmd)


def test_law_equals_the_published_formula_on_random_states():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(3, 3))
    J = A @ A.T + 0.3 * np.eye(3)
    B = rng.normal(size=(3, 3))
    kR, kW = B @ B.T + np.eye(3), np.diag([0.7, 1.1, 0.9])
    ctrl = homatt.GeometricController(kR, kW)
    tracker = homatt.AttitudeTracker(ctrl, J, homatt.ConstantAttitude())
    worst = 0.0
    for k in range(400):
        Rd = Rotation.random(random_state=rng).as_matrix()
        angle = np.pi * rng.random() ** (1 / 3) if k % 4 else 10.0 ** rng.uniform(-9, -2)
        axis = rng.normal(size=3)
        R = Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix() @ Rd
        Om, Omd, dOmd = rng.normal(size=3) * 2, rng.normal(size=3) * 2, rng.normal(size=3)
        out = tracker.step_with_reference(R, Om, Rd, Omd, dOmd)
        M = lee_torque(R, Om, Rd, Omd, dOmd, J, kR, kW)
        worst = max(worst, np.abs(out.torque - M).max() / np.abs(M).max())
        # the equivalent u reproduces the torque through eq. (23)
        np.testing.assert_allclose(homatt.torque_law(out.u, Rd, Om, Omd, dOmd, J), out.torque, rtol=1e-11, atol=1e-12)
    assert worst < 1e-12, worst


def test_lee_in_the_hosts():
    ctrl = homatt.GeometricController.matching(12.0, 6.0, C.INERTIA)
    ref = homatt.paper_reference(horizon=12.0)
    res = homatt.simulate(ctrl, C.INERTIA, ref, C.R0, C.OMEGA0, 10.0)
    assert res.settling_time(1e-3) < 6.0 and np.isfinite(res.control_energy(4.0))
    stage = homatt.simulate(ctrl, C.INERTIA, ref, C.R0, C.OMEGA0, 2.0, sampling="stage")
    assert np.isfinite(stage.xi_norm).all()
    R0 = np.stack([C.R0, Rotation.from_rotvec([0.3, 0.2, -0.1]).as_matrix()])
    batch = homatt.simulate_batch(ctrl, C.INERTIA, ref, R0, np.stack([C.OMEGA0, np.zeros(3)]), 10.0)
    np.testing.assert_array_equal(batch[0].xi, res.xi)  # a batch row equals the single run bit for bit
    with pytest.raises(TypeError, match="torque"):
        ctrl(np.zeros(6))
    # pointing: with kR = kp J, kOmega = kd J, Lee's torque is -kp J sinc|phi| phi - kd J omega + omega x J omega,
    # u_2's is the same with sinc = 1, so from 0.1 rad they agree to O(|theta|^2/6) ~ 0.2 % in the law (the runs:
    # up to 0.92 % in |xi| over 3 s, the small stiffness difference accumulating as a phase drift)
    point = homatt.ConstantAttitude(Rotation.from_rotvec([0.2, -0.4, 0.1]).as_matrix())
    R1 = Rotation.from_rotvec([0.05, 0.08, -0.02]).as_matrix() @ point.evaluate(np.array(0.0))[0]
    lee = homatt.simulate(ctrl, C.INERTIA, point, R1, np.zeros(3), 3.0)
    pd = homatt.simulate(homatt.LinearPD(12.0, 6.0), C.INERTIA, point, R1, np.zeros(3), 3.0)
    rel = np.abs(lee.xi_norm - pd.xi_norm) / pd.xi_norm
    assert rel.max() < 1.5e-2, rel.max()


def test_lee_in_mujoco_and_scenarios(tmp_path):
    from homatt.scenario import TEMPLATE, load_scenario

    text = TEMPLATE.replace('type = "u_hom"', 'type = "lee"\nkR = [0.12, 0.0984, 0.1776]\nkOmega = [0.06, 0.0492, 0.0888]')
    for key in ("mu", "K1", "k2", "epsilon"):
        import re

        text = re.sub(rf"^{key} = ", f"# {key} = ", text, flags=re.M)
    scn = load_scenario(text.replace("t_final = 10.0", "t_final = 1.0"))
    assert isinstance(scn["controller"], homatt.GeometricController)
    pytest.importorskip("mujoco")
    from homatt.integrations.mujoco import MujocoRigidBody

    ctrl = homatt.GeometricController.matching(12.0, 6.0, C.INERTIA)
    ref = homatt.paper_reference(horizon=3.0)
    tracker = homatt.AttitudeTracker(ctrl, C.INERTIA, ref)
    mj = MujocoRigidBody(C.INERTIA).run(tracker, C.R0, C.OMEGA0, 2.0)
    own = homatt.simulate(ctrl, C.INERTIA, ref, C.R0, C.OMEGA0, 2.0)
    k = int(np.argmax(own.xi_norm < 1e-3)) or len(own.time)
    assert np.abs(mj.xi_norm[:k] - own.xi_norm[:k]).max() < 1e-9


class _ForeignRecord(__import__("typing").NamedTuple):
    k: float


def test_a_users_record_does_not_poison_the_cache_for_other_processes():
    """The torque-law dispatch must not write users' record types into homatt's kernel cache: after
    a controller defined here (outside homatt) has run, a fresh process still runs homatt."""
    import subprocess
    import sys

    from homatt import jit
    from homatt.controllers.base import CONTROL_LAWS, Controller

    @CONTROL_LAWS.register(_ForeignRecord)
    @jit
    def _law(p, xi, u, memory):
        for a in range(3):
            u[a] = -p.k * xi[a] - 2.0 * xi[3 + a]
        return np.nan

    class Foreign(Controller):
        name = "foreign"

        def record(self):
            return _ForeignRecord(4.0)

    homatt.simulate(Foreign(), C.INERTIA, homatt.ConstantAttitude(), C.R0, C.OMEGA0, 0.05)
    code = ("import numpy as np, homatt; from homatt.experiments import constants as C; "
            "r = homatt.simulate(homatt.LinearPD(12, 6), C.INERTIA, homatt.ConstantAttitude(), C.R0, C.OMEGA0, 0.05); "
            "print(np.isfinite(r.xi_norm).all())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("True"), proc.stderr[-2000:]
