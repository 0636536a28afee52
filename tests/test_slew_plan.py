"""Planned slews (issue 30): the eigenaxis profile as a reference, its certified tracking design,
and the slews flown from the tracking set's corners and random points against every bound the
plan prints (torque per axis, completion time), the ratio to the bang-bang time, the CLI and its
certificate (a tampered file refused)."""

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from homatt.cli import main
from homatt.loop.results import stays_below_from
from homatt.loop.simulate import simulate
from homatt.loop.trajectories import EigenaxisSlew
from homatt.so3 import exp, log, rotation_angle
from homatt.studies.slew_plan import plan_slew
from homatt.studies.slews import bang_bang_time, eigenaxis_acceleration

J = np.diag([0.02, 0.025, 0.03])  # the README cubesat
LIMIT = 0.01


def test_eigenaxis_slew_is_a_consistent_reference():
    """R_d(0) = R_start, R_d(T) = R_target and after; omega_d and domega_d are the derivatives of
    R_d (central differences of the attitude, of the rate), the profile's rate is continuous and
    its acceleration +-alpha; the duration is 2 sqrt(angle / alpha)."""
    rng = np.random.default_rng(0)
    Ra, Rb = Rotation.random(2, random_state=rng).as_matrix()
    ref = EigenaxisSlew(Ra, Rb, 0.7)
    assert ref.duration == pytest.approx(2 * math.sqrt(ref.angle / 0.7), rel=1e-15)
    R, w, dw = ref.evaluate(np.array([0.0, ref.duration, ref.duration + 3.0]))
    assert np.allclose(R[0], Ra, atol=1e-14) and np.allclose(R[1], Rb, atol=1e-12) and np.allclose(R[2], Rb, atol=1e-12)
    assert np.allclose(w[1:], 0.0) and np.allclose(dw[2], 0.0)
    h = 1e-5
    for t in np.linspace(0.05, ref.duration - 0.05, 7):
        Rm, Rp = ref.evaluate(np.array([t - h, t + h]))[0]
        W = ref.evaluate(np.array(t))[0].T @ (Rp - Rm) / (2 * h)
        _, wt, dwt = ref.evaluate(np.array(t))
        assert np.allclose([W[2, 1], W[0, 2], W[1, 0]], wt, atol=1e-8)
        if abs(t - ref.duration / 2) > 2 * h:
            wm, wp = ref.evaluate(np.array([t - h, t + h]))[1]
            assert np.allclose((wp - wm) / (2 * h), dwt, atol=1e-8)
            assert np.linalg.norm(dwt) == pytest.approx(0.7, rel=1e-12)
    half = ref.duration / 2
    w_before, w_after = ref.evaluate(np.array([half - 1e-12, half + 1e-12]))[1]
    assert np.allclose(w_before, w_after, atol=1e-9)
    with pytest.raises(ValueError, match="nothing to slew"):
        EigenaxisSlew(Ra, Ra, 1.0)
    # from a rate turning away: the double integrator's minimum time, the rate continuous at the switch
    away = EigenaxisSlew(Ra, Rb, 0.7, start_rate=-0.4)
    assert away.duration == pytest.approx(bang_bang_time(away.angle, 0.7, 0.4), rel=1e-14)
    assert away.breakpoints[0] == pytest.approx(0.4 / 0.7) and len(away.breakpoints) == 3
    p = away.profile(np.array([0.0, away.switch - 1e-12, away.switch + 1e-12, away.duration]))
    assert np.allclose(p[0], [0.0, -0.4, 0.7]) and np.allclose(p[1, 1], p[2, 1], atol=1e-9)
    assert np.allclose(p[3, :2], [away.angle, 0.0], atol=1e-12)
    assert np.allclose(away.evaluate(np.array(away.duration))[0], Rb, atol=1e-12)
    with pytest.raises(ValueError, match="overshoots"):
        EigenaxisSlew(Ra, Rb, 0.7, start_rate=2 * math.sqrt(2 * 0.7 * away.angle))
    with pytest.raises(ValueError, match="acceleration"):
        EigenaxisSlew(Ra, Rb, 0.0)


