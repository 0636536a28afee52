"""The adversary of a practical guarantee: a search over the admissible inputs of the loop as
flown for the run that comes closest to (or beyond) a printed bound (``docs/real-loop.md``,
"The adversary").

A practical guarantee (:class:`~homatt.design.real_loop.PracticalGuarantee`) is stated for every
noise sequence inside the noise box, every disturbance torque up to its bound, every inertia of
the Loewner interval and every start of the initial set.  Random samples of that set miss its
worst members (a slow square wave of noise at the box's corner drives the loop much harder than
any i.i.d. draw or a constant corner), so the bounds are measured against this search, in the
manner of the falsification tools for Simulink models (S-TaLiRo, Breach): a parametrised family
of admissible inputs, an optimiser over its parameters, every candidate one run of homatt's
compiled batch engine (a population is one batch).

Families of noise (each component inside ``|n_R_i| <= a``, ``|n_w_i| <= b``, held over a
control period, :class:`~homatt.loop.sensors.NoiseSequence`):

* ``square`` -- a +-1 square wave of free half-period (one control period to a third of the
  run) and phases (attitude and rate apart) times a free point of the box (corners favoured);
* ``sine`` -- a sinusoid of free period, per-component amplitude and phase;
* ``switched`` -- eight segments of free durations, cycled, each with its own signs on a free
  corner;
* ``feedback`` (pointing only) -- noise that depends on the state, chosen each period: per
  component the sign of a free mix of ``theta_e``, ``omega_e`` (over a free time scale), a bias
  and a sinusoidal dither of free period and phases, on a free corner
  (:class:`~homatt.loop.sensors.FeedbackNoise`): the sign of the error, of its rate, and
  everything between;
* ``impulse`` (fixed, not searched) -- for each output component, the sign of the loop's
  time-reversed impulse response, measured by finite differences at the noise floor (for a
  linear loop this sequence attains the peak-to-peak gain exactly).

Every candidate also carries a disturbance torque of the bound's norm, in a free direction,
switching sign as a square wave of free half-period (a half-period beyond the run: constant),
fixed in the body or in the inertial frame (:class:`~homatt.loop.disturbances.TorqueSequence`);
a plant inertia anywhere in the Loewner interval (``S Q diag(1 + D s) Q^T S`` with free axes ``Q``
and factors ``s``); and, for the transient objectives, a start anywhere in the initial set.

The optimiser is SciPy's differential evolution (``vectorized``: each generation is one batch),
its first population seeded with the principled cases (square waves of half-periods spread over
the range at aligned corners, the box's corners held) and Latin-hypercube points.  The
objectives are the steady attitude and rate errors (the maxima of ``|theta_e|`` and
``|omega_e|`` over the last third of the run, the window of the guarantee's check), the time of
the last exit from the accuracies, and the peak torque per axis.  The search is a falsifier: its
worst values are lower bounds on the true suprema, never proofs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import qmc

from ..loop.disturbances import TorqueSequence
from ..loop.events import ExitTimes
from ..loop.sensors import ComputationDelay, FeedbackNoise, NoiseSequence
from ..loop.simulate import SaveAt, simulate_batch
from ..loop.trajectories import ConstantAttitude
from ..so3 import exp

__all__ = ["AdversarySetting", "AdversaryResult", "FAMILIES", "OBJECTIVES", "search", "evaluate_inputs",
           "impulse_inputs", "square_wave_inputs", "record_runs", "decode", "DEFAULT_ADVERSARY_RUNS", "POPULATION"]

#: the searched families of noise (``impulse`` is evaluated as fixed cases besides)
FAMILIES = ("square", "sine", "switched", "feedback")
#: what the adversary maximises
OBJECTIVES = ("attitude", "rate", "time", "torque")
#: the default budget of simulated runs of one adversary (all its searches together)
DEFAULT_ADVERSARY_RUNS = 1024
#: candidates per generation of differential evolution (one batch)
POPULATION = 16
_SEGMENTS = 8
_FAMILY_DIMS = {"square": 9, "sine": 13, "switched": 6 + 3 * _SEGMENTS, "feedback": 17}
_COMMON = 11  # disturbance (5) and inertia (6)
_START = 6


@dataclass(frozen=True)
class AdversarySetting:
    """What every run of one adversary shares: the controller as flown (its digital law), the
    integrator step ``dt`` and the run's length ``horizon`` (those of the guarantee's check),
    the steady window's start, the loop's specs and the vehicle's (initial set, nominal inertia,
    torque limit), and the reference (None: pointing at the identity; a start ``xi0`` is the
    tracking error at ``t = 0``, ``R = Exp(theta_e) R_d``, ``omega = omega_d + R_d^T omega_e``)."""

    controller: object
    loop: object  # LoopSpecs
    specs: object  # VehicleSpecs
    dt: float
    horizon: float
    steady_from: float
    threads: int | None = None
    reference: object = None  # None: pointing at the identity; else the reference flown (a slew's profile)

    @property
    def periods(self) -> int:
        """Control periods in a run (the length of the input tables)."""
        return int(math.ceil(self.horizon / self.loop.control_period - 1e-9)) + 1


@dataclass
class AdversaryResult:
    """What an adversary found: per objective the worst value measured, the search and family
    that produced it and its inputs in words (``worst``); ``tried``: per search its objective,
    family, runs and best value; ``runs``: runs simulated in all."""

    worst: dict = field(default_factory=dict)
    tried: list = field(default_factory=list)
    runs: int = 0
    seed: int = 0
    budget: int = 0
    diverged: int = 0

    def merge_run(self, objective: str, value: float, family: str, search: str, inputs: dict) -> None:
        """Keep ``value`` as ``objective``'s worst if it is."""
        w = self.worst.get(objective)
        if w is None or value > w["value"]:
            self.worst[objective] = {"value": float(value), "family": family, "search": search, "inputs": inputs}

    def value(self, objective: str, default: float = 0.0) -> float:
        """The worst value found for ``objective`` (``default`` if not searched)."""
        w = self.worst.get(objective)
        return default if w is None else w["value"]

    def as_dict(self) -> dict:
        """JSON-ready."""
        return {"runs": self.runs, "seed": self.seed, "budget": self.budget, "diverged": self.diverged,
                "optimizer": "scipy differential_evolution (vectorized, population "
                             f"{POPULATION}, Latin hypercube + principled seeds)",
                "families": list(FAMILIES) + ["impulse"], "worst": self.worst, "tried": self.tried}


