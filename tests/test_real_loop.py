"""The real loop (docs/real-loop.md): its specs, the parts that model it (worst-sign noise, one
period of delay, the exit-time watcher), the verified practical guarantee and the design for it.

The guarantee is checked the way its docstring says it holds: on runs it was not made from
(another seed: other random initial errors, inertias, noise and disturbance directions), every
run must meet every bound, and each bound must be within 10x of the worst of those runs.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

import homatt
from homatt.cli import main
from homatt.design.real_loop import (ACCURACY_MARGIN, TIME_MARGIN, LoopSpecs, PracticalGuarantee, gaussian_bound,
                                     inertia_vertices)
from homatt.design.vehicle_design import VehicleDesign, design_for_vehicle
from homatt.loop.events import ExitTimes
from homatt.loop.sensors import ComputationDelay, MeasurementNoise, SensorBias
from homatt.scenario import run_scenario, scenario_summary_lines
from homatt.studies.sampling_study import period2_amplitude
from homatt.studies.real_loop import (check_real_loop, design_for_real_loop, practical_guarantee,
                                      verify_guarantee)

CUBESAT_6U = np.array([[0.12, 0.002, -0.001], [0.002, 0.14, 0.003], [-0.001, 0.003, 0.06]])
PAPER_J = 1e-2 * np.diag([1.0, 0.82, 1.48])


# ---------------------------------------------------------------------------------------------
# specs


@pytest.mark.parametrize("kwargs, words", [
    ({"control_period": 0.0}, "control_period must be > 0"),
    ({"delay": 2}, "delay must be 0 or 1"),
    ({"delay": True}, "delay must be 0 or 1"),
    ({"digital_law": "si_hpc"}, "digital_law must be one of zoh, implicit, semi-implicit, auto"),
    ({"attitude_noise": -1e-3}, "attitude_noise must be a finite number >= 0"),
    ({"rate_noise": float("nan")}, "rate_noise"),
    ({"attitude_noise": 0.5}, "at most 0.1 rad"),
    ({"inertia_uncertainty": 0.5}, "inertia_uncertainty must lie in [0, 0.5)"),
    ({"disturbance_torque": "abc"}, "disturbance_torque"),
])
def test_loop_specs_refuse_bad_values_naming_them(kwargs, words):
    with pytest.raises((ValueError, TypeError), match=words.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[")):
        LoopSpecs(**kwargs)


def test_loop_specs_round_trip_and_gaussian_bound():
    lp = LoopSpecs(0.1, 1, "implicit", 5e-5, 1e-5, 0.1, 1e-6)
    assert LoopSpecs.from_dict(lp.as_dict()) == lp
    assert not lp.ideal and LoopSpecs(0.01).ideal
    bound, p = gaussian_bound(1e-5, 3.0)
    assert bound == pytest.approx(3e-5, rel=1e-15)
    assert p == pytest.approx(0.99730020393674, abs=1e-12)  # the 3-sigma probability, erf(3/sqrt 2)


def test_inertia_vertices_are_the_loewner_interval_corners():
    D = 0.1
    V = inertia_vertices(CUBESAT_6U, D)
    w, Q = np.linalg.eigh(CUBESAT_6U)
    S_inv = (Q / np.sqrt(w)) @ Q.T
    for J in V:
        # J0^{-1/2} J J0^{-1/2} has eigenvalues exactly 1 +- D: on the boundary of both bounds
        e = np.linalg.eigvalsh(S_inv @ J @ S_inv)
        assert np.all(np.isclose(e, 1 - D, atol=1e-12) | np.isclose(e, 1 + D, atol=1e-12))
        assert np.allclose(J, J.T, atol=0)
    assert any(np.allclose(J, (1 + D) * CUBESAT_6U, rtol=1e-12) for J in V)
    assert any(np.allclose(J, (1 - D) * CUBESAT_6U, rtol=1e-12) for J in V)


# ---------------------------------------------------------------------------------------------
# the parts: against the tracker evaluated on the recorded states


def _recorded(sensor, h=0.01, steps=40):
    d = homatt.design_attitude(-1 / 3, 12, 6, 0.05)
    ctrl = homatt.HomogeneousController(d)
    ref = homatt.ConstantAttitude(np.eye(3))
    R0 = homatt.so3.exp(np.array([0.4, -0.3, 0.2]))
    res = homatt.simulate(ctrl, PAPER_J, ref, R0, np.array([0.1, 0.0, -0.2]), steps * h, dt=h, control_period=h,
                          sensor=sensor, monitor=None)
    tracker = homatt.AttitudeTracker(ctrl, PAPER_J, ref)
    return res, tracker


def test_sensor_bias_alternates_and_the_delay_uses_the_previous_measurement():
    b_R, b_w = np.array([1e-2, -2e-2, 5e-3]), np.array([3e-2, 0.0, -1e-2])
    res, tracker = _recorded(SensorBias(b_R, b_w, alternate=True))
    for k in range(0, 30):
        s = 1.0 if k % 2 == 0 else -1.0
        M = tracker(res.time[k], homatt.so3.exp(s * b_R) @ res.R[k], res.omega[k] + s * b_w)
        assert np.allclose(res.torque[k], M, rtol=1e-12, atol=1e-15), k
    res, tracker = _recorded(ComputationDelay())
    assert np.allclose(res.torque[0], tracker(0.0, res.R[0], res.omega[0]), rtol=1e-12, atol=1e-15)
    for k in range(1, 30):
        M = tracker(res.time[k], res.R[k - 1], res.omega[k - 1])
        assert np.allclose(res.torque[k], M, rtol=1e-12, atol=1e-15), k
    # noise then delay: the delayed measurement carries the noise drawn with it
    noise = MeasurementNoise(1e-2, 1e-2)
    res, tracker = _recorded((noise, ComputationDelay()))
    draws = noise.draw(0, 30)
    for k in range(1, 30):
        n = draws[k - 1]
        M = tracker(res.time[k], homatt.so3.exp(n[:3]) @ res.R[k - 1], res.omega[k - 1] + n[3:])
        assert np.allclose(res.torque[k], M, rtol=1e-12, atol=1e-15), k


def test_constant_bias_moves_the_equilibrium_by_exactly_the_bias():
    b_R = np.array([2e-3, -1e-3, 1.5e-3])
    res, _ = _recorded(SensorBias(b_R, np.zeros(3)), h=1e-3, steps=8000)
    # the loop drives the measured error Exp(b) R_e to 0: R_e -> Exp(-b)
    assert np.allclose(res.theta_e[-1], -b_R, atol=1e-9)


def test_exit_times_equal_the_last_exits_of_the_recorded_trajectory():
    levels = tuple(np.logspace(-8, 0, 17).tolist())
    d = homatt.design_attitude(-1 / 3, 12, 6, 0.05)
    R0 = homatt.so3.exp(np.array([[1.0, 0.5, 0.2], [-2.0, 0.1, 0.4]]))
    w0 = np.array([[0.0, -1.0, 0.0], [0.5, 0.5, 0.0]])
    res = homatt.simulate_batch(homatt.HomogeneousController(d), PAPER_J, homatt.ConstantAttitude(np.eye(3)), R0, w0,
                                4.0, sensor=MeasurementNoise(1e-4, 1e-4), events=ExitTimes(levels))
    L, last = res.exit_times()
    assert np.array_equal(L, levels)
    for i, tr in enumerate(res.trajectories):
        th = np.linalg.norm(tr.theta_e, axis=1)
        om = np.linalg.norm(tr.omega_e, axis=1)
        for j, lev in enumerate(levels):
            for q, e in ((0, th), (1, om)):
                above = np.flatnonzero(e > lev)
                expect = tr.time[above[-1]] if above.size else 0.0
                assert last[i, q, j] == pytest.approx(expect, abs=1e-12), (i, q, lev)
    with pytest.raises(ValueError, match="no ExitTimes watcher"):
        homatt.simulate_batch(homatt.HomogeneousController(d), PAPER_J, homatt.ConstantAttitude(np.eye(3)), R0, w0,
                              0.01).exit_times()
    with pytest.raises(ValueError, match="increasing positive"):
        ExitTimes((1.0, 0.5))


# ---------------------------------------------------------------------------------------------
# the practical guarantee


@pytest.fixture(scope="module")
def cubesat_design():
    """The issue's 6U CubeSat at 10 Hz: 5e-5 rad / 1e-5 rad/s bounded noise, inertia +-10 %,
    a 1e-6 N m disturbance, 120 deg / 0.02 rad/s initial set."""
    loop = LoopSpecs(0.1, 0, "zoh", 5e-5, 1e-5, 0.1, 1e-6)
    return design_for_real_loop(CUBESAT_6U, 0.003, math.radians(120), 0.02, loop=loop, certify=False)


def test_cubesat_guarantee_holds_on_2000_new_runs_within_10x(cubesat_design):
    vd = cubesat_design
    g = vd.practical
    assert g.method == "verified" and g.checked["runs"] >= 200
    v = verify_guarantee(vd, runs=2000, seed=11)
    assert v["runs"] == 2000 and v["diverged"] == 0
    assert v["time_violations"] == 0 and v["torque_violations"] == 0
    r = v["ratios"]
    for name in ("time", "attitude", "rate"):
        assert 1.0 <= r[name] <= 10.0, (name, r[name])
    assert all(1.0 <= x <= 10.0 for x in r["torque"]), r["torque"]
    # the noise alone moves the equilibrium by up to |n_R| = sqrt(3) 5e-5 rad (a constant corner)
    assert g.checked["worst_attitude_error"] >= math.sqrt(3) * 5e-5 * (1 - 1e-3)
    assert g.attitude_accuracy < math.radians(0.05)


def test_guarantee_tends_to_the_continuous_one_and_follows_homogeneity_in_h():
    """Without noise, inertia error or disturbance, the sampled loop's accuracies shrink as
    h^((1 - mu)/(-mu)) (attitude) and h^(1/(-mu)) (rate) -- the period-2 orbit at the homogeneous
    scale where the period h r^mu is fixed -- and the time to them approaches Theorem 3's."""
    vd = design_for_vehicle(PAPER_J, 0.5, math.radians(90), 1.0, mu=-1 / 3, certify=False)
    hs = np.array([2e-3, 4e-3, 8e-3, 16e-3])
    g = [practical_guarantee(vd, LoopSpecs(h), runs=48) for h in hs]
    a = np.array([x.attitude_accuracy for x in g])
    b = np.array([x.rate_accuracy for x in g])
    mu = -1 / 3
    assert np.polyfit(np.log(hs), np.log(a), 1)[0] == pytest.approx((1 - mu) / -mu, abs=0.1)
    assert np.polyfit(np.log(hs), np.log(b), 1)[0] == pytest.approx(1 / -mu, abs=0.1)
    # the constant too: the measured rate floor is the period-2 orbit's closed form
    # sqrt(k1) (k2 h / 2)^(-1/mu) (docs/discretization.md)
    w_star = period2_amplitude(hs, mu, float(vd.design.K1[0, 0]), vd.design.k2)
    assert np.allclose([x.checked["worst_rate_error"] for x in g], w_star, rtol=1e-6)
    T = vd.guarantee.settling_time_bound
    for x, h in zip(g, hs):
        # the nearly continuous loop settles within Theorem 3's bound; the verified time is that
        # measurement times its margin
        assert x.checked["worst_time"] <= T
        assert x.time_to_accuracy == pytest.approx(TIME_MARGIN * x.checked["worst_time"] + 2 * h, rel=1e-12)
    # noise makes every bound larger
    noisy = practical_guarantee(vd, LoopSpecs(2e-3, attitude_noise=1e-4, rate_noise=1e-4), runs=48)
    assert noisy.attitude_accuracy > 100 * g[0].attitude_accuracy and noisy.rate_accuracy > 10 * g[0].rate_accuracy


