"""The real loop, simulated: the practical guarantee of a design and the design that meets a
pointing-accuracy / rate-stability spec soonest (``docs/real-loop.md``).

:func:`check_real_loop` runs the loop as flown (:class:`~homatt.design.real_loop.LoopSpecs`:
zero-order hold or the implicit law at the control period, optional one-period delay, bounded
noise, an inertia anywhere in the Loewner interval, a disturbance torque, saturation at the
torque limit) in homatt's engine, as one batch over

* the initial set: its worst corners and uniform random points (:func:`set_samples`);
* the inertia set: J0, the 8 vertices of ``(1 - D) J0 <= J <= (1 + D) J0`` along J0's principal
  axes and random members (random axes, random factors in ``[1 - D, 1 + D]``);
* the noise: uniform draws redrawn every period, and the worst-sign sequences -- a constant
  error at a corner of the noise box and one alternating in sign every period
  (:class:`~homatt.loop.sensors.SensorBias`);
* the disturbance: a constant torque of the bound's norm along the axes and random directions,
  and one of random direction redrawn every period.

Every run is watched by :class:`~homatt.loop.events.ExitTimes` (the last time ``|theta_e|`` and
``|omega_e|`` exceeded each level of a fine ladder).  The steady errors are the maxima of
``|theta_e|`` and ``|omega_e|`` over the last part of the run; the guarantee is those worst
values times :data:`~homatt.design.real_loop.ACCURACY_MARGIN`, the latest exit from them times
``TIME_MARGIN`` plus two periods, and the peak torque times ``TORQUE_MARGIN`` (never above the
limit).  It is *verified on N runs*, and says so.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .._checks import nonnegative_integer, positive_integer, positive_number
from .._jit import set_num_threads
from ..controllers import (FixedTimeController, HomogeneousController, ImplicitHomogeneousController,
                           SemiImplicitHomogeneousController)
from ..design.real_loop import (ACCURACY_MARGIN, TIME_MARGIN, TORQUE_MARGIN, LoopSpecs, PracticalGuarantee,
                                inertia_vertices)
from ..design.vehicle_design import DesignInfeasibleError, VehicleDesign, design_for_vehicle, set_samples
from ..loop.disturbances import ConstantTorque, RandomTorque
from ..loop.events import ExitTimes
from ..loop.sensors import ComputationDelay, MeasurementNoise, SensorBias
from ..loop.simulate import SaveAt, simulate_batch
from ..loop.trajectories import ConstantAttitude, IntegratedReference, PolynomialRate
from ..files import atomic_write_text, output_dir, strict_json
from ..so3 import exp
from .chunked import cluster_arguments, read_chunks, run_chunks
from .falsify import (DEFAULT_ADVERSARY_RUNS, FAMILIES, POPULATION, AdversaryResult, AdversarySetting, evaluate_inputs,
                      impulse_inputs, record_runs, search)

__all__ = ["check_real_loop", "check_grid", "practical_guarantee", "design_for_real_loop", "verify_guarantee",
           "judge_run", "digital_controller", "run_columns", "summarise_runs", "practical_chunk", "practical_settings",
           "run_practical_verification", "adversary_setting", "adversary_steady", "adversary_transient",
           "transient_worst", "adversary_summary", "falsify_guarantee",
           "DEFAULT_CHECK_RUNS", "DEFAULT_ADVERSARY_RUNS", "LADDER"]

#: slow-downs tried per degree: factors 2^(-k/2), k = 0 .. SLOWDOWNS - 1
SLOWDOWNS = 7
#: the default number of simulated runs behind a practical guarantee
DEFAULT_CHECK_RUNS = 200
#: the ExitTimes ladder: 16 levels per decade from 1e-15 to 10 (a level's neighbour is 15 % away;
#: the time to a bound is read at the highest level at or below it, so it is never understated)
LADDER = tuple(np.logspace(-15.0, 1.0, 16 * 16 + 1).tolist())
#: integrator steps per control period, at least
SUBSTEPS = 4


def digital_controller(vd: VehicleDesign, loop: LoopSpecs):
    """The controller of ``vd`` for ``loop``'s digital law and period."""
    if loop.digital_law in ("implicit", "semi-implicit"):
        if vd.fixed_time:
            raise ValueError(f"digital_law {loop.digital_law!r} is built for u_hom designs; this design is u_fxt")
        law = ImplicitHomogeneousController if loop.digital_law == "implicit" else SemiImplicitHomogeneousController
        return law(vd.design, loop.control_period)
    return FixedTimeController(vd.design) if vd.fixed_time else HomogeneousController(vd.design)


