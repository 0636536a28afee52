"""The vehicle zoo (homatt.vehicles) through every door: each spacecraft, with its products of
inertia given as 9 numbers, through every ``homatt design`` mode (the numbers equal to Python's),
then certify, simulate, verify and export-c of what was saved; inertias in every input form read
alike (hypothesis)."""

import json
import math
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import homatt
from homatt.cli import _inertia_text, main
from homatt.design.vehicle_design import design_for_vehicle, design_from_pd
from homatt.scenario import load_scenario
from homatt.so3 import exp
from homatt.studies.saved_designs import load_design
from homatt.studies.slew_plan import plan_slew
from homatt.vehicles import ARCSEC, MULTIROTORS, SPACECRAFT, box_inertia, multirotor, spacecraft

#: the budgets of the loop-as-flown checks here (bench/zoo.py runs the defaults)
FAST = ["--check", "8", "--adversary", "0"]


def _run(argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, f"{' '.join(argv[:3])}...: exit {code}: {captured.err.strip()}"
    return captured.out


def _base(s):
    return ["design", "--inertia", s.inertia_text, "--torque-limit", repr(s.torque_limit), "--max-angle",
            repr(s.max_angle), "--max-rate", repr(s.max_rate), "--control-period", repr(s.control_period)]


def _gains(path):
    d = json.loads(path.read_text())
    return np.asarray(d["K1"]), d["k2"], d["epsilon"], d["mu"]


def _same_gains(path, vd):
    K1, k2, eps, mu = _gains(path)
    inner = vd.design.inner if vd.fixed_time else vd.design
    np.testing.assert_allclose(K1, inner.K1, rtol=1e-12)
    assert (k2, eps) == pytest.approx((inner.k2, vd.design.epsilon), rel=1e-12)
    assert mu == pytest.approx(vd.design.mu2 if vd.fixed_time else vd.design.mu, rel=1e-12)


def test_the_zoo_has_its_vehicles_with_sources_and_products_of_inertia():
    assert len(SPACECRAFT) >= 6 and len(MULTIROTORS) >= 3
    for s in SPACECRAFT.values():
        J = s.inertia
        assert np.allclose(J, J.T) and np.linalg.eigvalsh(J)[0] > 0 and s.source
        assert np.abs(J - np.diag(np.diag(J))).max() > 1e-4 * np.abs(J).max()  # products of inertia
        assert s.torque_limit > 0 and s.momentum_capacity > 0 and s.control_period > 0
        assert s.boresight_noise > s.attitude_noise > 0
    masses = sorted(s.mass for s in SPACECRAFT.values())
    assert masses[0] <= 2.0 and 40.0 <= masses[-2] <= 60.0
    assert max(np.linalg.eigvalsh(s.inertia)[-1] for s in SPACECRAFT.values()) >= 1000.0
    for m in MULTIROTORS.values():
        assert m.thrust_to_weight > 1.5 and m.source
        assert multirotor(m.name).quad_params is not m.quad_params  # a fresh copy
    with pytest.raises(ValueError, match="spacecraft must be one of"):
        spacecraft("cubesat-2u")


def test_box_inertia_against_the_parallel_axis_theorem_by_hand():
    # a point mass alone: the inertia about the centre of mass of a two-mass body
    J = box_inertia(2.0, (1e-9, 1e-9, 1e-9), point_share=0.5, offset=(1.0, 0.0, 0.0))
    # two unit masses 1 m apart along x: about their midpoint, Iyy = Izz = 2 * 0.5^2
    np.testing.assert_allclose(J, np.diag([0.0, 0.5, 0.5]), atol=1e-12)
    J = box_inertia(6.0, (0.1, 0.1, 0.3), point_share=0.0)
    np.testing.assert_allclose(J, np.diag([0.05, 0.05, 0.01]), rtol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SPACECRAFT))
