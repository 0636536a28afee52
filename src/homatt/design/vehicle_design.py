"""A vehicle's controller from its specs: torque limit, initial set, reference bounds, settling time.

Everything here rests on three facts of Theorem 3 (``docs/design.md`` derives each):

1. **Invariance.**  ``V = ||xi||_d`` never increases along the closed loop, jumps at
   ``|theta_e| = pi`` included (Theorem 1's conditions (hybrid_condition_a/b) hold for every
   design of Theorem 3).  A state that starts in the initial set
   ``S0 = {|theta_e| <= a, |omega_e| <= b}`` therefore stays in the ellipsoid
   ``E(r0) = {||xi||_d <= r0} = d(ln r0) {xi^T P xi <= 1}`` with ``r0 = max_{S0} ||xi||_d``, and
   ``r0`` is the root of one scalar equation (:func:`initial_level`): with ``s = ln r``,
   ``max_{S0} xi^T d(-s)^T P d(-s) xi = a^2 e^{-2(1-mu)s} + 2 eps a b e^{-(2-mu)s}
   + b^2 lambda_max(K1^{-1}) e^{-2s}`` (Cauchy-Schwarz, attained by theta_e and omega_e
   along K1's weakest eigenvector), which decreases in ``s``.
2. **Torque.**  On ``E(r0)``, ``u_hom = r^{1+mu} K z`` with ``z^T P z = 1`` and ``r <= r0``, so
   ``|u| <= r0^{1+mu} sigma``, ``sigma^2 = lambda_max(K P^{-1} K^T)``, and
   ``|omega_e| <= r0 w``, ``w^2 = lambda_max((P^{-1})_{omega omega})``.  Eq. (23),
   ``M = J [R_d^T u - omega_d x omega + domega_d] + omega x J omega`` with
   ``omega = omega_d + R_d^T omega_e``, then gives per body axis i (R_d arbitrary)
   ``|M_i| <= |J_i| (|u| + W |omega_e| + A) + q_i (W + |omega_e|)^2``, with ``|J_i|`` the norm
   of J's row i and ``q_i = max |eig(sym(hat(e_i) J))|`` (``e_i . (w x J w) = -w^T hat(e_i) J w``).
3. **Time scaling.**  If ``xi(t)`` is a closed-loop solution for (K1, k2, eps), then
   ``(theta_e(lt), l omega_e(lt))`` is one for ``(l^2 K1, l k2, eps/l)``: the law, its norm
   (``P -> S P S``, ``S = diag(I, I/l)``), eps_mu, eps_tilde (both ``/l``) and rho-tilde
   (``l rho``) transform exactly.  A design shape (mu, damping ratio ``zeta = k2/(2 sqrt k1)``,
   eps as a fraction of its bound) fixes everything up to ``l``; the torque bound grows with
   ``l`` and the settling bound ``r0^{-mu}/(-mu rho)`` falls, so the largest ``l`` whose torque
   bound fits the limit is the fastest certified design of that shape.  The search runs over
   shapes.

The bounds are proven for the continuous-time loop of Theorem 3 (torque evaluated continuously,
no saturation active, no noise, no perturbation).  A sampled controller holds the torque for one
period: homatt keeps ``torque_margin`` of the limit for it; :mod:`homatt.studies.design_check`
simulates the sampled loop over the set, :mod:`homatt.studies.real_loop` the loop as flown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
import scipy.optimize

from .._checks import number_in, positive_number, real_number
from .._jit import jit
from ..errors import FileFormatError
from ..files import atomic_write_text, read_json, strict_json
from .._compat import moved_names
from .certificate import STATED_ROUNDING, certify_design
from .integral import INTEGRAL_KIND
from .real_loop import PracticalGuarantee
from .set_bounds import (
    SetGuarantee,
    VehicleSpecs,
    decay_rows,
    initial_level,
    set_guarantee,
    settling_value,
    sphere_constants,
    switched_level_value,
    torque_parts_into,
)
from .theorem3 import (FixedTimeDesign, controller_of, convergence_rate, design_attitude, design_fixed_time,
                       epsilon_bounds, gain_matrix)

__all__ = ["VehicleSpecs", "SetGuarantee", "VehicleDesign", "DesignInfeasibleError", "initial_level",
           "set_guarantee", "design_for_vehicle", "design_from_pd", "set_samples"]

#: check_by_simulation moved to homatt.studies.design_check (it runs the loop; the design layer
#: does not): the former path serves it with a FutureWarning until homatt 0.4
__getattr__ = moved_names(__name__, {"check_by_simulation": "homatt.studies.design_check"})

# the search keeps to finite-time degrees mu >= -1/3, whose held-torque floor (~h^(-1/mu), h^3 at
# mu = -1/3) stays far below the 1e-5 that "settled" means in homatt's checks: at mu = -1/2 the
# paper's body designed for 0.5 N m floors at 1.2e-5 with a 1 ms period (docs/design.md)
DEFAULT_DEGREES = (-1.0 / 3.0, -0.3, -0.25, -0.2, -0.15, -0.1)
DAMPING_RATIOS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5, 2.0, 3.0)
EPSILON_FRACTIONS = (0.2, 0.4, 0.6, 0.8, 0.9, 0.97)


#: what the certified guarantee covers, in words (the practical guarantee says its own)
APPLIES_TO = ("the continuous-time closed loop of Theorem 3 (exact inertia and measurements, no disturbance, "
              "torque evaluated continuously, no saturation active)")


class DesignInfeasibleError(ValueError):
    """The specs admit no certified design; the message names the spec and what is achievable."""


# ---------------------------------------------------------------------------------------------
# the time-scaling family and the search over shapes


@dataclass(frozen=True)
class _Shape:
    """A design up to time scaling: (mu or (mu1, mu2)), zeta, eps as a fraction of its bound."""

    mu: float
    zeta: float
    eps_fraction: float
    mu1: float | None = None  # set for Corollary 2 (u_fxt); mu is then mu2

    def base(self):
        """The shape's design at scale 1 (K1 = I, k2 = 2 zeta)."""
        k2 = 2.0 * self.zeta
        if self.mu1 is None:
            upper = min(epsilon_bounds(self.mu, np.eye(3), k2))
        else:
            upper = min(epsilon_bounds(self.mu1, np.eye(3), k2) + epsilon_bounds(self.mu, np.eye(3), k2)[:1])
        return k2, self.eps_fraction * upper

    def at(self, lam: float):
        """The design of the shape at time scale ``lam``: ``(lam^2 I, 2 zeta lam, eps/lam)``."""
        k2, eps = self.base()
        if self.mu1 is None:
            return design_attitude(self.mu, lam * lam, lam * k2, eps / lam)
        return design_fixed_time(self.mu1, self.mu, lam * lam, lam * k2, eps / lam)