def _unit(rng, k):
    u = rng.normal(size=(k, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _random_inertias(J0, D, k, rng) -> np.ndarray:
    """``k`` members of the Loewner interval: ``S Q diag(1 + D s) Q^T S`` with random axes Q and
    factors s uniform in [-1, 1]."""
    w, V = np.linalg.eigh(J0)
    S = (V * np.sqrt(w)) @ V.T
    out = np.empty((k, 3, 3))
    for j in range(k):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        M = (Q * (1.0 + D * rng.uniform(-1.0, 1.0, 3))) @ Q.T
        A = S @ M @ S
        out[j] = 0.5 * (A + A.T)
    return out


def _physical(J) -> bool:
    """An inertia of a body: positive principal moments satisfying the triangle inequality."""
    m = np.linalg.eigvalsh(J)
    return bool(m[0] > 0 and m[0] + m[1] >= m[2] * (1 - 1e-12))


def _scenario(vd: VehicleDesign, loop: LoopSpecs, runs: int, seed: int, corners: bool = True, n_refs: int = 1):
    """The batch: initial errors (m, 6), plant inertias (m, 3, 3), sensors and disturbances per run
    (``corners``: the set's corners first; else random points only).  Run ``j`` flies reference
    ``j mod n_refs``; its noise kind, disturbance and inertia vertex are chosen by ``j // n_refs``,
    so every reference meets every kind."""
    specs = vd.specs
    rng = np.random.default_rng([seed, 29])
    corners = set_samples(specs, 0, seed) if corners else np.zeros((0, 6))
    n_random = max(runs - len(corners), 0)
    xi0 = np.vstack([corners, set_samples(specs, n_random, seed)[len(corners):]])[:max(runs, 1)]
    m = len(xi0)
    J0 = specs.inertia
    D = loop.inertia_uncertainty
    if D > 0.0:
        pool = [J for J in inertia_vertices(J0, D) if _physical(J)]
        extra = [J for J in _random_inertias(J0, D, 4 * m, rng) if _physical(J)]
        inertias = np.array([J0] + pool + extra)
        # every vertex meets the set's worst corners: run j takes vertex j mod (1 + vertices) for
        # the corners, random members for the random points
        k_fixed = 1 + len(pool)
        idx = np.concatenate([(np.arange(len(corners)) // n_refs) % k_fixed,
                              k_fixed + np.arange(m - len(corners)) % max(len(extra), 1)])[:m]
        J = inertias[np.minimum(idx, len(inertias) - 1)]
    else:
        J = np.broadcast_to(J0, (m, 3, 3)).copy()
    a_n, b_n = loop.attitude_noise, loop.rate_noise
    sensors: list = []
    for j in range(m):
        parts = []
        if a_n > 0.0 or b_n > 0.0:
            kind = (j // n_refs) % 3  # 0 uniform, 1 constant corner, 2 alternating corner
            signs = rng.choice([-1.0, 1.0], size=6)
            if kind == 0:
                parts.append(MeasurementNoise(a_n, b_n))
            else:
                parts.append(SensorBias(signs[:3] * a_n, signs[3:] * b_n, alternate=kind == 2))
        if loop.delay:
            parts.append(ComputationDelay())
        sensors.append(tuple(parts) if parts else None)
    tau = loop.disturbance_torque
    dist: list = []
    if tau > 0.0:
        axes = np.vstack([np.eye(3), -np.eye(3)])
        dirs = np.vstack([axes, _unit(rng, m)])
        for j in range(m):
            q = j // n_refs
            dist.append(RandomTorque(tau) if q % 4 == 3 else ConstantTorque(tau * dirs[q % len(dirs)]))
    else:
        dist = [None] * m
    return xi0, J, sensors, dist


def check_grid(vd: VehicleDesign, loop: LoopSpecs):
    """Integrator step (a whole fraction of the period, at most a quarter of it and 1/20 of the
    design's time unit 1/sqrt(lambda_max K1)) and the run's length: three settling-time bounds of the continuous
    design (the steady errors are read over the last third)."""
    d = vd.design.inner if vd.fixed_time else vd.design
    unit = 1.0 / math.sqrt(float(np.linalg.eigvalsh(d.K1)[-1]))
    h = loop.control_period
    # 4 steps per period where the period is not tiny against the design's time unit: the errors
    # are then watched between the control instants too (a period-2 orbit can have theta_e ~ 0 at
    # every instant and h |omega_e| / 8 between them); below 0.002 units one step per period, and
    # practical_guarantee pads the attitude bound with that excursion instead
    sub = max(SUBSTEPS if h >= 0.002 * unit else 1, int(math.ceil(h / (0.05 * unit) - 1e-9)))
    T = vd.guarantee.settling_time_bound
    periods = int(math.ceil(3.0 * max(T, 20.0 * h) / h))
    return h / sub, periods * h


def check_real_loop(vd: VehicleDesign, loop: LoopSpecs, runs: int = DEFAULT_CHECK_RUNS, seed: int = 0,
                    t_final: float | None = None, threads: int | None = None, extra_levels=(),
                    corners: bool = True) -> dict:
    """Simulate the real loop ``loop`` with design ``vd`` from ``runs`` initial errors (see the
    module doc for what varies from run to run).  Returns the measurements: ``runs``,
    ``horizon``, ``dt``, ``steady_from`` (the steady window's start), ``steady_attitude`` and
    ``steady_rate`` (each run's largest ``|theta_e|``, ``|omega_e|`` over the window), ``levels``
    and ``exits`` (each run's last exit times, :meth:`BatchResult.exit_times`), ``peak_torque``
    (per axis over all runs), ``diverged`` (runs whose state blew up).  ``extra_levels`` are
    added to the ladder (to read exit times at exactly a guarantee's accuracies); ``corners=False``
    leaves the set's corners out (the chunks of a verification after the first)."""
    if not isinstance(vd, VehicleDesign):
        raise TypeError(f"vd must be a VehicleDesign (design_for_vehicle), got {type(vd).__name__}")
    if not isinstance(loop, LoopSpecs):
        raise TypeError(f"loop must be a LoopSpecs, got {type(loop).__name__}")
    runs = nonnegative_integer(runs, "runs")
    if runs == 0:
        raise ValueError("runs must be at least 1 (0 skips the check: then there is no practical guarantee)")
    specs = vd.specs
    if specs.reference_windows is not None:
        raise ValueError("the practical guarantee is computed for pointing and for reference bounds (--reference-rate, "
                         "--reference-acceleration); this design was made for one known reference")
    dt, horizon = check_grid(vd, loop)
    if t_final is not None:
        horizon = math.ceil(positive_number(t_final, "t_final") / loop.control_period) * loop.control_period
    steady_from = math.floor(2.0 / 3.0 * horizon / loop.control_period) * loop.control_period
    refs = _references(specs, horizon, dt, seed)
    xi0, J, sensors, dist = _scenario(vd, loop, runs, seed, corners, len(refs))
    controller = digital_controller(vd, loop)
    ladder = ExitTimes(tuple(sorted(set(LADDER) | {float(x) for x in extra_levels})))
    m = len(xi0)
    cols = {"window_max": np.empty((m, 3)), "peak": np.empty((m, 3)), "status": np.empty(m, dtype=np.int64),
            "exits": None}
    for k, reference in enumerate(refs):
        rows = np.arange(k, m, len(refs))  # the runs of this reference: every len(refs)-th
        R_d0, w_d0, _ = reference.evaluate(np.array(0.0))
        R0 = exp(xi0[rows, :3]) @ R_d0
        w0 = w_d0 + xi0[rows, 3:] @ R_d0  # omega = omega_d + R_d^T omega_e
        res = simulate_batch(controller, J[rows], reference, R0, w0, horizon, dt=dt,
                             control_period=loop.control_period, torque_limit=specs.torque_limit,
                             sensor=[sensors[i] for i in rows], disturbances=[dist[i] for i in rows],
                             controller_inertia=specs.inertia, seeds=[seed + int(i) for i in rows],
                             saveat=SaveAt.summary(window_start=steady_from), events=ladder,
                             monitor=None, on_divergence="flag", threads=threads)
        s = res.summary
        levels, exits = res.exit_times()
        if cols["exits"] is None:
            cols["exits"] = np.empty((m,) + exits.shape[1:])
        cols["exits"][rows] = exits
        cols["window_max"][rows] = s.window_max
        cols["peak"][rows] = s.max_abs_torque
        cols["status"][rows] = s.status
    diverged = np.flatnonzero(cols["status"] != 0)
    return {"runs": m, "horizon": horizon, "dt": dt, "substeps": int(round(loop.control_period / dt)),
            "steady_from": steady_from, "references": len(refs),
            "steady_attitude": cols["window_max"][:, 1].copy(), "steady_rate": cols["window_max"][:, 2].copy(),
            "levels": levels, "exits": cols["exits"], "peak_torque": cols["peak"].max(axis=0),
            "run_peak_torque": cols["peak"], "status": cols["status"],
            "torque_limit": specs.torque_limit, "diverged": diverged, "initial_errors": xi0}


def _references(specs, horizon: float, dt: float, seed: int) -> list:
    """The references the check flies: the constant attitude for pointing; with reference bounds
    W = ``|omega_d|max`` and A = ``|domega_d/dt|max``, constant spins at W about two random axes and,
    if A > 0, a rate vector of norm W turning at A / W rad/s (``|domega_d/dt|`` = A) -- the extremes
    of the bounds' set of references, each run flying one of them."""
    W, A = specs.reference_rate, specs.reference_acceleration
    if W == 0.0 and A == 0.0:
        return [ConstantAttitude(np.eye(3))]
    if W == 0.0:
        raise ValueError("reference_acceleration > 0 with reference_rate = 0 admits no reference motion: give the rate "
                         "bound too")
    rng = np.random.default_rng([seed, 31])
    axes = _unit(rng, 2)
    refs = [IntegratedReference(PolynomialRate([W * e]), None, np.eye(3), horizon * (1 + 1e-9) + dt,
                                table_step=dt) for e in axes]
    if A > 0.0:
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        e1, e2 = Q[:, 0], Q[:, 1]
        nu = A / W

        def w_d(t):
            t = np.asarray(t, dtype=float)[..., None]
            return W * (np.cos(nu * t) * e1 + np.sin(nu * t) * e2)

        def dw_d(t):
            t = np.asarray(t, dtype=float)[..., None]
            return A * (-np.sin(nu * t) * e1 + np.cos(nu * t) * e2)

        refs.append(IntegratedReference(w_d, dw_d, np.eye(3), horizon * (1 + 1e-9) + dt, table_step=dt))
    return refs


def _exit_time(check: dict, a: float, b: float) -> float:
    """The latest time over the runs after which ``|theta_e| <= a`` and ``|omega_e| <= b``, read
    at the highest ladder levels at or below ``a`` and ``b`` (never earlier than the truth)."""
    levels, exits = check["levels"], check["exits"]
    ia = int(np.searchsorted(levels, a * (1 + 1e-12), side="right")) - 1
    ib = int(np.searchsorted(levels, b * (1 + 1e-12), side="right")) - 1
    if ia < 0 or ib < 0:
        return math.inf
    return float(max(exits[:, 0, ia].max(), exits[:, 1, ib].max()))


def adversary_setting(vd: VehicleDesign, loop: LoopSpecs, threads: int | None = None,
                      horizon: float | None = None, reference=None) -> AdversarySetting:
    """What the adversary's runs of ``vd`` flown as ``loop`` share: the digital controller, the
    check's integrator step, run length (or ``horizon``), steady window and the ``reference``
    (None: pointing)."""
    dt, h0 = check_grid(vd, loop)
    H = h0 if horizon is None else float(horizon)
    steady_from = math.floor(2.0 / 3.0 * H / loop.control_period) * loop.control_period
    return AdversarySetting(digital_controller(vd, loop), loop, vd.specs, dt, H, steady_from, threads, reference)


def adversary_steady(setting: AdversarySetting, runs: int, seed: int, reference: tuple,
                     result: AdversaryResult | None = None) -> AdversaryResult:
    """The adversary's search for the largest steady errors (about ``runs`` runs from rest on
    target): the impulse-response cases, then for the attitude and the rate error one search per
    noise family.  ``reference``: ``(attitude, rate)`` the ratios are taken to."""
    result = AdversaryResult(seed=seed, budget=runs) if result is None else result
    fixed = impulse_inputs(setting, seed)
    if fixed:
        m = evaluate_inputs(setting, fixed, None, seed=seed)
        _record_fixed(result, m, fixed, "impulse")
    # the state-dependent family reads theta_e = Log(R): pointing only
    families = [f for f in FAMILIES if f != "feedback" or setting.reference is None]
    share = max((runs - len(fixed) - 1) // (2 * len(families)), POPULATION)
    for objective, ref in zip(("attitude", "rate"), reference):
        for family in families:
            search(setting, objective, family, share, seed, max(ref, 1e-300), result)
    return result


def adversary_transient(setting: AdversarySetting, runs: int, seed: int, levels: tuple, reference: tuple,
                        result: AdversaryResult) -> AdversaryResult:
    """The adversary's search for the latest exit from ``levels = (a, b)`` and the largest torque
    (about ``runs`` runs from starts anywhere in the initial set); ``reference``: ``(time,
    torque (3,))`` the ratios are taken to."""
    share = max(runs // 2, POPULATION)
    search(setting, "time", "square", share, seed, max(reference[0], setting.loop.control_period), result, levels)
    search(setting, "torque", "square", share, seed, np.maximum(reference[1], 1e-300), result, levels)
    return result


def transient_worst(setting: AdversarySetting, adv: AdversaryResult, runs: int, seed: int, levels: tuple,
                    t_exit: float, peak, what: str = "loop") -> tuple:
    """:func:`adversary_transient` against the sampled runs' latest exit ``t_exit`` and ``peak``
    torque, returning both raised to the adversary's worst; DesignInfeasibleError if it drives
    the ``what`` to diverge."""
    adversary_transient(setting, runs, seed, levels, (t_exit, peak), adv)
    if adv.diverged:
        raise DesignInfeasibleError(f"control_period: the adversary drives the {what} to diverge in {adv.diverged} of "
                                    f"its {adv.runs} runs at h = {setting.loop.control_period:g} s")
    return max(t_exit, adv.value("time")), np.maximum(peak, [adv.value(f"torque_{x}") for x in "xyz"])


def _record_fixed(result: AdversaryResult, measured: dict, inputs: list, family: str, levels=None) -> None:
    record_runs(result, measured, inputs, family, family, levels)
    result.tried.append({"search": family, "objective": "attitude, rate", "family": family, "runs": len(inputs)})


def practical_guarantee(vd: VehicleDesign, loop: LoopSpecs, check: dict | None = None,
                        attitude_accuracy: float | None = None, rate_accuracy: float | None = None,
                        runs: int = DEFAULT_CHECK_RUNS, seed: int = 0,
                        adversary: int = DEFAULT_ADVERSARY_RUNS, threads: int | None = None) -> PracticalGuarantee:
    """The verified practical guarantee of ``vd`` flown as ``loop``: from ``check``
    (:func:`check_real_loop`, run here with ``runs`` and ``seed`` if not given) and an adversary
    of about ``adversary`` runs (:mod:`homatt.studies.falsify`; 0: none, and the guarantee says
    so).  Each bound is the worst the check and the adversary measured times its margin.  With
    ``attitude_accuracy`` (rad) / ``rate_accuracy`` (rad/s) the guarantee is stated for those
    accuracies (DesignInfeasibleError if the loop does not reach them: the message names what it
    reaches); without, for the accuracies the loop reaches."""
    c = check_real_loop(vd, loop, runs, seed, threads=threads) if check is None else check
    h = loop.control_period
    if len(c["diverged"]):
        raise DesignInfeasibleError(
            f"control_period: the loop diverges in {len(c['diverged'])} of {c['runs']} runs at h = {h:g} s")
    adversary = nonnegative_integer(adversary, "adversary")
    check_a = float(c["steady_attitude"].max())
    check_b = float(c["steady_rate"].max())
    adv = setting = None
    worst_a, worst_b = check_a, check_b
    # with no noise, disturbance or inertia error there is nothing for the steady search to
    # choose (every candidate is the same run from rest on target): only the starts are searched
    steady_budget = (2 * adversary) // 3
    if adversary:
        setting = adversary_setting(vd, loop, threads, horizon=c["horizon"])
        adv = adversary_steady(setting, steady_budget, seed, (check_a, check_b)) if loop.has_inputs else \
            AdversaryResult(seed=seed, budget=adversary)
        if adv.diverged:
            raise DesignInfeasibleError(f"control_period: the adversary drives the loop to diverge in {adv.diverged} "
                                        f"of its {adv.runs} runs at h = {h:g} s")
        worst_a = max(worst_a, adv.value("attitude"))
        worst_b = max(worst_b, adv.value("rate"))
    if c["substeps"] < SUBSTEPS:
        # watched at the control instants only: between two of them theta_e leaves its chord by at
        # most |u| h^2 / 8 <= h max|omega_e| / 4 (a held acceleration changes omega_e by <= 2 max)
        worst_a += 0.25 * h * worst_b
    reach_a, reach_b = ACCURACY_MARGIN * worst_a, ACCURACY_MARGIN * worst_b
    if not reach_a < 0.5 * max(vd.specs.max_angle, 1e-3):
        raise DesignInfeasibleError(
            f"control_period: at h = {h:g} s the loop does not settle (its steady attitude error, "
            f"{math.degrees(worst_a):.4g} deg, is of the initial set's size)")
    # a loop that holds an error below the ladder's lowest level is stated at that level
    floor = float(c["levels"][0])
    a = max(reach_a, floor) if attitude_accuracy is None else float(attitude_accuracy)
    b = max(reach_b, floor) if rate_accuracy is None else float(rate_accuracy)
    searched = "" if adv is None else f" and an adversary's {adv.runs} runs"
    if a < reach_a or b < reach_b:
        raise DesignInfeasibleError(
            f"at h = {h:g} s the best guaranteed accuracy is {math.degrees(reach_a):.4g} deg and {reach_b:.4g} rad/s "
            f"(the worst steady errors of {c['runs']} runs{searched}, {math.degrees(worst_a):.4g} deg and "
            f"{worst_b:.4g} rad/s, times {ACCURACY_MARGIN:g})")
    t_exit = _exit_time(c, a, b)
    if not t_exit < c["steady_from"]:
        raise DesignInfeasibleError(
            f"the loop does not settle within {math.degrees(a):.4g} deg and {b:.4g} rad/s before t = "
            f"{c['steady_from']:.4g} s in every run (latest exit {t_exit:.4g} s)")
    limit = np.asarray(c["torque_limit"], dtype=float)
    peak = np.asarray(c["peak_torque"], dtype=float)
    check_t, check_peak = t_exit, peak.copy()
    if adv is not None:
        t_exit, peak = transient_worst(setting, adv, adversary - steady_budget, seed, (a, b), t_exit, peak)
        if not t_exit < c["steady_from"]:
            raise DesignInfeasibleError(
                f"the adversary keeps the loop outside {math.degrees(a):.4g} deg and {b:.4g} rad/s until t = "
                f"{t_exit:.4g} s (the check's steady window starts at {c['steady_from']:.4g} s)")
    T = TIME_MARGIN * t_exit + 2.0 * h
    saturated = bool((peak >= limit * (1 - 1e-12)).any())
    torque = np.minimum(limit, TORQUE_MARGIN * peak)
    checked = {"runs": int(c["runs"]), "horizon": float(c["horizon"]), "dt": float(c["dt"]),
               "steady_from": float(c["steady_from"]), "worst_attitude_error": worst_a, "worst_rate_error": worst_b,
               "worst_time": t_exit, "peak_torque": peak.tolist(), "seed": seed,
               "sampled": {"worst_attitude_error": check_a, "worst_rate_error": check_b, "worst_time": check_t,
                           "peak_torque": check_peak.tolist()},
               "adversary": None if adv is None else adversary_summary(adv),
               "varied": "set corners and random points x inertia vertices and random members x uniform, "
                         "constant-corner and alternating-corner noise x disturbance directions (constant, random)"
                         + ("" if c.get("references", 1) == 1 else
                            f" x {c['references']} references (constant spins at the rate bound about random "
                            "axes" + (", a rate vector of that norm turning at the acceleration bound)"
                                      if c["references"] > 2 else ")"))}
    return PracticalGuarantee(loop, float(T), float(a), float(b), torque, saturated, "verified", checked)


def adversary_summary(adv: AdversaryResult) -> dict:
    """What a saved guarantee keeps of its adversary: its budget, seed, runs and worst values with
    the family and inputs that produced them."""
    d = adv.as_dict()
    d["searches"] = [t["search"] for t in adv.tried]
    del d["tried"]
    return d


def falsify_guarantee(vd: VehicleDesign, runs: int = DEFAULT_ADVERSARY_RUNS, seed: int = 1,
                      threads: int | None = None, reference=None) -> dict:
    """An adversary of ``runs`` runs (seed ``seed``, another than the design's) against
    ``vd.practical`` as printed: per bound the worst measured, ``ratios`` measured / printed (a
    ratio above 1 breaks the bound) and what produced it.  ``homatt verify --practical`` runs it.
    ``reference``: the reference the guarantee is for (a slew's profile; None: pointing)."""
    g = _practical_of(vd)
    runs = positive_integer(runs, "runs")
    if vd.specs.reference_windows is not None and reference is None:
        raise ValueError("this design tracks one known reference (a slew plan): give the reference its practical "
                         "guarantee is for (the plan's profile)")
    setting = adversary_setting(vd, g.loop, threads, horizon=g.checked["horizon"], reference=reference)
    adv = adversary_steady(setting, (2 * runs) // 3, seed, (g.attitude_accuracy, g.rate_accuracy))
    adversary_transient(setting, runs - (2 * runs) // 3, seed, (g.attitude_accuracy, g.rate_accuracy),
                        (g.time_to_accuracy, g.torque_bound), adv)
    tb = np.asarray(g.torque_bound)
    peak = np.array([adv.value(f"torque_{x}") for x in "xyz"])
    ratios = {"attitude": adv.value("attitude") / g.attitude_accuracy, "rate": adv.value("rate") / g.rate_accuracy,
              "time": adv.value("time") / g.time_to_accuracy, "torque": float((peak / tb).max())}
    return {"runs": adv.runs, "seed": seed, "diverged": adv.diverged, "ratios": ratios,
            "worst_attitude_error": adv.value("attitude"), "worst_rate_error": adv.value("rate"),
            "worst_time": adv.value("time"), "peak_torque": peak.tolist(), "adversary": adv.as_dict()}


def design_for_real_loop(inertia, torque_limit, max_angle, max_rate: float = 0.0, *, loop: LoopSpecs,
                         pointing_accuracy: float | None = None, rate_stability: float | None = None, mu=None,
                         check_runs: int = DEFAULT_CHECK_RUNS, search_runs: int = 64, seed: int = 0,
                         certify: bool = True, torque_margin: float = 0.05, fixed_time: bool = False,
                         start: VehicleDesign | None = None, threads: int | None = None,
                         adversary: int = DEFAULT_ADVERSARY_RUNS):
    """The design for the loop as flown, with its practical guarantee.

    Candidates: the fastest certified design of :func:`~homatt.design.vehicle_design.design_for_vehicle`
    for each degree (the default search, -0.2 and -0.1, or ``mu``), at its time scale and slowed
    by factors 2^(-k/2), k = 0 .. SLOWDOWNS - 1, until one meets the specs (time scaling keeps
    every certificate; the slowed design at period h is the unit design at the shorter
    dimensionless period ``l h``, so it tolerates a longer h, but it settles later and rejects a
    disturbance less), and for ``digital_law="auto"`` both digital laws.  Each is simulated on
    ``search_runs`` runs; among those that reach ``pointing_accuracy`` (rad) and
    ``rate_stability`` (rad/s) the one reaching them soonest is rechecked on ``check_runs`` runs
    (another seed) and by an adversary of about ``adversary`` runs (:mod:`homatt.studies.falsify`),
    and its guarantee returned (the next candidate if the adversary's worst misses the specs).
    Without accuracy specs: the first (fastest)
    candidate of the default degree whose loop settles, searched directly on ``check_runs`` runs
    (its check is the guarantee's).  ``start``: the default degree's design
    if already made (its specs must be these).  At a period where every candidate diverges or does
    not settle, the error names the largest period (of h / 2^j) at which the search finds one that
    does; otherwise DesignInfeasibleError names the accuracy the period and noise allow.  Returns the :class:`VehicleDesign` with
    ``practical`` set."""
    if not isinstance(loop, LoopSpecs):
        raise TypeError(f"loop must be a LoopSpecs, got {type(loop).__name__}")
    check_runs = nonnegative_integer(check_runs, "check_runs")
    if check_runs == 0:
        raise ValueError("check_runs must be at least 1: the practical guarantee rests on the check")
    a_req = None if pointing_accuracy is None else positive_number(pointing_accuracy, "pointing_accuracy")
    b_req = None if rate_stability is None else positive_number(rate_stability, "rate_stability")
    base = dict(inertia=inertia, torque_limit=torque_limit, max_angle=max_angle, max_rate=max_rate,
                control_period=loop.control_period, torque_margin=torque_margin, certify=False)
    base["fixed_time"] = fixed_time
    degrees = [None, -0.2, -0.1] if mu is None else [mu]
    laws = ("zoh", "implicit", "semi-implicit") if loop.digital_law == "auto" else (loop.digital_law,)
    starts = {None: start} if (start is not None and mu is None) else {}

    def start_of(m):
        if m not in starts:
            starts[m] = design_for_vehicle(mu=m, **base)
        return starts[m]

    specs_given = a_req is not None or b_req is not None
    # without accuracy specs the first candidate that settles is the answer: search on the final
    # check's runs and seed, and keep that check (one batch less)
    runs0, seed0 = (search_runs, seed + 1) if specs_given else (check_runs, seed)
    ok, tried = _search(start_of, degrees, laws, loop, a_req, b_req, runs0, seed0, threads)
    h = loop.control_period
    if not ok:
        settled = [c for c in tried if not len(c["diverged"]) and
                   ACCURACY_MARGIN * float(c["steady_attitude"].max()) < 0.5 * max(float(max_angle), 1e-3)]
        if not settled:
            raise DesignInfeasibleError(f"control_period: at h = {h:g} s every candidate design diverges or does "
                                        f"not settle; {_largest_period(start_of, degrees, laws, loop, search_runs, seed, threads)}")
        best_a = min(ACCURACY_MARGIN * float(c["steady_attitude"].max()) for c in settled)
        best_b = min(ACCURACY_MARGIN * float(c["steady_rate"].max()) for c in settled)
        raise DesignInfeasibleError(
            f"at h = {h:g} s with these noise, inertia and disturbance bounds the best guaranteed accuracy is "
            f"{math.degrees(best_a):.4g} deg and {best_b:.4g} rad/s (each the best of {len(settled)} candidate "
            f"designs, on sampled runs: the adversary can only widen it); asked " + ", ".join(x for x in (
                None if a_req is None else f"{math.degrees(a_req):.4g} deg",
                None if b_req is None else f"{b_req:.4g} rad/s") if x))
    # the candidates in the order of their time to the accuracies; the adversary may widen a
    # candidate's bounds past the specs, and then the next one is tried
    failures = []
    for _, _, vd, lp, c in sorted(ok, key=lambda t: t[:2]):
        try:
            g = practical_guarantee(vd, lp, None if specs_given else c, a_req, b_req, runs=check_runs, seed=seed,
                                    adversary=adversary, threads=threads)
            break
        except DesignInfeasibleError as e:
            failures.append(str(e))
    else:
        raise DesignInfeasibleError(f"every candidate that met the specs on the sampled runs fails them against the "
                                    f"adversary ({len(failures)} tried); the fastest: {failures[0]}")
    if certify:
        vd = vd.certified_copy()
    notes = dict(vd.notes, real_loop_search={"candidates": len(tried), "feasible": len(ok), "search_runs": search_runs})
    return replace(vd, practical=g, notes=notes)


def _search(start_of, degrees, laws, loop: LoopSpecs, a_req, b_req, search_runs: int, seed: int, threads):
    """The candidates of :func:`design_for_real_loop`: ``(ok, tried)`` with ``ok`` the
    ``(time to the accuracy, order, design, loop, check)`` of those meeting the specs and ``tried``
    every check run (``search_runs`` runs of ``seed`` each)."""
    specs_given = a_req is not None or b_req is not None
    tried, ok = [], []
    for m in degrees:
        start = start_of(m)
        for law in laws:
            lp = replace(loop, digital_law=law)
            # slower designs settle later: the first that meets the specs is this degree's best;
            # slowing helps only while it shrinks the steady errors (a sampling-limited loop), not
            # once the disturbance and the inertia error set them (they grow as the gains fall)
            previous = None
            for k in range(SLOWDOWNS):
                vd = start if k == 0 else start.time_scaled(2.0 ** (-k / 2.0))
                c = check_real_loop(vd, lp, search_runs, seed, threads=threads)
                tried.append(c)
                try:
                    g = practical_guarantee(vd, lp, c, a_req, b_req, adversary=0)
                except DesignInfeasibleError:
                    steady = (float(c["steady_attitude"].max()), float(c["steady_rate"].max()))
                    if not len(c["diverged"]) and previous is not None and \
                            steady[0] >= previous[0] and steady[1] >= previous[1]:
                        break
                    previous = None if len(c["diverged"]) else steady
                    continue
                ok.append((g.time_to_accuracy, len(ok), vd, lp, c))
                break
        if ok and not specs_given:
            break  # without accuracy specs: the fastest degree's design whose loop settles
    return ok, tried


def _largest_period(start_of, degrees, laws, loop: LoopSpecs, runs: int, seed: int, threads) -> str:
    """The largest of h / 2, h / 4, ... h / 1024 at which the search finds a loop that settles."""
    h = loop.control_period
    for j in range(1, 11):
        lp = replace(loop, control_period=h / 2 ** j)
        ok, _ = _search(start_of, degrees, laws, lp, None, None, runs, seed, threads)
        if ok:
            return f"the largest period that works (of h / 2^j) is {lp.control_period:.4g} s"
    return "none of h / 2 .. h / 1024 works either"


def verify_guarantee(vd: VehicleDesign, runs: int = 2000, seed: int = 1, threads: int | None = None) -> dict:
    """Recheck ``vd.practical`` on ``runs`` new runs (another seed: other random points, inertias,
    noise and disturbance directions; the same corners) in one batch: for each bound, how many
    runs exceed it and the ratio of the bound to the worst measured value (>= 1 where it holds).
    The runs are as long as the check's (its ``horizon``).  :func:`run_practical_verification`
    does the same on Dask, in resumable chunks."""
    g = _practical_of(vd)
    c = check_real_loop(vd, g.loop, runs, seed, t_final=g.checked["horizon"], threads=threads,
                        extra_levels=(g.attitude_accuracy, g.rate_accuracy))
    return summarise_runs(g, run_columns(g, c), seed)


def _practical_of(vd: VehicleDesign) -> PracticalGuarantee:
    if vd.practical is None:
        raise ValueError("this design has no practical guarantee to verify (design it with the loop's specs)")
    return vd.practical


def run_columns(g: PracticalGuarantee, c: dict) -> dict:
    """Per run of a check with ``g``'s accuracies in its ladder: ``t_exit`` (the last time either
    error was outside its bound), the steady errors, the peak torque per axis, ``diverged``."""
    levels, exits = c["levels"], c["exits"]
    ia = int(np.flatnonzero(levels == g.attitude_accuracy)[0])
    ib = int(np.flatnonzero(levels == g.rate_accuracy)[0])
    peak = np.asarray(c["run_peak_torque"])
    return {"t_exit": np.maximum(exits[:, 0, ia], exits[:, 1, ib]), "steady_attitude": c["steady_attitude"],
            "steady_rate": c["steady_rate"], "peak_x": peak[:, 0], "peak_y": peak[:, 1], "peak_z": peak[:, 2],
            "diverged": np.asarray(c["status"]) != 0}


def summarise_runs(g: PracticalGuarantee, cols, seed: int) -> dict:
    """The verification's verdict from :func:`run_columns` (a dict of arrays or a DataFrame of
    concatenated chunks): violations per bound (runs), worst values, bound / worst."""
    t_exit = np.asarray(cols["t_exit"])
    peak = np.column_stack([np.asarray(cols[k]) for k in ("peak_x", "peak_y", "peak_z")])
    worst_t = float(t_exit.max())
    worst_a = float(np.asarray(cols["steady_attitude"]).max())
    worst_b = float(np.asarray(cols["steady_rate"]).max())
    top = peak.max(axis=0)
    return {"runs": int(len(t_exit)), "seed": seed, "diverged": int(np.asarray(cols["diverged"]).sum()),
            "time_violations": int((t_exit > g.time_to_accuracy).sum()),
            "torque_violations": int((peak > g.torque_bound).any(axis=1).sum()),
            "worst_time": worst_t, "worst_attitude_error": worst_a, "worst_rate_error": worst_b,
            "peak_torque": top.tolist(),
            "ratios": {"time": g.time_to_accuracy / worst_t if worst_t > 0 else math.inf,
                       "attitude": g.attitude_accuracy / worst_a, "rate": g.rate_accuracy / worst_b,
                       "torque": (g.torque_bound / top).tolist()}}


def practical_settings(vd: VehicleDesign, runs: int, seed: int, chunk_size: int) -> dict:
    """What a Dask verification of ``vd``'s practical guarantee depends on (``settings.json``)."""
    _practical_of(vd)
    return {"study": "practical guarantee", "design": vd.as_dict(), "runs": int(runs), "seed": int(seed),
            "chunk_size": int(chunk_size)}


def _chunk_rows(settings: dict, chunk: int) -> int:
    n, k = settings["runs"], settings["chunk_size"]
    return min(k, n - chunk * k)


def practical_chunk(settings: dict, chunk: int) -> dict:
    """One chunk of :func:`run_practical_verification` (module level: Dask workers import it):
    chunk 0 holds the set's corners and random points, the others random points only, each chunk
    its own seed."""
    set_num_threads(1)
    vd = VehicleDesign.from_dict(settings["design"], "settings.json")
    g = _practical_of(vd)
    c = check_real_loop(vd, g.loop, _chunk_rows(settings, chunk), settings["seed"] + 7919 * chunk,
                        t_final=g.checked["horizon"], extra_levels=(g.attitude_accuracy, g.rate_accuracy),
                        corners=chunk == 0)
    cols = run_columns(g, c)
    return {k: np.asarray(v, dtype=np.float64 if k != "diverged" else np.bool_) for k, v in cols.items()}


def run_practical_verification(vd: VehicleDesign, runs: int, out, *, seed: int = 1, chunk_size: int = 500,
                               workers: int | None = None, scheduler: str | None = None,
                               scheduler_timeout: float = 10.0, progress: bool = True,
                               overwrite: bool = False) -> dict:
    """``homatt verify --design FILE --practical``: ``vd``'s practical guarantee rechecked on
    ``runs`` new runs in resumable chunks on Dask (:mod:`homatt.studies.chunked`); writes
    ``practical.json`` beside the chunks and returns it."""
    runs = positive_integer(runs, "samples")
    chunk_size = positive_integer(chunk_size, "chunk_size")
    workers, scheduler_timeout = cluster_arguments("verify", workers, scheduler, scheduler_timeout)
    g = _practical_of(vd)
    settings = practical_settings(vd, runs, seed, chunk_size)
    n_chunks = -(-runs // chunk_size)
    out = output_dir(out, "verify output folder")
    timing = run_chunks("verify", out, settings, n_chunks, lambda c: _chunk_rows(settings, c), practical_chunk,
                        what="practical verification", workers=workers, scheduler=scheduler,
                        scheduler_timeout=scheduler_timeout, progress=progress, overwrite=overwrite)
    summary = summarise_runs(g, read_chunks(out, n_chunks), seed)
    summary.update(chunks=n_chunks, wall_time_s=timing["wall_time_s"])
    atomic_write_text(out / "practical.json", strict_json(summary) + "\n")
    return summary


def judge_run(vd: VehicleDesign, res, *, plant_inertia, control_period: float, sampling: str = "zoh",
              torque_limit=None, sensor=None, disturbances=(), constant_reference: bool = True,
              delay: int = 0) -> dict:
    """Whether ``vd.practical`` applies to one run (a :class:`~homatt.loop.results.SimulationResult`
    of the loop described by the keywords) and, if so, whether the run met it: from
    ``time_to_accuracy`` on, ``|theta_e| <= attitude_accuracy`` and ``|omega_e| <= rate_accuracy``
    at every sample, and the torque within ``torque_bound``.  ``why_not`` lists what puts the run
    outside the guarantee's loop (another period, more noise, a disturbance it does not cover, an
    inertia outside the interval, an initial error outside the set, ...)."""
    g = vd.practical
    if g is None:
        return {"applies": False, "why_not": ["the design has no practical guarantee"], "met": None}
    lp, sp = g.loop, vd.specs
    why = []
    if sampling != "zoh" or abs(control_period - lp.control_period) > 1e-9 * lp.control_period:
        why.append(f"the guarantee is for a zero-order hold at h = {lp.control_period:g} s")
    if delay != lp.delay:
        why.append(f"the guarantee is for a loop with {lp.delay} period(s) of delay")
    for s in () if sensor is None else (sensor if isinstance(sensor, tuple) else (sensor,)):
        if not (isinstance(s, MeasurementNoise) and s.attitude <= lp.attitude_noise * (1 + 1e-12)
                and s.rate <= lp.rate_noise * (1 + 1e-12)):
            why.append(f"measurement noise beyond the guarantee's bounds ({lp.attitude_noise:g} rad, "
                       f"{lp.rate_noise:g} rad/s)")
    torque = 0.0
    for d in disturbances or ():
        if isinstance(d, ConstantTorque):
            torque += float(np.linalg.norm(d.torque))
        elif isinstance(d, RandomTorque):
            torque += d.amplitude
        else:
            why.append(f"{type(d).__name__} is not a bounded disturbance torque the guarantee covers")
    if torque > lp.disturbance_torque * (1 + 1e-12):
        why.append(f"a disturbance torque of {torque:g} N m beyond the guarantee's {lp.disturbance_torque:g}")
    J0 = sp.inertia
    w, Q = np.linalg.eigh(J0)
    S_inv = (Q / np.sqrt(w)) @ Q.T
    e = np.linalg.eigvalsh(S_inv @ np.asarray(plant_inertia, dtype=float) @ S_inv)
    D = lp.inertia_uncertainty
    if e.min() < 1 - D - 1e-12 or e.max() > 1 + D + 1e-12:
        why.append(f"the plant's inertia is outside (1 -+ {D:g}) J0 of the design")
    if not constant_reference:
        W, A = sp.reference_rate, sp.reference_acceleration
        wd = np.asarray(res.omega_d)
        rate = float(np.linalg.norm(wd, axis=1).max())
        accel = float(np.linalg.norm(np.diff(wd, axis=0), axis=1).max() / np.diff(res.time).min()) if len(wd) > 1 else 0.0
        if W == 0.0:
            why.append("the guarantee is for pointing (a constant reference)")
        elif rate > W * (1 + 1e-9) or accel > A * (1 + 1e-3) + 1e-12:
            why.append(f"the reference (|omega_d| up to {rate:.4g} rad/s, |domega_d| up to {accel:.4g} rad/s^2 by "
                       f"differences) exceeds the guarantee's bounds {W:g} rad/s, {A:g} rad/s^2")
    xi0 = np.concatenate([res.theta_e[0], res.omega_e[0]])
    if np.linalg.norm(xi0[:3]) > sp.max_angle * (1 + 1e-12) or np.linalg.norm(xi0[3:]) > sp.max_rate * (1 + 1e-12) + 1e-15:
        why.append("the initial error is outside the design's set")
    limit = None if torque_limit is None else np.broadcast_to(np.asarray(torque_limit, float), (3,))
    if g.saturated and (limit is None or (limit > sp.torque_limit * (1 + 1e-12)).any()):
        why.append("the guarantee is for the loop saturated at the design's limit")
    out = {"applies": not why, "why_not": why, "time_to_accuracy": g.time_to_accuracy,
           "attitude_accuracy": g.attitude_accuracy, "rate_accuracy": g.rate_accuracy,
           "torque_bound": g.torque_bound.tolist(), "method": g.method}
    th = np.linalg.norm(res.theta_e, axis=1)
    om = np.linalg.norm(res.omega_e, axis=1)
    outside = np.flatnonzero((th > g.attitude_accuracy) | (om > g.rate_accuracy))
    out["within_from"] = 0.0 if outside.size == 0 else (
        None if outside[-1] == len(th) - 1 else float(res.time[outside[-1] + 1]))
    if why:
        out["met"] = None
        return out
    late = res.time >= g.time_to_accuracy
    peak = np.abs(res.torque).max(axis=0)
    out["met"] = bool(res.time[-1] < g.time_to_accuracy or ((th[late] <= g.attitude_accuracy).all()
                      and (om[late] <= g.rate_accuracy).all())) and bool((peak <= g.torque_bound).all())
    out["covers_up_to"] = float(res.time[-1])
    return out
