"""The add-a-part experiment: a disturbance, a sensor, a monitor and a stop event of one's own,
one file each in examples/parts/ (outside homatt, no edits in it), compiled into the engine and
run in one batch beside the built-ins -- each checked against an oracle:

* gravity gradient (disturbance): the same torque written in NumPy as a Python
  ``TorqueDisturbance`` gives the same trajectory (1e-12);
* gyro bias (sensor): a PD regulating to rest settles exactly at theta_e = -(kd / kp) b, the
  closed-form equilibrium of u = -kp theta_e - kd (omega + b) = 0 (b on a principal axis);
* attitude energy (monitor): the recorded V is the NumPy formula at the recorded xi, and
  ``max_norm_increase`` is its largest relative step increase;
* attitude within (stop event): the run ends at the first sample with |theta_e| < angle of its
  twin without the event, and is the same trajectory up to there;
* built-in rows of the batch are bit for bit the same run without the user's parts; a row with
  everything equals its single run bit for bit.
"""

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

import homatt
from homatt import SaveAt, so3
from homatt.loop.parts import Disturbance

sys.path.insert(0, str(Path(__file__).parents[1] / "examples" / "parts"))
from attitude_energy import AttitudeEnergy  # noqa: E402
from attitude_within import AttitudeWithin  # noqa: E402
from gravity_gradient import EARTH_MU, GravityGradient  # noqa: E402
from gyro_bias import GyroBias  # noqa: E402

J = np.diag([1.0, 1.5, 2.0])
KP, KD = 12.0, 6.0
PD = homatt.LinearPD(KP, KD)
REF = homatt.ConstantAttitude()
T_FINAL = 8.0
BIAS = (0.0, 0.0, 0.01)  # on a principal axis: the measured rate's gyroscopic term b x J b vanishes
GG = GravityGradient(J, radius=6.778e6, mu=EARTH_MU * 1e4)  # scaled up to 0.02-0.04 N m: visible
NOISE = homatt.MeasurementNoise(0.01, 0.01)
ENERGY = AttitudeEnergy(KP)
ANGLE = 0.05

R0 = so3.exp(np.array([[0.9, -0.4, 0.3], [0.2, 0.7, -0.5], [-0.6, 0.1, 0.8], [1.1, 0.3, 0.2], [1.1, 0.3, 0.2],
                       [-0.3, -0.9, 0.6]]))
W0 = np.array([[0.1, 0.0, -0.2], [0.0, 0.3, 0.1], [0.2, -0.1, 0.0], [0.0, 0.0, 0.1], [0.0, 0.0, 0.1],
               [0.1, 0.1, 0.1]])
DISTURBANCES = [homatt.RatePerturbation(), GG, None, None, None, (homatt.RatePerturbation(mode="torque"), GG)]
SENSORS = [NOISE, None, GyroBias(BIAS), None, None, (NOISE, GyroBias(BIAS))]
EVENTS = [None, None, None, AttitudeWithin(ANGLE), None, AttitudeWithin(0.02)]


def run(rows):
    """Rows of the batch above, with the user's monitor."""
    return homatt.simulate_batch(
        PD, J, REF, R0[rows], W0[rows], T_FINAL, disturbances=[DISTURBANCES[i] for i in rows],
        sensor=[SENSORS[i] for i in rows], events=[EVENTS[i] for i in rows], seeds=[7 + i for i in rows],
        monitor=ENERGY, saveat=SaveAt(every=1, jumps=4))


@pytest.fixture(scope="module")
def batch():
    return run(list(range(6)))


def test_the_batch_runs_every_part(batch):
    s = batch.summary
    assert (s.status == 0).all()
    settings = batch[5].settings
    assert "gravity gradient" in settings["perturbation"] and "gyro bias" in settings["noise"]


def test_builtin_row_is_untouched_by_the_users_parts(batch):
    alone = homatt.simulate_batch(PD, J, REF, R0[:1], W0[:1], T_FINAL, disturbances=homatt.RatePerturbation(),
                                  sensor=NOISE, seeds=[7], monitor=None, saveat=SaveAt(every=1, jumps=4))
    for field in ("R", "omega", "theta_e", "omega_e", "torque", "energy_sq"):
        np.testing.assert_array_equal(getattr(batch[0], field), getattr(alone[0], field), err_msg=field)