def test_disturbance_enters_with_the_iss_exponent():
    """A bounded torque holds the loop where r^(1+mu) ~ |delta|: |theta_e| ~ tau^((1-mu)/(1+mu)),
    tau^2 for mu = -1/3 (docs/robustness.md; homatt robustness fits 1.97 +- 0.04)."""
    vd = design_for_vehicle(PAPER_J, 0.5, math.radians(90), 1.0, mu=-1 / 3, certify=False)
    taus = np.array([1e-4, 4e-4, 1.6e-3, 6.4e-3])
    a = [practical_guarantee(vd, LoopSpecs(1e-3, disturbance_torque=t), runs=32).checked["worst_attitude_error"]
         for t in taus]
    assert np.polyfit(np.log(taus), np.log(a), 1)[0] == pytest.approx(2.0, abs=0.1)


def test_delay_and_digital_law_enter_the_guarantee():
    vd = design_for_vehicle(PAPER_J, 0.5, math.radians(90), 1.0, mu=-1 / 3, certify=False)
    zoh = practical_guarantee(vd, LoopSpecs(8e-3), runs=32)
    late = practical_guarantee(vd, LoopSpecs(8e-3, delay=1), runs=32)
    implicit = practical_guarantee(vd, LoopSpecs(8e-3, digital_law="implicit"), runs=32)
    semi = practical_guarantee(vd, LoopSpecs(8e-3, digital_law="semi-implicit"), runs=32)
    assert late.rate_accuracy > 2 * zoh.rate_accuracy  # a delay excites the sampled loop
    assert implicit.rate_accuracy < 1e-3 * zoh.rate_accuracy  # the implicit law keeps no orbit
    assert semi.rate_accuracy < 1e-3 * zoh.rate_accuracy  # nor does the semi-implicit one