class _FamilyRecord(NamedTuple):
    """A shape's scale-1 constants and the specs' bounds, as the compiled family kernels take them
    (``mu1 = rho1 = NaN`` for Theorem 3 alone): the initial set ``(a, b)``, the base ``eps``, the
    degrees and rates, the sphere constants ``(sigma, w)``, the inertia constants ``(|J_i|, q_i)``,
    the reference windows, the design limit and the reference's horizon."""

    a: float
    b: float
    eps: float
    mu: float
    mu1: float
    rho: float
    rho1: float
    sigma: float
    w: float
    rows: np.ndarray
    q: np.ndarray
    windows: np.ndarray
    limit: np.ndarray
    horizon: float


@jit
def _family_level(F, lam):
    """``(r0, degree)`` at time scale ``lam``: the level of ``(a, b / lam)`` with K1 = I at scale 1
    (:func:`~homatt.design.set_bounds.switched_level_value`)."""
    return switched_level_value(F.mu, F.mu1, 1.0, F.eps, F.a, F.b / lam)


@jit
def _family_settling_from(F, lam, r0):
    """Theorem 3's (Corollary 2's) settling bound at time scale ``lam`` (rates ~ lam) from its level."""
    return settling_value(r0, F.mu, lam * F.rho, F.mu1, lam * F.rho1)


@jit
def _family_settling(F, lam):
    """:func:`_family_settling_from` at the level of time scale ``lam``."""
    return _family_settling_from(F, lam, _family_level(F, lam)[0])


@jit
def _family_ratio(F, lam, V, degree, out):
    """Largest per-axis ratio of the torque bound to the design limit at time scale ``lam``
    (``|u|`` ~ lam^2, ``|omega_e|`` ~ lam; inf when the settling bound outlasts the horizon).
    ``V``, ``degree`` (windows,) and ``out`` (4, 3): scratch.  One level per scale, shared by the
    settling bound and the decay."""
    r0, _ = _family_level(F, lam)
    if _family_settling_from(F, lam, r0) > F.horizon:
        return math.inf
    decay_rows(F.windows[:, 0], r0, F.mu, lam * F.rho, F.mu1, lam * F.rho1, V, degree)
    torque_parts_into(F.rows, F.q, F.windows, lam * lam * F.sigma, lam * F.w, V, degree, out)
    worst = -math.inf
    for i in range(3):
        worst = max(worst, out[0, i] / F.limit[i])
    return worst


