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
control period; while its sampled peak exceeds the limit, or it is not back within the tracking set
by 1.5 times its completion bound, the tracking gains are slowed (time scaling keeps the certificate),
then the share is refused (the next one is tried), so the printed simulated peak never exceeds the
limit.  The saved plan
(:meth:`PlannedSlew.file_dict`) holds the tracking design, the profile and the completion bound;
``homatt certify`` recomputes the feed-forward from the profile and refuses a file whose windows,
reference bounds or completion bound disagree with it (:func:`plan_conditions`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .._checks import number_in, positive_integer, positive_number
from ..design.set_bounds import VehicleSpecs
from ..files import atomic_write_text, strict_json
from ..design.vehicle_design import DesignInfeasibleError, VehicleDesign, design_for_vehicle, set_samples
from ..loop.trajectories import EigenaxisSlew
from ..design.real_loop import (ACCURACY_MARGIN, TIME_MARGIN, TORQUE_MARGIN, LoopSpecs, PracticalGuarantee,
                                inertia_vertices)
from ..loop.results import stays_below_from
from ..loop.simulate import simulate
from ..so3 import log, validate_rotation
from .falsify import DEFAULT_ADVERSARY_RUNS, evaluate_inputs
from .real_loop import SUBSTEPS, adversary_setting, adversary_steady, adversary_summary, transient_worst
from .slews import bang_bang_time, eigenaxis_acceleration

__all__ = ["PlannedSlew", "plan_slew", "plan_conditions", "plan_reference", "slew_guarantee", "plan_slew_for_loop", "SHARES"]

#: the profile's shares of the eigenaxis acceleration tried, largest first
SHARES = (0.9, 0.85, 0.8, 0.75, 0.7, 0.6, 0.5, 0.4, 0.3)
#: time scalings 2^(-k/2), k < SLOWDOWNS, of a tracking design tried before a share is lowered
SLOWDOWNS = 6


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

    @classmethod
    def from_file_dict(cls, data: dict, design: VehicleDesign | None = None, where: str = "design file") -> "PlannedSlew":
        """The plan a :meth:`file_dict` describes (``design``: its tracking design, already read by
        :meth:`VehicleDesign.from_dict`; read here when None).  The profile is rebuilt from its
        start, target, acceleration and start rate, and must agree with the saved angle, axis,
        duration and switch (a ValueError naming ``where`` otherwise)."""
        design = VehicleDesign.from_dict(data, where) if design is None else design
        reference = plan_reference(data, where)
        if reference is None:
            raise ValueError(f"{where}: holds no slew plan (no 'slew' section)")
        p = data["slew"]
        try:
            saved = {k: float(p[k]) for k in ("angle", "duration", "switch", "share", "eigenaxis_acceleration",
                                              "bang_bang_time")}
            axis = np.asarray(p["axis"], dtype=float).reshape(3)
            peak = p.get("sampled_peak")
            peak = None if peak is None else tuple(float(x) for x in peak)
        except KeyError as exc:
            raise ValueError(f"{where}: its slew plan is not readable (missing {exc.args[0]!r})") from None
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: its slew plan is not readable ({exc})") from None
        numbers = list(saved.values()) + axis.tolist() + list(peak or ())
        if not all(math.isfinite(x) for x in numbers):
            raise ValueError(f"{where}: its slew plan holds a number that is not finite (NaN or inf)")
        if not 0.0 < saved["share"] < 1.0 or abs(reference.alpha - saved["share"] * saved["eigenaxis_acceleration"]) > \
                1e-9 * reference.alpha:
            raise ValueError(f"{where}: the plan's share {saved['share']!r} of the eigenaxis acceleration "
                             f"{saved['eigenaxis_acceleration']!r} is not its profile's acceleration {reference.alpha!r}")
        limit = design.specs.torque_limit
        if peak is not None and (len(peak) != 3 or (np.asarray(peak) > limit * (1 + 1e-9)).any()):
            raise ValueError(f"{where}: the plan's sampled_peak {list(peak)} exceeds its torque limit {limit.tolist()} "
                             f"(a plan is refused when its sampled loop does)")
        for name, value in (("angle", reference.angle), ("duration", reference.duration), ("switch", reference.switch)):
            if abs(value - saved[name]) > 1e-9 * max(1.0, abs(value)):
                raise ValueError(f"{where}: the plan's {name} {saved[name]!r} is not its profile's {value!r} "
                                 f"(recomputed from R_start, R_target, acceleration and start_rate)")
        if float(np.abs(axis - reference.axis).max()) > 1e-9:
            raise ValueError(f"{where}: the plan's axis {axis.tolist()} is not its profile's {reference.axis.tolist()}")
        return cls(reference, design, saved["share"], saved["eigenaxis_acceleration"], saved["bang_bang_time"], peak)

    def save(self, path) -> None:
        """Write :meth:`file_dict` (``homatt design --objective slew --save`` writes the same)."""
        atomic_write_text(path, strict_json(self.file_dict()) + "\n")

    def file_dict(self) -> dict:
        """What ``homatt design --objective slew --save`` writes: the tracking design (a saved
        design, its specs holding the profile) with the plan under ``"slew"``."""
        out = self.design.as_dict()
        plan = self.as_dict()
        del plan["design"]
        out["slew"] = plan
        return out


def plan_reference(data, where: str = "design file"):
    """The profile (:class:`~homatt.loop.trajectories.EigenaxisSlew`) of a saved plan's JSON
    (:meth:`PlannedSlew.file_dict`); None when ``data`` holds no plan; a ValueError naming
    ``where`` when its plan is not readable."""
    if not (isinstance(data, dict) and isinstance(data.get("slew"), dict)):
        return None
    p = data["slew"]
    try:
        return EigenaxisSlew(np.asarray(p["R_start"], dtype=float), np.asarray(p["R_target"], dtype=float),
                             p["acceleration"], p["start_rate"])
    except KeyError as exc:
        raise ValueError(f"{where}: its slew plan is not readable (missing {exc.args[0]!r})") from None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: its slew plan is not readable ({exc})") from None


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
             "duration) is the one its design was certified for, and its axis and angle are those of "
             "R_start^T R_target (to 1e-9)", "interval": [angle, angle], "bound": float(plan["angle"]), "passed": same},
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
        period); while its peak torque exceeds the limit on some axis, slow the tracking design by
        ``2^(-k/2)``, ``k < SLOWDOWNS`` (time scaling keeps its certificate), then refuse the share.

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
            # a tracking design fast for the period (a small tracking set gives fast gains) is slowed
            # by 2^(-k/2) before the share is lowered: time scaling keeps its certificate
            for k in range(SLOWDOWNS):
                candidate = vd if k == 0 else vd.time_scaled(2.0 ** (-k / 2.0), certify=certify)
                done = max(reference.duration, candidate.guarantee.settling_time_bound)
                T = math.ceil(1.5 * done / control_period) * control_period
                # unsaturated: the torque the law demands
                res = simulate(candidate.controller(), J, reference, R_start, reference.start_rate * reference.axis,
                               T, dt=control_period / 4.0, control_period=control_period, monitor=None)
                peak = np.abs(res.torque).max(axis=0)
                # the sampled loop on the profile again (within the tracking set) by 1.5x the completion bound
                settled = stays_below_from(res.time, np.linalg.norm(res.theta_e, axis=-1), tracking_angle) <= T
                if not (peak > limit).any() and settled:
                    break
            if (peak > limit).any() or not settled:
                what = (f"commands {(peak / limit).max():.3f} of the limit" if (peak > limit).any() else
                        f"is not back within the tracking set by {T:.4g} s")
                reasons.append(f"share {share:g}: the sampled loop at h = {control_period:g} s {what}, tracking gains "
                               f"slowed down to {2.0 ** (-(SLOWDOWNS - 1) / 2.0):.3g}x included")
                continue
            vd, peak = candidate, tuple(float(x) for x in peak)
        return PlannedSlew(reference, vd, share, alpha_e, bang_bang_time(probe.angle, alpha_e, -reference.start_rate),
                           peak)
    raise DesignInfeasibleError("torque_limit: no profile share leaves room for a certified tracking design ("
                                + "; ".join(reasons[-2:]) + ")")