def test_accuracy_specs_pick_a_design_or_say_what_the_period_allows():
    loop = LoopSpecs(0.1, 0, "zoh", 5e-5, 1e-5, 0.1, 1e-6)
    vd = design_for_real_loop(CUBESAT_6U, 0.003, math.radians(120), 0.02, loop=loop, certify=False, mu=-1 / 3,
                              pointing_accuracy=math.radians(0.02), rate_stability=3e-4, check_runs=48,
                              search_runs=32)
    g = vd.practical
    assert g.attitude_accuracy == math.radians(0.02) and g.rate_accuracy == 3e-4
    assert g.checked["worst_attitude_error"] * ACCURACY_MARGIN <= g.attitude_accuracy
    with pytest.raises(homatt.DesignInfeasibleError, match=r"at h = 0.1 s .* best guaranteed accuracy is"):
        design_for_real_loop(CUBESAT_6U, 0.003, math.radians(120), 0.02, loop=loop, certify=False, mu=-1 / 3,
                             pointing_accuracy=math.radians(1e-4), check_runs=16, search_runs=16)


def test_saved_design_keeps_its_practical_guarantee(tmp_path, cubesat_design):
    path = tmp_path / "sat.json"
    cubesat_design.save(path)
    back = VehicleDesign.load(path)
    assert isinstance(back.practical, PracticalGuarantee)
    assert back.practical.as_dict() == cubesat_design.practical.as_dict()
    data = json.loads(path.read_text())
    data["practical"]["delay"] = 5
    path.write_text(json.dumps(data))
    with pytest.raises(homatt.FileFormatError, match="practical"):
        VehicleDesign.load(path)


