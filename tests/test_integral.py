"""The homogeneous PID (issue 33, docs/integral.md): its design equals the PID on the unit sphere
and is homogeneous of degree mu; the chain's Lyapunov inequality holds in floating point; under
a constant body torque the loop settles at zero attitude error where u_hom without integral
action keeps one, the steady torque cancels the disturbance, and the integral survives a jump;
the anti-windup limits hold; it runs from a scenario and in the real-time tracker."""

import math

import numpy as np
import pytest

import homatt
from homatt.controllers import build_controller
from homatt.controllers.integral import HomogeneousIntegralController, _law
from homatt.controllers.base import MEMORY
from homatt.design.integral import design_integral, integral_chain
from homatt.scenario import ScenarioError, load_scenario

pytest.importorskip("cvxpy")

J = np.diag([0.02, 0.025, 0.03])  # the README satellite
H = 0.01


@pytest.fixture(scope="module")
def design():
    return design_integral(-0.2)


def _u(design, z, xi):
    """The law's u at the integral z and the error xi (a fresh memory holding z)."""
    record = HomogeneousIntegralController(design, H).record()
    memory = np.full(MEMORY, np.nan)
    memory[0:3] = z
    u = np.empty(3)
    _law(record, np.asarray(xi, float), u, memory)
    return u, memory[0:3].copy()


def test_the_pid_must_stabilise_the_chain_and_mu_is_checked():
    with pytest.raises(ValueError, match="kd kp > ki"):
        design_integral(-0.2, ki=100.0, kp=12.0, kd=6.0)
    with pytest.raises(ValueError, match="mu"):
        design_integral(0.3)
    with pytest.raises(ValueError, match="integral_limit"):
        design_integral(-0.2, integral_limit=-1.0)


def test_equal_to_the_pid_on_the_unit_sphere_and_homogeneous(design):
    rng = np.random.default_rng(3)
    for _ in range(5):
        eta = rng.normal(size=9)
        eta = design.norm.project(eta)  # ||eta||_d = 1
        u, _ = _u(design, eta[:3], eta[3:])
        pid = -design.ki * eta[:3] - design.kp * eta[3:6] - design.kd * eta[6:]
        assert np.allclose(u, pid, rtol=1e-10, atol=1e-12)
        # u(d(s) eta) = e^{(1 + mu) s} u(eta): the virtual control has the rate's weight plus mu
        s = rng.uniform(-3, 3)
        scaled = np.diag(np.exp(s * np.diag(design.G))) @ eta
        us, _ = _u(design, scaled[:3], scaled[3:])
        assert np.allclose(us, math.exp((1 + design.mu) * s) * u, rtol=1e-9, atol=1e-14)


def test_the_chains_lyapunov_inequality_holds(design):
    """P A_cl + A_cl^T P + rho (P G + G P) <= 0 and P G + G P > 0, checked in floating point
    (numpy's eigenvalues, not the LMI solver's word)."""
    A, B = integral_chain()
    Acl = A + B @ np.hstack([-design.ki * np.eye(3), -design.kp * np.eye(3), -design.kd * np.eye(3)])
    P, G = design.P, design.G
    assert np.linalg.eigvalsh(P @ G + G @ P)[0] > 0
    M = P @ Acl + Acl.T @ P + design.rho * (P @ G + G @ P)
    assert np.linalg.eigvalsh(0.5 * (M + M.T))[-1] <= 1e-9 * np.abs(M).max()


def test_zero_steady_error_under_a_constant_torque_where_u_hom_keeps_one():
    tau = np.array([2e-4, -1e-4, 5e-5])  # N m, ~ a centre-of-mass offset on a 3U satellite
    pi, _ = build_controller("u_hom_pi", {}, J, H)
    hom, _ = build_controller("u_hom", {}, J)
    R0 = homatt.so3.exp(np.array([0.3, -0.2, 0.1]))
    ref = homatt.ConstantAttitude(np.eye(3))
    runs = {c.name: homatt.simulate(c, J, ref, R0, np.zeros(3), 25.0, dt=H, disturbances=homatt.ConstantTorque(tau))
            for c in (pi, hom)}
    late = runs["u_hom_pi"].time >= 20.0
    pi_err = np.linalg.norm(runs["u_hom_pi"].theta_e[late], axis=1).max()
    hom_err = np.linalg.norm(runs["u_hom"].theta_e[late], axis=1).min()
    assert pi_err < 1e-12 < 1e-7 < hom_err, (pi_err, hom_err)
    # at rest the controller's torque cancels the disturbance
    assert np.allclose(runs["u_hom_pi"].torque[-1], -tau, rtol=1e-9, atol=1e-15)