def test_every_design_mode_on_the_zoo_spacecraft_exits_0_and_agrees_with_python(name, tmp_path, capsys):
    s = spacecraft(name)
    J, L, A, B, h = s.inertia, s.torque_limit, math.radians(s.max_angle), s.max_rate, s.control_period
    # default, then the settling-time target, --from-pd and --fixed-time
    _run(_base(s) + FAST + ["--save", str(tmp_path / "d.json")], capsys)
    vd = design_for_vehicle(J, L, A, B, control_period=h)
    _same_gains(tmp_path / "d.json", vd)
    T = 2.0 * vd.guarantee.settling_time_bound
    _run(_base(s) + FAST + ["--settling-time", repr(T), "--save", str(tmp_path / "t.json")], capsys)
    _same_gains(tmp_path / "t.json", design_for_vehicle(J, L, A, B, settling_time=T, control_period=h))
    kp, kd = 0.25 * float(np.linalg.eigvalsh(vd.design.K1)[-1]), 0.5 * vd.design.k2
    _run(_base(s) + FAST + ["--from-pd", f"{kp!r},{kd!r}", "--save", str(tmp_path / "pd.json")], capsys)
    _same_gains(tmp_path / "pd.json", design_from_pd(kp, kd, J, L, A, B, control_period=h))
    _run(_base(s) + FAST + ["--fixed-time", "--save", str(tmp_path / "fxt.json")], capsys)
    _same_gains(tmp_path / "fxt.json", design_for_vehicle(J, L, A, B, control_period=h, fixed_time=True))
    # the loop's specs: delay, the tracker's and gyro's noise, inertia error, a disturbance
    _run(_base(s) + ["--check", "8", "--adversary", "0", "--delay", "1", "--attitude-noise", repr(s.attitude_noise),
                     "--rate-noise", repr(s.rate_noise), "--inertia-uncertainty", "0.05", "--disturbance-torque",
                     repr(1e-3 * L)], capsys)
    # a planned slew of up to 120 deg about (1, 2, 3), equal to plan_slew's
    angle = min(s.max_angle, 120.0)
    _run(["design", "--inertia", s.inertia_text, "--torque-limit", repr(L), "--max-angle", repr(angle), "--objective",
          "slew", "--slew-axis", "1,2,3", "--control-period", repr(h), "--save", str(tmp_path / "slew.json")], capsys)
    axis = np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0)
    plan = plan_slew(J, L, exp(-math.radians(angle) * axis), np.eye(3), control_period=h,
                     tracking_angle=math.radians(0.0573))
    saved = load_design(tmp_path / "slew.json")
    assert saved.share == plan.share and saved.reference.alpha == pytest.approx(plan.reference.alpha, rel=1e-12)
    _same_gains(tmp_path / "slew.json", plan.design)
    # integral action: from a PID, and from the specs
    pytest.importorskip("cvxpy")
    _run(["design", "--integral", "--from-pid", "2.38,1.403,2.357", "--inertia", s.inertia_text, "--torque-limit",
          repr(L), "--control-period", repr(h), "--save", str(tmp_path / "pid.json")], capsys)
    assert np.allclose(load_design(tmp_path / "pid.json").inertia, J, rtol=0, atol=0)
    _run(["design", "--integral", "--inertia", s.inertia_text, "--torque-limit", repr(L), "--max-angle", "30",
          "--control-period", repr(h), "--disturbance-torque", repr(0.01 * L), "--pointing-accuracy", "0.1", "--check",
          "8", "--save", str(tmp_path / "pi.json")], capsys)
    pi = load_design(tmp_path / "pi.json")
    assert pi.verified["runs"] >= 8 and np.allclose(pi.inertia, J, rtol=0, atol=0)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SPACECRAFT))
