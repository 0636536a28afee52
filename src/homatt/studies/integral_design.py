"""The homogeneous PID from a vehicle's specs, with a constant-disturbance bound, verified by
simulation (``homatt design --integral --max-angle ...``, ``docs/integral.md``).

The gains start from the vehicle's certified u_hom (:func:`~homatt.design.vehicle_design.design_for_vehicle`:
its degree mu, ``K1`` and ``k2`` fit the torque limit over the initial set).  The PID the
homogeneous law equals on its unit sphere is u_hom's linear part time-scaled by ``lambda``
(``kp = lambda^2 K1``, ``kd = lambda k2``: the chain's poles times lambda) with ``ki = kp kd / 4``
(inside Routh's ``ki < kp kd``); anti-windup: no integration while ``max |u_i|`` exceeds what the
weakest axis delivers (``min_i limit_i / |J_i|``) and each integral component clamped to three
times ``|J^-1| d / ki``, the integral that cancels the largest disturbance in the linear chain.
Each ``lambda`` of ``time_scales`` is flown on the set's corners and random initial errors, each
under a constant body torque of the bound's size in another direction (the axes both ways and
random ones), with the torque limit, the control period's zero-order hold and the jump at pi; the
design is the lambda whose worst run stays within ``accuracy`` soonest.  Its guarantee is
*verified on N runs*, never certified (the integral's equilibrium is not covered by a proof).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._checks import nonnegative_integer, positive_number, real_number
from ..controllers.integral import HomogeneousIntegralController
from ..design.integral import design_integral
from ..design.vehicle_design import DesignInfeasibleError, VehicleDesign, design_for_vehicle, set_samples
from ..loop.disturbances import ConstantTorque
from ..loop.events import ExitTimes
from ..loop.simulate import SaveAt, simulate_batch
from ..loop.trajectories import ConstantAttitude
from ..so3 import exp

__all__ = ["IntegralVehicleDesign", "design_integral_for_vehicle", "TIME_SCALES", "KI_RATIO"]

#: the time scales tried, fastest first
TIME_SCALES = (4.0, 3.0, 2.0, 1.5, 1.0)
#: ki = KI_RATIO kp kd (Routh needs < 1)
KI_RATIO = 0.25


@dataclass(frozen=True)
class IntegralVehicleDesign:
    """A homogeneous PID for a vehicle (module doc): the ``controller``, the certified u_hom it is
    built from (``base``), the chosen ``time_scale``, the ``disturbance_torque`` bound (N m),
    ``accuracy`` (rad), and what the check measured: ``time_to_accuracy`` (s, the worst run's last
    exit from ``|theta_e| <= accuracy``), ``peak_torque`` (N m per axis, the worst), over ``runs``
    runs of ``horizon`` s; ``tried``: ``(lambda, worst time or inf, worst peak / limit)`` of every
    scale flown.  ``method`` is ``"verified"``: measured, not proven."""

    controller: HomogeneousIntegralController
    base: VehicleDesign
    time_scale: float
    disturbance_torque: float
    accuracy: float
    time_to_accuracy: float
    peak_torque: np.ndarray
    runs: int
    horizon: float
    tried: list = field(default_factory=list)
    method: str = "verified"

    def summary(self) -> dict:
        """JSON-ready numbers."""
        d = self.controller.design
        return {"method": self.method, "runs": self.runs, "horizon_s": self.horizon, "time_scale": self.time_scale,
                "disturbance_torque": self.disturbance_torque, "accuracy_rad": self.accuracy,
                "time_to_accuracy_s": self.time_to_accuracy, "peak_torque": self.peak_torque.tolist(),
                "control_period": self.controller.control_period, "design": d.summary(),
                "tried": [{"time_scale": s, "time_to_accuracy_s": t if math.isfinite(t) else None, "peak_share": p}
                          for s, t, p in self.tried]}


def _directions(n: int, rng) -> np.ndarray:
    axes = np.vstack([np.eye(3), -np.eye(3)])
    extra = rng.normal(size=(max(n - 6, 0), 3))
    extra /= np.linalg.norm(extra, axis=1, keepdims=True)
    return np.vstack([axes, extra])[:n]


def _fly(controller, J, limit, xi0, torques, horizon, dt, period, accuracy):
    """Worst last exit time from ``|theta_e| <= accuracy`` (inf if a run is still outside at the
    end) and the worst per-axis peak torque over the batch."""
    n = len(xi0)
    R0 = exp(xi0[:, :3])
    res = simulate_batch(controller, J, ConstantAttitude(np.eye(3)), R0, xi0[:, 3:], horizon, dt=dt,
                         control_period=period, torque_limit=limit, saveat=SaveAt.summary(),
                         disturbances=[ConstantTorque(t) for t in torques] if torques is not None else None,
                         events=[ExitTimes((accuracy,))] * n, monitor=None, seeds=list(range(n)))
    _, last = res.exit_times()
    exits = last[:, 0, 0]
    final = res.summary.final_xi[:, :3]
    reached = np.linalg.norm(final, axis=1) <= accuracy
    worst = float(exits.max()) if reached.all() and exits.max() < horizon - 2 * period else math.inf
    return worst, res.summary.max_abs_torque.max(axis=0)


def design_integral_for_vehicle(inertia, torque_limit, max_angle: float, max_rate: float = 0.0,
                                disturbance_torque: float = 0.0, *, control_period: float = 0.01, mu=None,
                                accuracy: float = math.radians(0.01), runs: int = 64, seed: int = 0,
                                time_scales=TIME_SCALES) -> IntegralVehicleDesign:
    """The homogeneous PID for a vehicle (module doc): body ``inertia`` (kg m^2), per-axis
    ``torque_limit`` (N m), the initial set ``|theta_e(0)| <= max_angle`` (rad), ``|omega_e(0)| <=
    max_rate`` (rad/s), constant disturbances up to ``disturbance_torque`` (N m, any direction),
    ``control_period`` (s); ``runs`` simulated runs per time scale (the set's corners first).
    DesignInfeasibleError if no time scale brings every run within ``accuracy``."""
    disturbance_torque = real_number(disturbance_torque, "disturbance_torque")
    if disturbance_torque < 0:
        raise ValueError(f"disturbance_torque must be >= 0, got {disturbance_torque:g}")
    accuracy = positive_number(accuracy, "accuracy")
    runs = nonnegative_integer(runs, "runs")
    if runs < 8:
        raise ValueError(f"runs must be at least 8 (the check needs the set's corners), got {runs}")
    base = design_for_vehicle(inertia, torque_limit, max_angle, max_rate, mu=mu, control_period=control_period,
                              certify=False)
    J, limit = base.specs.inertia, np.broadcast_to(np.asarray(base.specs.torque_limit, float), (3,))
    K1 = np.asarray(base.design.K1, dtype=np.float64)
    k1 = float(K1) if K1.ndim == 0 else float(np.linalg.eigvalsh(K1)[-1])  # its largest gain
    k2 = float(base.design.k2)
    windup = float(np.min(limit / np.linalg.norm(J, axis=1)))
    rng = np.random.default_rng(seed)
    samples = set_samples(base.specs, runs, seed)
    xi0 = samples[:runs]
    torques = (disturbance_torque * _directions(runs, rng)) if disturbance_torque > 0 else None
    worst_accel = disturbance_torque / float(np.linalg.eigvalsh(J)[0])  # |J^-1 tau| at most
    dt = control_period / 4.0  # the plant between control instants, so errors are watched between them
    # a whole number of control periods (the engine's grid)
    horizon = math.ceil((4.0 * float(base.guarantee.settling_time_bound) + 20.0) / control_period) * control_period
    tried, best = [], None
    for lam in time_scales:
        lam = positive_number(lam, "time_scales")
        kp, kd = lam * lam * k1, lam * k2
        ki = KI_RATIO * kp * kd
        z_limit = 3.0 * worst_accel / ki if disturbance_torque > 0 else math.inf
        controller = HomogeneousIntegralController(
            design_integral(base.design.mu, ki, kp, kd, z_limit, windup), control_period)
        worst, peak = _fly(controller, J, limit, xi0, torques, horizon, dt, control_period, accuracy)
        tried.append((lam, worst, float(np.max(peak / limit))))
        if math.isfinite(worst) and (best is None or worst < best[1]):
            best = (controller, worst, peak, lam)
    if best is None:
        raise DesignInfeasibleError(
            f"no time scale of {tuple(time_scales)} brings every one of {runs} runs within {math.degrees(accuracy):g} deg "
            f"in {horizon:g} s under {disturbance_torque:g} N m (tried: "
            + ", ".join(f"lambda {s:g}: {'never' if not math.isfinite(t) else f'{t:.3g} s'}" for s, t, _ in tried) + ")")
    controller, worst, peak, lam = best
    return IntegralVehicleDesign(controller, base, lam, disturbance_torque, accuracy, worst, peak, runs, horizon, tried)