@pytest.fixture(scope="module")
def plans():
    out = {}
    for name, axis in (("z", np.array([0, 0, 1.0])), ("(1,1,1)", np.ones(3) / math.sqrt(3))):
        out[name] = (axis, plan_slew(J, LIMIT, exp(-math.pi / 2 * axis), np.eye(3), control_period=0.01))
    return out


def test_plans_are_certified_and_within_the_number_to_beat(plans):
    """Certified, the profile 1/sqrt(share) of the bang-bang time (exact), the torque bound within
    the design share of the limit; the issue's number: completion within 1.5x of the bang-bang time."""
    for name, (axis, p) in plans.items():
        assert p.design.certified
        alpha = eigenaxis_acceleration(J, LIMIT, axis, math.pi / 2)
        assert p.bang_bang_time == pytest.approx(bang_bang_time(math.pi / 2, alpha), rel=1e-15)
        assert p.reference.duration / p.bang_bang_time == pytest.approx(1 / math.sqrt(p.share), rel=1e-12)
        assert (p.design.guarantee.torque_bound <= 0.95 * LIMIT * (1 + 1e-7)).all()
        assert p.completion_bound <= 1.5 * p.bang_bang_time, name
        print(f"{name}: share {p.share}, completion bound {p.completion_bound:.3f} s = "
              f"{p.completion_bound / p.bang_bang_time:.3f} x bang-bang")


def _starts(p, n_random=6, seed=1):
    """The tracking set's corners (|theta_e| = a along +-x, +-y, +-z with |omega_e| = b along and
    against it) and random points: R(0) = Exp(theta) R_start, omega(0) = R_start^T omega_e."""
    a, b = p.design.specs.max_angle, p.design.specs.max_rate
    Rs = p.reference.R_start
    th, we = [], []
    for i in range(3):
        for s in (1.0, -1.0):
            e = np.zeros(3)
            e[i] = s
            for sw in (1.0, -1.0):
                th.append(a * e)
                we.append(sw * b * e)
    rng = np.random.default_rng(seed)
    for _ in range(n_random):
        u, v = rng.normal(size=(2, 3))
        th.append(a * rng.random() ** (1 / 3) * u / np.linalg.norm(u))
        we.append(b * rng.random() ** (1 / 3) * v / np.linalg.norm(v))
    return [(exp(t) @ Rs, Rs.T @ w) for t, w in zip(th, we)]


def test_every_printed_bound_holds_from_the_tracking_set(plans):
    """From the corners and random points of the tracking set, flown with a 0.1 ms hold (close to the
    continuous-time loop the bounds are proven for): the peak torque on every axis stays within the
    certified bound, but for the hold's own error at the profile's switch (the feed-forward flips
    inside a period: 0.32 % at 0.1 ms, 1.7 % at 1 ms, linear in the period; the 5 % margin is kept for
    it), and the attitude is within 0.01 deg of the target for good by the certified completion bound."""
    h = 1e-4
    for name, (axis, p) in plans.items():
        bound = p.design.guarantee.torque_bound
        T = math.ceil(1.3 * p.completion_bound / h) * h
        worst_time, worst_share, worst_ratio = 0.0, 0.0, 0.0
        for R0, w0 in _starts(p):
            res = simulate(p.controller(), J, p.reference, R0, w0, T, dt=h, control_period=h, monitor=None,
                           saveat=None)
            peak = np.abs(res.torque).max(axis=0)
            worst_ratio = max(worst_ratio, (peak / bound).max())
            t = stays_below_from(res.time, rotation_angle(log(res.R)), math.radians(0.01))
            assert t <= p.completion_bound, (name, t, p.completion_bound)
            worst_time, worst_share = max(worst_time, t), max(worst_share, (peak / LIMIT).max())
        assert worst_ratio <= 1.005, (name, worst_ratio)
        print(f"{name}: worst settling {worst_time:.3f} s <= {p.completion_bound:.3f} s, peak / bound "
              f"{worst_ratio:.5f}, peak share {worst_share:.3f}")
        assert worst_share >= 0.8  # the number: the deciding axis uses at least 80 % of the limit