@jit
def _family_ratios(F, lams, V, degree, out, ratios):
    """:func:`_family_ratio` at every scale of ``lams`` into ``ratios``."""
    for j in range(lams.shape[0]):
        ratios[j] = _family_ratio(F, lams[j], V, degree, out)


@jit
def _family_last_fit(F, lo, hi, V, degree, out):
    """``e^lo`` after 60 bisections of ``[lo, hi]`` (in ``ln lam``), keeping ``lo`` where the torque
    ratio is at most 1: the largest scale that fits, from a grid scale that does and the next."""
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _family_ratio(F, math.exp(mid), V, degree, out) <= 1.0:
            lo = mid
        else:
            hi = mid
    return math.exp(lo)


class _ScaledFamily:
    """A shape's guarantee as a function of the time scale, from its scale-1 constants
    (``docs/design.md``: rho ~ lam, r0(lam) = r0_1(a, b/lam), ``|u|`` ~ lam^2, ``|omega_e|`` ~ lam);
    the evaluations are the compiled ``_family_*`` kernels on its :class:`_FamilyRecord`."""

    def __init__(self, shape: _Shape, specs: VehicleSpecs):
        self.shape, self.specs = shape, specs
        k2, eps = shape.base()
        self.k2, self.eps = k2, eps
        K = np.hstack([-np.eye(3), -k2 * np.eye(3)])
        P = np.block([[np.eye(3), eps * np.eye(3)], [eps * np.eye(3), np.eye(3)]])
        self.sigma, self.w = sphere_constants(K, P)
        self.rho = convergence_rate(shape.mu, np.eye(3), k2, eps)
        self.rho1 = math.nan if shape.mu1 is None else convergence_rate(shape.mu1, np.eye(3), k2, eps)
        rows, q = specs.inertia_constants
        self.record = _FamilyRecord(float(specs.max_angle), float(specs.max_rate), float(eps), float(shape.mu),
                                   math.nan if shape.mu1 is None else float(shape.mu1), float(self.rho),
                                   float(self.rho1), float(self.sigma), float(self.w), rows, q,
                                   np.array(specs.windows), np.array(specs.design_limit),  # copies: one (writable) type
                                   float(specs.horizon))
        n = len(self.record.windows)
        self._scratch = (np.empty(n), np.empty(n), np.empty((4, 3)))

    def torque_ratio(self, lam: float) -> float:
        """Largest per-axis ratio of the torque bound to the design limit (inf when the settling
        bound outlasts a known reference's horizon)."""
        return _family_ratio(self.record, float(lam), *self._scratch)

    def settling(self, lam: float) -> float:
        return _family_settling(self.record, float(lam))

    def _solve(self, g, target: float) -> float:
        """The lam in [1e-8, 1e8] where the monotone ``g`` crosses ``target`` (bisection on ln)."""
        lo, hi = math.log(1e-8), math.log(1e8)
        sign = g(math.exp(hi)) - g(math.exp(lo))
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if (g(math.exp(mid)) - target) * sign > 0:
                hi = mid
            else:
                lo = mid
            if hi - lo < 1e-13:
                break
        return math.exp(lo if sign > 0 else hi)

    GRID = np.logspace(-4, 4, 97)

    def ratios(self) -> np.ndarray:
        if not hasattr(self, "_ratios"):
            self._ratios = np.empty(len(self.GRID))
            _family_ratios(self.record, self.GRID, *self._scratch, self._ratios)
        return self._ratios

    def fastest(self) -> float:
        """The largest scale whose torque bound fits the design limit: the last grid scale that
        fits, refined by bisection towards the next (with a known reference the ratio need not be
        monotone in the scale: a faster loop leaves less error for the reference's late terms)."""
        ok = np.flatnonzero(self.ratios() <= 1.0)
        if ok.size == 0:
            return math.nan  # no scale of this shape fits (the reference's terms, or its horizon)
        k = int(ok[-1])
        if k == len(self.GRID) - 1:
            return float(self.GRID[-1])
        return _family_last_fit(self.record, math.log(self.GRID[k]), math.log(self.GRID[k + 1]), *self._scratch)

    def least_torque_meeting(self, T: float) -> float:
        """Among the scales whose settling bound is at most ``T`` (``lam >= lam_T``), the one with
        the smallest torque ratio (``lam_T`` itself or a grid scale above it)."""
        lam_T = self._solve(self.settling, T)
        if self.specs.reference_windows is None:
            return lam_T  # V <= r0 at all times: the torque bound grows with the scale
        cands = [lam_T] + [float(x) for x in self.GRID if x > lam_T]
        return min(cands, key=self.torque_ratio)

    def least_ratio(self) -> float:
        return float(self.ratios().min())


