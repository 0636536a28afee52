"""Slews that use the actuator: a planned eigenaxis profile tracked by a certified design
(``docs/slews.md``, "Planned slews").

Regulating straight to the target makes the design's torque bound hold for every error of the
initial set, its largest rates in the worst direction included, so the limit is sized for states a
slew from rest never visits.  A slew planned as a reference moves that budget to where it is used:
:func:`plan_slew` gives the rest-to-rest slew from ``R_start`` to ``R_target`` the eigenaxis
bang-bang profile (:class:`~homatt.loop.trajectories.EigenaxisSlew`) at a share ``beta`` of the
largest eigenaxis acceleration the per-axis limit allows (gyroscopic term at the profile's peak
rate included, :func:`~homatt.studies.slews.eigenaxis_acceleration`), and designs u_hom to track
it from a small tracking set ``|theta_e(0)| <= tracking_angle``, ``|omega_e(0)| <= tracking_rate``
(the attitude and rate knowledge at the start) with the reference's own feed-forward in the torque
bound (:meth:`~homatt.design.set_bounds.VehicleSpecs.with_reference`).  The largest share whose
design fits the limit wins.

What is certified (interval arithmetic, ``certify=True``): for every start in the tracking set, the
continuous-time loop of Theorem 3 keeps the torque within the limit's design share over the
reference's horizon and reaches the reference by the design's settling bound, the profile's
feed-forward maxima enclosed from its angle, acceleration and start rate
(``VehicleSpecs.reference_profile``); the reference is at rest on the target from ``duration``
on, so the attitude is on the target, at rest, by ``completion_bound = max(duration, settling
bound)``.  The sampled loop is simulated, not certified: each share's nominal slew is flown at the
control period and a share whose sampled peak exceeds the limit is refused (the next one is
tried), so the printed simulated peak never exceeds the limit.  The saved plan
(:meth:`PlannedSlew.file_dict`) holds the tracking design, the profile and the completion bound;
``homatt certify`` recomputes the feed-forward from the profile and refuses a file whose windows,
reference bounds or completion bound disagree with it (:func:`plan_conditions`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import number_in, positive_number
from ..design.set_bounds import VehicleSpecs
from ..design.vehicle_design import DesignInfeasibleError, VehicleDesign, design_for_vehicle
from ..loop.trajectories import EigenaxisSlew
from ..loop.simulate import simulate
from ..so3 import log, validate_rotation
from .slews import bang_bang_time, eigenaxis_acceleration

__all__ = ["PlannedSlew", "plan_slew", "plan_conditions", "SHARES"]

#: the profile's shares of the eigenaxis acceleration tried, largest first
SHARES = (0.9, 0.85, 0.8, 0.75, 0.7, 0.6, 0.5, 0.4, 0.3)


@dataclass(frozen=True)
class PlannedSlew:
    """A planned slew: its ``reference`` (the profile), the certified tracking ``design``, the
    profile's ``share`` of the eigenaxis acceleration ``eigenaxis_acceleration`` and the
    ``bang_bang_time`` of that acceleration from the same start (the time the axis needs, for
    comparison)."""

    reference: EigenaxisSlew
    design: VehicleDesign
    share: float
    eigenaxis_acceleration: float
    bang_bang_time: float
    sampled_peak: tuple | None = None

    @property
    def completion_bound(self) -> float:
        """Time (s) by which the continuous-time loop is on the target at rest, for every start of
        the tracking set: ``max(profile duration, tracking settling bound)``."""
        return max(self.reference.duration, self.design.guarantee.settling_time_bound)

    def controller(self):
        """The tracking controller (u_hom)."""
        return self.design.controller()

    def as_dict(self) -> dict:
        """The plan as JSON-ready data."""
        return {"angle": self.reference.angle, "axis": self.reference.axis.tolist(),
                "start_rate": self.reference.start_rate,
                "acceleration": self.reference.alpha, "share": self.share, "duration": self.reference.duration,
                "eigenaxis_acceleration": self.eigenaxis_acceleration, "bang_bang_time": self.bang_bang_time,
                "completion_bound": self.completion_bound, "switch": self.reference.switch,
                "breakpoints": list(self.reference.breakpoints), "R_start": self.reference.R_start.tolist(),
                "R_target": self.reference.R_target.tolist(),
                "sampled_peak": None if self.sampled_peak is None else list(self.sampled_peak),
                "design": self.design.as_dict()}

    def file_dict(self) -> dict:
        """What ``homatt design --objective slew --save`` writes: the tracking design (a saved
        design, its specs holding the profile) with the plan under ``"slew"``."""
        out = self.design.as_dict()
        plan = self.as_dict()
        del plan["design"]
        out["slew"] = plan
        return out


def plan_conditions(data: dict, certificate) -> list:
    """The plan's own conditions for ``homatt certify`` on a saved plan: its profile is the one the
    design's specs were certified for, and its completion bound covers the profile's duration and
    the certified settling bound.  Each is a certificate condition (name, statement, interval,
    bound, passed)."""
    plan = data["slew"]
    profile = (data.get("specs") or {}).get("reference_profile") or {}
    keys = (("angle", "angle"), ("acceleration", "acceleration"), ("start_rate", "start_rate"),
            ("duration", "duration"), ("switch", "switch"))
    try:
        same = bool(profile) and all(float(plan[a]) == float(profile[b]) for a, b in keys) and \
            [float(x) for x in plan["axis"]] == [float(x) for x in profile["axis"]]
        R0 = validate_rotation(plan["R_start"], "slew.R_start")
        R1 = validate_rotation(plan["R_target"], "slew.R_target")
        v = log(R0.T @ R1)
        angle = float(np.linalg.norm(v))
        same = same and abs(angle - float(plan["angle"])) <= 1e-9 and \
            float(np.linalg.norm(v / angle - np.asarray(plan["axis"], dtype=float))) <= 1e-9
        completion = float(plan["completion_bound"])
    except (KeyError, TypeError, ValueError) as exc:
        return [{"name": "slew_plan", "statement": f"the plan is readable ({exc})", "interval": [0.0, 0.0],
                 "bound": 0.0, "passed": False}]
    T = certificate.settling_time_bound
    need = max(float(plan["duration"]), T if T is not None else math.inf)
    return [{"name": "slew_profile", "statement": "the plan's profile (axis, angle, acceleration, start rate, switch, "
             "duration) is the one its design was certified for, and its axis and angle are those of R_start^T R_target "
             "(to 1e-9)", "interval": [angle, angle], "bound": float(plan["angle"]), "passed": same},
            {"name": "completion_bound", "statement": f"on target by {completion:.10g} s >= max(profile duration, "
             "certified settling bound)", "interval": [need, need], "bound": completion,
             "passed": bool(need <= completion)}]


def plan_slew(inertia, torque_limit, R_start, R_target, *, start_rate: float = 0.0, tracking_angle: float = 1e-3,
              tracking_rate: float = 1e-4, control_period: float = 0.01, torque_margin: float = 0.05,
              shares=SHARES, certify: bool = True, sampled_check: bool = True) -> PlannedSlew:
    """The planned slew of the module docstring from ``R_start`` (at rest) to ``R_target``.

    Parameters
    ----------
    inertia, torque_limit
        As for :func:`~homatt.design.vehicle_design.design_for_vehicle`.
    R_start, R_target : (3, 3)
        Body to inertial at the start and at the end.
    start_rate : float
        The body's rate at the start (rad/s) about the slew's axis, negative when turning away from
        the target (0: at rest); the profile is then the double integrator's minimum-time one.
    tracking_angle, tracking_rate : float
        The tracking set (rad, rad/s): how far from the profile's start the body may be.
    control_period, torque_margin : float
        As for the design (the margin is kept for the sampled loop).
    shares : sequence of float
        The profile accelerations tried, as shares of the eigenaxis acceleration, in (0, 1).
    certify : bool
        Prove the chosen design's bounds in interval arithmetic.
    sampled_check : bool
        Fly each share's nominal slew at ``control_period`` (zero-order hold, 4 integrator steps per
        period) and refuse a share whose peak torque exceeds the limit on some axis.

    Raises
    ------
    DesignInfeasibleError
        When no share leaves room for a certified tracking design."""
    R_start = validate_rotation(R_start, "R_start")
    R_target = validate_rotation(R_target, "R_target")
    tracking_angle = number_in(tracking_angle, "tracking_angle", 0.0, math.pi, lower_open=True)
    tracking_rate = number_in(tracking_rate, "tracking_rate", 0.0, 1e3)
    positive_number(control_period, "control_period")
    shares = sorted((number_in(s, "shares", 0.0, 1.0, lower_open=True, upper_open=True) for s in shares),
                    reverse=True)
    if not shares:
        raise ValueError("shares must name at least one share in (0, 1)")
    probe = EigenaxisSlew(R_start, R_target, 1e300)  # the axis and angle (the acceleration is set below)
    # the vehicle's numbers checked (and read: 3 moments, 9 numbers or 3x3) as every design checks them
    vehicle = VehicleSpecs(inertia, torque_limit, tracking_angle, tracking_rate, control_period=control_period,
                           torque_margin=torque_margin)
    J, limit = vehicle.inertia, vehicle.torque_limit
    alpha_e = eigenaxis_acceleration(J, limit, probe.axis, probe.angle)
    reasons = []
    for share in shares:
        try:
            reference = EigenaxisSlew(R_start, R_target, share * alpha_e, start_rate)
        except ValueError as exc:  # a start too fast towards the target for this share's braking
            reasons.append(f"share {share:g}: {exc}")
            continue
        try:
            vd = design_for_vehicle(J, limit, tracking_angle, tracking_rate, reference=reference,
                                    reference_horizon=1.5 * reference.duration, control_period=control_period,
                                    torque_margin=torque_margin, certify=certify)
        except DesignInfeasibleError as exc:
            reasons.append(f"share {share:g}: {exc}")
            continue
        peak = None
        if sampled_check:
            T = math.ceil(1.5 * max(reference.duration, vd.guarantee.settling_time_bound) / control_period) * \
                control_period
            res = simulate(vd.controller(), J, reference, R_start, reference.start_rate * reference.axis, T,
                           dt=control_period / 4.0, control_period=control_period, monitor=None)  # unsaturated: the demand
            peak = np.abs(res.torque).max(axis=0)
            if (peak > limit).any():
                reasons.append(f"share {share:g}: the sampled loop at h = {control_period:g} s commands "
                               f"{(peak / limit).max():.3f} of the limit")
                continue
            peak = tuple(float(x) for x in peak)
        return PlannedSlew(reference, vd, share, alpha_e, bang_bang_time(probe.angle, alpha_e, -reference.start_rate),
                           peak)
    raise DesignInfeasibleError("torque_limit: no profile share leaves room for a certified tracking design ("
                                + "; ".join(reasons[-2:]) + ")")
