"""Closed-loop simulation on SO(3): sampled controller, RKMK4 plant, jumps, noise, perturbations.

One core, :func:`simulate_batch`, runs N closed loops at once over a leading batch axis;
:func:`simulate` is the N = 1 case of the same core, so a batch equals N single runs.

Per control period (default 1 ms): the sensor model gives the measured ``(R~, omega~)``, the
:class:`~homatt.tracker.AttitudeTracker` turns them and the reference into a torque (error map,
controller, torque law), saturation is applied, and the torque is held (zero-order hold) while
the plant is integrated by RKMK4 with fixed step ``dt`` (default 1 ms).  With
``sampling="stage"`` the tracker is instead evaluated at every RK4 stage (as a continuous
Simulink block would be; the measurement noise is still held over the control period).
Perturbations act at every stage on the true state.  After every step the true ``xi`` is
formed; a sign flip of Log between two steps is recorded as a jump (Theorem 3's reset).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from . import _kernels
from .controllers import Controller
from .disturbances import MeasurementNoise, RatePerturbation, TorqueDisturbance
from .homogeneous import HomogeneousNorm
from .plant import RigidBody, euler_acceleration, rkmk4_step, validate_inertia
from .results import BatchResult, BatchSummary, Jump, SimulationResult
from .so3 import exp, validate_rotation, validate_vectors
from .tracker import AttitudeTracker
from .tracking_error import log_sign_flipped, tracking_error_unchecked

__all__ = ["simulate", "simulate_batch", "SimulationDivergedError", "SAMPLING_MODES"]

SAMPLING_MODES = ("zoh", "stage")
_STAGE_OFFSET = (0, 1, 1, 2)  # RK4 nodes in half steps


def _settings(controller, dt, period, sampling, disturbance, tracker, t_final) -> dict:
    return {
        "controller": controller.name,
        "integrator": "RKMK4 (Lie-group Runge-Kutta-Munthe-Kaas, order 4)",
        "dt": dt,
        "control_period": period,
        "sampling": sampling,
        "disturbance": disturbance is not None,
        "torque_limit": None if tracker.torque_limit is None else tracker.torque_limit.tolist(),
        "energy_quadrature": "exact sum of |M_k|^2 dt (zero-order hold)" if sampling == "zoh"
        else "RK4 stage weights (1, 2, 2, 1)/6 on |M|^2",
        "t_final": t_final,
    }


def _simulate_compiled(params, R, omega, body, R_d, w_d, dw_d, dt, n_steps, per_control, tracker, norm,
                       stop_tolerance, progress) -> BatchSummary:
    """simulate_batch(store="summary") for noise-free ZOH loops, in one parallel numba kernel."""
    N = R.shape[0]
    J = body.inertia.reshape(-1, 3, 3)
    Jinv = body.inertia_inv.reshape(-1, 3, 3)
    switched = norm is not None and getattr(norm, "numba_outer", None) is not None
    if norm is not None:
        _, m_g, m_P, m_sl = norm.numba_tables
        block_of = norm.numba_tables[0]
    else:
        m_g, m_P, m_sl = np.ones(1), np.eye(6), np.ones(2)
    m_g2, m_sl2 = norm.numba_outer if switched else (m_g, m_sl)
    out = dict(
        converged_time=np.empty(N), final_xi=np.empty((N, 6)), final_time=np.empty(N),
        max_norm_increase=np.empty(N), jump_count=np.empty(N, dtype=np.int64), max_jump_ratio=np.empty(N),
        initial_norm=np.empty(N), energy_sq=np.empty(N),
    )
    kind, fpar, K, kp, kd, c_block_of, g_in, g_out, P, sl_in, sl_out = params
    # one solve serves control and monitoring when the monitored norm is the controller's (inner) one
    shared = bool(
        norm is not None and not switched and kind in (0, 1) and np.array_equal(block_of, c_block_of)
        and np.array_equal(m_g, g_in) and np.array_equal(m_P, P) and np.array_equal(m_sl, sl_in)
    )
    if progress is not None:
        progress(0, n_steps)
    _kernels.simulate_summary(
        np.ascontiguousarray(R), np.ascontiguousarray(omega), np.ascontiguousarray(J), np.ascontiguousarray(Jinv),
        np.ascontiguousarray(R_d), np.ascontiguousarray(w_d), np.ascontiguousarray(dw_d), dt, n_steps, per_control,
        tracker._limit, kind, fpar, K, kp, kd, c_block_of if norm is None else block_of, g_in, g_out, P, sl_in,
        sl_out, norm is not None, shared, m_g, m_P, m_sl, switched, m_g2, m_sl2,
        -1.0 if stop_tolerance is None else stop_tolerance,
        out["converged_time"], out["final_xi"], out["final_time"], out["max_norm_increase"], out["jump_count"],
        out["max_jump_ratio"], out["initial_norm"], out["energy_sq"],
    )
    if progress is not None:
        progress(n_steps, n_steps)
    bad = np.flatnonzero(out["final_time"] < 0)
    if bad.size:
        raise SimulationDivergedError(
            f"the closed loop diverged: state non-finite at t = {-out['final_time'][bad[0]]:.6g} s in trajectory {bad[0]}"
        )
    if norm is None:
        out["initial_norm"][:] = np.nan
    return BatchSummary(**out)


def _full_trajectories(rec, rec_idx, dt, R_d, w_d, jumps, norm, record_every, summary, per_run) -> list:
    """SimulationResults of a full run; the monitored norm is evaluated here on all recorded
    samples at once (and at the jumps), and the summaries' norm checks derived from it."""
    N = rec["xi"].shape[1]
    if norm is not None:
        rec["V"] = norm.solve(rec["xi"], projection=False)[1]
        for i in range(N):
            for jmp in jumps[i]:
                jmp_norms = norm.solve(np.stack([jmp.xi_before, jmp.xi_after]), projection=False)[1]
                object.__setattr__(jmp, "norm_before", float(jmp_norms[0]))
                object.__setattr__(jmp, "norm_after", float(jmp_norms[1]))
            if record_every == 1:
                V_i = rec["V"][:, i]
                with np.errstate(invalid="ignore", divide="ignore"):
                    inc = np.where(V_i[:-1] > 0, np.diff(V_i) / V_i[:-1], 0.0)
                summary.max_norm_increase[i] = float(np.max(inc, initial=0.0))
                summary.max_jump_ratio[i] = max(
                    (j.norm_after / j.norm_before for j in jumps[i] if j.norm_before > 0), default=0.0
                )
        summary.initial_norm[:] = rec["V"][0]
    times = rec_idx * dt
    rd_rec, wd_rec = R_d[2 * rec_idx], w_d[2 * rec_idx]
    return [
        SimulationResult(
            time=times, R=rec["R"][:, i], omega=rec["omega"][:, i], R_d=rd_rec, omega_d=wd_rec,
            theta_e=rec["xi"][:, i, :3], omega_e=rec["xi"][:, i, 3:], torque=rec["torque"][:, i],
            homogeneous_norm=rec["V"][:, i], energy_sq=rec["E"][:, i], jumps=jumps[i], settings=per_run[i],
        )
        for i in range(N)
    ]