def _sampled_inputs(setting, runs: int, seed: int) -> list:
    """The sampled part of a slew's check: the tracking set's corners and random points, the
    inertia interval's J0 and vertices, noise drawn uniformly in its box every period, a constant
    disturbance of the bound's norm in a random direction (body frame)."""
    lp, sp = setting.loop, setting.specs
    rng = np.random.default_rng([seed, 47])
    xi0 = set_samples(sp, runs, seed)[:max(runs, 1)]
    D = lp.inertia_uncertainty
    pool = np.concatenate([[sp.inertia], inertia_vertices(sp.inertia, D)]) if D > 0 else np.array([sp.inertia])
    box = np.array([lp.attitude_noise] * 3 + [lp.rate_noise] * 3)
    K = setting.periods
    out = []
    for j, x in enumerate(xi0):
        u = rng.normal(size=3)
        out.append({"xi0": x, "inertia": pool[j % len(pool)], "noise": rng.uniform(-1.0, 1.0, (K, 6)) * box,
                    "torque": np.tile(lp.disturbance_torque * u / np.linalg.norm(u), (K, 1)), "frame": "body",
                    "words": {"sampled": j}})
    return out


def slew_guarantee(plan: PlannedSlew, loop: LoopSpecs, *, runs: int = 64, adversary: int = DEFAULT_ADVERSARY_RUNS,
                   seed: int = 0, threads: int | None = None) -> PracticalGuarantee:
    """The plan flown as ``loop`` (its period, delay, noise, inertia error and disturbance): a
    practical guarantee whose ``time_to_accuracy`` is the slew's completion time -- from then on
    ``|theta_e| <= attitude_accuracy`` and ``|omega_e| <= rate_accuracy`` relative to the profile,
    which is at rest on the target from its duration -- and ``torque_bound`` the peak torque over
    the slew.  Verified, as :func:`~homatt.studies.real_loop.practical_guarantee`: the worst of
    ``runs`` sampled runs (the tracking set's corners and random points, J0 and the inertia
    vertices, uniform noise, constant disturbances) and of an adversary of about ``adversary``
    runs flying the profile, times the margins.  The runs last three completion bounds; the
    steady errors are read over their last third."""
    if not isinstance(loop, LoopSpecs):
        raise TypeError(f"loop must be a LoopSpecs, got {type(loop).__name__}")
    vd, h = plan.design, loop.control_period
    H = math.ceil(3.0 * plan.completion_bound / h) * h
    setting = adversary_setting(vd, loop, threads, horizon=H, reference=plan.reference)
    sampled = _sampled_inputs(setting, positive_integer(runs, "runs"), seed)
    m = evaluate_inputs(setting, sampled, None, seed=seed)
    if (m["status"] != 0).any():
        raise DesignInfeasibleError(f"control_period: the slew diverges in {int((m['status'] != 0).sum())} of "
                                    f"{len(sampled)} sampled runs at h = {h:g} s")
    check_a, check_b = float(m["steady_attitude"].max()), float(m["steady_rate"].max())
    adv = adversary_steady(setting, (2 * adversary) // 3, seed, (check_a, check_b)) if adversary else None
    worst_a = max(check_a, adv.value("attitude") if adv else 0.0)
    worst_b = max(check_b, adv.value("rate") if adv else 0.0)
    if round(h / setting.dt) < SUBSTEPS:
        worst_a += 0.25 * h * worst_b  # watched at the control instants only (practical_guarantee)
    a, b = ACCURACY_MARGIN * worst_a, ACCURACY_MARGIN * worst_b
    m = evaluate_inputs(setting, sampled, (a, b), seed=seed)
    t_exit, peak = float(m["exits"].max()), m["peak"].max(axis=0)
    check_t, check_peak = t_exit, peak.copy()
    if adv is not None:
        t_exit, peak = transient_worst(setting, adv, adversary - (2 * adversary) // 3, seed, (a, b), t_exit, peak,
                                       "slew")
    if not t_exit < setting.steady_from:
        raise DesignInfeasibleError(f"the slew does not settle within {math.degrees(a):.4g} deg and {b:.4g} rad/s "
                                    f"before t = {setting.steady_from:.4g} s (latest exit {t_exit:.4g} s)")
    limit = np.asarray(vd.specs.torque_limit, dtype=float)
    checked = {"runs": len(sampled), "horizon": H, "dt": setting.dt, "steady_from": setting.steady_from,
               "worst_attitude_error": worst_a, "worst_rate_error": worst_b, "worst_time": t_exit,
               "peak_torque": peak.tolist(), "seed": seed,
               "sampled": {"worst_attitude_error": check_a, "worst_rate_error": check_b, "worst_time": check_t,
                           "peak_torque": check_peak.tolist()},
               "adversary": None if adv is None else adversary_summary(adv),
               "varied": "the slew's profile from the tracking set's corners and random points x J0 and the inertia "
                         "vertices x uniform noise x constant disturbances in random directions"}
    return PracticalGuarantee(loop, float(TIME_MARGIN * t_exit + 2.0 * h), float(a), float(b),
                              np.minimum(limit, TORQUE_MARGIN * peak), bool((peak >= limit * (1 - 1e-12)).any()),
                              "verified", checked)


def plan_slew_for_loop(inertia, torque_limit, R_start, R_target, loop: LoopSpecs, *, runs: int = 64,
                       adversary: int = DEFAULT_ADVERSARY_RUNS, seed: int = 0, shares=SHARES, slowdowns: int = 5,
                       **options):
    """The planned slew for the loop as flown: :func:`plan_slew` at ``loop``'s period, then
    :func:`slew_guarantee`.  While the guarantee's loop saturates (the sampled, noisy, delayed loop
    commands the limit in some run: noise amplified by fast tracking gains, or a profile that
    leaves too little torque), the tracking design is slowed by ``2^(-k/2)``, ``k = 1 ..
    slowdowns - 1`` (time scaling keeps its certificate; the slower gains amplify the noise less),
    then the next lower share is planned.  Returns ``(plan, guarantee)``: the first unsaturated
    one, else the one completing soonest (saturated: its guarantee says so)."""
    options.setdefault("control_period", loop.control_period)
    certify = options.pop("certify", True)
    tried = []
    remaining = sorted(shares, reverse=True)
    while remaining:
        plan = plan_slew(inertia, torque_limit, R_start, R_target, shares=remaining, certify=False, **options)
        for k in range(max(int(slowdowns), 1)):
            candidate = plan if k == 0 else replace(plan, design=plan.design.time_scaled(2.0 ** (-k / 2.0)))
            if candidate.completion_bound > 1.5 * candidate.reference.duration:
                break  # the torque bound covers the reference's horizon only
            try:
                g = slew_guarantee(candidate, loop, runs=runs, adversary=adversary, seed=seed)
            except DesignInfeasibleError:
                continue
            tried.append((candidate, g))
            if not g.saturated:
                return _certified(tried[-1], certify)
        remaining = [x for x in remaining if x < plan.share]
    if not tried:
        raise DesignInfeasibleError(f"control_period: no planned slew settles in the loop as flown at h = "
                                    f"{loop.control_period:g} s")
    return _certified(min(tried, key=lambda t: t[1].time_to_accuracy), certify)


def _certified(pair, certify: bool):
    plan, g = pair
    if certify:
        plan = replace(plan, design=plan.design.certified_copy())
        if not plan.design.certified:
            raise DesignInfeasibleError("the slowed tracking design could not be certified")
    return plan, g