def test_the_10ms_loop_flies_the_plan_within_the_limit(plans):
    """The README cubesat's 10 ms hold from rest: within 1.2x of the bang-bang time (measured 1.05x
    about z, 1.13x about (1,1,1)), peak torque within the limit and above 80 % of it."""
    for name, (axis, p) in plans.items():
        h = 0.01
        res = simulate(p.controller(), J, p.reference, p.reference.R_start, np.zeros(3),
                       math.ceil(2 * p.completion_bound / h) * h, dt=h, control_period=h, monitor=None)
        t = stays_below_from(res.time, rotation_angle(log(res.R)), math.radians(0.01))
        share = (np.abs(res.torque).max(axis=0) / LIMIT).max()
        assert t <= 1.2 * p.bang_bang_time and 0.8 <= share <= 1.0, (name, t, share)


def test_cli_objective_slew_saves_a_design_certify_rechecks(tmp_path, capsys):
    path = tmp_path / "slew.json"
    assert main(["design", "--inertia", "0.02,0.025,0.03", "--torque-limit", "0.01", "--max-angle", "90",
                 "--objective", "slew", "--slew-axis", "0,0,1", "--save", str(path)]) == 0
    out = capsys.readouterr().out
    assert "certified (interval arithmetic)" in out and "ratio 1.054" in out
    assert main(["certify", str(path)]) == 0
    data = json.loads(path.read_text())
    data["torque_bound"] = [0.5 * x for x in data["torque_bound"]]
    path.write_text(json.dumps(data))
    assert main(["certify", str(path)]) != 0
    capsys.readouterr()
    assert main(["design", "--inertia", "0.02,0.025,0.03", "--torque-limit", "0.01", "--max-angle", "90",
                 "--objective", "slew", "--max-rate", "0.1"]) == 2
    err = capsys.readouterr().err
    assert "--max-rate" in err and len(err.strip().splitlines()) == 1
    assert main(["design", "--inertia", "0.02,0.025,0.03", "--torque-limit", "0.01", "--max-angle", "90",
                 "--start-rate", "-0.05"]) == 2
    assert "only with --objective slew" in capsys.readouterr().err
    assert main(["design", "--inertia", "0.02,0.025,0.03", "--torque-limit", "0.01", "--max-angle", "90",
                 "--objective", "slew", "--slew-axis", "0,0,1", "--start-rate", "-0.05"]) == 0
    out = capsys.readouterr().out
    assert "from -0.05 rad/s about the axis" in out and "certified (interval arithmetic)" in out


# ---------------------------------------------------------------------------------------------
# the profile from a start rate, against the double integrator's minimum-time formulas


@pytest.mark.parametrize("start_rate", [-0.3, -0.05, 0.0, 0.2, 0.5])
def test_profile_from_a_start_rate_meets_the_minimum_time_formulas(start_rate):
    """A rate ``v0`` about the axis, acceleration bound ``a``, angle ``q``: the minimum-time
    profile accelerates to ``v_p = sqrt(a q + v0^2 / 2)`` (the rate at which the remaining angle
    is exactly the braking distance) and brakes: switch ``(v_p - v0)/a``, duration ``(2 v_p -
    v0)/a``; phi and phi' are continuous, phi(T) = q, phi'(T) = 0.  A sign error in the switch for
    a nonzero start rate fails here."""
    a, q = 0.4, 1.2
    ref = EigenaxisSlew(np.eye(3), exp(np.array([0.0, 0.0, q])), a, start_rate)
    vp = math.sqrt(a * q + start_rate ** 2 / 2)
    # an independent derivation: accelerate for t1, brake for t2, t2 = (v0 + a t1)/a and
    # v0 (t1 + t2) + a t1^2 / 2 + a t1 t2 - a t2^2 / 2 = q, solved by scipy
    from scipy.optimize import brentq
    def remaining(t1):
        t2 = (start_rate + a * t1) / a
        return start_rate * t1 + 0.5 * a * t1 ** 2 + (start_rate + a * t1) * t2 - 0.5 * a * t2 ** 2 - q
    t1 = brentq(remaining, 0.0, 20.0)
    assert ref.switch == pytest.approx(t1, rel=1e-10, abs=1e-12)
    assert ref.switch == pytest.approx((vp - start_rate) / a, rel=1e-14)
    assert ref.duration == pytest.approx((2 * vp - start_rate) / a, rel=1e-14)
    eps = 1e-9
    p = ref.profile(np.array([0.0, ref.switch - eps, ref.switch + eps, ref.duration - eps, ref.duration,
                              ref.duration + 1.0]))
    assert p[0, 1] == pytest.approx(start_rate, abs=1e-15)
    assert abs(p[1, 0] - p[2, 0]) < 1e-8 and abs(p[1, 1] - p[2, 1]) < 1e-8  # phi, phi' continuous
    assert p[1, 2] == a and p[2, 2] == -a
    assert p[4, 0] == pytest.approx(q, abs=1e-12) and p[5, 0] == pytest.approx(q, abs=1e-12)
    assert abs(p[3, 1]) < 1e-8 and p[5, 1] == 0.0