def _disturbance_tables(noises, perturbations, seeds, n_controls):
    """Noise draws ``(N, n_controls, 6)`` (None if no trajectory is noisy) and the delta_2 gains
    per trajectory by where they enter (SPEC-NOTES item 10): acceleration, torque ``(N, 3, 3)``."""
    N = len(noises)
    draws = None
    if any(n is not None for n in noises):
        draws = np.stack([
            n.draw(s, n_controls) if n is not None else np.zeros((n_controls, 6))
            for n, s in zip(noises, seeds)
        ])
    gain_acc = np.zeros((N, 3, 3))
    gain_torque = np.zeros((N, 3, 3))
    for i, p in enumerate(perturbations):
        if p is not None:
            (gain_acc if p.mode == "acceleration" else gain_torque)[i] = p.gain
    return draws, gain_acc, gain_torque


def _describe(item):
    if item is None:
        return None
    if isinstance(item, MeasurementNoise):
        return {"attitude": item.attitude, "rate": item.rate}
    return {"mode": item.mode, "gain": item.gain.tolist()}


class _ControllerMix(Controller):
    """One controller per trajectory: evaluates each distinct controller on its own rows.

    ``rows`` (set by the simulator each step) says which trajectories the current xi rows are."""

    name = "mix"

    def __init__(self, controllers: list):
        self.controllers = []
        self.assignment = np.empty(len(controllers), dtype=np.int64)
        for i, c in enumerate(controllers):
            if not isinstance(c, Controller):
                raise TypeError("controller must be a homatt Controller or a list of them")
            for j, known in enumerate(self.controllers):
                if known is c:
                    break
            else:
                j = len(self.controllers)
                self.controllers.append(c)
            self.assignment[i] = j
        self.rows = slice(None)
        norms = {id(c.norm): c.norm for c in self.controllers}
        self.norm = next(iter(norms.values())) if len(norms) == 1 else None

    def evaluate(self, xi):
        groups = self.assignment[self.rows]
        u = np.empty(xi.shape[:-1] + (3,))
        for j, c in enumerate(self.controllers):
            sel = groups == j
            if np.any(sel):
                u[sel] = c.evaluate(xi[sel])
        return u


