"""Design from a vehicle's specs: the set's level, the torque bound, time scaling, the certificate,
and the sampled loop simulated over the set (docs/design.md).

Oracles written here, not homatt's: the canonical homogeneous norm by root finding on
``||expm(-s G) xi||_P = 1`` (scipy), u_hom from eq. (20) and the torque from eq.
(23) typed from the paper, the rate of convergence from the pencil's definition.
"""

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

import homatt
from homatt.design.certificate import certify_design
from homatt.experiments import constants as C
from homatt.design.set_bounds import VehicleSpecs, initial_level, set_guarantee
from homatt.so3 import exp
from homatt.studies.design_check import check_by_simulation
from homatt.design.vehicle_design import (DesignInfeasibleError, VehicleDesign, _ScaledFamily, _Shape,
                                   design_for_vehicle, design_from_pd)

SAT_J = [0.02, 0.025, 0.03]


def norm_oracle(G, P, xi):
    """Definition 1: ||xi||_d = e^s with ||expm(-s G) xi||_P = 1 (bisection-free brentq on s)."""
    def f(s):
        y = scipy.linalg.expm(-s * G) @ xi
        return math.log(y @ P @ y) / 2

    return math.exp(scipy.optimize.brentq(f, -60, 60, xtol=1e-14))


def u_hom_oracle(design, xi):
    """eq. (20): u = ||xi||_d^(1+mu) K d(-ln ||xi||_d) xi."""
    r = norm_oracle(design.G_d, design.P, xi)
    return r ** (1 + design.mu) * design.K @ scipy.linalg.expm(-math.log(r) * design.G_d) @ xi


def torque_oracle(J, u, R_d, omega, omega_d, domega_d):
    """eq. (23): M = J [R_d^T u - omega_d^ omega + domega_d] + omega x J omega."""
    return J @ (R_d.T @ u - np.cross(omega_d, omega) + domega_d) + np.cross(omega, J @ omega)


@pytest.fixture(scope="module")
def satellite():
    return design_for_vehicle(SAT_J, 0.01, math.radians(90), 0.05)


@pytest.fixture(scope="module")
def paper_vehicle():
    ref = homatt.paper_reference(horizon=30.0)
    return design_for_vehicle(C.INERTIA, 0.5, math.pi, 1.0, reference=ref, reference_horizon=10.0), ref


def test_level_is_the_norm_of_the_worst_corner_and_bounds_the_set(satellite):
    d, sp = satellite.design, satellite.specs
    r0 = satellite.guarantee.level
    lam, V = np.linalg.eigh(d.K1)
    v = V[:, 0]  # K1's weakest direction: theta_e and omega_e aligned along it
    corner = np.concatenate([sp.max_angle * v, sp.max_rate * v])
    assert abs(norm_oracle(d.G_d, d.P, corner) / r0 - 1) < 1e-10
    rng = np.random.default_rng(3)
    for _ in range(60):
        th, om = rng.normal(size=3), rng.normal(size=3)
        xi = np.concatenate([th / np.linalg.norm(th) * sp.max_angle * rng.random() ** 0.3,
                             om / np.linalg.norm(om) * sp.max_rate * rng.random() ** 0.3])
        assert norm_oracle(d.G_d, d.P, xi) <= r0 * (1 + 1e-12)


def test_initial_level_limits():
    assert initial_level(-0.5, 2.0, 0.1, 0.0, 0.0) == 0.0
    # omega only: r0^2 = b^2 lambda_max(K1^-1)
    assert abs(initial_level(-0.5, 4.0, 0.1, 0.0, 0.3) - 0.6) < 1e-14
    # theta only: r0^(2(1-mu)) = a^2
    assert abs(initial_level(-1 / 3, 4.0, 0.1, 2.0, 0.0) - 2.0 ** (3 / 4)) < 1e-14
    # outside its domain: an error naming the argument, never a silent number
    for args, name in (((1.0, 4.0, 0.1, 1.0, 1.0), "mu"), ((math.nan, 4.0, 0.1, 1.0, 1.0), "mu"),
                       ((-0.5, 0.0, 0.1, 1.0, 1.0), "lam_max_K1_inv"), ((-0.5, 4.0, 0.1, -1.0, 1.0), "a"),
                       ((-0.5, 4.0, 0.1, 1.0, math.nan), "b")):
        with pytest.raises(ValueError, match=name):
            initial_level(*args)


