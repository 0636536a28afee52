"""The adversary of the practical guarantee (homatt.studies.falsify, docs/real-loop.md "The
adversary") and the parts it drives (NoiseSequence, TorqueSequence).

A printed practical bound must survive an adversary it was not made from: on each vehicle the
guarantee is designed with the default adversary (seed 0) and then attacked by another (seed 7)
and by the slow square wave of noise that broke the bounds of homatt 0.3.  A guarantee computed
without the adversary is shown to fall to that square wave, so the regression case has teeth.
"""

import math

import numpy as np
import pytest

import homatt
from homatt import NoiseSequence, TorqueSequence
from homatt.cli import main
from homatt.design.real_loop import ACCURACY_MARGIN, LoopSpecs
from homatt.loop.disturbances import TorqueDisturbance
from homatt.loop.sensors import SensorBias
from homatt.studies.falsify import decode, evaluate_inputs, impulse_inputs, square_wave_inputs, FAMILIES, bounds_of
from homatt.studies.real_loop import adversary_setting, design_for_real_loop, falsify_guarantee, practical_guarantee

CUBESAT_6U = np.array([[0.12, 0.002, -0.001], [0.002, 0.14, 0.003], [-0.001, 0.003, 0.06]])
CUBESAT_12U = np.array([[0.35, 0.004, -0.002], [0.004, 0.42, 0.006], [-0.002, 0.006, 0.21]])
MICROSAT = np.array([[4.2, 0.12, -0.08], [0.12, 5.1, 0.15], [-0.08, 0.15, 3.3]])

# ---------------------------------------------------------------------------------------------
# the parts: a table per control period


def _design():
    return homatt.HomogeneousController(homatt.design_attitude(-0.2, np.eye(3) * 0.01, 0.2))


def test_noise_sequence_equals_the_constant_and_alternating_bias_bit_for_bit():
    c, J = _design(), np.diag([0.12, 0.14, 0.06])
    b, r = np.array([5e-3, -5e-3, 5e-3]), np.array([1e-3, 1e-3, -1e-3])
    alt = np.array([1.0, -1.0] * 100)[:, None]
    sensors = [NoiseSequence(b, r), SensorBias(b, r), NoiseSequence(alt * b, alt * r, cyclic=True),
               SensorBias(b, r, alternate=True), NoiseSequence(alt[:2] * b, alt[:2] * r, cyclic=True)]
    R0 = np.broadcast_to(homatt.so3.exp(np.array([0.3, -0.2, 0.1])), (5, 3, 3)).copy()
    res = homatt.simulate_batch(c, J, homatt.ConstantAttitude(np.eye(3)), R0, np.zeros((5, 3)), 30.0, dt=0.025,
                                control_period=0.1, sensor=sensors, monitor=None)
    assert np.array_equal(res[0].omega_e, res[1].omega_e)
    assert np.array_equal(res[2].omega_e, res[3].omega_e)  # 200 rows, cycled over the 300 periods
    assert np.array_equal(res[3].omega_e, res[4].omega_e)  # two rows cycled: the same alternation
    assert not np.array_equal(res[0].omega_e, res[2].omega_e)