# ---------------------------------------------------------------------------------------------
# the command line


SAT = ["design", "--inertia", "0.02,0.025,0.03", "--torque-limit", "0.01", "--max-angle", "90", "--max-rate", "0.05"]


def test_cli_prints_the_practical_guarantee_and_its_json(capsys):
    assert main(SAT + ["--control-period", "0.01", "--attitude-noise", "1e-4", "--check", "48", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    p = out["practical"]
    for key in ("control_period", "delay", "digital_law", "attitude_noise", "rate_noise", "inertia_uncertainty",
                "disturbance_torque", "time_to_accuracy", "attitude_accuracy", "rate_accuracy", "torque_bound",
                "method", "checked"):
        assert key in p, key
    assert p["method"] == "verified" and p["control_period"] == 0.01 and p["checked"]["runs"] == 48
    for key in ("runs", "worst_attitude_error", "worst_rate_error", "worst_time", "peak_torque"):
        assert key in p["checked"]
    assert "checked by simulation" not in out["applies_to"]
    assert main(SAT + ["--check", "0"]) == 0
    text = capsys.readouterr().out
    assert "practical guarantee   not computed (--check 0)" in text


@pytest.mark.parametrize("extra, words", [
    (["--delay", "2"], "--delay takes 0 or 1"),
    (["--check", "1.5"], "--check takes a whole number"),
    (["--attitude-noise", "-1"], "attitude_noise must be a finite number >= 0"),
    (["--check", "0", "--pointing-accuracy", "0.1"], "need the check"),
])
def test_cli_refuses_bad_loop_specs_in_one_line(capsys, extra, words):
    assert main(SAT + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


# ---------------------------------------------------------------------------------------------
# saved designs in scenarios, and the run judged against the guarantee that applies to it

SCENARIO = """
t_final = 250.0
dt = 0.025
control_period = 0.1
seeds = [3]
torque_limit = 0.003
[plant]
inertia = [[0.13, 0.002, -0.001], [0.002, 0.15, 0.003], [-0.001, 0.003, 0.065]]
[initial]
rotation_vector = [1.5, 1.0, 0.5]
[reference]
type = "constant"
[controller]
design = "sat.json"
[noise]
attitude = {noise}
rate = 1e-5
[disturbance]
constant_torque = [5e-7, 0.0, 5e-7]
"""


def test_a_saved_design_flies_in_a_scenario_and_its_guarantee_judges_the_run(tmp_path, cubesat_design):
    cubesat_design.save(tmp_path / "sat.json")
    (tmp_path / "ok.toml").write_text(SCENARIO.format(noise="5e-5"))
    s = run_scenario(tmp_path / "ok.toml", out=tmp_path / "ok")
    r = s["runs"][0]
    p = r["practical"]
    assert p["applies"] and p["met"] is True and p["within_from"] <= p["time_to_accuracy"]
    assert r["bound_respected"] is None  # Theorem 3's bound does not apply under noise: not "false"
    assert r["design"]["gains"]["k2"] == cubesat_design.design.k2
    lines = scenario_summary_lines(s, "ok")
    assert any("practical guarantee" in line and ": met" in line for line in lines)
    # twice the noise the guarantee covers: it says so instead of judging
    (tmp_path / "loud.toml").write_text(SCENARIO.format(noise="1e-4"))
    r = run_scenario(tmp_path / "loud.toml", out=tmp_path / "loud")["runs"][0]
    assert not r["practical"]["applies"] and r["practical"]["met"] is None
    assert "measurement noise beyond" in r["practical"]["why_not"][0]
    # a computation delay the guarantee was not made for: flown (ComputationDelay), and said
    (tmp_path / "late.toml").write_text("delay = 1\n" + SCENARIO.format(noise="5e-5"))
    r = run_scenario(tmp_path / "late.toml", out=tmp_path / "late")["runs"][0]
    assert not r["practical"]["applies"] and "delay" in r["practical"]["why_not"][0]
    with pytest.raises(ValueError, match="scenario key delay: 0 or 1"):
        run_scenario("delay = 2\n" + SCENARIO.format(noise="5e-5"), out=tmp_path / "bad")
    # --design in place of the scenario's [controller]
    assert main(["simulate", str(tmp_path / "loud.toml"), "--design", str(tmp_path / "sat.json"),
                 "--out", str(tmp_path / "cli"), "--quiet"]) == 0


@pytest.mark.slow
def test_verify_practical_runs_in_chunks_on_dask(tmp_path, cubesat_design):
    """homatt verify --design F --practical: new runs in resumable chunks on a LocalCluster, the
    same verdict as the in-process batch computes from the same columns."""
    pytest.importorskip("distributed")
    cubesat_design.save(tmp_path / "sat.json")
    args = ["verify", "--design", str(tmp_path / "sat.json"), "--practical", "--samples", "300", "--chunk-size", "150",
            "--out", str(tmp_path / "v"), "--workers", "2", "--quiet"]
    assert main(args) == 0
    v = json.loads((tmp_path / "v" / "practical.json").read_text())
    assert v["runs"] == 300 and v["chunks"] == 2
    assert v["time_violations"] == 0 and v["torque_violations"] == 0 and v["diverged"] == 0
    assert 1.0 <= v["ratios"]["attitude"] <= 10.0 and 1.0 <= v["ratios"]["time"] <= 10.0
    # chunk 0 holds the corners: the batch of its 150 runs, computed here, gives its columns
    import pandas as pd

    from homatt.studies.real_loop import practical_chunk, practical_settings

    first = pd.read_parquet(tmp_path / "v" / "chunks" / "chunk-000000.parquet")
    again = practical_chunk(practical_settings(cubesat_design, 300, 1, 150), 0)
    assert np.array_equal(first["t_exit"].to_numpy(), again["t_exit"])
    assert main(args) == 0  # resumed: both chunks reused


def test_tracker_wheel_momentum_single_and_batch_before_saturation():
    d = homatt.design_attitude(-1 / 3, 12, 6, 0.05)
    J = PAPER_J
    rng = np.random.default_rng(3)
    R = homatt.so3.exp(rng.normal(size=(5, 3)))
    w = rng.normal(size=(5, 3))
    h = rng.normal(size=(5, 3)) * 0.05
    free = homatt.AttitudeTracker(homatt.HomogeneousController(d), J, homatt.ConstantAttitude())
    limited = homatt.AttitudeTracker(homatt.HomogeneousController(d), J, homatt.ConstantAttitude(), torque_limit=0.05)
    base = np.stack([free(0.0, R[k], w[k]) for k in range(5)])
    want = base + np.cross(w, h)  # eq. (23) with omega x (J omega + h_w)
    assert np.allclose(np.stack([free(0.0, R[k], w[k], wheel_momentum=h[k]) for k in range(5)]), want, rtol=1e-13,
                       atol=1e-15)
    assert np.allclose(free(0.0, R, w, wheel_momentum=h), want, rtol=1e-13, atol=1e-15)
    clipped = np.clip(want, -0.05, 0.05)
    assert (np.abs(want) > 0.05).any()  # the saturation acts after the wheels' term
    assert np.allclose(limited(0.0, R, w, wheel_momentum=h), clipped, rtol=1e-13, atol=1e-15)
    assert np.allclose(limited(0.0, R[0], w[0], wheel_momentum=h[0]), clipped[0], rtol=1e-13, atol=1e-15)
    with pytest.raises(ValueError, match="wheel_momentum"):
        free(0.0, R, w, wheel_momentum=np.ones((2, 3)))


def test_a_period_nothing_works_at_is_refused_with_the_largest_that_works():
    loop = LoopSpecs(4.096, 0, "zoh", 1e-3, 1e-3, 0.1, 1e-3)
    with pytest.raises(homatt.DesignInfeasibleError,
                       match=r"at h = 4.096 s every candidate design diverges or does not settle; the largest period "
                             r"that works \(of h / 2\^j\) is 1.024 s"):
        design_for_real_loop(PAPER_J, 0.5, math.radians(90), 1.0, loop=loop, certify=False, mu=-1 / 3,
                             search_runs=64)


def test_reference_bounds_are_flown_and_the_guarantee_holds_on_new_references():
    """With |omega_d| <= W and |domega_d| <= A the check flies constant spins at W and a rate
    vector turning at A / W; a recheck with another seed (other axes) stays within every bound."""
    loop = LoopSpecs(0.05, 0, "zoh", 5e-5, 1e-5, 0.1, 1e-6)
    vd = homatt.design_for_vehicle([0.02, 0.025, 0.03], 0.01, math.radians(90), 0.05, reference_rate=0.02,
                                   reference_acceleration=0.002, control_period=0.05, certify=False)
    g = practical_guarantee(vd, loop, runs=96)
    vd = dataclasses.replace(vd, practical=g)
    assert "3 references" in g.checked["varied"]
    v = verify_guarantee(vd, runs=192, seed=5)
    assert v["time_violations"] == 0 and v["torque_violations"] == 0 and v["diverged"] == 0
    assert 1.0 <= v["ratios"]["attitude"] <= 10.0 and 1.0 <= v["ratios"]["rate"] <= 10.0