def test_initial_level_is_the_root_brentq_finds():
    """The compiled Newton iteration against scipy's brentq on the same equation, over degrees,
    couplings and sets from tiny to large (every term present, and each pair alone)."""
    rng = np.random.default_rng(21)
    for k in range(400):
        mu = rng.uniform(-1.0, 0.9)
        lam_inv, eps = 10 ** rng.uniform(-3, 3), rng.uniform(0.0, 0.9)
        a, b = 10 ** rng.uniform(-6, 0.5), 10 ** rng.uniform(-6, 3)
        if k % 4 == 1:
            a = 0.0
        elif k % 4 == 2:
            eps = 0.0
        terms = [(a * a, 2 * (1 - mu)), (2 * eps * a * b, 2 - mu), (b * b * lam_inv, 2.0)]
        terms = [(c, e) for c, e in terms if c > 0]

        def f(s):
            return sum(c * math.exp(-e * s) for c, e in terms) - 1.0

        lo = max(math.log(c) / e for c, e in terms)
        hi = max(math.log(len(terms) * c) / e for c, e in terms)
        # the terms' roots bracket the root; widened, as f(lo) >= 0 and f(hi) <= 0 hold only to rounding
        s_ref = lo if hi <= lo else scipy.optimize.brentq(f, lo - 1e-6, hi + 1e-6, xtol=1e-16,
                                                          rtol=4 * np.finfo(float).eps)
        r0 = initial_level(mu, lam_inv, eps, a, b)
        assert math.log(r0) == pytest.approx(s_ref, rel=1e-14, abs=1e-14), (mu, lam_inv, eps, a, b)


def test_decay_and_torque_bounds_are_the_formulas():
    """decay_bound (both degrees of Corollary 2) and torque_terms against the formulas of
    docs/design.md written out here with NumPy."""
    from homatt.design.set_bounds import decay_bound, torque_terms
    t = np.linspace(0.0, 12.0, 97)
    r0, mu, rho, mu1, rho1 = 2.5, -0.3, 0.8, 0.2, 0.6
    V, deg = decay_bound(t, r0, mu, rho)
    assert np.allclose(V, np.maximum(0.0, r0 ** -mu + mu * rho * t) ** (-1 / mu), rtol=1e-15, atol=0) and (deg == mu).all()
    V, deg = decay_bound(t, r0, mu, rho, mu1, rho1)
    t1 = (1 - r0 ** -mu1) / (mu1 * rho1)
    outer = (r0 ** -mu1 + mu1 * rho1 * t) ** (-1 / mu1)
    inner = np.maximum(0.0, 1 + mu * rho * np.maximum(t - t1, 0.0)) ** (-1 / mu)
    assert np.allclose(V, np.where(t < t1, outer, inner), rtol=1e-15, atol=0)
    assert (deg == np.where(t < t1, mu1, mu)).all()
    assert decay_bound(2.0, 0.5, mu, rho, mu1, rho1)[0] == pytest.approx((0.5 ** -mu + mu * rho * 2.0) ** (-1 / mu))
    rng = np.random.default_rng(4)
    win = np.column_stack([np.arange(6.0), np.arange(1.0, 7.0), rng.random((6, 6))])
    sp = VehicleSpecs(SAT_J, 0.01, 1.0, 0.05, reference_windows=win)
    rows, q = np.linalg.norm(sp.inertia, axis=1), sp.inertia_constants[1]
    V, deg = decay_bound(win[:, 0], 1.7, mu, rho)
    total, parts = torque_terms(sp, 0.7, 1.3, V, deg)
    control = rows[None] * (0.7 * V ** (1 + deg))[:, None]
    reference = win[:, 2:5] + win[:, 5:8] * (1.3 * V)[:, None]
    gyro = q[None] * ((1.3 * V) ** 2)[:, None]
    k = np.argmax(control + reference + gyro, axis=0)
    assert np.allclose(total, (control + reference + gyro)[k, range(3)], rtol=1e-15, atol=0)
    for name, ref in (("control", control), ("reference", reference), ("gyroscopic", gyro)):
        assert np.allclose(parts[name], ref[k, range(3)], rtol=1e-15, atol=0)


