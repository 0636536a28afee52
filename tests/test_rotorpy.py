"""homatt inside RotorPy (issue 34): the Crazyflie flown by RotorPy 3's own simulator with
homatt's attitude loop in both abstractions, the convention map, and a wrong map failing the
same bounds.  Bounds are stated from the measured flights (docs/multirotor.md) with margin, and
below SE3Control's own numbers where homatt claims to beat it."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

rotorpy = pytest.importorskip("rotorpy", reason="pip install 'homatt[rotorpy]'")

from rotorpy.trajectories.circular_traj import ThreeDCircularTraj  # noqa: E402
from rotorpy.trajectories.hover_traj import HoverTraj  # noqa: E402
from rotorpy.vehicles.crazyflie_params import quad_params  # noqa: E402

from homatt.integrations.rotorpy import HomogeneousControl, vehicle_inertia, vehicle_moment_limits  # noqa: E402
from homatt.integrations.rotorpy_runs import fly, hover_start, upset_start  # noqa: E402
from homatt.controllers.rate_setpoint import HomogeneousRateLaw  # noqa: E402
from homatt.so3 import exp  # noqa: E402


def circle():
    return ThreeDCircularTraj(center=np.zeros(3), radius=np.array([1.0, 1.0, 0.0]), freq=np.array([0.2, 0.2, 0.0]))


class ScalarFirst:
    """A wrong map: the controller handed RotorPy's quaternion as if it were (w, x, y, z)."""

    def __init__(self, inner):
        self.inner = inner

    def update(self, t, state, flat):
        s = dict(state, q=np.roll(state["q"], 1))
        return self.inner.update(t, s, flat)


class WorldRates:
    """A wrong map: the body rates handed over in the world frame."""

    def __init__(self, inner):
        self.inner = inner

    def update(self, t, state, flat):
        R = Rotation.from_quat(state["q"]).as_matrix()
        return self.inner.update(t, dict(state, w=R @ state["w"]), flat)


def test_the_map_of_rotorpys_state_and_the_vehicle_constants():
    """The controller's R is scipy's Rotation.from_quat(q) (RotorPy's own reading); its moment at a
    rest state away from the reference is eq. (23) of u_hom with the same R (no rates: J u)."""
    c = HomogeneousControl(quad_params, "cmd_ctbm", mu=0.0, moment_limit=None, drag_compensation=False)
    R = Rotation.from_rotvec([0.2, -0.1, 0.3])
    state = {"x": np.zeros(3), "v": np.zeros(3), "q": R.as_quat(), "w": np.zeros(3)}
    flat = {"x": np.zeros(3), "x_dot": np.zeros(3), "x_ddot": np.zeros(3), "yaw": 0.0}
    out = c.update(0.0, state, flat)
    assert np.allclose(c._R, R.as_matrix(), atol=1e-15)
    # hover reference: R_d = I, omega_d = 0, so M = J (-kp theta_e) with theta_e = Log(R), kp = 310
    assert np.allclose(out["cmd_moment"], vehicle_inertia(quad_params) @ (-310.0 * R.as_rotvec()), rtol=1e-12)
    assert out["cmd_thrust"] == pytest.approx(quad_params["mass"] * 9.81 * R.as_matrix()[2, 2], rel=1e-12)
    assert np.allclose(vehicle_moment_limits(quad_params), [0.0085348, 0.0085348, 0.0095194], rtol=1e-4)
    # a free-fall command (no thrust direction) keeps the last thrust attitude: here the one above
    fall = dict(flat, x_ddot=np.array([0.0, 0.0, -9.81]))
    still = {"x": np.zeros(3), "v": np.zeros(3), "q": R.as_quat(), "w": np.zeros(3)}
    out2 = c.update(0.01, still, fall)
    assert np.allclose(c._Rd, np.eye(3)) and np.isfinite(out2["cmd_moment"]).all()
    assert np.allclose(out2["cmd_moment"], out["cmd_moment"], rtol=1e-12)
    with pytest.raises(ValueError, match="abstraction must be one of"):
        HomogeneousControl(quad_params, "cmd_vel")
    with pytest.raises(ValueError, match="missing mass"):
        HomogeneousControl({k: v for k, v in quad_params.items() if k != "mass"})


@pytest.mark.parametrize("abstraction,bound", [("cmd_ctbm", 1.1), ("cmd_ctbr", 2.2)])
def test_upset_recovery(abstraction, bound):
    """60 degree roll at hover: tilt below 5 degrees for good within 1.1 s with cmd_ctbm (measured
    0.83 s; SE3Control 1.68 s) and 2.2 s with the rate law (measured 1.78 s), the motors saturated on
    at most 1 % of the steps, back at the hover point."""
    f = fly(HomogeneousControl(quad_params, abstraction), abstraction, quad_params, HoverTraj(x0=np.zeros(3)), 3.0,
            initial_state=upset_start(quad_params, 60.0))
    assert f.tilt_settled(5.0) <= bound
    assert f.motor_saturation_share() <= 0.01
    assert np.linalg.norm(f.position[-1]) < 0.02