def _search(specs, shapes, settling_time):
    """Best shape and scale: the fastest certified one, or with a settling target the one that
    meets it with the smallest torque ratio.  Returns ``(best, fastest)`` as
    ``(shape, lam, T, torque_ratio)`` tuples (``best`` None when the target is infeasible)."""
    fastest = None
    best = None
    least = math.inf  # the smallest torque ratio any shape reaches (at its slowest scale)
    for shape in shapes:
        fam = _ScaledFamily(shape, specs)
        lam = fam.fastest()
        if not math.isfinite(lam):
            least = min(least, fam.least_ratio())
            continue
        T = fam.settling(lam)
        if fastest is None or T < fastest[2]:
            fastest = (shape, lam, T, fam.torque_ratio(lam))
        if settling_time is not None and T <= settling_time:
            lam_T = fam.least_torque_meeting(settling_time)
            ratio = fam.torque_ratio(lam_T)
            if ratio <= 1.0 and (best is None or ratio < best[3]):
                best = (shape, lam_T, fam.settling(lam_T), ratio)
    if settling_time is None:
        best = fastest
    return best, fastest, least


def _refine(specs, start: _Shape) -> _Shape:
    """Local refinement of the fastest shape over (zeta, eps fraction) at fixed degree(s)."""

    def cost(x):
        zeta, frac = math.exp(x[0]), 1.0 / (1.0 + math.exp(-x[1]))
        if not (0.05 < zeta < 50.0) or not (1e-3 < frac < 0.999):
            return math.inf
        fam = _ScaledFamily(replace(start, zeta=zeta, eps_fraction=frac), specs)
        lam = fam.fastest()
        return fam.settling(lam) if math.isfinite(lam) else math.inf

    x0 = [math.log(start.zeta), math.log(start.eps_fraction / (1.0 - start.eps_fraction))]
    res = scipy.optimize.minimize(cost, x0, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-9,
                                                                           "maxiter": 400})
    if not (math.isfinite(res.fun) and res.fun < cost(x0)):
        return start
    return replace(start, zeta=math.exp(res.x[0]), eps_fraction=1.0 / (1.0 + math.exp(-res.x[1])))