@pytest.mark.parametrize("which", ["satellite", "paper"])
def test_torque_bound_holds_on_the_invariant_set(which, satellite, paper_vehicle):
    """Random states of {||xi||_d <= r0}, random R_d and reference (within the specs): eq.
    (23) typed here never exceeds the printed per-axis bound."""
    vd, ref = (satellite, None) if which == "satellite" else paper_vehicle
    d, sp, g = vd.design, vd.specs, vd.guarantee
    rng = np.random.default_rng(11)
    worst = np.zeros(3)
    L = np.linalg.cholesky(np.linalg.inv(d.P))
    for _ in range(150):
        z = L @ rng.normal(size=6)
        z /= math.sqrt(z @ d.P @ z)  # on the unit sphere of ||.||_P, so ||z||_d = 1
        r = g.level * rng.random() ** 0.2
        xi = scipy.linalg.expm(math.log(r) * d.G_d) @ z  # ||xi||_d = r
        u = u_hom_oracle(d, xi)
        R_d = exp(rng.normal(size=3))
        if ref is None:
            wd = rng.normal(size=3)
            wd *= sp.reference_rate / np.linalg.norm(wd)
            dwd = np.zeros(3)
        else:  # a state of norm r can occur at times up to when the decay bound reaches r
            t_max = min(sp.horizon, (g.level ** (-d.mu) - r ** (-d.mu)) / (-d.mu * d.rho))
            _, wd, dwd = ref.evaluate(np.array(rng.random() * t_max))
        omega = wd + R_d.T @ xi[3:]
        M = torque_oracle(sp.inertia, u, R_d, omega, wd, dwd)
        worst = np.maximum(worst, np.abs(M))
    assert (worst <= g.torque_bound).all(), (worst, g.torque_bound)
    assert (g.torque_bound <= sp.torque_limit).all()


def test_time_scaling_is_exact():
    """docs/design.md: (l^2 K1, l k2, eps/l) gives rho -> l rho, and the family's closed-form torque
    and settling bounds equal set_guarantee of the scaled design."""
    specs = VehicleSpecs(SAT_J, 0.01, math.radians(60), 0.1)
    shape = _Shape(-0.4, 0.8, 0.6)
    fam = _ScaledFamily(shape, specs)
    for lam in (0.3, 1.0, 4.0):
        d = shape.at(lam)
        assert abs(d.rho / (lam * fam.rho) - 1) < 1e-12
        g = set_guarantee(d, specs)
        assert abs(g.settling_time_bound / fam.settling(lam) - 1) < 1e-10
        assert abs((g.torque_bound / specs.design_limit).max() / fam.torque_ratio(lam) - 1) < 1e-10


def test_the_issues_number_to_beat():
    """The paper's gain shape scaled until a simple bound fits 0.01 N m (K1 = 0.132, k2 = 0.628,
    eps = 0.477) has a 76 s Theorem 3 bound over |theta_e(0)| <= 90 deg, omega_e(0) = 0."""
    specs = VehicleSpecs(SAT_J, 0.01, math.radians(90), 0.0)
    scaled = set_guarantee(homatt.design_attitude(-1 / 3, 0.132, 0.628, 0.477), specs)
    assert 75 < scaled.settling_time_bound < 77
    ours = design_for_vehicle(SAT_J, 0.01, math.radians(90), 0.0, mu=-1 / 3)  # the full search's degree
    assert ours.certified
    assert ours.guarantee.settling_time_bound < scaled.settling_time_bound / 4  # 17.2 s measured
    assert ours.guarantee.torque_bound.max() <= 0.01


