"""Guarantees of a Theorem 3 / Corollary 2 design over a vehicle's initial set (the invariance,
torque and settling bounds of ``docs/design.md``), and the specs they are stated for.

``||xi||_d`` never increases along the closed loop (jumps included), so a state starting in
``S0 = {|theta_e| <= a, |omega_e| <= b}`` stays in ``{||xi||_d <= r0}``, ``r0 = max_{S0} ||xi||_d``
(:func:`initial_level`); on that set eq. (20) and eq. (23) are bounded in closed
form (:func:`set_guarantee`).  Floating point here; :mod:`homatt.design.certificate` checks the same
inequalities in interval arithmetic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import replace as _replace

import numpy as np

from .._checks import as_float_array, number_in, positive_number, real_number, validate_inertia
from .._jit import jit
from ..so3 import hat
from .theorem3 import AttitudeDesign, FixedTimeDesign

__all__ = ["VehicleSpecs", "SetGuarantee", "initial_level", "sphere_constants", "gyroscopic_coefficients",
           "torque_terms", "reference_coefficients", "decay_bound", "settling_bound", "set_guarantee"]


def _inertia_from(value) -> np.ndarray:
    arr = as_float_array(value, "inertia")
    if arr.shape == (3,):
        if not np.isfinite(arr).all() or (arr <= 0).any():
            raise ValueError(f"inertia: the 3 principal moments must be finite and > 0, got {arr.tolist()}")
        arr = np.diag(arr)
    elif arr.shape == (9,):
        arr = arr.reshape(3, 3)
    if arr.shape != (3, 3):
        raise ValueError(f"inertia must be 3 moments, 9 numbers or a 3x3 matrix, got shape {arr.shape}")
    J = validate_inertia(arr, "inertia")
    lam = np.linalg.eigvalsh(J)
    if lam[0] < SPEC_RANGE[0] or lam[-1] > SPEC_RANGE[1]:
        raise ValueError(f"inertia: principal moments must lie within [{SPEC_RANGE[0]:g}, {SPEC_RANGE[1]:g}] kg m^2, "
                         f"got [{lam[0]:.3g}, {lam[-1]:.3g}]")
    return J


SPEC_RANGE = (1e-12, 1e12)  # inertias [kg m^2] and torque limits [N m] a vehicle can have; past them the bounds overflow
MAX_RATE = 1e3  # rad/s, for the initial set and the reference bounds


def _per_axis(value, name: str) -> np.ndarray:
    arr = as_float_array(value, name, copy=True)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.isfinite(arr).all() or (arr <= 0).any():
        raise ValueError(f"{name} must be one number or 3 (per body axis), finite and > 0, got {arr.tolist()}")
    if arr.min() < SPEC_RANGE[0] or arr.max() > SPEC_RANGE[1]:
        raise ValueError(f"{name} must lie within [{SPEC_RANGE[0]:g}, {SPEC_RANGE[1]:g}], got {arr.tolist()}")
    return arr


#: what a piecewise-polynomial reference profile states (an eigenaxis bang-bang slew)
PROFILE_KEYS = ("axis", "angle", "acceleration", "start_rate", "switch", "duration")


def _profile_from(value) -> dict:
    """A reference profile's numbers, checked: ``axis`` 3 finite numbers, the others finite."""
    if not isinstance(value, dict):
        raise ValueError(f"reference_profile must be a dict with {', '.join(PROFILE_KEYS)}, got {type(value).__name__}")
    missing = [k for k in PROFILE_KEYS if k not in value]
    unknown = sorted(set(value) - set(PROFILE_KEYS))
    if missing or unknown:
        raise ValueError(f"reference_profile: {'missing ' + ', '.join(missing) if missing else ''}"
                         f"{'; ' if missing and unknown else ''}{'unknown ' + ', '.join(unknown) if unknown else ''}")
    axis = as_float_array(value["axis"], "reference_profile.axis", copy=True).reshape(-1)
    if axis.shape != (3,) or not np.isfinite(axis).all():
        raise ValueError(f"reference_profile.axis must be 3 finite numbers, got {value['axis']!r}")
    out = {"axis": axis.tolist()}
    for k in PROFILE_KEYS[1:]:
        out[k] = real_number(value[k], f"reference_profile.{k}")
    return out