@pytest.mark.parametrize("abstraction", ["cmd_ctbm", "cmd_ctbr"])
def test_circle_both_abstractions(abstraction):
    """RotorPy's circle (1 m, 0.2 Hz) started on it, 4 s: position RMS after 2 s below 0.008 m
    (measured over 10 s: 0.0048 / 0.0047 m; SE3Control 0.0124 m with cmd_ctbm, 14.8 m with cmd_ctbr)."""
    f = fly(HomogeneousControl(quad_params, abstraction), abstraction, quad_params, circle(), 4.0)
    assert f.position_rms(2.0) < 0.008
    assert f.attitude_rms(2.0) < math.radians(1.0)


@pytest.mark.parametrize("wrong", [ScalarFirst, WorldRates])
def test_a_wrong_frame_map_fails_the_same_bounds(wrong):
    """The same hover (yawed 90 degrees, so world and body rates differ) flown with the state read
    wrongly ends far outside the bounds the right map meets."""
    start = hover_start(quad_params, R=exp(np.array([0.0, 0.0, math.pi / 2])))
    start["w"] = np.array([1.5, -1.0, 0.0])
    right = fly(HomogeneousControl(quad_params, "cmd_ctbm"), "cmd_ctbm", quad_params, HoverTraj(x0=np.zeros(3)), 2.0,
                initial_state=dict(start))
    # measured: 0.0175 m and 0.23 s; scalar first: out of control; world rates: 0.21 m and 1.38 s
    assert right.position_rms(1.0) < 0.03 and right.tilt_settled(5.0) < 0.5
    bad = fly(wrong(HomogeneousControl(quad_params, "cmd_ctbm")), "cmd_ctbm", quad_params, HoverTraj(x0=np.zeros(3)),
              2.0, initial_state=dict(start))
    assert not (bad.position_rms(1.0) < 0.03 and bad.tilt_settled(5.0) < 0.5)


def test_from_specs_is_certified_within_the_rotors_limits_and_flies():
    """HomogeneousControl.from_specs: design_for_vehicle with the rotors' moment limits at hover,
    settling target 12 tau_m; its torque bound over the set fits the limits, and the upset is
    recovered (measured 1.45 s; the certificate does not cover the motors' lag, so the bound
    is the flight's, stated with margin)."""
    c = HomogeneousControl.from_specs(quad_params)
    g = c.design.guarantee
    assert c.design.certified and g.within_limit and (g.torque_bound <= vehicle_moment_limits(quad_params)).all()
    assert g.settling_time_bound == pytest.approx(12 * quad_params["tau_m"], rel=1e-6)
    f = fly(c, "cmd_ctbm", quad_params, HoverTraj(x0=np.zeros(3)), 2.5, initial_state=upset_start(quad_params, 60.0))
    assert f.tilt_settled(5.0) <= 2.0


def test_from_specs_on_the_hummingbird_defaults_to_the_fastest_certified_design():
    """RotorPy's Hummingbird: 12 tau_m = 0.06 s is below what its moment limits allow, so the
    default falls back to the fastest certified design and says so; "fastest" asks for it; a
    target at that bound is accepted; a word other than "fastest" is refused naming the argument."""
    from rotorpy.vehicles.hummingbird_params import quad_params as hb
    c = HomogeneousControl.from_specs(hb, certify=False)
    T = c.design.guarantee.settling_time_bound
    assert "fastest certified design" in c.design.notes["settling_time_default"]
    assert HomogeneousControl.from_specs(hb, settling_time="fastest", certify=False).design.guarantee.\
        settling_time_bound == pytest.approx(T, rel=1e-12)
    assert HomogeneousControl.from_specs(hb, settling_time=1.001 * T, certify=False).design.guarantee.within_limit
    from homatt import DesignInfeasibleError
    with pytest.raises(DesignInfeasibleError, match="below"):
        HomogeneousControl.from_specs(hb, settling_time=0.06, certify=False)
    with pytest.raises(ValueError, match="settling_time must be a number of seconds, 'fastest' or None"):
        HomogeneousControl.from_specs(hb, settling_time="slow")


def test_tilt_before_yaw_on_a_large_yaw_error():
    """A 150 degree yaw error with a 1 m step (cmd_ctbm): the moment is mixed before the collective,
    so no motor command leaves the motors' range with either weight; with yaw_weight 0.3 the
    position error after 2 s is smaller than with the full attitude error, and the yaw still
    converges."""
    start = hover_start(quad_params, R=exp(np.array([0.0, 0.0, math.radians(150.0)])))
    flights = {w: fly(HomogeneousControl(quad_params, "cmd_ctbm", yaw_weight=w), "cmd_ctbm", quad_params,
                      HoverTraj(x0=np.array([1.0, 0.0, 0.0])), 5.0, initial_state=dict(start)) for w in (1.0, 0.3)}
    full, tilt_first = flights[1.0], flights[0.3]
    assert tilt_first.motor_saturation_share() == 0.0 and full.motor_saturation_share() == 0.0
    assert tilt_first.position_rms(2.0) < full.position_rms(2.0)
    for f in flights.values():
        yaw = math.atan2(f.R[-1, 1, 0], f.R[-1, 0, 0])
        assert abs(yaw) < math.radians(1.0)