def test_satellite_is_certified_and_simulated_over_the_set(satellite):
    assert satellite.certified
    assert abs(satellite.guarantee.settling_time_bound - 18.06) < 0.01  # 18.0596 s measured
    assert abs(satellite.guarantee.torque_bound.max() - 0.0095) < 1e-7  # the bound uses the design limit
    chk = check_by_simulation(satellite, samples=1000, seed=1)
    assert chk["runs"] >= 1000 and chk["all_converged"]
    assert chk["torque_within_bound"] and chk["torque_within_limit"], chk
    assert chk["settled_within_bound"], chk


def test_paper_body_with_its_reference(paper_vehicle):
    vd, ref = paper_vehicle
    assert vd.certified
    paper = set_guarantee(homatt.design_attitude(C.MU, C.K1, C.K2, C.EPSILON), vd.specs)
    assert not paper.within_limit  # the paper's gains are not proven within 0.5 N m over this set
    assert (vd.guarantee.torque_bound <= 0.5).all()
    chk = check_by_simulation(vd, reference=ref, samples=1000, seed=2)
    assert chk["all_converged"] and chk["torque_within_bound"] and chk["settled_within_bound"], chk


def test_settling_target_meets_it_with_less_torque(satellite):
    fastest = satellite.guarantee.settling_time_bound
    # at the fastest design's degree (the full search is the fixture's; one degree keeps CI short)
    slow = design_for_vehicle(SAT_J, 0.01, math.radians(90), 0.05, settling_time=2 * fastest, mu=satellite.design.mu)
    assert slow.guarantee.settling_time_bound <= 2 * fastest * (1 + 1e-8)
    assert slow.guarantee.torque_bound.max() < satellite.guarantee.torque_bound.max()
    with pytest.raises(DesignInfeasibleError, match=r"settling_time: 5 s is not achievable.*allows .*18\.06"):
        design_for_vehicle(SAT_J, 0.01, math.radians(90), 0.05, settling_time=5.0, mu=satellite.design.mu)


def test_no_design_beats_the_time_optimal_bound(satellite):
    """VehicleSpecs.time_optimal_bound = 2 sqrt(max_angle lambda_min / |tau|) is below the single-axis
    bang-bang time 2 sqrt(max_angle J_ii / tau_i) that a controller can reach, and above nothing
    the search certifies; a target below it is refused at once."""
    sp = satellite.specs
    T = sp.time_optimal_bound
    assert T == pytest.approx(2 * math.sqrt(math.pi / 2 * 0.02 / (0.01 * math.sqrt(3))), rel=1e-14)  # 2.6935 s
    assert all(T <= 2 * math.sqrt(sp.max_angle * j / 0.01) for j in SAT_J)
    assert satellite.guarantee.settling_time_bound >= T
    # the certified loop itself, from rest at 90 deg about each axis: it settles, no sooner than T
    ctrl = satellite.controller()
    for axis in np.eye(3):
        run = homatt.simulate(ctrl, np.diag(SAT_J), homatt.ConstantAttitude(np.eye(3)), exp(sp.max_angle * axis),
                              np.zeros(3), 20.0, control_period=sp.control_period, saveat=homatt.SaveAt(every=10))
        settled = run.settling_time(1e-6)
        assert T <= settled <= satellite.guarantee.settling_time_bound, (axis, settled)
    start = time.perf_counter()
    with pytest.raises(DesignInfeasibleError, match=r"settling_time: 2 s is below 2\.694 s"):
        design_for_vehicle(SAT_J, 0.01, math.radians(90), 0.05, settling_time=2.0)
    assert time.perf_counter() - start < 1.0  # no search
    assert VehicleSpecs(SAT_J, 0.01, 1.0, reference_rate=0.1).time_optimal_bound == 0.0  # pointing only


