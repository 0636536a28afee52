"""Slews near the actuator's limit (homatt.studies.slews, docs/slews.md): the references' formulas
against first principles, and the designed slews simulated -- torque within the bound, settling
within the certified bound, the ratios to the eigenaxis bang-bang time."""

import math

import numpy as np
import pytest

import homatt
from homatt.cli import main
from homatt.studies.slews import bang_bang_time, budget_pd, compare_slews, eigenaxis_acceleration

J3U = np.diag([0.02, 0.025, 0.03])


def test_bang_bang_time_is_the_double_integrators_minimum():
    a, d = 0.3, 1.2
    assert bang_bang_time(d, a) == pytest.approx(2 * math.sqrt(d / a), rel=1e-15)
    # moving away at v: stop (v / a, covering v^2 / 2a more), then rest-to-rest over the longer way
    v = 0.4
    assert bang_bang_time(d, a, v) == pytest.approx(v / a + 2 * math.sqrt((d + v * v / (2 * a)) / a), rel=1e-14)
    # the time-optimal trajectory integrated: accelerate towards the target, switch on the curve
    # x = v^2 / 2a, decelerate to rest at x = 0
    dt = 1e-6
    x, vel, t = d, -v, 0.0  # distance, rate towards the target
    while x > 0 or abs(vel) > 1e-3:
        acc = a if (vel < 0 or vel * vel < 2 * a * x) else -a
        vel += acc * dt
        x -= vel * dt
        t += dt
        if t > 10:
            break
    assert t == pytest.approx(bang_bang_time(d, a, v), rel=1e-3)


def test_eigenaxis_acceleration_uses_the_limit_and_never_exceeds_it():
    J = np.array([[0.12, 0.002, -0.001], [0.002, 0.14, 0.003], [-0.001, 0.003, 0.06]])
    limit = np.array([0.003, 0.002, 0.003])
    angle = math.radians(120)
    rng = np.random.default_rng(4)
    for _ in range(50):
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        alpha = eigenaxis_acceleration(J, limit, e, angle)
        w2 = np.linspace(0, alpha * angle, 11)  # the eigenaxis rate squared over the slew
        M = np.abs((J @ e)[None, :] * alpha + w2[:, None] * np.cross(e, J @ e)[None, :])
        assert (M <= limit * (1 + 1e-12)).all()
        # tight for the triangle bound it uses: |J e| alpha + alpha angle |e x J e| reaches a limit
        need = np.abs(J @ e) * alpha + alpha * angle * np.abs(np.cross(e, J @ e))
        assert np.isclose(need / limit, 1.0, rtol=1e-12).any()


def test_designed_slews_respect_the_bounds_and_report_ratios():
    vd = homatt.design_for_vehicle(J3U, 0.01, math.radians(90), 0.05, certify=False, control_period=0.01)
    rows = compare_slews(vd, control_period=0.01, planned=False)  # the planned rows: tests/test_slew_plan.py
    ours = [r for r in rows if r["controller"] == "homatt"]
    assert len(ours) == 10  # 5 axes x (rest, largest rate away)
    share = vd.guarantee.torque_bound / vd.specs.torque_limit
    for r in ours:
        assert r["time"] <= vd.guarantee.settling_time_bound  # Theorem 3's bound, certified over the set
        assert r["peak_share"] <= share.max() * (1 + 1e-9)  # the torque bound holds on each slew
        assert 1.0 < r["ratio"] < 5.0
    pd = [r for r in rows if r["controller"] == "PD (same budget)"]
    assert all(p["time"] > o["time"] for p, o in zip(pd, ours))  # the PD of the same budget is slower
    sat = [r for r in rows if r["controller"] == "saturated PD"]
    assert all(r["peak_share"] == pytest.approx(1.0) for r in sat)  # it runs into the limit
    d, lam = budget_pd(vd)
    assert (homatt.design.set_bounds.set_guarantee(d, vd.specs).torque_bound <= vd.specs.design_limit).all()


def test_cli_compare(capsys):
    args = ["design", "--inertia", "0.02,0.025,0.03", "--torque-limit", "0.01", "--max-angle", "90", "--max-rate",
            "0.05", "--control-period", "0.01", "--check", "0", "--compare"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "| worst | rest | homatt |" in out and "eigenaxis bang-bang" in out
    assert "| worst | rest | homatt, planned slew |" in out
    assert main(["design", "--compare"]) == 2
