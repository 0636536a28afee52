"""Slews near the actuator's limit: how long a design takes against what the torque limit allows
(``docs/slews.md``, ``bench/slews.py``, ``homatt design ... --compare``).

For a design from specs (:class:`~homatt.design.vehicle_design.VehicleDesign`) and a set of slew
axes, :func:`compare_slews` simulates rest-to-rest slews of the set's largest angle about each
axis, and the same slews started with the set's largest rate pointing away from the target,
for

* ``homatt``: the design itself (u_hom, certified over the set);
* ``PD (same budget)``: the linear PD ``u = -kp theta_e - kd omega_e`` (u_hom with mu = 0) whose
  torque bound over the same set, by the same closed form, fits the same design limit -- the
  fastest such PD of damping ratio 0.9;
* ``saturated PD``: the PD with 4x that bandwidth, saturated per axis at the limit (what an
  engineer tunes by hand; no guarantee);
* ``Lee``: Lee, Leok and McClamroch's geometric controller with the gains whose linearization is
  the budget PD, saturated at the limit;
* with ``basilisk=True``, Basilisk's ``mrpFeedback`` at the budget PD's gains, flown in Basilisk
  (no torque limit: it has none);

with the torque law of eq. (23), zero-order hold at ``control_period``, and measures the time
after which ``|theta_e|`` stays below ``accuracy`` (0.01 deg), the peak torque share of the limit
and the control energy.  Beside them, two references: the **eigenaxis bang-bang** time
``2 sqrt(angle / alpha)`` with ``alpha`` the largest angular acceleration about the axis that the
per-axis limit allows with the gyroscopic term of the eigenaxis rate at its peak (from rest;
from an initial rate, the 1-D minimum time of a double integrator with that ``alpha``) -- the
time a slew about that axis needs, not a lower bound for every path -- and the proven lower bound
for any controller (:attr:`~homatt.design.set_bounds.VehicleSpecs.time_optimal_bound`).
"""

from __future__ import annotations

import importlib
import math

import numpy as np

from ..controllers import GeometricController, HomogeneousController
from ..design.set_bounds import set_guarantee
from ..design.theorem3 import design_attitude
from ..design.vehicle_design import VehicleDesign
from ..loop.events import ExitTimes
from ..loop.results import stays_below_from
from ..loop.simulate import SaveAt, simulate, simulate_batch
from ..loop.trajectories import ConstantAttitude
from ..so3 import exp, log, rotation_angle

__all__ = ["compare_slews", "slew_axes", "bang_bang_time", "eigenaxis_acceleration", "budget_pd", "ACCURACY"]

#: "settled": ``|theta_e|`` stays below 0.01 deg
ACCURACY = math.radians(0.01)


def slew_axes(J, limit, angle: float) -> dict:
    """The slew axes of the comparison: the body axes, the diagonal (1, 1, 1)/sqrt 3, and the
    worst direction for a bang-bang slew (the smallest eigenaxis acceleration of 2000 axes)."""
    axes = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0]),
            "(1,1,1)": np.ones(3) / math.sqrt(3)}
    rng = np.random.default_rng(0)
    cand = rng.normal(size=(2000, 3))
    cand /= np.linalg.norm(cand, axis=1, keepdims=True)
    worst = min(cand, key=lambda e: eigenaxis_acceleration(J, limit, e, angle))
    axes["worst"] = worst
    return axes


def eigenaxis_acceleration(J, limit, axis, angle: float) -> float:
    """An ``alpha`` with ``|(J e alpha + w^2 (e x J e))_i| <= limit_i`` for every ``w^2 <= alpha
    angle`` (the eigenaxis rate's square at the peak of a rest-to-rest bang-bang slew), by the
    triangle inequality: ``alpha = min_i limit_i / (|(J e)_i| + angle |(e x J e)_i|)`` (the largest
    one about a principal axis, where ``e x J e = 0``; a little below it elsewhere)."""
    J = np.asarray(J, dtype=float)
    e = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    Je = J @ e
    g = np.cross(e, Je)
    limit = np.broadcast_to(np.asarray(limit, dtype=float), (3,))
    need = np.abs(Je) + angle * np.abs(g)  # per unit alpha; 0 on an axis the slew does not load
    return float(np.min(np.where(need > 0, limit / np.where(need > 0, need, 1.0), np.inf)))