# ------------------------------------------------------------------------------------------ inputs

def _corner(z):
    """A point of [-1, 1] from a parameter in [-1, 1], the outer third mapped to the corner."""
    return np.clip(1.5 * np.asarray(z, dtype=float), -1.0, 1.0)


def _square(t, half_period, phase):
    """+-1 square wave of ``half_period``, ``phase`` in [0, 1) of its full period."""
    return np.where(np.floor(t / half_period + 2.0 * phase) % 2 == 0, 1.0, -1.0)


def _unit(zc, phi):
    rho = math.sqrt(max(0.0, 1.0 - zc * zc))
    return np.array([rho * math.cos(phi), rho * math.sin(phi), zc])


def _inertia_member(J0, D, s, rotvec):
    """``S Q diag(1 + D s) Q^T S``, ``S = J0^(1/2)``, ``Q = Exp(rotvec)``: a member of the Loewner
    interval; one that is not a body's (the triangle inequality of its principal moments) is
    replaced by ``(1 + D mean(s)) J0``."""
    w, V = np.linalg.eigh(J0)
    S = (V * np.sqrt(w)) @ V.T
    Q = exp(np.asarray(rotvec, dtype=float))
    J = S @ ((Q * (1.0 + D * s)) @ Q.T) @ S
    J = 0.5 * (J + J.T)
    m = np.linalg.eigvalsh(J)
    if not (m[0] > 0 and m[0] + m[1] >= m[2] * (1 - 1e-12)):
        J = (1.0 + D * float(np.mean(s))) * J0
    return J