def test_a_slew_from_a_start_rate_is_flown_within_its_bounds():
    """Turning away from the target at the start: the plan's profile, flown at a 1 ms hold from the
    start rate, is on target by the completion bound within the torque bound."""
    axis = np.array([0.0, 0.0, 1.0])
    plan = plan_slew(J, LIMIT, exp(-math.radians(90) * axis), np.eye(3), start_rate=-0.05, control_period=1e-3)
    ref, vd = plan.reference, plan.design
    assert ref.start_rate == -0.05 and ref.switch > ref.duration / 2  # it first stops the wrong-way rate
    T = math.ceil(1.2 * plan.completion_bound / 1e-3) * 1e-3
    res = simulate(vd.controller(), J, ref, exp(-math.radians(90) * axis), -0.05 * axis, T, dt=2.5e-4,
                   control_period=1e-3, monitor=None)
    late = res.time >= plan.completion_bound
    assert rotation_angle(log(res.R[late])).max() < math.radians(0.01)
    assert (np.abs(res.torque).max(axis=0) <= LIMIT).all()


# ---------------------------------------------------------------------------------------------
# the saved plan keeps its word: a tampered field is refused unless the file's own profile, flown
# with its gains at a 0.1 ms hold, stays within the file's stated bounds

CUBESAT_12U = np.array([[0.35, 0.004, -0.002], [0.004, 0.42, 0.006], [-0.002, 0.006, 0.21]])


@pytest.fixture(scope="module")
def saved_plan(tmp_path_factory):
    path = tmp_path_factory.mktemp("plan") / "slew.json"
    assert main(["design", "--inertia", "0.02,0.025,0.03", "--torque-limit", "0.01", "--max-angle", "60",
                 "--objective", "slew", "--slew-axis", "1,1,1", "--control-period", "0.01",
                 "--save", str(path)]) == 0
    return json.loads(path.read_text())


def _flies_within_its_bounds(data) -> bool:
    """The file's own profile (start, target, acceleration, start rate) flown with its gains in the
    loop the certificate is for -- the continuous-time law, evaluated at every RK4 stage of a 0.1 ms
    step -- from the profile's start: torque within the stated bound on every axis, on target (0.01
    deg) by the stated completion bound.  (A 0.1 ms zero-order hold is not that loop: the
    finite-time law is not Lipschitz at zero error, and the held torque at the profile's switch
    exceeds the continuous bound by 0.4 % on this plan; the torque margin and the plan's sampled
    check cover the hold.)"""
    import homatt
    p = data["slew"]
    try:
        ref = EigenaxisSlew(np.array(p["R_start"]), np.array(p["R_target"]), p["acceleration"], p["start_rate"])
    except ValueError:
        return False
    c = homatt.HomogeneousController(homatt.design_attitude(data["mu"], np.array(data["K1"]), data["k2"],
                                                            data["epsilon"]))
    T = math.ceil(1.1 * max(ref.duration, p["completion_bound"]) / 1e-4) * 1e-4
    res = simulate(c, np.array(data["specs"]["inertia"]), ref, ref.R_start, ref.start_rate * ref.axis, T, dt=1e-4,
                   sampling="stage", monitor=None)
    late = res.time >= p["completion_bound"]
    return bool((np.abs(res.torque).max(axis=0) <= np.array(data["torque_bound"])).all()
                and np.degrees(rotation_angle(log(np.einsum("nij,jk->nik", res.R[late], ref.R_target.T)))).max() < 0.01)