class SimulationDivergedError(ValueError):
    """The closed loop's state became non-finite (raised with the time and trajectory)."""


def _positive(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number") from None
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def _per_trajectory(value, N: int, kind: type, name: str) -> list:
    """``value`` (one object, None, or a sequence of N of them) as a list of N."""
    items = list(value) if isinstance(value, (list, tuple)) else [value] * N
    if len(items) != N:
        raise ValueError(f"{name} has {len(items)} entries for {N} trajectories")
    for item in items:
        if item is not None and not isinstance(item, kind):
            raise TypeError(f"{name} must be a homatt.disturbances.{kind.__name__}, None, or a list of them")
    return items


def _check_options(sampling, disturbance, norm):
    if sampling not in SAMPLING_MODES:
        raise ValueError(f"sampling must be one of {SAMPLING_MODES}, got {sampling!r}")
    if disturbance is not None and not isinstance(disturbance, TorqueDisturbance):
        raise TypeError("disturbance must be a homatt.disturbances.TorqueDisturbance or None")
    if norm is not None and not hasattr(norm, "solve"):
        raise TypeError("norm must be a HomogeneousNorm (or SwitchedNorm) or None")


def simulate(
    controller: Controller,
    inertia,
    reference,
    R0,
    omega0,
    t_final: float,
    *,
    dt: float = 1e-3,
    control_period: float | None = None,
    sampling: str = "zoh",
    torque_limit=None,
    noise: MeasurementNoise | None = None,
    perturbation: RatePerturbation | None = None,
    disturbance: TorqueDisturbance | None = None,
    seed: int | None = 0,
    controller_inertia=None,
    norm: HomogeneousNorm | None = None,
    record_every: int = 1,
) -> SimulationResult:
    """Simulate one closed loop from ``R(0) = R0``, ``omega(0) = omega0`` over ``[0, t_final]``.

    Parameters
    ----------
    controller : Controller
        ``u(xi)``: :class:`HomogeneousController`, :class:`FixedTimeController`,
        :class:`ShiFiniteTime`, :class:`LinearPD` or your own subclass.
    inertia : (3, 3) array
        Plant inertia J (kg m^2).  ``controller_inertia`` (default: the same) is the one the
        torque law uses, for model-mismatch studies.
    reference : object with ``evaluate(t)``
        Desired trajectory (:mod:`homatt.trajectories`).
    dt : float
        RKMK4 step (s).  ``control_period`` (default ``dt``) must be a whole multiple of it.
    sampling : ``"zoh"`` | ``"stage"``
        Zero-order-hold sampled controller, or evaluated at every RK4 stage.
    torque_limit : float or (3,), optional
        Per-axis saturation of the controller's torque.
    noise, perturbation, disturbance : optional
        See :mod:`homatt.disturbances`; ``seed`` seeds the noise (same seed, same result).
    norm : HomogeneousNorm, optional
        Norm recorded along the run and at jumps (default: the controller's own, if any).
    record_every : int
        Keep every k-th sample (the jump detector and energy still see every step).

    Raises ``ValueError``/``TypeError`` on bad input and :class:`SimulationDivergedError` if the
    state becomes non-finite (with the time).
    """
    R0 = validate_rotation(R0, "R0")
    omega0 = validate_vectors(omega0, "omega0")
    if R0.shape != (3, 3) or omega0.shape != (3,):
        raise ValueError("simulate takes one initial state: R0 (3, 3), omega0 (3,); use simulate_batch")
    batch = simulate_batch(
        controller, inertia, reference, R0[None], omega0[None], t_final, dt=dt,
        control_period=control_period, sampling=sampling, torque_limit=torque_limit, noise=noise,
        perturbation=perturbation, disturbance=disturbance, seeds=[seed],
        controller_inertia=controller_inertia, norm=norm, record_every=record_every,
    )
    return batch[0]


def simulate_batch(
    controller,
    inertia,
    reference,
    R0,
    omega0,
    t_final: float,
    *,
    dt: float = 1e-3,
    control_period: float | None = None,
    sampling: str = "zoh",
    torque_limit=None,
    noise=None,
    perturbation=None,
    disturbance: TorqueDisturbance | None = None,
    seeds: Sequence[int | None] | None = None,
    controller_inertia=None,
    norm: HomogeneousNorm | None = None,
    record_every: int = 1,
    store: str = "full",
    stop_tolerance: float | None = None,
    progress=None,
) -> BatchResult:
    """Simulate N closed loops at once: ``R0 (N, 3, 3)``, ``omega0 (N, 3)``.

    Same semantics as :func:`simulate` (which is this function with N = 1).  ``inertia`` may be
    ``(3, 3)`` or one per trajectory ``(N, 3, 3)``; ``seeds`` one per trajectory (default
    ``0..N-1``); ``controller``, ``noise`` and ``perturbation`` one object for all or a list
    with one entry (or None) per trajectory (trajectories sharing a controller are evaluated
    together).  ``store="summary"`` keeps only per-trajectory summaries (memory O(N));
    ``stop_tolerance`` stops each trajectory once ``|xi| < stop_tolerance`` (its summary then
    reports the time; the rest of the batch goes on).  ``progress(done_steps, total_steps)`` is
    called about 100 times during the run if given.
    """
    if not hasattr(reference, "evaluate"):
        raise TypeError("reference must have evaluate(t) -> (R_d, omega_d, domega_d)")
    _check_options(sampling, disturbance, norm)
    if store not in ("full", "summary"):
        raise ValueError(f"store must be 'full' or 'summary', got {store!r}")
    R = validate_rotation(R0, "R0").copy()
    omega = validate_vectors(omega0, "omega0").copy()
    if R.ndim != 3 or omega.ndim != 2 or R.shape[0] != omega.shape[0]:
        raise ValueError(f"R0 must be (N, 3, 3) and omega0 (N, 3) with the same N; got {R.shape}, {omega.shape}")
    N = R.shape[0]
    if isinstance(controller, (list, tuple)):
        if len(controller) != N:
            raise ValueError(f"controller list has {len(controller)} entries for {N} trajectories")
        mix = _ControllerMix(list(controller))
        names = [c.name for c in controller]
        controller = mix if len(mix.controllers) > 1 else mix.controllers[0]
    elif isinstance(controller, Controller):
        names = [controller.name] * N
    else:
        raise TypeError("controller must be a homatt Controller or a list of them (one per trajectory)")
    mixed = isinstance(controller, _ControllerMix)
    noises = _per_trajectory(noise, N, MeasurementNoise, "noise")
    perturbations = _per_trajectory(perturbation, N, RatePerturbation, "perturbation")
    dt = _positive(dt, "dt")
    t_final = _positive(t_final, "t_final")
    period = dt if control_period is None else _positive(control_period, "control_period")
    per_control = int(round(period / dt))
    if per_control < 1 or abs(per_control * dt - period) > 1e-9 * period:
        raise ValueError(f"control_period = {period} must be a whole multiple of dt = {dt}")
    n_steps = int(round(t_final / dt))
    if abs(n_steps * dt - t_final) > 1e-9 * t_final:
        raise ValueError(f"t_final = {t_final} must be a whole multiple of dt = {dt}")
    if not isinstance(record_every, int) or record_every < 1:
        raise ValueError("record_every must be an integer >= 1")
    if stop_tolerance is not None:
        stop_tolerance = _positive(stop_tolerance, "stop_tolerance")
    J = validate_inertia(inertia)
    if J.ndim == 3 and J.shape[0] != N:
        raise ValueError(f"inertia has {J.shape[0]} matrices for {N} trajectories")
    body = RigidBody(J)
    tracker = AttitudeTracker(
        controller, J if controller_inertia is None else controller_inertia, reference, torque_limit
    )
    if norm is None:
        norm = controller.norm
    seeds = list(range(N)) if seeds is None else list(seeds)
    if len(seeds) != N:
        raise ValueError(f"seeds has {len(seeds)} entries for {N} trajectories")

    # reference on the half-step grid (RK4 nodes), evaluated once
    half_times = np.arange(2 * n_steps + 1) * (0.5 * dt)
    R_d, w_d, dw_d = reference.evaluate(half_times)
    n_controls = (n_steps + per_control - 1) // per_control + 1
    draws, gain_acc, gain_torque = _disturbance_tables(noises, perturbations, seeds, n_controls)
    has_acc = bool(np.any(gain_acc))
    has_torque = bool(np.any(gain_torque))

    compiled = (
        _kernels.AVAILABLE and store == "summary" and sampling == "zoh" and draws is None
        and not has_acc and not has_torque and disturbance is None and not mixed
        and controller_inertia is None and (norm is None or getattr(norm, "numba_tables", None) is not None)
    )
    params = controller.numba_params() if compiled else None
    if params is not None:
        summary = _simulate_compiled(
            params, R, omega, body, R_d, w_d, dw_d, dt, n_steps, per_control, tracker, norm,
            stop_tolerance, progress,
        )
        settings = _settings(controller, dt, period, sampling, disturbance, tracker, t_final)
        settings["engine"] = "numba"
        return BatchResult(summary=summary, trajectories=[], settings=settings)

    need_attitude = sampling == "stage" or disturbance is not None
    per_body_J = J.ndim == 3

    def Jc(rows):
        """The torque law's inertia for these rows (None: the tracker's own, shared by all)."""
        return tracker.inertia[rows] if tracker.inertia.ndim == 3 else None
    stage_weights = (1.0, 2.0, 2.0, 1.0)

    def measured(Rs, ws, rows, j):
        if draws is None:
            return Rs, ws
        d = draws[rows, j]
        return exp(d[:, :3]) @ Rs, ws + d[:, 3:]

    full = store == "full"
    # The monitored norm is needed every step only for the summaries' per-step checks; a full
    # run evaluates it afterwards on all recorded samples in one batched call (much cheaper).
    monitor_each_step = norm is not None and not full

    def xi_norm_of(xi):
        if not monitor_each_step:
            return np.full(xi.shape[:-1], np.nan)
        return norm.solve(xi, projection=False)[1]

    # recording
    rec_idx = list(range(0, n_steps + 1, record_every))
    if rec_idx[-1] != n_steps:
        rec_idx.append(n_steps)
    n_rec = len(rec_idx)
    if full:
        rec = {
            "R": np.empty((n_rec, N, 3, 3)), "omega": np.empty((n_rec, N, 3)),
            "xi": np.empty((n_rec, N, 6)), "torque": np.empty((n_rec, N, 3)),
            "V": np.empty((n_rec, N)), "E": np.empty((n_rec, N)),
        }
    jumps: list[list[Jump]] = [[] for _ in range(N)]
    energy = np.zeros(N)
    xi = tracking_error_unchecked(R, omega, R_d[0], w_d[0])
    V = xi_norm_of(xi)
    initial_norm = V.copy()
    max_increase = np.zeros(N)
    jump_count = np.zeros(N, dtype=np.int64)
    max_jump_ratio = np.zeros(N)
    converged_time = np.full(N, np.inf)
    final_time = np.full(N, n_steps * dt)
    active = np.ones(N, dtype=bool)
    if stop_tolerance is not None:
        now = np.linalg.norm(xi, axis=1) < stop_tolerance
        converged_time[now] = 0.0
        final_time[now] = 0.0
        active &= ~now
    M_hold = np.zeros((N, 3))
    next_rec = 0

    def record(slot, M_now):
        rec["R"][slot], rec["omega"][slot], rec["xi"][slot] = R, omega, xi
        rec["torque"][slot], rec["V"][slot], rec["E"][slot] = M_now, V, energy

    report_every = max(1, n_steps // 100)
    for k in range(n_steps):
        if progress is not None and k % report_every == 0:
            progress(k, n_steps)
        rows = np.flatnonzero(active) if stop_tolerance is not None else slice(None)
        if stop_tolerance is not None and rows.size == 0:
            break
        t = k * dt
        ih = 2 * k
        if mixed:
            controller.rows = rows
        Ra, wa = R[rows], omega[rows]
        Ja = body.inertia[rows] if per_body_J else body.inertia
        Jia = body.inertia_inv[rows] if per_body_J else body.inertia_inv
        if k % per_control == 0:
            j = k // per_control
            Rm, wm = measured(Ra, wa, rows, j)
            if sampling == "zoh":
                M_hold[rows] = tracker.torque_unchecked(Rm, wm, R_d[ih], w_d[ih], dw_d[ih], Jc(rows)).torque
            noise_now = None if draws is None else draws[rows, j]
        if full and rec_idx[next_rec] == k:
            if sampling == "stage":  # torque at the sample itself
                Rm0, wm0 = measured(Ra, wa, rows, k // per_control)
                M_hold[rows] = tracker.torque_unchecked(Rm0, wm0, R_d[ih], w_d[ih], dw_d[ih], Jc(rows)).torque
            record(next_rec, M_hold)
            next_rec += 1
        Mz = M_hold[rows]
        Ga = gain_acc[rows] if has_acc else None
        Gt = gain_torque[rows] if has_torque else None

        def acceleration(ts, Rs, ws, stage, Mz=Mz, ih=ih, noise_now=noise_now, Ja=Ja, Jia=Jia, Ga=Ga, Gt=Gt,
                         rows=rows):
            idx = ih + _STAGE_OFFSET[stage]
            if sampling == "stage":
                if noise_now is None:
                    Rms, wms = Rs, ws
                else:
                    Rms, wms = exp(noise_now[:, :3]) @ Rs, ws + noise_now[:, 3:]
                Ms = tracker.torque_unchecked(Rms, wms, R_d[idx], w_d[idx], dw_d[idx], Jc(rows)).torque
            else:
                Ms = Mz
            applied = Ms
            if Gt is not None:
                applied = applied + np.einsum("nij,nj->ni", Gt, ws)
            if disturbance is not None:
                applied = applied + np.asarray(disturbance.function(ts, Rs, ws), dtype=np.float64)
            acc = euler_acceleration(Ja, Jia, ws, applied)
            if Ga is not None:
                # delta_2 adds gain @ omega to d omega_e/dt = R_d (... + d omega/dt): body frame R_d^T
                acc = acc + np.einsum("ji,nj->ni", R_d[idx], np.einsum("nij,nj->ni", Ga, ws))
            return acc, Ms

        R_new, w_new, stage_M = rkmk4_step(Ra, wa, t, dt, acceleration, need_attitude)
        if not (np.all(np.isfinite(w_new)) and np.all(np.isfinite(R_new))):
            bad = np.flatnonzero(~(np.isfinite(w_new).all(-1) & np.isfinite(R_new).all((-1, -2))))
            which = (np.arange(N)[rows])[bad[0]]
            raise SimulationDivergedError(
                f"the closed loop diverged: state non-finite at t = {t + dt:.6g} s in trajectory "
                f"{which} (omega before the step: {omega[which].tolist()})"
            )
        if sampling == "zoh":
            energy[rows] += dt * np.einsum("...i,...i->...", Mz, Mz)
        else:
            energy[rows] += (dt / 6.0) * sum(w * np.einsum("...i,...i->...", m, m) for w, m in zip(stage_weights, stage_M))
        R[rows], omega[rows] = R_new, w_new
        xi_prev = xi[rows]
        xi_new = tracking_error_unchecked(R_new, w_new, R_d[ih + 2], w_d[ih + 2])
        V_prev = V[rows]
        V_new = xi_norm_of(xi_new)
        flipped = log_sign_flipped(xi_prev[:, :3], xi_new[:, :3])
        if np.any(flipped):
            for b in np.flatnonzero(flipped):
                i = int(np.arange(N)[rows][b])
                jumps[i].append(Jump(float((k + 1) * dt), xi_prev[b].copy(), xi_new[b].copy(), float(V_prev[b]), float(V_new[b])))
                jump_count[i] += 1
                if V_prev[b] > 0:
                    max_jump_ratio[i] = max(max_jump_ratio[i], V_new[b] / V_prev[b])
        with np.errstate(invalid="ignore", divide="ignore"):
            inc = np.where(V_prev > 0, (V_new - V_prev) / V_prev, 0.0)
        max_increase[rows] = np.maximum(max_increase[rows], np.nan_to_num(inc, nan=0.0))
        xi[rows], V[rows] = xi_new, V_new
        if stop_tolerance is not None:
            done = np.linalg.norm(xi_new, axis=1) < stop_tolerance
            if np.any(done):
                idx_done = np.arange(N)[rows][done]
                converged_time[idx_done] = (k + 1) * dt  # as the compiled loop: no t + dt rounding drift
                final_time[idx_done] = (k + 1) * dt
                active[idx_done] = False
    if progress is not None:
        progress(n_steps, n_steps)
    if full:
        if mixed:
            controller.rows = slice(None)
        # last sample: the torque the controller would apply at t_final
        Rm, wm = measured(R, omega, slice(None), min(n_steps // per_control, n_controls - 1))
        M_last = tracker.torque_unchecked(Rm, wm, R_d[-1], w_d[-1], dw_d[-1]).torque
        while next_rec < n_rec:
            record(next_rec, M_last)
            next_rec += 1

    settings = _settings(controller, dt, period, sampling, disturbance, tracker, t_final)
    settings["engine"] = "numpy"
    summary = BatchSummary(
        converged_time=converged_time, final_xi=xi.copy(), final_time=final_time,
        max_norm_increase=max_increase, jump_count=jump_count, max_jump_ratio=max_jump_ratio,
        initial_norm=initial_norm, energy_sq=energy.copy(),
    )
    trajectories = []
    if full:
        per_run = [dict(settings, controller=names[i], seed=seeds[i], noise=_describe(noises[i]),
                        perturbation=_describe(perturbations[i])) for i in range(N)]
        trajectories = _full_trajectories(rec, np.array(rec_idx), dt, R_d, w_d, jumps, norm, record_every,
                                          summary, per_run)
    return BatchResult(summary=summary, trajectories=trajectories, settings=settings)