def bounds_of(family: str, setting: AdversarySetting, with_start: bool) -> list:
    """The search box of ``family``'s parameters: the family's, then the disturbance's and the
    inertia's, then (``with_start``) the start's."""
    h, H = setting.loop.control_period, setting.horizon
    lp = (math.log(h), math.log(max(H / 3.0, 2.0 * h)))
    fam = {"square": [lp, (0, 1), (0, 1)] + [(-1, 1)] * 6,
           "sine": [(math.log(2 * h), lp[1])] + [(-1, 1)] * 6 + [(0, 2 * math.pi)] * 6,
           "switched": [(-1, 1)] * 6 + [lp] * _SEGMENTS + [(-1, 1)] * (2 * _SEGMENTS),
           "feedback": [(-1, 1)] * 6 + [(0, 2 * math.pi), lp, (-1, 1)] * 2 + [(0, 2), (0, 2),
                        (math.log(2.0), math.log(max(H / (3.0 * h), 4.0))), (0, 2 * math.pi), (0, 2 * math.pi)]}[family]
    common = [(math.log(h), math.log(4.0 * H)), (0, 1), (-1, 1), (0, 2 * math.pi), (0, 1)] + \
             [(-1, 1)] * 3 + [(-math.pi, math.pi)] * 3
    start = [(-1, 1), (0, 2 * math.pi), (0, 1), (-1, 1), (0, 2 * math.pi), (0, 1)] if with_start else []
    return fam + common + start


def decode(family: str, z, setting: AdversarySetting, with_start: bool) -> dict:
    """The inputs of one candidate: ``xi0`` (6,), ``inertia`` (3, 3), ``noise`` (K, 6) per control
    period, ``torque`` (K, 3) and its ``frame``, and ``words`` (the parameters in SI terms)."""
    z = np.asarray(z, dtype=float)
    lp, sp = setting.loop, setting.specs
    h, K = lp.control_period, setting.periods
    a, b = lp.attitude_noise, lp.rate_noise
    t = np.arange(K) * h
    box = np.array([a, a, a, b, b, b])
    nf = _FAMILY_DIMS[family]
    f, c, s = z[:nf], z[nf:nf + _COMMON], z[nf + _COMMON:]
    if family == "square":
        P = math.exp(f[0])
        sa, sb = _square(t, P, f[1]), _square(t, P, f[2])
        corner = _corner(f[3:9])
        noise = np.column_stack([sa] * 3 + [sb] * 3) * corner * box
        words = {"half_period": P, "phase": [float(f[1]), float(f[2])], "corner": corner.tolist()}
    elif family == "sine":
        P = math.exp(f[0])
        amp = _corner(f[1:7])
        noise = amp * np.sin(2 * math.pi * t[:, None] / P + f[7:13]) * box
        words = {"period": P, "amplitude": amp.tolist(), "phase": f[7:13].tolist()}
    elif family == "feedback":
        corner = _corner(f[:6]) * box
        gains = np.array([f[6], math.exp(f[7]), f[8], f[9], math.exp(f[10]), f[11]])
        dither = np.array([f[12], f[13], math.exp(f[14]), f[15], f[16]])
        noise = None
        words = {"corner": (corner / np.where(box > 0, box, 1.0)).tolist(), "gains": gains.tolist(),
                 "dither": dither.tolist()}
    else:
        corner = _corner(f[:6])
        durations = np.exp(f[6:6 + _SEGMENTS])
        edges = np.cumsum(durations)
        seg = np.searchsorted(edges, t % edges[-1], side="right")
        sa = np.where(f[6 + _SEGMENTS:6 + 2 * _SEGMENTS] >= 0, 1.0, -1.0)[seg]
        sb = np.where(f[6 + 2 * _SEGMENTS:] >= 0, 1.0, -1.0)[seg]
        noise = np.column_stack([sa] * 3 + [sb] * 3) * corner * box
        words = {"durations": durations.tolist(), "corner": corner.tolist()}
    feedback = None
    if noise is None:
        feedback = (corner, gains, dither)
    else:
        noise = np.clip(noise, -box, box)
    tau = lp.disturbance_torque
    Pd = math.exp(c[0])
    direction = _unit(float(np.clip(c[2], -1, 1)), float(c[3]))
    frame = "inertial" if c[4] >= 0.5 else "body"
    torque = _square(t, Pd, c[1])[:, None] * direction * tau
    J = _inertia_member(sp.inertia, lp.inertia_uncertainty, _corner(c[5:8]), c[8:11]) \
        if lp.inertia_uncertainty > 0 else np.array(sp.inertia, dtype=float)
    xi0 = np.zeros(6)
    if with_start:
        xi0[:3] = _unit(float(s[0]), float(s[1])) * sp.max_angle * min(1.0, 1.25 * float(s[2]))
        xi0[3:] = _unit(float(s[3]), float(s[4])) * sp.max_rate * min(1.0, 1.25 * float(s[5]))
    words.update({"disturbance_half_period": Pd, "disturbance_direction": direction.tolist(),
                  "disturbance_frame": frame,
                  "inertia_factors": (np.linalg.eigvalsh(np.linalg.solve(sp.inertia, J)).tolist()),
                  "start": xi0.tolist()})
    return {"xi0": xi0, "inertia": J, "noise": noise, "feedback": feedback, "torque": torque, "frame": frame,
            "words": words}