def test_noise_sequence_holds_its_last_row_unless_cyclic():
    c, J = _design(), np.diag([0.12, 0.14, 0.06])
    up = np.array([[1e-3, 0, 0], [-1e-3, 0, 0]])
    held = [NoiseSequence(up, np.zeros((2, 3))), NoiseSequence(up, np.zeros((2, 3)), cyclic=True),
            SensorBias((1e-3, 0, 0), (0, 0, 0), alternate=True)]
    res = homatt.simulate_batch(c, J, homatt.ConstantAttitude(np.eye(3)), np.broadcast_to(np.eye(3), (3, 3, 3)).copy(),
                                np.zeros((3, 3)), 5.0, dt=0.025, control_period=0.1, sensor=held, monitor=None)
    assert np.array_equal(res[1].omega_e, res[2].omega_e)
    assert not np.array_equal(res[0].omega_e, res[1].omega_e)
    with pytest.raises(ValueError, match=r"NoiseSequence.attitude must be a \(K, 3\) table"):
        NoiseSequence(np.zeros((4, 2)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="3 rows and rate 2"):
        NoiseSequence(np.zeros((3, 3)), np.zeros((2, 3)))


def test_feedback_noise_is_the_sign_of_the_state_it_names():
    """FeedbackNoise with phi_a = 0 (the sign of theta_e) and phi_b = pi/2 (the sign of omega_e):
    the tracker sees Exp(a sign(theta)) R and omega + b sign(omega), which a hand-built
    NoiseSequence of those signs (read off the run itself) reproduces bit for bit."""
    c, J = _design(), np.diag([0.12, 0.14, 0.06])
    a, b = np.array([1e-3, -1e-3, 1e-3]), np.array([2e-4, 2e-4, -2e-4])
    R0 = homatt.so3.exp(np.array([0.3, -0.2, 0.1]))
    w0 = np.array([0.01, -0.03, 0.02])
    fb = homatt.loop.sensors.FeedbackNoise(a, b, (0.0, 1.0, 0.0, math.pi / 2, 1.0, 0.0))
    res = homatt.simulate(c, J, homatt.ConstantAttitude(np.eye(3)), R0, w0, 3.0, dt=0.025, control_period=0.1,
                          sensor=fb, monitor=None)
    k = np.arange(0, len(res.time), 4)  # the control instants
    th, om = res.theta_e[k], res.omega_e[k]
    # sin(pi/2) is not exactly 1 nor cos(pi/2) exactly 0: the signs are of those very mixes
    sa = np.where(np.cos(0.0) * th + np.sin(0.0) * om >= 0, 1.0, -1.0)
    sb = np.where(np.cos(math.pi / 2) * th + np.sin(math.pi / 2) * om >= 0, 1.0, -1.0)
    seq = NoiseSequence(sa * a, sb * b)
    again = homatt.simulate(c, J, homatt.ConstantAttitude(np.eye(3)), R0, w0, 3.0, dt=0.025, control_period=0.1,
                            sensor=seq, monitor=None)
    assert np.array_equal(res.omega_e, again.omega_e)
    assert len(set(map(tuple, np.hstack([sa, sb])))) > 1  # the signs do change along the run


def test_torque_sequence_in_the_inertial_frame_is_R_transpose_tau():
    c, J = _design(), np.diag([0.12, 0.14, 0.06])
    tau = np.array([2e-3, -1e-3, 5e-4])
    R0 = np.broadcast_to(homatt.so3.exp(np.array([0.4, 0.9, -0.3])), (3, 3, 3)).copy()
    w0 = np.array([[0.05, -0.02, 0.03]] * 3)
    dist = [TorqueSequence(tau, frame="inertial"), TorqueDisturbance(lambda t, R, w: R.T @ tau),
            TorqueSequence(tau)]
    res = homatt.simulate_batch(c, J, homatt.ConstantAttitude(np.eye(3)), R0, w0, 4.0, dt=0.01, control_period=0.01,
                                disturbances=dist, monitor=None)
    assert np.abs(res[0].omega_e - res[1].omega_e).max() < 1e-13
    assert np.abs(res[0].omega_e - res[2].omega_e).max() > 1e-4
    with pytest.raises(ValueError, match="frame must be 'body' or 'inertial'"):
        TorqueSequence(tau, frame="orbit")


# ---------------------------------------------------------------------------------------------
# the adversary's inputs stay admissible


def test_decoded_inputs_stay_inside_the_stated_sets():
    loop = LoopSpecs(0.1, 1, "zoh", 5e-5, 1e-5, 0.1, 1e-6)
    vd = homatt.design_for_vehicle(CUBESAT_6U, 0.003, math.radians(120), 0.02, control_period=0.1, certify=False)
    st = adversary_setting(vd, loop)
    rng = np.random.default_rng(3)
    w, V = np.linalg.eigh(CUBESAT_6U)
    S_inv = (V / np.sqrt(w)) @ V.T
    factors = []
    for family in FAMILIES:
        for with_start in (False, True):
            b = np.array(bounds_of(family, st, with_start))
            for _ in range(20):
                x = decode(family, b[:, 0] + (b[:, 1] - b[:, 0]) * rng.random(len(b)), st, with_start)
                noise = x["noise"] if x["feedback"] is None else x["feedback"][0][None, :]
                assert np.abs(noise[:, :3]).max() <= 5e-5 * (1 + 1e-15)
                assert np.abs(noise[:, 3:]).max() <= 1e-5 * (1 + 1e-15)
                assert np.linalg.norm(x["torque"], axis=1).max() <= 1e-6 * (1 + 1e-12)
                e = np.linalg.eigvalsh(S_inv @ x["inertia"] @ S_inv)
                assert e.min() >= 0.9 - 1e-12 and e.max() <= 1.1 + 1e-12
                factors += e.tolist()
                assert np.linalg.norm(x["xi0"][:3]) <= math.radians(120) * (1 + 1e-12)
                assert np.linalg.norm(x["xi0"][3:]) <= 0.02 * (1 + 1e-12)
    # the search reaches the interval's ends (the outer third of each factor maps to them)
    assert min(factors) < 0.9 + 1e-6 and max(factors) > 1.1 - 1e-6
    for x in impulse_inputs(st):
        assert np.array_equal(np.abs(x["noise"]), np.tile([5e-5] * 3 + [1e-5] * 3, (st.periods, 1)))


# ---------------------------------------------------------------------------------------------
# printed bounds against an independent adversary and the slow square wave


VEHICLES = {
    "6U, 10 Hz, one period of delay": (CUBESAT_6U, 0.003, 120, 0.02, LoopSpecs(0.1, 1, "zoh", 5e-5, 1e-5, 0.1, 1e-6)),
    "6U, 10 Hz": (CUBESAT_6U, 0.003, 120, 0.02, LoopSpecs(0.1, 0, "zoh", 5e-5, 1e-5, 0.1, 1e-6)),
    "12U, 5 Hz, one period of delay": (CUBESAT_12U, 0.004, 120, 0.02,
                                       LoopSpecs(0.2, 1, "zoh", 5e-5, 1e-5, 0.08, 5e-6)),
    "3U (README), 100 Hz": (np.diag([0.02, 0.025, 0.03]), 0.01, 90, 0.05,
                            LoopSpecs(0.01, 0, "zoh", 5e-5, 1e-5, 0.1, 1e-6)),
    "microsat, 1 Hz": (MICROSAT, 0.02, 90, 0.01, LoopSpecs(1.0, 0, "zoh", 2e-5, 5e-6, 0.15, 2e-5)),
}


def _square_waves(vd):
    g = vd.practical
    st = adversary_setting(vd, g.loop, horizon=g.checked["horizon"])
    h = g.loop.control_period
    D = g.loop.inertia_uncertainty
    cases = [square_wave_inputs(st, P, inertia_factor=f, corner=corner)
             for P in (30 * h, 40 * h, 50 * h, 60 * h, 80 * h)
             for f in (1 - D, 0.9 if D >= 0.1 else 1.0)
             for corner in ((1, 1, 1, 1, 1, 1), (1, 1, 1, -1, -1, -1))]
    return st, cases


@pytest.mark.slow
@pytest.mark.parametrize("name", list(VEHICLES))
def test_printed_bounds_hold_against_another_adversary_and_the_square_wave(name):
    """Designed with the default adversary (seed 0); attacked by another (seed 7, 512 runs) and by
    the slow square waves: no bound broken, each accuracy within 3x of the worst found (not
    vacuous), and the design's adversary found the square wave itself within 10 %."""
    J, limit, angle, rate, loop = VEHICLES[name]
    vd = design_for_real_loop(J, limit, math.radians(angle), rate, loop=loop, certify=False)
    g = vd.practical
    assert g.checked["adversary"]["runs"] >= 900
    f = falsify_guarantee(vd, runs=512, seed=7)
    assert f["diverged"] == 0
    for bound, ratio in f["ratios"].items():
        assert ratio <= 1.0, (name, bound, ratio)
    # within 3x of the worst found: a bound padded until nothing breaks it is no answer
    assert f["ratios"]["attitude"] >= 1 / 3 and f["ratios"]["rate"] >= 1 / 3, (name, f["ratios"])
    assert g.checked["worst_rate_error"] * ACCURACY_MARGIN <= g.rate_accuracy * (1 + 1e-12)
    # the slow square waves of noise that broke homatt 0.3's bounds
    st, cases = _square_waves(vd)
    m = evaluate_inputs(st, cases, levels=(g.attitude_accuracy, g.rate_accuracy))
    assert (m["status"] == 0).all()
    assert m["steady_attitude"].max() <= g.attitude_accuracy, name
    assert m["steady_rate"].max() <= g.rate_accuracy, name
    assert m["exits"].max() <= g.time_to_accuracy, name
    assert (m["peak"] <= g.torque_bound).all(), name
    # the design's adversary found the regression case itself, within 10 %: a family dropped from
    # its search fails here before any bound breaks (measured: at most 5.4 % beyond, the 12U)
    assert m["steady_rate"].max() <= 1.10 * g.checked["worst_rate_error"], name
    assert m["steady_attitude"].max() <= 1.10 * g.checked["worst_attitude_error"], name


@pytest.mark.slow
def test_a_guarantee_without_the_adversary_falls_to_the_square_wave():
    """The planted weakening: the same design and check, no adversary -- the square wave breaks
    the rate bound (homatt 0.3's guarantee, 1.75x in the issue that found it)."""
    J, limit, angle, rate, loop = VEHICLES["6U, 10 Hz, one period of delay"]
    vd = design_for_real_loop(J, limit, math.radians(angle), rate, loop=loop, certify=False, adversary=0)
    assert vd.practical.checked["adversary"] is None
    assert "no adversary searched" in vd.practical.lines()[0]
    st, cases = _square_waves(vd)
    m = evaluate_inputs(st, cases)
    assert m["steady_rate"].max() / vd.practical.rate_accuracy > 1.5


@pytest.mark.slow
def test_verify_practical_runs_the_adversary_and_fails_a_weak_bound(tmp_path, capsys):
    J, limit, angle, rate, loop = VEHICLES["6U, 10 Hz, one period of delay"]
    weak = design_for_real_loop(J, limit, math.radians(angle), rate, loop=loop, certify=False, adversary=0,
                                check_runs=32)
    weak.save(tmp_path / "weak.json")
    code = main(["verify", "--design", str(tmp_path / "weak.json"), "--practical", "--samples", "16", "--adversary",
                 "160", "--workers", "1", "--quiet", "--out", str(tmp_path / "v")])
    out = capsys.readouterr().out
    assert code == 1
    assert "an adversary of" in out and "broken: " in out and "rate" in out.split("broken: ")[1]
    assert (tmp_path / "v" / "adversary.json").exists()