def test_fixed_time_design():
    vd = design_for_vehicle(SAT_J, 0.01, math.radians(90), 0.05, fixed_time=True, mu=-1 / 3)
    assert vd.certified and vd.fixed_time
    assert vd.guarantee.settling_time_bound <= vd.guarantee.uniform_settling_time_bound
    chk = check_by_simulation(vd, samples=200, seed=4)
    assert chk["all_converged"] and chk["torque_within_bound"] and chk["settled_within_bound"], chk


def test_from_pd_equals_the_pd_on_the_unit_level_set():
    kp, kd = 0.05, 0.4
    vd = design_from_pd(kp, kd, SAT_J, 0.01, math.radians(30), 0.02)
    assert vd.certified and vd.method == "pd"
    d = vd.design
    rng = np.random.default_rng(5)
    J = np.diag(SAT_J)
    tracker = homatt.AttitudeTracker(vd.controller(), J, homatt.ConstantAttitude(np.eye(3)))
    for _ in range(10):
        z = rng.normal(size=6)
        z /= math.sqrt(z @ d.P @ z)  # ||z||_d = 1
        M = tracker(0.0, exp(z[:3]), z[3:])
        u = np.linalg.solve(J, M - np.cross(z[3:], J @ z[3:]))
        np.testing.assert_allclose(u, -kp * z[:3] - kd * z[3:], rtol=1e-9, atol=1e-13)
    # its printed bounds hold for the sampled loop over its set, like a design from specs
    chk = check_by_simulation(vd, samples=200, seed=6)
    assert chk["all_converged"] and chk["torque_within_bound"] and chk["settled_within_bound"], chk
    with pytest.raises(DesignInfeasibleError, match="torque_limit"):
        design_from_pd(1.0, 2.0, SAT_J, 0.01, math.radians(90), 0.05)


def test_certificate_refuses_what_does_not_hold(satellite):
    d, sp, g = satellite.design, satellite.specs, satellite.guarantee
    ok = certify_design(d, sp, g.settling_time_bound, g.torque_bound)
    assert ok.passed and len(ok.conditions) >= 15
    assert ok.settling_time_bound <= g.settling_time_bound
    short = certify_design(d, sp, g.settling_time_bound * (1 - 1e-6), g.torque_bound)
    assert [c["name"] for c in short.failed()] == ["settling_time_bound"]
    lowered = np.array(g.torque_bound)
    lowered[1] *= 1 - 1e-6
    tight = certify_design(d, sp, g.settling_time_bound, lowered)
    assert {c["name"] for c in tight.failed()} == {"torque_bound_axis_2"}
    smaller = VehicleSpecs(SAT_J, [0.01, 0.0094, 0.01], sp.max_angle, sp.max_rate)  # axis 2's bound is 0.0095
    assert {c["name"] for c in certify_design(d, smaller, g.settling_time_bound, g.torque_bound).failed()} == \
        {"torque_bound_axis_2"}
    import copy

    def tampered(**fields):  # a design edited behind AttitudeDesign's own consistency check
        out = copy.copy(d)
        for k, v in fields.items():
            object.__setattr__(out, k, v)
        return out

    bad = tampered(epsilon=1.01 * min(d.epsilon_mu, d.epsilon_tilde))
    names = {c["name"] for c in certify_design(bad, sp, 1e9, [1e9] * 3).failed()}
    assert "epsilon_tilde" in names or "epsilon_mu" in names
    low_c = tampered(c=1.999)
    assert "jacobian_bound" in {c["name"] for c in certify_design(low_c, sp, 1e9, [1e9] * 3).failed()}