def bang_bang_time(angle: float, alpha: float, rate_away: float = 0.0) -> float:
    """Minimum time of ``x'' = a``, ``|a| <= alpha``, from distance ``angle`` to the target at rate
    ``rate_away`` moving away from it, to rest on the target: ``(2 sqrt(alpha d + v^2/2) - v)/alpha``
    with ``v = -rate_away`` the rate towards it."""
    v = -rate_away
    return (2.0 * math.sqrt(alpha * angle + 0.5 * v * v) - v) / alpha


def budget_pd(vd: VehicleDesign, zeta: float = 0.9):
    """The fastest PD (u_hom with mu = 0, damping ratio ``zeta``) whose torque bound over ``vd``'s
    set fits the same design limit, by the same closed form (bisection on its bandwidth)."""
    specs = vd.specs
    lo, hi = 1e-6, 1e6

    def fits(lam):
        d = design_attitude(0.0, lam * lam, 2.0 * zeta * lam)
        return bool((set_guarantee(d, specs).torque_bound <= specs.design_limit).all()), d

    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if fits(mid)[0]:
            lo = mid
        else:
            hi = mid
        if hi / lo < 1 + 1e-9:
            break
    return fits(lo)[1], lo


def compare_slews(vd: VehicleDesign, control_period: float = 0.01, accuracy: float = ACCURACY, axes=None,
                  t_final: float | None = None, threads: int | None = None, basilisk: bool = False,
                  planned: bool = True) -> list[dict]:
    """Rows ``{controller, axis, start, time, bang_bang, ratio, peak_share, energy}`` for the
    slews of the module doc (``time`` inf: not settled within ``t_final``, default 4 x the
    design's settling-time bound).  ``basilisk``: also Basilisk's ``mrpFeedback`` with the gains of
    the budget PD's linearization, flown in Basilisk without a torque limit (it has none; the
    wheels would limit it) (needs the basilisk extra; :mod:`homatt.integrations.basilisk_runs`).
    ``planned``: also each slew planned as an eigenaxis profile from its start and tracked by its own
    certified design (:func:`homatt.studies.slew_plan.plan_slew`; rows ``"homatt, planned slew"``
    with the plan's ``share`` and certified ``completion_bound``)."""
    specs = vd.specs
    J, limit = specs.inertia, specs.torque_limit
    angle, rate = specs.max_angle, specs.max_rate
    axes = slew_axes(J, limit, angle) if axes is None else axes
    pd_design, lam = budget_pd(vd)
    fast_pd = design_attitude(0.0, (4 * lam) ** 2, 2.0 * 0.9 * 4 * lam)
    controllers = {
        "homatt": (vd.controller(), None),
        "PD (same budget)": (HomogeneousController(pd_design), None),
        "saturated PD": (HomogeneousController(fast_pd), limit),
        "Lee": (GeometricController.matching(lam * lam, 2.0 * 0.9 * lam, J), limit),
    }
    starts = {"rest": 0.0}
    if rate > 0:
        starts["max rate, away"] = rate
    T = vd.guarantee.settling_time_bound
    h = float(control_period)
    t_final = (math.ceil(4.0 * max(T, 1.0) / h) * h) if t_final is None else t_final
    R0, w0, keys = [], [], []
    for an, e in axes.items():
        e = e / np.linalg.norm(e)
        for sn, w in starts.items():
            # the body is turned by -angle about e from the target (R_d = I): theta_e(0) = -angle e...
            # ... and, with a rate, turning further away: omega(0) = -w e
            R0.append(exp(-angle * e))
            w0.append(-w * e)
            keys.append((an, sn, e, w))
    R0, w0 = np.array(R0), np.array(w0)
    rows = []
    ref = ConstantAttitude(np.eye(3))
    for cname, (ctrl, lim) in controllers.items():
        res = simulate_batch(ctrl, J, ref, R0, w0, t_final, dt=h, control_period=h, torque_limit=lim,
                             saveat=SaveAt.summary(), events=ExitTimes((accuracy,)), monitor=None,
                             on_divergence="flag", threads=threads)
        s = res.summary
        _, last = res.exit_times()
        for k, (an, sn, e, w) in enumerate(keys):
            alpha = eigenaxis_acceleration(J, limit, e, angle)
            bb = bang_bang_time(angle, alpha, w)
            settled = last[k, 0, 0] < t_final - h and s.status[k] == 0
            t = float(last[k, 0, 0] + h) if settled else math.inf
            rows.append({"controller": cname, "axis": an, "start": sn, "time": t, "bang_bang": bb,
                         "ratio": t / bb, "peak_share": float((s.max_abs_torque[k] / limit).max()),
                         "energy": float(math.sqrt(s.energy_sq[k]))})
    if planned:
        rows += _planned_rows(vd, keys, R0, h, accuracy)
    if basilisk:
        rows += _mrp_feedback_rows(vd, lam, keys, R0, w0, h, t_final, accuracy, angle)
    return rows


