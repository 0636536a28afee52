"""The engine's native link (``homatt._jit.native``): a held run of a compiled law runs the loop
compiled once per composition of parts and calls the law through a C entry point.  It must be the
direct call, bit for bit, and a law's error must still reach the caller."""

import dataclasses
import math
from typing import NamedTuple

import numpy as np
import pytest

from homatt import LinearPD, MeasurementNoise, RatePerturbation, SaveAt, paper_reference, simulate_batch, so3
from homatt._jit import jit
from homatt.controllers.base import CONTROL_LAWS, Controller
from homatt.experiments import constants as C
from homatt.loop import engine as E
from homatt.loop import simulate as S


def _direct(ctrl, parts, P, St, rows, k_end, X):
    E._drive_direct(E.SAMPLED if P.stage_sampling else E.HELD, ctrl, parts, P, St, rows, k_end, X)


def test_linked_run_is_the_direct_run_bit_for_bit(monkeypatch):
    """Noise, a perturbation, a torque limit, three rows, full records: the linked loop and the
    direct driver give the same bits in every recorded signal and summary."""
    rng = np.random.default_rng(3)
    R0 = so3.exp(rng.normal(size=(3, 3)))
    w0 = rng.normal(scale=0.5, size=(3, 3))
    kw = dict(sensor=[None, MeasurementNoise(), MeasurementNoise(0.01, 0.02)],
              disturbances=[RatePerturbation(mode="torque"), None, None], torque_limit=0.8, seeds=[5, 6, 7],
              saveat=SaveAt(every=7))
    ref = paper_reference(horizon=1.0)
    ctrl = LinearPD()
    linked = simulate_batch(ctrl, C.INERTIA, ref, R0, w0, 0.8, **kw)
    monkeypatch.setattr(S, "advance", _direct)
    direct = simulate_batch(ctrl, C.INERTIA, ref, R0, w0, 0.8, **kw)
    assert any("LinearRecord" in str(sig) for sig in E._drive_direct.signatures)  # the direct path ran
    for a, b in zip(linked.trajectories, direct.trajectories):
        for name in ("R", "omega", "theta_e", "omega_e", "torque", "homogeneous_norm", "energy_sq"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for field in dataclasses.fields(linked.summary):
        a, b = getattr(linked.summary, field.name), getattr(direct.summary, field.name)
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=field.name)
    assert np.isfinite(linked.trajectories[1].torque).all() and np.ptp(linked.trajectories[1].torque) > 0


class _RefusingRecord(NamedTuple):
    below: float  # the law raises once |theta_e| falls below this


@CONTROL_LAWS.register(_RefusingRecord)
@jit
def _refusing_law(p, xi, u, memory):
    if xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2] < p.below * p.below:
        raise ValueError("the test law refuses small attitude errors")
    for a in range(3):
        u[a] = -4.0 * xi[a] - 4.0 * xi[3 + a]
    return math.nan


class Refusing(Controller):
    name = "refusing"

    def record(self):
        return _RefusingRecord(0.2)


def test_a_law_error_in_the_linked_call_reaches_the_caller():
    """A compiled law that raises stops the linked loop; the error is the law's own."""
    ref = paper_reference(horizon=6.0)
    with pytest.raises(ValueError, match="refuses small attitude errors"):
        simulate_batch(Refusing(), C.INERTIA, ref, C.R0[None], np.asarray(C.OMEGA0)[None], 5.0,
                       saveat=SaveAt.summary())
    # the linked path ran (a law compiled without reference counting): the direct driver was not compiled for it
    assert not any("_RefusingRecord" in str(sig) for sig in E._drive_direct.signatures)