def square_wave_inputs(setting: AdversarySetting, half_period: float, *, corner=(1, 1, 1, 1, 1, 1),
                       disturbance_direction=(1, 1, 1), disturbance_half_period=None, inertia_factor: float = None,
                       xi0=None) -> dict:
    """A square wave of noise at ``corner`` of the box (signs per component) with
    ``half_period``, a disturbance of the bound's norm along ``disturbance_direction`` switching
    with ``disturbance_half_period`` (default 0.75 of the noise's), the plant at
    ``inertia_factor`` J0 (default ``1 - D``) and start ``xi0`` (default 0): the slow square wave
    that broke the guarantees of homatt 0.3, kept as a regression case."""
    lp, sp = setting.loop, setting.specs
    h, K = lp.control_period, setting.periods
    t = np.arange(K) * h
    box = np.array([lp.attitude_noise] * 3 + [lp.rate_noise] * 3)
    noise = _square(t, half_period, 0.0)[:, None] * np.asarray(corner, dtype=float) * box
    u = np.asarray(disturbance_direction, dtype=float)
    u = u / np.linalg.norm(u)
    Pd = 0.75 * half_period if disturbance_half_period is None else disturbance_half_period
    torque = _square(t, Pd, 0.0)[:, None] * u * lp.disturbance_torque
    f = 1.0 - lp.inertia_uncertainty if inertia_factor is None else inertia_factor
    return {"xi0": np.zeros(6) if xi0 is None else np.asarray(xi0, dtype=float), "inertia": f * np.asarray(sp.inertia),
            "noise": noise, "torque": torque, "frame": "body",
            "words": {"half_period": half_period, "corner": list(corner), "disturbance_half_period": Pd,
                      "inertia_factor": f}}


# -------------------------------------------------------------------------------------- the runs

def evaluate_inputs(setting: AdversarySetting, inputs: list, levels=None, seed: int = 0, saveat=None):
    """Simulate one run per entry of ``inputs`` (dicts of :func:`decode`) in one batch.  Returns
    ``steady_attitude``, ``steady_rate`` (maxima over the steady window), ``peak`` (m, 3), the
    last exit times ``exits`` (m, 2) from ``levels = (a, b)`` if given, ``status`` and the result."""
    lp, sp = setting.loop, setting.specs
    m = len(inputs)
    xi0 = np.array([x["xi0"] for x in inputs])
    reference = ConstantAttitude(np.eye(3)) if setting.reference is None else setting.reference
    R_d0, w_d0, _ = reference.evaluate(np.array(0.0))
    R0 = exp(xi0[:, :3]) @ R_d0  # R_e = R R_d^T = Exp(theta_e)
    w0 = w_d0 + xi0[:, 3:] @ R_d0  # omega = omega_d + R_d^T omega_e
    sensors = []
    for x in inputs:
        if x.get("feedback") is not None:
            corner, gains, dither = x["feedback"]
            seq = FeedbackNoise(corner[:3], corner[3:], gains, dither)
        else:
            seq = NoiseSequence(x["noise"][:, :3], x["noise"][:, 3:])
        sensors.append((seq, ComputationDelay()) if lp.delay else seq)
    dist = [TorqueSequence(x["torque"], frame=x["frame"]) if lp.disturbance_torque > 0 else None for x in inputs]
    lv = () if levels is None else tuple(sorted({float(levels[0]), float(levels[1])}))
    res = simulate_batch(setting.controller, np.array([x["inertia"] for x in inputs]), reference,
                         R0, w0, setting.horizon, dt=setting.dt, control_period=lp.control_period,
                         torque_limit=sp.torque_limit, sensor=sensors, disturbances=dist,
                         controller_inertia=sp.inertia, seeds=[seed + i for i in range(m)],
                         saveat=saveat or SaveAt.summary(window_start=setting.steady_from),
                         events=ExitTimes(lv) if lv else None, monitor=None, on_divergence="flag",
                         threads=setting.threads)
    s = res.summary
    out = {"steady_attitude": s.window_max[:, 1].copy(), "steady_rate": s.window_max[:, 2].copy(),
           "peak": s.max_abs_torque.copy(), "status": np.asarray(s.status).copy(), "result": res}
    if lv:
        got, exits = res.exit_times()
        ia = int(np.flatnonzero(np.asarray(got) == float(levels[0]))[0])
        ib = int(np.flatnonzero(np.asarray(got) == float(levels[1]))[0])
        out["exits"] = np.column_stack([exits[:, 0, ia], exits[:, 1, ib]])
    return out