ZOO = ("crazyflie", "hummingbird", "x500")


@pytest.mark.slow
@pytest.mark.parametrize("name", ZOO)
@pytest.mark.parametrize("abstraction", ["cmd_ctbm", "cmd_ctbr"])
def test_the_zoo_multirotors_fly_the_circle_and_recover_a_150_degree_roll(name, abstraction):
    """Each zoo multirotor, both abstractions, the defaults sized from its quad_params: the circle
    within 0.03 m RMS after 2 s (measured 0.001-0.005 m over 10 s; SE3Control 0.012-0.056 m), and a
    150 degree roll at hover recovered (tilt below 5 degrees for good) within 3.5 s (measured
    0.77-3.0 s; SE3Control crashes the Crazyflie and the x500 and takes 2.47 s on the Hummingbird)
    without leaving the hover point by more than 2.5 m."""
    from homatt.vehicles import multirotor
    p = multirotor(name).quad_params
    f = fly(HomogeneousControl(p, abstraction), abstraction, p, circle(), 4.0)
    assert f.position_rms(2.0) < 0.03
    up = fly(HomogeneousControl(p, abstraction), abstraction, p, HoverTraj(x0=np.zeros(3)), 4.0,
             initial_state=upset_start(p, 150.0))
    assert up.tilt_settled(5.0) <= 3.5
    assert np.linalg.norm(up.position, axis=1).max() < 2.5


def test_the_rate_law_is_sized_to_the_vehicles_rate_loop():
    """cmd_ctbr reads k_w and tau_m: the Crazyflie (200 1/s, 72 ms: bandwidth 13.9 rad/s) keeps the
    kinematic law of gain 4; the Hummingbird (k_w = 1) gets the inverted rate loop, and a kinematic
    law there is refused naming k_w; without k_w the inverse is refused too."""
    from homatt.vehicles import multirotor
    cf, hb = multirotor("crazyflie").quad_params, multirotor("hummingbird").quad_params
    c = HomogeneousControl(cf, "cmd_ctbr")
    assert c.rate_mode == "kinematic" and c.rate_law.gain == 4.0
    assert c.rate_bandwidth == pytest.approx(1 / 0.072)
    h = HomogeneousControl(hb, "cmd_ctbr")
    assert h.rate_mode == "inverse"
    with pytest.raises(ValueError, match=r"k_w = 1 1/s, tau_m = 0.005 s"):
        HomogeneousControl(hb, "cmd_ctbr", rate_law=HomogeneousRateLaw(4.0, -0.2, 10.0))
    with pytest.raises(ValueError, match="no k_w"):
        HomogeneousControl({k: v for k, v in hb.items() if k != "k_w"}, "cmd_ctbr", rate_mode="inverse")
    # inverted: RotorPy's rate loop J k_w (omega_sp - omega) gives back the torque law's moment
    R = Rotation.from_rotvec([0.3, -0.2, 0.1])
    state = {"x": np.zeros(3), "v": np.zeros(3), "q": R.as_quat(), "w": np.array([0.2, -0.1, 0.05])}
    flat = {"x": np.zeros(3), "x_dot": np.zeros(3), "x_ddot": np.zeros(3), "yaw": 0.0}
    out = h.update(0.0, state, flat)
    m = HomogeneousControl(hb, "cmd_ctbm").update(0.0, state, flat)
    np.testing.assert_allclose(vehicle_inertia(hb) @ (hb["k_w"] * (out["cmd_w"] - state["w"])), m["cmd_moment"],
                               rtol=1e-10, atol=1e-12)


def test_a_saved_design_flies_in_rotorpy_through_load_design(tmp_path):
    """from_specs' design saved, read back by homatt.load_design, flown by HomogeneousControl.from_design:
    the same gains, and the 60 degree upset recovered as the design built in place recovers it."""
    import homatt
    c = HomogeneousControl.from_specs(quad_params, certify=False)
    c.design.save(tmp_path / "cf.json")
    loaded = HomogeneousControl.from_design(quad_params, homatt.load_design(tmp_path / "cf.json"))
    np.testing.assert_array_equal(loaded.controller.design.K1, c.controller.design.K1)
    assert loaded.design.guarantee.settling_time_bound == pytest.approx(c.design.guarantee.settling_time_bound)
    flights = [fly(x, "cmd_ctbm", quad_params, HoverTraj(x0=np.zeros(3)), 2.5, initial_state=upset_start(quad_params, 60.0))
               for x in (c, loaded)]
    assert flights[1].tilt_settled(5.0) == pytest.approx(flights[0].tilt_settled(5.0), abs=1e-9)