def test_a_zoo_design_goes_through_certify_simulate_verify_and_export_c(name, tmp_path, capsys):
    s = spacecraft(name)
    path = tmp_path / "d.json"
    _run(_base(s) + FAST + ["--save", str(path)], capsys)
    assert "certified" in _run(["certify", str(path)], capsys)
    vd = load_design(path)
    T = math.ceil(1.2 * vd.guarantee.settling_time_bound / s.control_period) * s.control_period
    (tmp_path / "s.toml").write_text(
        f"t_final = {T!r}\ndt = {s.control_period / 4!r}\ncontrol_period = {s.control_period!r}\n"
        f"torque_limit = {s.torque_limit!r}\n[plant]\ninertia = {s.inertia.tolist()}\n"
        f"[initial]\nrotation_vector = {(0.5 * math.radians(s.max_angle) * np.array([0.6, -0.48, 0.64])).tolist()}\n"
        f"[controller]\ndesign = \"{path}\"\n")
    assert np.array_equal(load_scenario(tmp_path / "s.toml").inertia, s.inertia)
    out = _run(["simulate", str(tmp_path / "s.toml"), "--out", str(tmp_path / "sim"), "--quiet"], capsys)
    assert "settled" in out or "within" in out, out
    res = homatt.SimulationResult.load(next((tmp_path / "sim").rglob("*.npz")))
    assert np.degrees(np.linalg.norm(res.theta_e[-1])) < 0.5  # back near the target after 1.2x its bound
    _run(["verify", "--design", str(path), "--samples", "8", "--chunk-size", "8", "--workers", "1", "--quiet",
          "--out", str(tmp_path / "v")], capsys)
    _run(["export-c", "--design", str(path), "--out", str(tmp_path / "c")], capsys)
    if shutil.which("make") and shutil.which("cc"):
        proc = subprocess.run(["make", "-C", str(tmp_path / "c"), "test"], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stdout + proc.stderr


def _spd(draw_values):
    """An SPD matrix with condition number <= 20 from 3 moments' logs and a rotation vector."""
    logs, rv, scale = draw_values
    w = scale * np.exp(np.asarray(logs))
    Q = exp(np.asarray(rv))
    J = (Q * w) @ Q.T
    return 0.5 * (J + J.T)


inertias = st.tuples(st.lists(st.floats(0.0, math.log(20.0)), min_size=3, max_size=3),
                     st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
                     st.sampled_from([1e-3, 0.05, 2.0, 1500.0])).map(_spd)


@settings(max_examples=40, deadline=None)
@given(J=inertias)
def test_an_inertia_reads_the_same_in_every_input_form(J, tmp_path_factory):
    """9 numbers, a 3x3 list (CLI), TOML ([plant] inertia) and JSON (a saved design's specs) give
    the matrix Python validates, bit for bit; 3 moments give its diagonal."""
    tmp = tmp_path_factory.mktemp("forms")
    python = homatt.loop.plant.validate_inertia(J)
    assert np.array_equal(_inertia_text(",".join(repr(float(x)) for x in J.ravel())), python)
    assert np.array_equal(_inertia_text(json.dumps(J.tolist())), python)
    assert np.array_equal(_inertia_text(",".join(repr(float(x)) for x in np.diag(J))), np.diag(np.diag(J)))
    (tmp / "s.toml").write_text(f"t_final = 1.0\n[plant]\ninertia = {J.tolist()}\n[controller]\ntype = \"u_2\"\n")
    assert np.array_equal(load_scenario(tmp / "s.toml").inertia, python)
    specs = homatt.VehicleSpecs(J, 1.0, 1.0)
    assert np.array_equal(homatt.VehicleSpecs.from_dict(json.loads(json.dumps(specs.as_dict()))).inertia, python)


@pytest.mark.slow
@settings(max_examples=6, deadline=None)
@given(J=inertias)
def test_the_cli_and_python_design_the_same_for_an_inertia_with_products(J, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    limit = 0.05 * float(np.linalg.eigvalsh(J)[-1])
    assert main(["design", "--inertia", json.dumps(J.tolist()), "--torque-limit", repr(limit), "--max-angle", "90",
                 "--save", str(tmp / "d.json")] + FAST) == 0
    _same_gains(tmp / "d.json", design_for_vehicle(J, limit, math.radians(90.0)))


def test_arcsec_and_tracker_noise_are_in_radians():
    assert ARCSEC == pytest.approx(4.84813681109536e-06, rel=1e-15)
    assert spacecraft("cubesat-3u").attitude_noise == pytest.approx(6 * 4.84813681109536e-06)


def test_the_zoo_is_read_only_and_a_ragged_list_is_refused(capsys):
    s = spacecraft("cubesat-3u")
    with pytest.raises(ValueError):
        s.inertia[0, 0] = 99.0
    assert spacecraft("cubesat-3u").inertia[0, 0] != 99.0
    for text in ("[[0.02,0.001,0,0.001],[0.03,0],[0,0,0.04]]", "[[0.02 0 0],[0 1 0],[0 0 1]]", "[[1,2,3],[4,5,6]]"):
        with pytest.raises(ValueError, match=r"--inertia as a list takes \[\[a, b, c\]"):
            _inertia_text(text)
    assert main(["design", "--inertia", "[[0.02,0.001,0,0.001],[0.03,0],[0,0,0.04]]", "--torque-limit", "0.01",
                 "--max-angle", "90"]) == 2
    assert "--inertia as a list" in capsys.readouterr().err