def _values(objective: str, measured: dict, reference) -> np.ndarray:
    """The objective of each run, as a ratio to ``reference`` (inf for a run that diverged)."""
    if objective == "attitude":
        v = measured["steady_attitude"] / reference
    elif objective == "rate":
        v = measured["steady_rate"] / reference
    elif objective == "time":
        v = measured["exits"].max(axis=1) / reference
    else:
        v = (measured["peak"] / np.asarray(reference, dtype=float)).max(axis=1)
    return np.where(measured["status"] != 0, np.inf, v)


def record_runs(result: AdversaryResult, measured: dict, inputs: list, family: str, search: str, levels) -> None:
    """Every run counts for every objective it measured."""
    n = len(inputs)
    result.runs += n
    result.diverged += int((measured["status"] != 0).sum())
    for j in range(n):
        bad = measured["status"][j] != 0
        words = inputs[j]["words"]
        result.merge_run("attitude", math.inf if bad else measured["steady_attitude"][j], family, search, words)
        result.merge_run("rate", math.inf if bad else measured["steady_rate"][j], family, search, words)
        result.merge_run("torque_x", measured["peak"][j, 0], family, search, words)
        result.merge_run("torque_y", measured["peak"][j, 1], family, search, words)
        result.merge_run("torque_z", measured["peak"][j, 2], family, search, words)
        if levels is not None:
            result.merge_run("time", math.inf if bad else float(measured["exits"][j].max()), family, search, words)