def test_cli_design_json_certify_and_infeasible(tmp_path):
    path = tmp_path / "sat.json"
    cmd = [sys.executable, "-m", "homatt.cli", "design", "--inertia", "0.02,0.025,0.03", "--torque-limit", "0.01",
           "--max-angle", "90", "--max-rate", "0.05", "--mu=-1/3", "--json", "--save", str(path)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    for key in ("mu", "K1", "k2", "epsilon", "settling_time_bound", "torque_bound", "torque_limit", "certified",
                "certificate"):
        assert key in d
    assert d["certified"] is True and len(d["torque_bound"]) == 3 and np.shape(d["K1"]) == (3, 3)
    ok = subprocess.run([sys.executable, "-m", "homatt.cli", "certify", str(path)], capture_output=True, text=True,
                        timeout=300)
    assert ok.returncode == 0 and "certified" in ok.stdout.splitlines()[0]
    loaded = VehicleDesign.load(path)
    assert loaded.guarantee.settling_time_bound <= d["settling_time_bound"]
    d["settling_time_bound"] *= 0.5  # a file claiming more than the design proves
    path.write_text(json.dumps(d))
    bad = subprocess.run([sys.executable, "-m", "homatt.cli", "certify", str(path)], capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "below the recomputed" in bad.stderr
    inf = subprocess.run(cmd[:-3] + ["--settling-time", "1"], capture_output=True, text=True, timeout=300)
    assert inf.returncode == 2
    line = inf.stderr.strip().splitlines()
    # 1 s is below what any controller within 0.01 N m can do (2.69 s): refused before the search
    assert len(line) == 1 and "settling_time: 1 s is below 2.69" in line[0], line


def test_bad_specs_are_named():
    with pytest.raises(ValueError, match="torque_limit"):
        VehicleSpecs(SAT_J, -1, 1.0)
    with pytest.raises(ValueError, match="max_angle"):
        VehicleSpecs(SAT_J, 0.01, 4.0)
    with pytest.raises(ValueError, match="inertia"):
        VehicleSpecs([1, 2], 0.01, 1.0)
    with pytest.raises(ValueError, match="single point"):
        VehicleSpecs(SAT_J, 0.01, 0.0, 0.0)
    with pytest.raises(ValueError, match="mu"):
        design_for_vehicle(SAT_J, 0.01, 1.0, mu=0.2)


@pytest.mark.parametrize("inertia, limit", [
    ([0.00365, 0.00368, 0.00703], [0.589621, 0.589621, 0.119763]),  # RotorPy's Hummingbird at hover
    ([[0.05, 0.002, 0.0], [0.002, 0.07, 0.001], [0.0, 0.001, 0.09]], [0.02, 0.02, 0.01]),
])
def test_the_settling_bound_an_infeasible_target_suggests_is_accepted(inertia, limit):
    """A target below what the limit allows is refused naming the bound it allows; that bound (and
    anything above it) is then accepted -- the suggestion is one the search can meet."""
    J = np.array(inertia, dtype=float)
    J = np.diag(J) if J.ndim == 1 else J
    angle, rate = math.pi / 3, 2.0 if J[0, 0] < 0.01 else 0.05
    fastest = homatt.design_for_vehicle(J, limit, angle, rate, control_period=1 / 500, certify=False)
    T_fast = fastest.guarantee.settling_time_bound
    with pytest.raises(homatt.DesignInfeasibleError, match="allows a certified settling-time bound of") as info:
        homatt.design_for_vehicle(J, limit, angle, rate, settling_time=0.9 * T_fast, control_period=1 / 500,
                                  certify=False)
    suggested = float(str(info.value).split("bound of ")[1].split(" s")[0])
    for T in (suggested * (1 + 1e-3), 1.05 * suggested):
        vd = homatt.design_for_vehicle(J, limit, angle, rate, settling_time=T, control_period=1 / 500, certify=False)
        assert vd.guarantee.settling_time_bound <= T * (1 + 1e-6) and vd.guarantee.within_limit