def test_gravity_gradient_equals_the_numpy_torque(batch):
    k = 3.0 * GG.mu / GG.radius ** 3
    n = np.array(GG.nadir) / np.linalg.norm(GG.nadir)

    def numpy_torque(t, R, w):
        c = R.T @ n
        return k * np.cross(c, J @ c)

    oracle = homatt.simulate_batch(PD, J, REF, R0[1:2], W0[1:2], T_FINAL,
                                   disturbances=homatt.TorqueDisturbance(numpy_torque), monitor=None,
                                   saveat=SaveAt(every=1))
    free = homatt.simulate_batch(PD, J, REF, R0[1:2], W0[1:2], T_FINAL, monitor=None, saveat=SaveAt(every=1))
    # the torque matters: without it the trajectory differs by far more than the tolerance
    assert np.abs(free[0].theta_e - batch[1].theta_e).max() > 1e-4
    np.testing.assert_allclose(batch[1].theta_e, oracle[0].theta_e, rtol=0, atol=1e-12)
    np.testing.assert_allclose(batch[1].omega, oracle[0].omega, rtol=0, atol=1e-12)


def test_gyro_bias_settles_at_the_closed_form_equilibrium(batch):
    expected = -(KD / KP) * np.array(BIAS)
    np.testing.assert_allclose(batch[2].theta_e[-1], expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(batch[2].omega[-1], 0.0, atol=1e-9)  # the true body is at rest


def test_monitor_is_the_formula_at_the_recorded_error(batch):
    for i in range(6):
        r = batch[i]
        samples = len(r.time) if not np.isfinite(batch.summary.converged_time[i]) else \
            int(round(batch.summary.converged_time[i] / 1e-3)) + 1
        xi = np.concatenate([r.theta_e, r.omega_e], axis=1)[:samples]
        V = ENERGY(xi)
        np.testing.assert_allclose(r.homogeneous_norm[:samples], V, rtol=1e-13, atol=1e-16)
        inc = np.max((V[1:] - V[:-1]) / V[:-1])
        assert batch.summary.max_norm_increase[i] == pytest.approx(max(inc, 0.0), rel=1e-9, abs=1e-15)
        assert batch.summary.initial_norm[i] == pytest.approx(V[0], rel=1e-14)


def test_stop_event_ends_at_the_first_sample_of_its_twin(batch):
    twin = batch[4]  # same initial state, no event
    first = int(np.flatnonzero(np.linalg.norm(twin.theta_e, axis=1) < ANGLE)[0])
    assert batch.summary.converged_time[3] == pytest.approx(first * 1e-3, abs=1e-12)
    assert batch.summary.final_time[3] == pytest.approx(first * 1e-3, abs=1e-12)
    np.testing.assert_array_equal(batch[3].theta_e[:first + 1], twin.theta_e[:first + 1])
    assert not np.isfinite(batch.summary.converged_time[4])


def test_row_with_every_part_equals_its_single_run(batch):
    alone = run([5])
    for field in ("R", "omega", "torque", "homogeneous_norm", "energy_sq"):
        np.testing.assert_array_equal(getattr(batch[5], field), getattr(alone[0], field), err_msg=field)
    assert alone.summary.converged_time[0] == batch.summary.converged_time[5]


class _Unregistered(NamedTuple):
    x: float


@dataclass(frozen=True)
class _NoLaw(Disturbance):
    @classmethod
    def batch_records(cls, acting, seeds):
        return [_Unregistered(0.0)]


def test_a_part_without_a_law_is_refused_before_the_run():
    with pytest.raises(TypeError, match=r"no compiled disturbance law is registered for _Unregistered.*"
                                        r"DISTURBANCE_LAWS\.register"):
        homatt.simulate_batch(PD, J, REF, R0[:1], W0[:1], 0.01, disturbances=_NoLaw())


def test_wrong_parts_name_the_argument():
    with pytest.raises(TypeError, match="disturbances entries must be"):
        homatt.simulate_batch(PD, J, REF, R0[:1], W0[:1], 0.01, disturbances=3)
    with pytest.raises(TypeError, match="sensor entries must be"):
        homatt.simulate_batch(PD, J, REF, R0[:1], W0[:1], 0.01, sensor=GG)
    with pytest.raises(TypeError, match="events entries must be"):
        homatt.simulate_batch(PD, J, REF, R0[:1], W0[:1], 0.01, events=NOISE)
    with pytest.raises(TypeError, match="monitor must be"):
        homatt.simulate_batch(PD, J, REF, R0[:1], W0[:1], 0.01, monitor=object())


def test_the_users_parts_stay_out_of_homatts_kernel_cache(batch):
    """Another program (without examples/parts on its path) must be able to read homatt's
    cache: no specialisation for the user's records is written there."""
    from homatt.loop import engine

    cache = getattr(engine.drive, "_cache", None)
    path = Path(getattr(cache, "_cache_path", "") or "")
    if not path.is_dir():
        pytest.skip("numba caching is off")
    users = [b"gravity_gradient", b"gyro_bias", b"attitude_energy", b"attitude_within"]
    for root in {path, path.parent}:
        for index in root.glob("homatt*/*.nbi") if root == path.parent else root.glob("*.nbi"):
            data = index.read_bytes()
            assert not [u for u in users if u in data], index.name