# ---------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class VehicleDesign:
    """A design for one vehicle: ``design`` (an :class:`~homatt.design.AttitudeDesign` or
    :class:`~homatt.design.FixedTimeDesign`), the ``specs`` it was made for, its ``guarantee``
    over the initial set (:class:`SetGuarantee`), the ``certificate`` (interval arithmetic,
    :mod:`homatt.design.certificate`; None when not asked for), how it was made (``method``: "specs" or
    "pd"), ``notes`` (the search's alternatives: what the limit allows) and ``practical`` (the
    real loop's :class:`~homatt.design.real_loop.PracticalGuarantee`, verified by simulation:
    :func:`homatt.studies.real_loop.design_for_real_loop`; None when not computed)."""

    design: object
    specs: VehicleSpecs
    guarantee: SetGuarantee
    certificate: object = None
    method: str = "specs"
    notes: dict = field(default_factory=dict)
    practical: PracticalGuarantee | None = None

    @property
    def certified(self) -> bool:
        """True if the certificate was computed and every condition holds."""
        return self.certificate is not None and bool(self.certificate.passed)

    @property
    def fixed_time(self) -> bool:
        """True for a Corollary 2 (u_fxt) design."""
        return isinstance(self.design, FixedTimeDesign)

    def controller(self):
        """The controller of this design (u_hom, or u_fxt for a fixed-time design)."""
        return controller_of(self.design)

    def as_dict(self) -> dict:
        """The design, specs, guarantee and certificate as JSON-ready data."""
        d = self.design
        inner = d.inner if self.fixed_time else d
        out = {
            "kind": "u_fxt" if self.fixed_time else "u_hom",
            "method": self.method,
            "mu": d.mu2 if self.fixed_time else d.mu,
            "mu1": d.mu1 if self.fixed_time else None,
            "K1": inner.K1.tolist(),
            "k2": inner.k2,
            "epsilon": d.epsilon,
            "rho": inner.rho,
            "rho1": d.outer.rho if self.fixed_time else None,
            "settling_time_bound": self.guarantee.settling_time_bound,
            "torque_bound": self.guarantee.torque_bound.tolist(),
            "torque_limit": self.specs.torque_limit.tolist(),
            "torque_margin": self.specs.torque_margin,
            "level": self.guarantee.level,
            "rate_error_bound": self.guarantee.rate_error_bound,
            "specs": self.specs.as_dict(),
            "guarantee": self.guarantee.as_dict(),
            "certified": self.certified,
            "certificate": None if self.certificate is None else self.certificate.as_dict(),
            "applies_to": APPLIES_TO,
            "notes": self.notes,
            "practical": None if self.practical is None else self.practical.as_dict(),
        }
        if not self.fixed_time:
            out.pop("mu1")
            out.pop("rho1")
        return out

    def save(self, path) -> None:
        """Write the design as JSON (``homatt certify PATH`` rechecks it, ``homatt verify --design``
        simulates it)."""
        atomic_write_text(path, strict_json(self.as_dict()) + "\n")

    @classmethod
    def load(cls, path, certify: bool = False) -> "VehicleDesign":
        """Read a saved design; the gains are rebuilt through Theorem 3's checks and the guarantee
        recomputed (``certify=True`` recomputes the certificate too).  The saved bounds must be
        at least the recomputed ones, or :class:`~homatt.errors.FileFormatError` says which."""
        return cls.from_dict(read_json(path, "design file"), path, certify)

    @classmethod
    def from_dict(cls, data: dict, path="design", certify: bool = False) -> "VehicleDesign":
        """:meth:`load` from the parsed JSON (``path`` names it in errors)."""
        if not isinstance(data, dict):
            raise FileFormatError(f"{path}: not a homatt design (a JSON object expected)")
        if INTEGRAL_KIND in (data.get("kind"), data.get("type")):
            raise FileFormatError(f"{path}: an integral design ({INTEGRAL_KIND}, homatt design --integral --save): it "
                                  f"flies in a scenario ([controller] design = \"{path}\" or homatt simulate --design) "
                                  f"and homatt certify reads it; VehicleDesign.load reads u_hom and u_fxt designs")
        try:
            if not isinstance(data.get("specs"), dict):
                raise ValueError(f"its 'specs' must be an object, got {type(data.get('specs')).__name__}")
            specs = VehicleSpecs.from_dict(data["specs"])
            kind = data["kind"]
            if kind == "u_fxt":
                design = design_fixed_time(data["mu1"], data["mu"], np.asarray(data["K1"]), data["k2"], data["epsilon"])
            elif kind == "u_hom":
                design = design_attitude(data["mu"], np.asarray(data["K1"]), data["k2"], data["epsilon"])
            else:
                raise ValueError(f"kind must be 'u_hom' or 'u_fxt', got {kind!r}")
        except KeyError as exc:
            raise FileFormatError(f"{path}: not a homatt design (missing {exc.args[0]!r})") from None
        except (TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: not a homatt design ({exc})") from None
        g = set_guarantee(design, specs)
        saved_T = data.get("settling_time_bound")
        try:
            saved_M = np.asarray(data.get("torque_bound", [np.inf] * 3), dtype=float).reshape(3)
        except (TypeError, ValueError):
            raise FileFormatError(f"{path}: torque_bound must be 3 numbers") from None
        if isinstance(saved_T, bool) or not isinstance(saved_T, (int, float)) or not math.isfinite(saved_T) or \
                not np.isfinite(saved_M).all():
            raise FileFormatError(f"{path}: settling_time_bound and torque_bound must be finite numbers, got {saved_T!r} "
                                  f"and {saved_M.tolist()}")
        if saved_T < g.settling_time_bound * (1 - 1e-9) or (saved_M < g.torque_bound * (1 - 1e-9)).any():
            raise FileFormatError(f"{path}: the saved bounds (settling {saved_T}, torque {saved_M.tolist()}) are "
                                  f"below the recomputed ones ({g.settling_time_bound}, {g.torque_bound.tolist()})")
        # the stated bounds are the saved ones (they cover the recomputed ones): saved again, the
        # file is the same
        saved_M.setflags(write=False)
        g = replace(g, settling_time_bound=float(saved_T), torque_bound=saved_M,
                    within_limit=bool(g.within_limit and (saved_M <= specs.torque_limit).all()))
        cert = None
        if certify:
            cert = certify_design(design, specs, settling_time_bound=saved_T, torque_bound=saved_M)
        practical = data.get("practical")
        try:
            practical = None if practical is None else PracticalGuarantee.from_dict(practical)
        except (KeyError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{path}: its 'practical' guarantee is not readable ({exc})") from None
        return cls(design, specs, g, cert, data.get("method", "specs"), data.get("notes", {}), practical)

    def time_scaled(self, factor: float, certify: bool = False) -> "VehicleDesign":
        """The design of the same shape ``factor`` times faster (``< 1``: slower): gains
        ``(f^2 K1, f k2, eps / f)``, its guarantees over the set recomputed (and certified if
        asked).  Fact 3 of the module doc: the loop's solutions are ``(theta_e(f t), f omega_e(f t))``;
        at control period h it is the unit design's loop at period ``f h``."""
        f = positive_number(factor, "factor")
        d = self.design
        if self.fixed_time:
            new = design_fixed_time(d.mu1, d.mu2, f * f * d.inner.K1, f * d.inner.k2, d.epsilon / f)
        else:
            new = design_attitude(d.mu, f * f * d.K1, f * d.k2, d.epsilon / f)
        notes = dict(self.notes, time_scaled_by=f * self.notes.get("time_scaled_by", 1.0))
        return _finish(new, self.specs, self.method, notes, certify)

    def certified_copy(self) -> "VehicleDesign":
        """This design with its certificate computed (interval arithmetic; DesignInfeasibleError if
        a condition fails)."""
        out = _finish(self.design, self.specs, self.method, self.notes, True)
        return replace(out, practical=self.practical)


def _finish(design, specs, method, notes, certify):
    g = set_guarantee(design, specs)

    # printed bounds: rounded up in the 8th digit, so the interval check proves what is shown
    T = float(np.nextafter(g.settling_time_bound * (1 + STATED_ROUNDING), np.inf))
    M = np.nextafter(g.torque_bound * (1 + STATED_ROUNDING), np.inf)
    M.setflags(write=False)
    g = replace(g, settling_time_bound=T, torque_bound=M, within_limit=bool((M <= specs.torque_limit).all()))
    cert = None
    if certify:
        cert = certify_design(design, specs, settling_time_bound=T, torque_bound=M)
        if not cert.passed:
            failed = cert.failed()
            raise DesignInfeasibleError(f"the design could not be certified: {failed[0]['name']} "
                                        f"({failed[0]['statement']}; interval {failed[0]['interval']})")
    return VehicleDesign(design, specs, g, cert, method, notes)


def _specs_from(inertia, torque_limit, max_angle, max_rate, reference_rate, reference_acceleration,
                control_period, torque_margin, reference=None, reference_horizon=None):
    specs = VehicleSpecs(inertia, torque_limit, max_angle, max_rate, reference_rate, reference_acceleration,
                         control_period, torque_margin)
    if reference is not None:
        if not hasattr(reference, "evaluate"):
            raise TypeError(f"reference must have evaluate(t) -> (R_d, omega_d, domega_d), got "
                            f"{type(reference).__name__}")
        if reference_horizon is None:
            raise ValueError("reference_horizon: give the time span [s] over which the reference is flown")
        specs = specs.with_reference(reference, reference_horizon, min(control_period, 1e-3))
    return specs


def design_for_vehicle(inertia, torque_limit, max_angle, max_rate: float = 0.0, *, settling_time=None, mu=None,
                       reference_rate: float = 0.0, reference_acceleration: float = 0.0,
                       reference=None, reference_horizon: float | None = None,
                       control_period: float = 1e-3, torque_margin: float = 0.05, fixed_time: bool = False,
                       mu1=None, certify: bool = True) -> VehicleDesign:
    """Gains of Theorem 3 (or Corollary 2) for a vehicle, from its specs.

    Parameters
    ----------
    inertia : 3 moments or (3, 3)
        The body's inertia J (kg m^2) in body axes.
    torque_limit : float or (3,)
        Per-axis torque limit (N m).  The continuous-time torque bound fits
        ``(1 - torque_margin) torque_limit``; the margin is kept for the sampled loop.
    max_angle, max_rate : float
        The initial set: ``|theta_e(0)| <= max_angle`` (rad, at most pi) and ``|omega_e(0)| <= max_rate``
        (rad/s).
    settling_time : float, optional
        Target (s).  Without it the design is the fastest certified one the torque limit allows;
        with it, the one that meets it with the most torque to spare, or
        :class:`DesignInfeasibleError` saying what the limit allows instead.
    mu : float, optional
        Homogeneity degree in [-1, 0) (for ``fixed_time``: mu2); default: searched over
        ``DEFAULT_DEGREES``.
    reference_rate, reference_acceleration : float
        Bounds on ``|omega_d|`` (rad/s) and ``|d omega_d/dt|`` (rad/s^2) in any direction; 0 for
        pointing.
    reference, reference_horizon : optional
        A known reference (anything with ``evaluate(t)``) flown over ``[0, reference_horizon]``: the
        torque bound then uses its omega_d and d omega_d/dt at every control instant (stated at those
        samples) instead of the worst direction of the two bounds above.
    control_period : float
        The controller's period (s); recorded with the design and used by its simulation check.
    fixed_time, mu1 : bool, float
        Corollary 2's switched design (u_fxt) with outer degree ``mu1`` (default ``-mu2``).
    certify : bool
        Check every condition in interval arithmetic (needs python-flint: ``pip install
        "homatt[certify]"``); a design that fails is refused.

    Notes
    -----
    Returns a :class:`VehicleDesign`; ``.controller()`` gives its controller.
    """
    specs = _specs_from(inertia, torque_limit, max_angle, max_rate, reference_rate, reference_acceleration,
                        control_period, torque_margin, reference, reference_horizon)
    if settling_time is not None:
        settling_time = positive_number(settling_time, "settling_time")
    if mu is None:
        degrees = DEFAULT_DEGREES
    else:
        m = real_number(mu, "mu", text=True)
        if not -1.0 <= m < 0.0:
            raise ValueError(f"mu must lie in [-1, 0) for a finite-time design, got {m:g}")
        degrees = (m,)
    if fixed_time:
        outer = None if mu1 is None else number_in(real_number(mu1, "mu1", text=True), "mu1", 0.0, 1.0)
        if outer is not None and outer in (0.0, 1.0):
            raise ValueError(f"mu1 must lie in (0, 1), got {outer:g}")
        shapes = [_Shape(m, z, e, outer if outer is not None else min(-m, 0.99))
                  for m in degrees for z in DAMPING_RATIOS for e in EPSILON_FRACTIONS]
    else:
        shapes = [_Shape(m, z, e) for m in degrees for z in DAMPING_RATIOS for e in EPSILON_FRACTIONS]
    if settling_time is not None and settling_time < specs.time_optimal_bound:
        raise DesignInfeasibleError(
            f"settling_time: {settling_time:g} s is below {specs.time_optimal_bound:.4g} s, the time any controller "
            f"within torque_limit {_fmt(specs.torque_limit)} N m needs to turn this body by max_angle "
            f"{specs.max_angle:g} rad and stop (VehicleSpecs.time_optimal_bound)")
    best, fastest, least = _search(specs, shapes, settling_time)
    if fastest is None:
        raise DesignInfeasibleError(
            f"torque_limit: every gain of the family needs at least {least:.3g} times the design limit "
            f"{_fmt(specs.design_limit)} N m on some axis over this set (the reference's feed-forward and "
            "gyroscopic terms with |omega_e| up to the set's rate"
            + (f", or a settling bound beyond the reference's horizon {specs.horizon:g} s" if
               math.isfinite(specs.horizon) else "")
            + "); raise the limit, shrink the set or give the reference itself instead of its bounds")
    if best is None:
        # the grid's shapes miss the target; the fastest refined shape may still reach it (the bound
        # the message below names must be one the search accepts)
        quickest = _refine(specs, fastest[0])
        fam = _ScaledFamily(quickest, specs)
        T_quick = fam.settling(fam.fastest())
        if T_quick <= settling_time:
            lam_T = fam.least_torque_meeting(settling_time)
            if fam.torque_ratio(lam_T) <= 1.0:
                best = (quickest, lam_T, fam.settling(lam_T), fam.torque_ratio(lam_T))
        if best is None:
            raise DesignInfeasibleError(
                f"settling_time: {settling_time:g} s is not achievable within torque_limit "
                f"{_fmt(specs.torque_limit)} N m over this initial set; the limit allows a certified "
                f"settling-time bound of {T_quick:.4g} s (mu = {quickest.mu:.4g})")
    shape, lam = best[0], best[1]
    if settling_time is None:
        shape = _refine(specs, shape)
        fam = _ScaledFamily(shape, specs)
        lam = fam.fastest()
    notes = {"fastest_settling_time_bound": fastest[2] if settling_time is not None else None,
             "shape": {"mu": shape.mu, "mu1": shape.mu1, "damping_ratio": shape.zeta,
                       "epsilon_fraction": shape.eps_fraction, "time_scale": lam},
             "settling_time_target": settling_time}
    if settling_time is None:
        notes.pop("fastest_settling_time_bound")
    return _finish(shape.at(lam), specs, "specs", notes, certify)


def _fmt(v) -> str:
    v = np.asarray(v)
    return f"{v[0]:g}" if np.all(v == v[0]) else "(" + ", ".join(f"{x:g}" for x in v) + ")"


def design_from_pd(kp, kd, inertia, torque_limit, max_angle, max_rate: float = 0.0, *, mu=None,
                   reference_rate: float = 0.0, reference_acceleration: float = 0.0, reference=None,
                   reference_horizon: float | None = None, control_period: float = 1e-3,
                   torque_margin: float = 0.05, certify: bool = True) -> VehicleDesign:
    """A certified u_hom from a tuned linear attitude PD ``u = -kp theta_e - kd omega_e``.

    ``K1 = kp I_3`` (or ``kp`` as a 3x3 SPD matrix), ``k2 = kd``: on the unit level set
    ``||xi||_d = 1`` u_hom equals the PD exactly (``d(0) = I``), and with ``mu < 0`` it converges
    in finite time.  The degree (searched over [-1/3, -0.05] unless given, as in
    :func:`design_for_vehicle`) and epsilon are chosen
    to minimise the settling bound over the initial set with the torque bound within the limit;
    when no degree fits, :class:`DesignInfeasibleError` names the torque bound reached.
    (For Basilisk's ``mrpFeedback`` gains K, P with MRPs, ``sigma ~ theta/4``: kp ~ K/(4 J),
    kd ~ P/J on each axis.)
    """
    specs = _specs_from(inertia, torque_limit, max_angle, max_rate, reference_rate, reference_acceleration,
                        control_period, torque_margin, reference, reference_horizon)
    K1 = gain_matrix(kp, "kp")
    kd = positive_number(kd, "kd", text=True)
    if mu is None:
        degrees = tuple(np.linspace(-1.0 / 3.0, -0.05, 12))
    else:
        m = real_number(mu, "mu", text=True)
        if not -1.0 <= m < 0.0:
            raise ValueError(f"mu must lie in [-1, 0), got {m:g}")
        degrees = (m,)
    best, least = None, None
    for m in degrees:
        upper = min(epsilon_bounds(m, K1, kd))
        for frac in EPSILON_FRACTIONS:
            d = design_attitude(m, K1, kd, frac * upper)
            g = set_guarantee(d, specs)
            ratio = float((g.torque_bound / specs.design_limit).max())
            if least is None or ratio < least[0]:
                least = (ratio, m, g.torque_bound.max())
            if g.within_limit and (best is None or g.settling_time_bound < best[1].settling_time_bound):
                best = (d, g)
    if best is None:
        raise DesignInfeasibleError(
            f"torque_limit: no degree mu in [{degrees[0]:.3g}, {degrees[-1]:.3g}] keeps this PD's homogeneous "
            f"version within {_fmt(specs.torque_limit)} N m (margin {specs.torque_margin:g}) over the set; the "
            f"smallest torque bound is {least[2]:.4g} N m at mu = {least[1]:.3g}: lower kp/kd or design from specs")
    notes = {"pd": {"kp": K1.tolist(), "kd": kd}}
    return _finish(best[0], specs, "pd", notes, certify)


# ---------------------------------------------------------------------------------------------
# the set's samples (the checks of homatt.studies use them)


def set_samples(specs: VehicleSpecs, n: int, seed: int = 0) -> np.ndarray:
    """``(m, 6)`` initial errors over the set: the worst corners (max angle and max rate, aligned,
    opposed and orthogonal, along each body axis and K1-free diagonal directions, and with
    ``|theta_e|`` within 1e-3 of pi when the set reaches it) and ``n`` uniform samples."""
    rng = np.random.default_rng(seed)
    a, b = specs.max_angle, specs.max_rate
    dirs = np.vstack([np.eye(3), -np.eye(3), np.array([[1, 1, 1], [1, -1, 1], [-1, 1, 1], [1, 1, -1]]) / math.sqrt(3)])
    corners = []
    for v in dirs:
        ortho = np.cross(v, [0.3, 0.5, 0.8])
        ortho /= np.linalg.norm(ortho)
        for angle in ({a, max(a - 1e-3, 0.0)} if a >= math.pi - 1e-3 else {a}):
            for wdir in (v, -v, ortho):
                corners.append(np.concatenate([angle * v, b * wdir]))
            corners.append(np.concatenate([angle * v, np.zeros(3)]))
        corners.append(np.concatenate([np.zeros(3), b * v]))

    def directions(k):
        u = rng.normal(size=(k, 3))
        return u / np.linalg.norm(u, axis=1, keepdims=True)

    theta = directions(n) * (a * rng.random(n) ** (1 / 3))[:, None]
    omega = directions(n) * (b * rng.random(n) ** (1 / 3))[:, None]
    return np.vstack([np.array(corners), np.concatenate([theta, omega], axis=1)])