@dataclass(frozen=True)
class VehicleSpecs:
    """What a user knows about the vehicle and the manoeuvre (SI units, angles in radians).

    ``inertia`` (3 moments or 3x3, kg m^2), ``torque_limit`` (N m, one number or per body axis),
    the initial set ``|theta_e(0)| <= max_angle`` (<= pi) and ``|omega_e(0)| <= max_rate`` (rad/s),
    reference bounds ``|omega_d| <= reference_rate`` and ``|d omega_d/dt| <= reference_acceleration``
    in any direction (0 and 0: pointing or a rest-to-rest slew), the controller's ``control_period``
    (s) and the share of the limit kept for the sampled loop (``torque_margin``).

    ``reference_windows`` ``(m, 8)``: a known reference, from :meth:`with_reference`: rows
    ``[t_start, t_end, |c|_max (3), |g|_max (3)]`` with the feed-forward coefficients of
    :func:`reference_coefficients` maximised over the reference's samples in each time window.
    The torque bound then pairs each window with the error bound at its start (the homogeneous
    norm decays by Theorem 3's inequality), much tighter than the worst direction of W and A; it
    holds at the samples, over ``[0, t_end of the last window]``, which must cover the settling time.
    """

    inertia: np.ndarray
    torque_limit: np.ndarray
    max_angle: float
    max_rate: float = 0.0
    reference_rate: float = 0.0
    reference_acceleration: float = 0.0
    control_period: float = 1e-3
    torque_margin: float = 0.05
    reference_windows: np.ndarray | None = None
    reference_profile: dict | None = None

    def __post_init__(self):
        object.__setattr__(self, "inertia", _inertia_from(self.inertia))
        object.__setattr__(self, "torque_limit", _per_axis(self.torque_limit, "torque_limit"))
        object.__setattr__(self, "max_angle", number_in(self.max_angle, "max_angle", 0.0, math.pi))
        for name in ("max_rate", "reference_rate", "reference_acceleration"):
            v = real_number(getattr(self, name), name)
            if not 0.0 <= v <= (MAX_RATE if name != "reference_acceleration" else MAX_RATE ** 2):
                raise ValueError(f"{name} must lie within [0, {MAX_RATE if name != 'reference_acceleration' else MAX_RATE ** 2:g}], "
                                 f"got {v:g}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "control_period", positive_number(self.control_period, "control_period"))
        m = real_number(self.torque_margin, "torque_margin")
        if not 0.0 <= m < 1.0:
            raise ValueError(f"torque_margin must lie in [0, 1), got {m:g}")
        object.__setattr__(self, "torque_margin", m)
        if self.reference_windows is not None:
            win = as_float_array(self.reference_windows, "reference_windows", copy=True)
            if win.ndim != 2 or win.shape[1] != 8 or len(win) == 0 or not np.isfinite(win).all() \
                    or (win[:, 2:] < 0).any() or (win[:, 1] < win[:, 0]).any() or win[0, 0] != 0.0:
                raise ValueError(f"reference_windows must be finite rows [t_start, t_end, |c| (3), |g| (3)] "
                                 f"from t = 0, shape (m, 8), got {win.shape}")
            win.setflags(write=False)
            object.__setattr__(self, "reference_windows", win)
        if self.reference_profile is not None:
            object.__setattr__(self, "reference_profile", _profile_from(self.reference_profile))
            if self.reference_windows is None:
                raise ValueError("reference_profile needs the reference_windows sampled from it (with_reference)")
        if self.max_angle == 0.0 and self.max_rate == 0.0:
            raise ValueError("the initial set is a single point (max_angle = max_rate = 0): nothing to design for")
        for arr in (self.inertia, self.torque_limit):
            arr.setflags(write=False)

    @property
    def time_optimal_bound(self) -> float:
        """A lower bound on the settling time of *any* controller within ``torque_limit`` over the
        initial set, for pointing (no reference motion; else 0): ``2 sqrt(max_angle lambda_min(J) / |tau|)``.

        Why: ``d|theta_e|/dt = theta_e^T omega_e / |theta_e|`` (``J_r^{-1}(theta) theta = theta``), so
        ``||theta_e|'| <= |omega|``; the kinetic energy ``E`` has ``E' = omega^T u`` (the gyroscopic
        term does no work), so ``|(sqrt E)'| <= |tau| / sqrt(2 lambda_min)`` and ``|omega(t)| <=
        (|tau| / lambda_min) min(t, T - t)`` from rest at 0 to rest at T; the rotation
        ``max_angle`` (a point of the set, at rest) then needs ``T^2 |tau| / (4 lambda_min) >= max_angle``.
        ``|tau|`` is the Euclidean norm of the per-axis limits, so the bound is below the true minimum."""
        if self.reference_windows is not None or self.reference_rate > 0.0 or self.reference_acceleration > 0.0:
            return 0.0
        lam = float(np.linalg.eigvalsh(self.inertia)[0])
        return 2.0 * math.sqrt(self.max_angle * lam / float(np.linalg.norm(self.torque_limit)))

    @property
    def inertia_constants(self) -> tuple[np.ndarray, np.ndarray]:
        """``(|J_i|, q_i)``: the norms of J's rows and :func:`gyroscopic_coefficients`."""
        if "_inertia_constants" not in self.__dict__:
            object.__setattr__(self, "_inertia_constants",
                               (np.linalg.norm(self.inertia, axis=1), gyroscopic_coefficients(self.inertia)))
        return self.__dict__["_inertia_constants"]

    @property
    def windows(self) -> np.ndarray:
        """The reference's windows, or for bounds only one window over all time with
        ``|c_i| <= |J_i| A + q_i W^2`` and ``|g_i| <= |J_i| W + 2 q_i W``."""
        if self.reference_windows is not None:
            return self.reference_windows
        rows, q = self.inertia_constants
        W, A = self.reference_rate, self.reference_acceleration
        return np.concatenate([[0.0, math.inf], rows * A + q * W * W, rows * W + 2.0 * q * W])[None, :]

    @property
    def horizon(self) -> float:
        """The time the reference is known for (inf for bounds only)."""
        return float(self.windows[-1, 1])

    @property
    def design_limit(self) -> np.ndarray:
        """The per-axis torque the continuous-time bound must fit: ``(1 - torque_margin) limit``."""
        return (1.0 - self.torque_margin) * self.torque_limit

    def as_dict(self) -> dict:
        """The specs as JSON-ready data."""
        return {"inertia": self.inertia.tolist(), "torque_limit": self.torque_limit.tolist(),
                "max_angle": self.max_angle, "max_rate": self.max_rate, "reference_rate": self.reference_rate,
                "reference_acceleration": self.reference_acceleration, "control_period": self.control_period,
                "torque_margin": self.torque_margin,
                "reference_windows": None if self.reference_windows is None else self.reference_windows.tolist(),
                "reference_profile": None if self.reference_profile is None else dict(self.reference_profile)}

    def with_reference(self, reference, horizon: float, dt: float = 1e-3, windows: int = 200) -> "VehicleSpecs":
        """These specs with ``reference`` (anything with ``evaluate(t)``) sampled on ``[0, horizon]``
        every ``dt`` and at its ``breakpoints`` (if it has them: the instants where its acceleration
        jumps; each with the float just before it, its left limit), summarised in ``windows`` time windows (``reference_windows``).  The maxima are the
        samples'; they bound the reference between samples where its coefficients are monotone between
        them, as for :class:`~homatt.loop.trajectories.EigenaxisSlew`."""
        horizon = positive_number(horizon, "horizon")
        dt = positive_number(dt, "dt")
        n = int(math.ceil(horizon / dt)) + 1
        t = np.linspace(0.0, horizon, n)
        # instants where the reference's acceleration jumps (its ``breakpoints``) are samples too, and
        # the float just before each (the left limit; a reference evaluates a jump's instant on its
        # right), so a window's maxima see both sides of the jump
        extra = [x for b in getattr(reference, "breakpoints", ()) if 0.0 < float(b) <= horizon
                 for x in (float(np.nextafter(float(b), -math.inf)), float(b))]
        if extra:
            t = np.unique(np.concatenate([t, extra]))
            n = len(t)
        _, w_d, dw_d = reference.evaluate(t)
        w_d, dw_d = np.asarray(w_d, dtype=float), np.asarray(dw_d, dtype=float)
        if not (np.isfinite(w_d).all() and np.isfinite(dw_d).all()):
            raise ValueError("reference: omega_d or domega_d is not finite on [0, horizon]")
        c, g = reference_coefficients(self.inertia, np.hstack([w_d, dw_d]))
        edges = np.unique(np.linspace(0, n - 1, min(windows, n - 1) + 1).round().astype(np.int64))
        rows = []
        for k0, k1 in zip(edges[:-1], edges[1:]):
            sl = slice(k0, k1 + 1)  # both ends: each sample belongs to the window that starts before it
            # floating-point maxima, raised by 1e-12 relative: upper bounds of the exact values at the samples
            rows.append(np.concatenate([[t[k0], t[k1]], c[sl].max(axis=0) * (1 + 1e-12) + 1e-300,
                                        g[sl].max(axis=0) * (1 + 1e-12) + 1e-300]))
        parameters = getattr(reference, "profile_parameters", None)
        return _replace(self, reference_windows=np.array(rows), reference_rate=float(np.linalg.norm(w_d, axis=1).max()),
                        reference_acceleration=float(np.linalg.norm(dw_d, axis=1).max()),
                        reference_profile=parameters() if callable(parameters) else None)

    @classmethod
    def from_dict(cls, d: dict) -> "VehicleSpecs":
        """The specs from the dict :meth:`as_dict` wrote (a saved design's ``"specs"``); the first
        three keys are required, the others take their defaults."""
        keys = ("inertia", "torque_limit", "max_angle", "max_rate", "reference_rate", "reference_acceleration",
                "control_period", "torque_margin", "reference_windows", "reference_profile")
        missing = [k for k in keys[:3] if k not in d]
        if missing:
            raise ValueError(f"specs: missing {', '.join(missing)}")
        return cls(**{k: d[k] for k in keys if k in d})


#: Newton's iteration for the level stops when a step falls below this many ulp of the root
_LEVEL_ULP = 4.0 * float(np.finfo(np.float64).eps)


@jit
def level_log(mu, lam_inv, eps, a, b):
    """``s = ln r0`` of :func:`initial_level` (``-inf`` for ``a = b = 0``).

    ``f(s) = a^2 e^{-2(1-mu)s} + 2 eps a b e^{-(2-mu)s} + b^2 lam_inv e^{-2s} - 1`` is convex and
    decreasing.  Newton's method from the left end of the bracket, ``lo = max_i ln(c_i)/k_i``
    (each term alone is 1 there, so ``f(lo) >= 0``), therefore climbs monotonically to the root
    without overshooting and converges quadratically; it stops when a step falls below 4 ulp of
    the root or ``f`` reaches 0 (100 steps at most; a few from ``lo``, whose distance to the root is
    at most ``ln 3 / min_i k_i``).  One term alone: its root ``lo`` itself."""
    c0 = a * a
    k0 = 2.0 * (1.0 - mu)
    c1 = 2.0 * eps * a * b
    k1 = 2.0 - mu
    c2 = b * b * lam_inv
    k2 = 2.0
    terms = 0
    lo = -math.inf
    if c0 > 0.0:
        terms += 1
        lo = max(lo, math.log(c0) / k0)
    if c1 > 0.0:
        terms += 1
        lo = max(lo, math.log(c1) / k1)
    if c2 > 0.0:
        terms += 1
        lo = max(lo, math.log(c2) / k2)
    if terms <= 1:
        return lo
    s = lo
    for _ in range(100):
        f = -1.0
        df = 0.0
        if c0 > 0.0:
            e = c0 * math.exp(-k0 * s)
            f += e
            df -= k0 * e
        if c1 > 0.0:
            e = c1 * math.exp(-k1 * s)
            f += e
            df -= k1 * e
        if c2 > 0.0:
            e = c2 * math.exp(-k2 * s)
            f += e
            df -= k2 * e
        if f <= 0.0:
            break
        step = -f / df
        s += step
        if step <= _LEVEL_ULP * max(1.0, abs(s)):
            break
    return s


@jit
def level_value(mu, lam_inv, eps, a, b):
    """``r0 = e^s`` of :func:`level_log` (0 for ``a = b = 0``)."""
    s = level_log(mu, lam_inv, eps, a, b)
    return 0.0 if s == -math.inf else math.exp(s)


@jit
def switched_level_value(mu, mu1, lam_inv, eps, a, b):
    """``(r0, degree)``: Theorem 3's level with degree ``mu`` (``mu1 = NaN``), or Corollary 2's
    switched norm's (``mu1`` the outer degree, ``mu`` the inner): the outer norm's level, at least
    1, where the set reaches outside ``xi^T P xi = 1`` (``a^2 + 2 eps a b + b^2 lam_inv > 1``, the
    largest ``xi^T P xi`` over it), else the inner norm's (at most 1)."""
    if mu1 == mu1 and a * a + 2.0 * eps * a * b + b * b * lam_inv > 1.0:
        return max(1.0, level_value(mu1, lam_inv, eps, a, b)), mu1
    return level_value(mu, lam_inv, eps, a, b), mu


def initial_level(mu: float, lam_max_K1_inv: float, eps: float, a: float, b: float) -> float:
    """``r0 = max ||xi||_d`` over ``{|theta_e| <= a, |omega_e| <= b}`` for Theorem 3's norm.

    ``r0 = e^s`` with ``s`` the root of ``a^2 e^{-2(1-mu)s} + 2 eps a b e^{-(2-mu)s} + b^2
    lambda_max(K1^{-1}) e^{-2s} = 1`` (:func:`level_log`; each term decreases in s, so the root is
    unique).  0 for ``a = b = 0``.  ``mu < 1`` (every exponent then decreases), ``lam_max_K1_inv >
    0``, ``eps``, ``a``, ``b >= 0``, all finite; anything else is a ``ValueError`` naming it."""
    mu = number_in(mu, "mu", -math.inf, 1.0, lower_open=True, upper_open=True)
    lam_inv = positive_number(lam_max_K1_inv, "lam_max_K1_inv")
    eps, a, b = (number_in(v, name, 0.0, math.inf, upper_open=True) for v, name in ((eps, "eps"), (a, "a"), (b, "b")))
    return level_value(mu, lam_inv, eps, a, b)


def sphere_constants(K: np.ndarray, P: np.ndarray) -> tuple[float, float]:
    """``(sigma, w)``: ``max |K z|`` and ``max |z_omega|`` over ``z^T P z = 1``."""
    Pinv = np.linalg.inv(P)
    sigma = math.sqrt(max(np.linalg.eigvalsh(K @ Pinv @ K.T)[-1], 0.0))
    w = math.sqrt(max(np.linalg.eigvalsh(0.5 * (Pinv[3:, 3:] + Pinv[3:, 3:].T))[-1], 0.0))
    return sigma, w


def gyroscopic_coefficients(J: np.ndarray) -> np.ndarray:
    """``q_i = max_{|w| = 1} |e_i . (w x J w)| = max |eig(sym(hat(e_i) J))|`` per body axis."""
    q = np.empty(3)
    for i in range(3):
        A = hat(np.eye(3)[i]) @ J
        q[i] = np.abs(np.linalg.eigvalsh(0.5 * (A + A.T))).max()
    return q


@dataclass(frozen=True)
class SetGuarantee:
    """What Theorem 3 guarantees for a design over a vehicle's initial set (continuous-time loop).

    ``level`` (r0, the largest ``||xi||_d`` on the set; the switched norm for u_fxt),
    ``settling_time_bound`` (s, for every initial error of the set), ``u_bound`` (rad/s^2, ``|u|``)
    and ``rate_error_bound`` (rad/s, ``|omega_e|``) at t = 0, ``torque_bound`` (N m, per body axis)
    and its ``torque_terms`` (control, reference and gyroscopic parts in the deciding window),
    ``within_limit`` (the bound fits the design limit and, for a known reference, its horizon
    covers the settling time).
    """

    level: float
    settling_time_bound: float
    u_bound: float
    rate_error_bound: float
    torque_bound: np.ndarray
    torque_terms: dict
    within_limit: bool
    uniform_settling_time_bound: float | None = None

    def as_dict(self) -> dict:
        """The guarantee as JSON-ready data."""
        out = {"level": self.level, "settling_time_bound": self.settling_time_bound, "u_bound": self.u_bound,
               "rate_error_bound": self.rate_error_bound, "torque_bound": self.torque_bound.tolist(),
               "torque_terms": {k: list(map(float, v)) for k, v in self.torque_terms.items()},
               "within_limit": self.within_limit}
        if self.uniform_settling_time_bound is not None:
            out["uniform_settling_time_bound"] = self.uniform_settling_time_bound
        return out


def reference_coefficients(J: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(|c|, |g|)``, each ``(n, 3)``: with ``v = R_d^T omega_e`` the feed-forward part of eq.
    (23), ``F = -J (omega_d x v) + J domega_d + (omega_d + v) x J (omega_d + v)``, is
    ``c + G v + v x J v`` with ``c = omega_d x J omega_d + J domega_d`` and
    ``G = hat(omega_d) J - J hat(omega_d) - hat(J omega_d)``; ``|g_i|`` is the norm of G's row i."""
    w, dw = samples[:, :3], samples[:, 3:]
    Jw = w @ J.T
    c = np.cross(w, Jw) + dw @ J.T
    G = hat(w) @ J - J @ hat(w) - hat(Jw)
    return np.abs(c), np.linalg.norm(G, axis=2)


@jit
def settling_value(r0, mu, rho, mu1, rho1):
    """:func:`settling_bound` with ``mu1 = NaN`` for Theorem 3 alone."""
    if mu >= 0:
        return math.inf
    if mu1 == mu1 and r0 > 1.0:
        return (1.0 - r0 ** (-mu1)) / (mu1 * rho1) + 1.0 / (-mu * rho)
    return r0 ** (-mu) / (-mu * rho)


def settling_bound(r0: float, mu: float, rho: float, mu1: float | None = None, rho1: float | None = None) -> float:
    """Time for ``||xi||_d`` to reach 0 from ``r0`` by ``dV/dt <= -rho V^(1+mu)`` (Theorem 3):
    ``r0^-mu/(-mu rho)`` (inf for mu >= 0); Corollary 2 (``mu1``, ``rho1`` given) from r0 > 1: the
    outer degree to the unit sphere, ``(1 - r0^-mu1)/(mu1 rho1)``, then ``1/(-mu rho)``."""
    return settling_value(float(r0), float(mu), float(rho), math.nan if mu1 is None else float(mu1),
                          math.nan if rho1 is None else float(rho1))


@jit
def decay_value(t, r0, mu, rho, mu1, rho1):
    """``(V(t), degree)`` of :func:`decay_bound` at one time (``mu1 = NaN``: Theorem 3 alone)."""
    if mu1 == mu1 and r0 > 1.0:
        t1 = (1.0 - r0 ** (-mu1)) / (mu1 * rho1)
        if t < t1:
            return (r0 ** (-mu1) + mu1 * rho1 * t) ** (-1.0 / mu1), mu1
        return max(0.0, 1.0 + mu * rho * max(t - t1, 0.0)) ** (-1.0 / mu), mu
    if mu >= 0:
        return r0, mu
    return max(0.0, r0 ** (-mu) + mu * rho * t) ** (-1.0 / mu), mu


@jit
def decay_rows(t, r0, mu, rho, mu1, rho1, V, degree):
    """:func:`decay_value` at every time of ``t`` into ``V`` and ``degree``."""
    for k in range(t.shape[0]):
        V[k], degree[k] = decay_value(t[k], r0, mu, rho, mu1, rho1)


def decay_bound(t, r0: float, mu: float, rho: float, mu1: float | None = None, rho1: float | None = None):
    """``(V(t), degree)``: Theorem 3's bound on ``||xi(t)||_d`` from ``dV/dt <= -rho V^(1+mu)``,
    ``V(0) <= r0``: ``max(0, r0^-mu + mu rho t)^(-1/mu)`` (mu < 0).  Corollary 2 (``mu1``,
    ``rho1`` given, r0 > 1): the outer degree's ``(r0^-mu1 + mu1 rho1 t)^(-1/mu1)`` until V = 1 at
    ``t1 = (1 - r0^-mu1)/(mu1 rho1)``, then the inner degree from 1.  ``degree`` is the one acting
    (the exponent of ``|u| <= V^(1+degree) sigma``)."""
    t = np.asarray(t, dtype=float)
    flat = np.ascontiguousarray(t.reshape(-1))
    V, degree = np.empty(flat.shape), np.empty(flat.shape)
    decay_rows(flat, float(r0), float(mu), float(rho), math.nan if mu1 is None else float(mu1),
               math.nan if rho1 is None else float(rho1), V, degree)
    return V.reshape(t.shape), degree.reshape(t.shape)


#: rows of :func:`torque_parts_into`'s output: the per-axis total and its three parts
TORQUE_PARTS = ("total", "control", "reference", "gyroscopic")


@jit
def torque_parts_into(rows, q, win, sigma, w, V, degree, out):
    """``out (4, 3)``: per body axis the largest over the windows k of ``|J_i| sigma V_k^(1+deg_k)
    + |c_ki| + |g_ki| w V_k + q_i (w V_k)^2`` (row 0) and its control, reference and gyroscopic
    parts in that window (rows 1-3; the first window attaining the maximum)."""
    for i in range(3):
        best = -math.inf
        for k in range(win.shape[0]):
            u = sigma * V[k] ** (1.0 + degree[k])
            rate = w * V[k]
            control = rows[i] * u
            reference = win[k, 2 + i] + win[k, 5 + i] * rate
            gyroscopic = q[i] * (rate * rate)
            total = control + reference + gyroscopic
            if total > best or k == 0:
                best = total
                out[0, i], out[1, i], out[2, i], out[3, i] = total, control, reference, gyroscopic


def torque_terms(specs: "VehicleSpecs", sigma: float, w: float, V: np.ndarray, degree: np.ndarray):
    """Per-axis torque bound and its parts (module docstring) with ``V`` the norm bound at each
    reference window's start (decreasing in time, so a bound over the window):
    ``max_k |J_i| sigma V_k^(1+deg_k) + |c_ki| + |g_ki| w V_k + q_i (w V_k)^2``
    (:func:`torque_parts_into`)."""
    rows, q = specs.inertia_constants
    out = np.empty((4, 3))
    torque_parts_into(rows, q, np.array(specs.windows), float(sigma), float(w), np.ascontiguousarray(V, dtype=float),
                      np.ascontiguousarray(degree, dtype=float), out)
    return out[0].copy(), {name: out[k].copy() for k, name in enumerate(TORQUE_PARTS) if k}


def _switched_level(fx: FixedTimeDesign, a: float, b: float, lam_inv: float) -> tuple[float, float]:
    """``(R0, degree)`` for Corollary 2's switched norm (:func:`switched_level_value`)."""
    return switched_level_value(float(fx.mu2), float(fx.mu1), float(lam_inv), float(fx.epsilon), float(a), float(b))


def set_guarantee(design, specs: VehicleSpecs) -> SetGuarantee:
    """Theorem 3's (or Corollary 2's) guarantees of ``design`` over ``specs``' initial set.

    Works for any :class:`~homatt.design.AttitudeDesign` with ``mu < 0`` (finite time; for
    ``mu >= 0`` the settling bound is inf and the torque bound uses V <= r0) and any
    :class:`~homatt.design.FixedTimeDesign`: the paper's gains can be compared with a design
    from specs on the same set."""
    if not isinstance(specs, VehicleSpecs):
        raise TypeError(f"specs must be a VehicleSpecs, got {type(specs).__name__}")
    a, b = specs.max_angle, specs.max_rate
    t = specs.windows[:, 0]
    if isinstance(design, FixedTimeDesign):
        lam_inv = 1.0 / float(np.linalg.eigvalsh(design.inner.K1)[0])
        r0, degree = _switched_level(design, a, b, lam_inv)
        sigma, w = sphere_constants(design.K, design.P)
        r1, r2 = design.outer.rho, design.inner.rho
        T = settling_bound(r0, design.mu2, r2, design.mu1, r1)
        V, deg = decay_bound(t, r0, design.mu2, r2, design.mu1, r1)
        uniform = design.fixed_time_bound
    elif isinstance(design, AttitudeDesign):
        lam_inv = 1.0 / float(np.linalg.eigvalsh(design.K1)[0])
        r0, degree = initial_level(design.mu, lam_inv, design.epsilon, a, b), design.mu
        sigma, w = sphere_constants(design.K, design.P)
        T = settling_bound(r0, design.mu, design.rho)
        V, deg = decay_bound(t, r0, design.mu, design.rho)
        uniform = None
    else:
        raise TypeError(f"design must be an AttitudeDesign or a FixedTimeDesign, got {type(design).__name__}")
    torque, terms = torque_terms(specs, sigma, w, V, deg)
    within = bool((torque <= specs.design_limit).all()) and T <= specs.horizon
    torque.setflags(write=False)
    return SetGuarantee(r0, float(T), r0 ** (1.0 + degree) * sigma, r0 * w, torque, terms, within, uniform)