def _seeds(family: str, setting: AdversarySetting, with_start: bool, bounds: list, rng) -> np.ndarray:
    """The principled part of the first population: square waves of half-periods spread over
    the range (log-uniform), aligned and opposed corners (for ``feedback``: the sign of the error,
    of its rate and their opposites, without and with a dither), the disturbance along (1, 1, 1),
    the plant at the interval's lower end; for the transient searches, starts at the set's
    largest angle."""
    n = POPULATION // 2
    d = len(bounds)
    lo = np.array([b[0] for b in bounds], dtype=float)
    hi = np.array([b[1] for b in bounds], dtype=float)
    z = lo + (hi - lo) * rng.random((n, d))
    nf = _FAMILY_DIMS[family]
    if family == "square":
        z[:, 0] = np.linspace(bounds[0][0], bounds[0][1], n)
        z[:, 1] = 0.0
        z[:, 2] = np.where(np.arange(n) % 2 == 0, 0.0, 0.5)  # rate in phase, then opposed
        z[:, 3:9] = 1.0
    # the disturbance switching near the noise's period, along (1, 1, 1), in the body frame
    if family == "square":
        z[:, nf] = np.clip(z[:, 0] + math.log(0.75), bounds[nf][0], bounds[nf][1])
    if family == "feedback":
        # the sign of the error, of its rate, and their opposites, on the aligned corner
        z[:, :6] = 1.0
        z[:, 6] = (np.arange(n) % 4) * (math.pi / 2.0)
        z[:, 9] = ((np.arange(n) // 4 + np.arange(n)) % 4) * (math.pi / 2.0)
        z[:, 7] = z[:, 10] = 0.5 * (bounds[7][0] + bounds[7][1])
        z[:, 8] = z[:, 11] = 0.0
        z[:, 12] = z[:, 13] = np.where(np.arange(n) < n // 2, 0.0, 1.0)  # no dither, then a full one
    z[:, nf + 1] = 0.0
    z[:, nf + 2] = 1.0 / math.sqrt(3.0)
    z[:, nf + 3] = math.pi / 4.0
    z[:, nf + 4] = 0.0
    z[:, nf + 5:nf + 8] = -1.0  # (1 - D) J0
    z[:, nf + 8:nf + 11] = 0.0
    if with_start:
        z[:, nf + _COMMON + 2] = 1.0
        z[:, nf + _COMMON + 5] = np.where(np.arange(n) % 2 == 0, 1.0, 0.0)
    return np.clip(z, lo, hi)


def search(setting: AdversarySetting, objective: str, family: str, runs: int, seed: int, reference,
           result: AdversaryResult, levels=None) -> float:
    """One differential-evolution search of ``family`` for the largest ``objective`` (a ratio
    to ``reference``), about ``runs`` simulated runs; every run is recorded in ``result``.
    Returns the largest ratio found."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if family not in FAMILIES:
        raise ValueError(f"family must be one of {', '.join(FAMILIES)}, got {family!r}")
    with_start = objective in ("time", "torque")
    bounds = bounds_of(family, setting, with_start)
    rng = np.random.default_rng([seed, 43, FAMILIES.index(family), OBJECTIVES.index(objective)])
    lo = np.array([b[0] for b in bounds], dtype=float)
    hi = np.array([b[1] for b in bounds], dtype=float)
    principled = _seeds(family, setting, with_start, bounds, rng)
    lhs = qmc.LatinHypercube(d=len(bounds), seed=rng).random(POPULATION - len(principled))
    init = np.vstack([principled, lo + (hi - lo) * lhs])
    best = [0.0]
    name = f"{objective}/{family}"

    def f(x):
        zs = np.atleast_2d(x.T)
        inputs = [decode(family, z, setting, with_start) for z in zs]
        measured = evaluate_inputs(setting, inputs, levels, seed=seed)
        record_runs(result, measured, inputs, family, name, levels)
        v = _values(objective, measured, reference)
        best[0] = max(best[0], float(np.max(v)))
        return -np.where(np.isfinite(v), v, 1e300)

    generations = max(int(runs) // POPULATION - 1, 0)
    differential_evolution(f, bounds, init=init, maxiter=generations, vectorized=True, updating="deferred",
                           polish=False, tol=0.0, atol=0.0, mutation=(0.5, 1.0), recombination=0.9,
                           seed=int(rng.integers(2**31)))
    result.tried.append({"search": name, "objective": objective, "family": family, "best_ratio": best[0]})
    return best[0]


def impulse_inputs(setting: AdversarySetting, seed: int = 0) -> list:
    """For each output component (theta_e and omega_e, three each) the noise sequence that
    maximises it at the run's end for the loop linearised along its noise floor: the sign of the
    time-reversed impulse response from each noise channel, at the box's bound (the peak-to-peak
    gain's worst input).  The response is measured by finite differences: a run at the constant
    corner of the box, and six runs with one channel of one period moved by half the bound."""
    lp = setting.loop
    h, K = lp.control_period, setting.periods
    box = np.array([lp.attitude_noise] * 3 + [lp.rate_noise] * 3)
    if not (box > 0).any():
        return []
    k0 = int(setting.steady_from / h)
    base = {"xi0": np.zeros(6), "inertia": np.array(setting.specs.inertia, dtype=float),
            "noise": np.tile(box, (K, 1)), "torque": np.zeros((K, 3)), "frame": "body", "words": {}}
    runs = [base]
    for ch in range(6):
        x = dict(base, noise=base["noise"].copy())
        x["noise"][k0, ch] -= 0.5 * box[ch]
        runs.append(x)
    sub = int(round(h / setting.dt))
    measured = evaluate_inputs(setting, runs, None, seed=seed, saveat=SaveAt(every=sub))
    res = measured["result"]
    y = [np.hstack([res[i].theta_e, res[i].omega_e])[::1] for i in range(7)]
    n = min(len(v) for v in y)
    tk = np.asarray(res[0].time)[:n]
    idx = np.searchsorted(tk, k0 * h - 1e-9 * h)
    out = []
    L = n - idx  # the response's length
    for o in range(6):
        signs = np.ones((K, 6))
        for ch in range(6):
            if box[ch] == 0:
                continue
            g = -(y[1 + ch][idx:n, o] - y[0][idx:n, o]) / (0.5 * box[ch])
            # u(K_end - j) = sign(g(j)): the input j periods before the end meets response j
            j = np.arange(min(L, K))
            signs[K - 1 - j, ch] = np.where(g[j] >= 0, 1.0, -1.0)
        out.append(dict(base, noise=signs * box, words={"impulse_output": ["theta_x", "theta_y", "theta_z",
                                                                             "omega_x", "omega_y", "omega_z"][o]}))
    return out