def _planned_rows(vd, keys, R0, h, accuracy) -> list[dict]:
    """Each slew planned (from its start's rate) and tracked, one design and one run each; the error
    is to the target ``R_d = I``, recorded every period."""
    plan_slew = importlib.import_module("homatt.studies.slew_plan").plan_slew  # it imports this module
    specs = vd.specs
    J, limit = specs.inertia, specs.torque_limit
    rows = []
    for k, (an, sn, e, w) in enumerate(keys):
        # the start's rate is -w e (turning away): the profile starts with it
        plan = plan_slew(J, limit, R0[k], np.eye(3), start_rate=-w, control_period=h,
                         torque_margin=specs.torque_margin, certify=False)
        T = math.ceil(2.0 * plan.completion_bound / h) * h
        res = simulate(plan.controller(), J, plan.reference, R0[k], -w * e, T, dt=h, control_period=h,
                       monitor=None)
        err = rotation_angle(log(res.R))
        t = stays_below_from(res.time, err, accuracy)
        bb = plan.bang_bang_time
        rows.append({"controller": "homatt, planned slew", "axis": an, "start": sn, "time": t, "bang_bang": bb,
                     "ratio": t / bb, "peak_share": float((np.abs(res.torque).max(axis=0) / limit).max()),
                     "energy": float(math.sqrt(res.energy_sq[-1])), "share": plan.share,
                     "completion_bound": plan.completion_bound})
    return rows


def _mrp_feedback_rows(vd, lam, keys, R0, w0, h, t_final, accuracy, angle) -> list[dict]:
    """The slews flown in Basilisk by ``mrpFeedback`` (one run each)."""
    # the Basilisk bridge is loaded only when asked: importing it imports Basilisk (0.8 s), which
    # every homatt command would otherwise pay through the CLI's import of this module
    runs = importlib.import_module("homatt.integrations.basilisk_runs")
    fly, mrp_feedback_gains = runs.fly, runs.mrp_feedback_gains
    specs = vd.specs
    J, limit = specs.inertia, specs.torque_limit
    rows = []
    # mrpFeedback has no torque limit of its own (Basilisk's wheels limit it): it flies unlimited,
    # and its peak share says whether the budget PD's gains kept it within the limit
    for cname, bw in (("mrpFeedback (budget gains)", lam),):
        gains = mrp_feedback_gains(bw * bw, 2.0 * 0.9 * bw, J)
        for k, (an, sn, e, w) in enumerate(keys):
            run = fly(gains, J, ConstantAttitude(np.eye(3)), R0[k], w0[k], t_final, dt=h, control_period=h)
            alpha = eigenaxis_acceleration(J, limit, e, angle)
            bb = bang_bang_time(angle, alpha, w)
            t = run.time_to(accuracy)
            rows.append({"controller": cname, "axis": an, "start": sn, "time": t, "bang_bang": bb, "ratio": t / bb,
                         "peak_share": float((np.abs(run.torque).max(axis=0) / limit).max()),
                         "energy": math.sqrt(run.energy())})
    return rows


def table_lines(rows: list[dict], proven_bound: float | None = None) -> list[str]:
    """The comparison as a markdown table (one row per slew and controller)."""
    lines = ["| axis | start | controller | time to 0.01 deg [s] | eigenaxis bang-bang [s] | ratio | "
             "peak torque / limit | energy |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        t = "not settled" if not math.isfinite(r["time"]) else f"{r['time']:.2f}"
        ratio = "-" if not math.isfinite(r["ratio"]) else f"{r['ratio']:.2f}"
        lines.append(f"| {r['axis']} | {r['start']} | {r['controller']} | {t} | {r['bang_bang']:.2f} | {ratio} | "
                     f"{r['peak_share']:.2f} | {r['energy']:.3g} |")
    if proven_bound is not None:
        lines.append(f"\nProven lower bound for any controller within the limit over the set: {proven_bound:.3g} s.")
    return lines