def test_the_integral_is_kept_across_a_jump_and_the_loop_still_settles():
    tau = np.array([0.0, 1e-4, 0.0])
    pi, _ = build_controller("u_hom_pi", {}, J, H)
    ref = homatt.ConstantAttitude(np.eye(3))
    R0 = homatt.so3.exp(np.array([0.0, 3.0, 0.0]))  # 172 deg, turning outwards: a jump at pi
    res = homatt.simulate(pi, J, ref, R0, np.array([0.0, 8.0, 0.0]), 40.0, dt=H, disturbances=homatt.ConstantTorque(tau))
    assert len(res.jumps) >= 1
    assert np.linalg.norm(res.theta_e[-1]) < 1e-9 and np.allclose(res.torque[-1], -tau, rtol=1e-6, atol=1e-14)


def test_anti_windup_limits_hold(design):
    clamped = design_integral(-0.2, integral_limit=0.05)
    z = np.zeros(3)
    for _ in range(400):  # a large constant error held: the integral stops at its clamp
        _, z = _u(clamped, z, [0.5, -0.5, 0.2, 0.0, 0.0, 0.0])
    assert np.allclose(np.abs(z), 0.05)
    limited = design_integral(-0.2, windup_limit=1.0)
    # conditional integration: with u beyond windup_limit, z does not move
    u, z_after = _u(limited, np.zeros(3), [3.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert np.abs(u).max() > 1.0 and np.array_equal(z_after, np.zeros(3))
    u, z_after = _u(limited, np.zeros(3), [1e-3, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert np.abs(u).max() < 1.0 and z_after[0] == pytest.approx(H * 1e-3)


def test_tracker_keeps_the_integral_between_calls():
    pi, _ = build_controller("u_hom_pi", {}, J, H)
    tracker = homatt.AttitudeTracker(pi, J, homatt.ConstantAttitude(np.eye(3)))
    theta = np.array([0.01, 0.0, -0.02])
    R = homatt.so3.exp(theta)
    for k in range(5):
        tracker(k * H, R, np.zeros(3))
    assert np.allclose(pi.integral(tracker.memory), 5 * H * theta, rtol=1e-12)
    tracker.reset()
    assert np.array_equal(pi.integral(tracker.memory), np.zeros(3))


def test_from_a_scenario_and_only_as_a_zero_order_hold(tmp_path):
    text = ("t_final = 1\ndt = 0.01\n[plant]\ninertia = [0.02, 0.025, 0.03]\n[controller]\ntype = \"u_hom_pi\"\n"
            "ki = 8.0\nintegral_limit = 0.1\n[disturbance]\nconstant_torque = [1e-4, 0, 0]\n")
    scn = load_scenario(text)
    assert isinstance(scn.controller, HomogeneousIntegralController)
    assert scn.controller.design.integral_limit == 0.1 and scn.controller.control_period == 0.01
    with pytest.raises(ScenarioError, match=r"\[controller\].*kd kp > ki"):
        load_scenario(text.replace("ki = 8.0", "ki = 100.0"))
    with pytest.raises(ScenarioError, match="controller.integral_limit"):
        load_scenario(text.replace("integral_limit = 0.1", "integral_limit = -1"))
    with pytest.raises(ValueError, match="zero-order hold"):
        homatt.simulate(scn.controller, J, scn.reference, scn.R0, scn.omega0, 0.1, dt=0.01, sampling="stage")


def test_the_readmes_integral_block_loads_and_its_numbers_are_the_examples():
    import json
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    block = next(b for b in re.findall(r"```toml\n(.*?)```", (root / "README.md").read_text(), flags=re.S)
                 if "u_hom_pi" in b)
    scn = load_scenario("t_final = 1\ndt = 0.01\n[plant]\ninertia = [0.02, 0.025, 0.03]\n" + block)
    d = scn.controller.design
    saved = json.loads((root / "docs" / "integral" / "integral.json").read_text())["u_hom_pi"]
    for key in ("ki", "kp", "kd"):
        assert getattr(d, key) == pytest.approx(saved[key], abs=1e-3)
    assert d.integral_limit == saved["integral_limit"] and d.windup_limit == pytest.approx(saved["windup_limit"], abs=1e-3)


def test_homatt_design_integral_prints_a_scenario_table_that_loads(capsys):
    from homatt.cli import main

    argv = ["design", "--integral", "--from-pid", "2.38,1.403,2.357", "--mu", "-1/3", "--inertia", "0.02,0.025,0.03",
            "--torque-limit", "0.01", "--integral-limit", "0.01", "--control-period", "0.01"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    table = out[out.index("[controller]"):]
    scn = load_scenario("t_final = 1\ndt = 0.01\n[plant]\ninertia = [0.02, 0.025, 0.03]\n"
                        + "\n".join(line.strip() for line in table.splitlines()))
    d = scn.controller.design
    assert (d.kp, d.ki, d.kd, d.integral_limit) == (2.38, 1.403, 2.357, 0.01)
    assert d.windup_limit == pytest.approx(0.01 / 0.03)  # what the weakest axis delivers
    assert np.array_equal(d.K, np.hstack([-1.403 * np.eye(3), -2.38 * np.eye(3), -2.357 * np.eye(3)]))
    assert "verified by simulation only" in out and "the attitude system is not certified" in out
    assert main(["design", "--integral", "--max-angle", "30"]) == 2
    assert "needs --inertia, --torque-limit" in capsys.readouterr().err
    assert main(["design", "--integral", "--settling-time", "5"]) == 2
    assert "not --settling-time" in capsys.readouterr().err
    assert main(["design", "--integral", "--disturbance-torque", "1e-4"]) == 2
    assert "give --max-angle" in capsys.readouterr().err
    assert main(["design", "--integral", "--from-pid", "1,100,1"]) == 2
    assert "kd kp > ki" in capsys.readouterr().err


def test_the_design_from_specs_holds_on_new_runs():
    """design_integral_for_vehicle: the time it reports (the worst of its own runs) holds within 1.25x
    on 24 new runs of another seed (other initial errors and torque directions), every one of which
    ends at the accuracy, and the time scales it tried are reported."""
    from homatt.studies.integral_design import _directions, _fly, design_integral_for_vehicle
    from homatt.design.vehicle_design import set_samples

    v = design_integral_for_vehicle([0.02, 0.025, 0.03], 0.01, math.radians(30), 0.0, 1e-4, control_period=0.01,
                                    runs=24, time_scales=(4.0, 2.0))
    assert [s for s, _, _ in v.tried] == [4.0, 2.0] and v.time_scale in (4.0, 2.0)
    rng = np.random.default_rng(11)
    xi0 = set_samples(v.base.specs, 24, seed=7)[-24:]  # random points of the set, not the corners
    worst, peak = _fly(v.controller, v.base.specs.inertia, 0.01, xi0, 1e-4 * _directions(24, rng)[::-1], v.horizon,
                       0.0025, 0.01, v.accuracy)
    assert math.isfinite(worst) and worst <= 1.25 * v.time_to_accuracy, (worst, v.time_to_accuracy)
    assert np.all(peak <= 0.01 * (1 + 1e-12))


def test_the_chain_certificate_and_a_saved_design_recheck(tmp_path, capsys):
    """homatt design --integral --save writes the chain's certified rate; homatt certify rechecks the
    file (exit 0), and refuses a file whose rate was raised or whose PID no longer stabilises the chain
    (exit 1, naming the failed condition); the interval bound sits within 1e-9 of numpy's rate."""
    pytest.importorskip("flint")
    import json

    from homatt.cli import main
    from homatt.design.certificate import certify_integral_chain

    d = design_integral(-1 / 3, 1.403, 2.38, 2.357)
    cert = certify_integral_chain(d)
    assert cert.passed and d.rho * (1 - 1e-9) <= cert.rho["chain"] <= d.rho
    path = tmp_path / "pi.json"
    assert main(["design", "--integral", "--from-pid", "2.38,1.403,2.357", "--mu", "-1/3", "--save", str(path)]) == 0
    assert "certified in interval arithmetic" in capsys.readouterr().out
    assert main(["certify", str(path)]) == 0
    assert "chain certified" in capsys.readouterr().out
    data = json.loads(path.read_text())
    for key, value, failed in (("rho", data["design"]["rho"] * 1.01, "claimed_rate"), ("ki", 20.0, "routh")):
        bad = json.loads(path.read_text())
        bad["design"][key] = value
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        assert main(["certify", str(tmp_path / "bad.json")]) == 1
        assert f"FAIL  {failed}" in capsys.readouterr().out


def test_a_saved_integral_design_flies_in_a_scenario_and_says_what_reads_it(tmp_path, capsys):
    """homatt design --integral --save writes "kind": "u_hom_pi"; a scenario flies it by
    [controller] design = "pi.json" (and homatt simulate --design), removing a constant torque's
    steady error; VehicleDesign.load names what reads it instead of failing on a missing key; a
    scenario at another control period is refused naming both."""
    pytest.importorskip("cvxpy")
    import json

    from homatt.cli import main
    from homatt.design.vehicle_design import VehicleDesign
    from homatt.errors import FileFormatError
    from homatt.scenario import run_scenario

    path = tmp_path / "pi.json"
    assert main(["design", "--integral", "--from-pid", "2.38,1.403,2.357", "--mu", "-1/3", "--control-period", "0.01",
                 "--save", str(path)]) == 0
    capsys.readouterr()
    assert json.loads(path.read_text())["kind"] == "u_hom_pi"
    with pytest.raises(FileFormatError, match="an integral design .* flies in a scenario"):
        VehicleDesign.load(path)
    scenario = f"""
t_final = 25.0
dt = 0.01
control_period = 0.01
seeds = [1]
[plant]
inertia = [[0.02, 0.0005, 0.0], [0.0005, 0.025, 0.0], [0.0, 0.0, 0.03]]
[initial]
rotation_vector = [0.3, -0.2, 0.1]
[reference]
type = "constant"
[controller]
design = "{path}"
[disturbance]
constant_torque = [2e-4, -1e-4, 5e-5]
"""
    (tmp_path / "s.toml").write_text(scenario)
    run_scenario(tmp_path / "s.toml", out=tmp_path / "out")
    res = homatt.SimulationResult.load(next((tmp_path / "out").rglob("*.npz")))
    assert np.linalg.norm(res.theta_e[-1]) < 1e-6  # the constant torque cancelled: no steady error
    (tmp_path / "slow.toml").write_text(scenario.replace("control_period = 0.01", "control_period = 0.02"))
    with pytest.raises(ScenarioError, match="made for a control period of 0.01 s"):
        load_scenario(tmp_path / "slow.toml")
    assert main(["simulate", str(tmp_path / "s.toml"), "--design", str(path), "--out", str(tmp_path / "cli"),
                 "--quiet"]) == 0
    # and into C from the same file: its cases replayed by make test, its period in the README
    import shutil
    import subprocess
    assert main(["export-c", "--design", str(path), "--inertia", "0.02,0.025,0.03", "--out", str(tmp_path / "c")]) == 0
    assert "called every 0.01 s" in (tmp_path / "c" / "README.md").read_text()
    if shutil.which("make") and (shutil.which("cc") or shutil.which("gcc")):
        made = subprocess.run(["make", "-s", "-C", str(tmp_path / "c"), "test"], capture_output=True, text=True,
                              timeout=300)
        assert made.returncode == 0 and " 0 failed" in made.stdout, made.stdout + made.stderr