def _tampered(data):
    """Each numeric field of the profile, the windows and the bounds, changed alone (x 0.5, x 1.5)."""
    out = []
    for key in ("angle", "acceleration", "start_rate", "switch", "duration", "completion_bound"):
        for f in (0.5, 1.5):
            d = json.loads(json.dumps(data))
            d["slew"][key] = d["slew"][key] * f if d["slew"][key] != 0 else 0.01 * (f - 1)
            out.append((f"slew.{key} x {f}", d))
    for key in ("angle", "acceleration", "start_rate", "switch", "duration"):
        for f in (0.5, 1.5):
            d = json.loads(json.dumps(data))
            prof = d["specs"]["reference_profile"]
            prof[key] = prof[key] * f if prof[key] != 0 else 0.01 * (f - 1)
            d["slew"][key] = prof[key]  # the plan changed consistently with the specs
            out.append((f"profile.{key} x {f}", d))
    d = json.loads(json.dumps(data))
    d["specs"]["reference_profile"]["axis"][0] *= 1.5
    out.append(("profile.axis[0] x 1.5", d))
    for k in (0, 40, 120):
        for col in (1, 2, 3, 4, 5, 6, 7):
            for f in (0.5, 1.5):
                d = json.loads(json.dumps(data))
                d["specs"]["reference_windows"][k][col] *= f
                out.append((f"window {k} column {col} x {f}", d))
    for key in ("reference_rate", "reference_acceleration"):
        for f in (0.5, 1.5):
            d = json.loads(json.dumps(data))
            d["specs"][key] *= f
            out.append((f"specs.{key} x {f}", d))
    for key, f in (("settling_time_bound", 0.5), ("settling_time_bound", 1.5)):
        d = json.loads(json.dumps(data))
        d[key] *= f
        out.append((f"{key} x {f}", d))
    for i in range(3):
        for f in (0.5, 1.5):
            d = json.loads(json.dumps(data))
            d["torque_bound"][i] *= f
            out.append((f"torque_bound[{i}] x {f}", d))
    return out


@pytest.mark.slow
def test_a_tampered_plan_is_refused_unless_its_own_profile_keeps_the_bounds(saved_plan, tmp_path, capsys):
    path = tmp_path / "t.json"
    path.write_text(json.dumps(saved_plan))
    assert main(["certify", str(path)]) == 0
    capsys.readouterr()
    accepted_bad, refused = [], 0
    for name, d in _tampered(saved_plan):
        path.write_text(json.dumps(d))
        code = main(["certify", str(path)])
        capsys.readouterr()
        if code == 0:
            if not _flies_within_its_bounds(d):
                accepted_bad.append(name)
        else:
            refused += 1
    assert not accepted_bad, accepted_bad
    assert refused >= 40  # every lowered bound, every profile change, every broken tiling


@pytest.mark.slow
def test_the_12U_plan_at_5_Hz_keeps_the_sampled_peak_within_the_limit(capsys):
    """At h = 0.2 s the share 0.9's tracking design commands more than the limit in the sampled loop;
    the plan slows the tracking gains (time scaling, certificate kept) rather than the profile, and
    the plan printed flies within the limit."""
    assert main(["design", "--inertia", ",".join(str(x) for x in CUBESAT_12U.ravel()), "--torque-limit", "0.004",
                 "--max-angle", "120", "--objective", "slew", "--control-period", "0.2"]) == 0
    out = capsys.readouterr().out
    share = float(out.split(" x the eigenaxis limit")[0].split("= ")[-1])
    of_limit = float(out.split(" of the limit; measured")[0].split("(")[-1])
    assert of_limit <= 1.0
    k2 = float(out.split("k2 = ")[1].split(",")[0])
    from homatt.studies.slews import slew_axes
    axis = slew_axes(CUBESAT_12U, np.full(3, 0.004), math.radians(120))["worst"]
    fast = plan_slew(CUBESAT_12U, 0.004, exp(-math.radians(120) * axis), np.eye(3), control_period=0.2,
                     tracking_angle=math.radians(0.0573), shares=[share], sampled_check=False, certify=False)
    res = simulate(fast.controller(), CUBESAT_12U, fast.reference, fast.reference.R_start, np.zeros(3),
                   math.ceil(7.5 * fast.completion_bound) * 0.2, dt=0.05, control_period=0.2, monitor=None)
    assert (np.abs(res.torque).max(axis=0) > 0.004).any()  # the full-speed tracking gains exceed the limit
    assert k2 < fast.design.design.k2 * 0.99  # and were slowed


@pytest.mark.slow
def test_the_12U_slew_as_flown_keeps_its_practical_completion_time(tmp_path, capsys):
    """The 12U at 5 Hz with one period of delay, 5e-5 rad / 1e-5 rad/s noise, +-8 % inertia and a
    5e-6 N m disturbance: the plan for that loop prints a practical completion time and torque
    (verified by its check and adversary), an adversary of another seed breaks none of them, the
    loop does not reach the limit, and homatt verify --practical agrees."""
    path = tmp_path / "slew.json"
    assert main(["design", "--inertia", ",".join(str(x) for x in CUBESAT_12U.ravel()), "--torque-limit", "0.004",
                 "--max-angle", "120", "--objective", "slew", "--control-period", "0.2", "--delay", "1",
                 "--attitude-noise", "5e-5", "--rate-noise", "1e-5", "--inertia-uncertainty", "0.08",
                 "--disturbance-torque", "5e-6", "--save", str(path)]) == 0
    out = capsys.readouterr().out
    assert "The slew as flown: h = 0.2 s (zoh, one period of delay)" in out and "on target (both) by" in out
    from homatt.design.vehicle_design import VehicleDesign
    from homatt.studies.real_loop import falsify_guarantee
    data = json.loads(path.read_text())
    vd = VehicleDesign.load(path)
    g = vd.practical
    assert g is not None and not g.saturated and g.checked["adversary"]["runs"] >= 900
    p = data["slew"]
    ref = EigenaxisSlew(np.array(p["R_start"]), np.array(p["R_target"]), p["acceleration"], p["start_rate"])
    f = falsify_guarantee(vd, 512, seed=7, reference=ref)
    assert f["diverged"] == 0
    assert all(x <= 1.0 for x in f["ratios"].values()), f["ratios"]
    assert (np.array(f["peak_torque"]) < 0.004).all()
    assert g.time_to_accuracy >= p["duration"]
    assert main(["certify", str(path)]) == 0
    assert main(["verify", "--design", str(path), "--practical", "--adversary", "128", "--quiet",
                 "--out", str(tmp_path / "v")]) == 0
    assert "no bound broken" in capsys.readouterr().out


def test_a_saved_plan_flies_its_profile_in_a_scenario(tmp_path, capsys):
    """[controller] design = "slew.json" (and homatt simulate --design slew.json) flies the plan's
    profile from the profile's start, not the tracking gains from the scenario's start: on target
    at the end."""
    from homatt.scenario import load_scenario, run_scenario
    path = tmp_path / "slew.json"
    assert main(["design", "--inertia", "0.02,0.025,0.03", "--torque-limit", "0.01", "--max-angle", "90",
                 "--objective", "slew", "--slew-axis", "0,0,1", "--control-period", "0.01", "--save", str(path)]) == 0
    capsys.readouterr()
    toml = (f't_final = 8.0\ndt = 0.0025\ncontrol_period = 0.01\ntorque_limit = 0.01\n[plant]\n'
            f'inertia = [0.02, 0.025, 0.03]\n[controller]\ndesign = "{path}"\n')
    (tmp_path / "s.toml").write_text(toml)
    scn = load_scenario(tmp_path / "s.toml")
    assert isinstance(scn.reference, EigenaxisSlew)
    assert np.allclose(scn.R0, exp(-math.radians(90) * np.array([0.0, 0.0, 1.0])), atol=1e-12)
    run_scenario(tmp_path / "s.toml", out=tmp_path / "out")
    import homatt
    res = homatt.SimulationResult.load(next((tmp_path / "out").rglob("*.npz")))
    assert np.degrees(np.linalg.norm(res.theta_e[-1])) < 0.01 and np.degrees(rotation_angle(log(res.R[-1]))) < 0.01
    assert main(["simulate", str(tmp_path / "s.toml"), "--design", str(path), "--out", str(tmp_path / "cli"),
                 "--quiet"]) == 0


def test_objective_slew_refuses_the_auto_digital_law_in_one_line(capsys):
    assert main(["design", "--inertia", "0.02,0.025,0.03", "--torque-limit", "0.01", "--max-angle", "90",
                 "--objective", "slew", "--digital-law", "auto"]) == 2
    err = capsys.readouterr().err
    assert "--digital-law auto" in err and len(err.strip().splitlines()) == 1
