"""Implicit (consistent) digital u_hom and u_fxt: the control held over the next period is the
continuous law evaluated at the state it produces (``docs/discretization.md``).

Near ``xi = 0`` the error system under the torque law (eq. (23)) is a double integrator
per axis, ``d theta_e/dt = omega_e``, ``d omega_e/dt = u``; with ``u`` held for one control period
``h`` its exact discretization is ``x+ = Phi x + Gamma u``, ``Phi = [[I, h I], [0, I]]``,
``Gamma = [h^2/2 I; h I]``.  The explicit (zero-order-hold) controller applies ``u_hom(x_k)``; the
implicit one applies the ``u`` that solves

    u = u_hom(Phi x_k + Gamma u)            (u_hom = ||y||_d^{1+mu} K d(-ln ||y||_d) y),

in the spirit of the implicit / consistent discretizations of homogeneous controllers
(Polyakov, Efimov, Brogliato, SIAM J. Control Optim. 2019; Efimov, Polyakov, Levant,
Perruquetti, IEEE TAC 2017).  Writing ``y = d(ln r) z`` with ``r = ||y||_d`` and ``||z||_P = 1``
and using ``d(-ln r) Phi(h) d(ln r) = Phi(s)``, ``r^{1+mu} d(-ln r) Gamma(h) = Gamma(s)`` with the
*scaled period* ``s = h r^mu``, the unknowns reduce to one scalar equation in ``r``:

    z(r) = (I - Gamma(s) K)^{-1} Phi(s) d(-ln r) x_k,        z(r)^T P z(r) = 1,

solved in ``ln r`` by a safeguarded secant (Illinois) iteration inside the compiled law, warm
started from the previous period; then ``u = r^{1+mu} K z``.  ``(I - Gamma(s) K) z = v`` is solved
by block elimination: ``z_theta = (I + c K1)^{-1} (v_theta - c k2 v_omega)``, ``c = s^2/(2(1 + s k2))``,
``z_omega = (v_omega - s K1 z_theta)/(1 + s k2)``, so no 6x6 factorisation is needed.  For
``mu < 0`` the predicted error shrinks faster than geometrically (``||x+|| ~ ||x||^{1/(1+...)}``
near the origin), so the disturbance-free loop converges to the floating-point floor instead of
the explicit scheme's limit cycle.  The law needs to know ``h``: it is part of the controller
(``control_period``), and the simulator checks that it is run with that period and ZOH.

The **semi-implicit** law (:class:`SemiImplicitHomogeneousController`, in the spirit of the HCS
Toolbox's ``si_hpc``; this reading is homatt's) keeps the implicit treatment of the linear part
and takes the homogeneous scale explicitly, from the measured state: ``r = ||x_k||_d`` and

    z = (I - Gamma(s) K)^{-1} Phi(s) d(-ln r) x_k,   s = h r^mu,   u = r^{1+mu} K z,

the implicit law's ``z(r)`` without the scalar equation (one norm solve per period, as the
explicit law).  Far from the origin (``s`` small) it is the explicit law; near it (``s`` large)
``(I - Gamma(s) K)^{-1} Phi(s)`` damps the held torque as a backward-Euler step of the double
integrator does, so the explicit law's period-2 orbit (``x_{k+1} = -x_k``, which keeps
``||x||_d`` and so defeats any law that only rescales by a predicted norm) cannot persist.
Unlike the implicit law the predicted state's norm is not forced down every period, so its
convergence near the origin is geometric at the period's rate rather than finite-time.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._checks import positive_number
from .._jit import jit
from ..design.theorem3 import AttitudeDesign, FixedTimeDesign
from ..homogeneous import NormTables, norm_solve, norm_work_size, quadratic_form
from .base import CONTROL_LAWS, MEMORY, Controller
from .fixed_time import FIXED_TIME_PARAMETERS, fixed_time_design_of
from .homogeneous import DESIGN_PARAMETERS, attitude_design_of
from .kinds import ControllerKind, register_controller_kind

__all__ = ["ImplicitHomogeneousController", "ImplicitFixedTimeController", "SemiImplicitHomogeneousController",
           "ImplicitRecord", "implicit_control"]

_WARM = MEMORY - 7  # memory slot of the previous period's ln r


class ImplicitRecord(NamedTuple):
    """Degree ``mu``, ``K1`` (3x3), ``k2``, ``P`` (6x6) and period ``h``; if ``switched``, the
    outer degree ``mu_outer`` with ``P_outer`` where the predicted state lies outside the unit level
    set (Corollary 2).  ``norm``: the continuous norm whose value at xi the law returns."""

    mu: float
    K1: np.ndarray
    k2: float
    P: np.ndarray
    h: float
    switched: bool
    mu_outer: float
    P_outer: np.ndarray
    norm: NormTables
    norm_outer: NormTables
    semi: bool = False  # the semi-implicit law: the scale r = ||xi||_d taken explicitly


@jit(hot=True)
def _level(lam, mu, K1, k2, P, h, x, z):
    """``z <- z(r)`` at ``r = e^lam``; returns ``z^T P z - 1`` (inf when r is too small to scale)."""
    s = h * math.exp(mu * lam)
    a_th = math.exp(-(1.0 - mu) * lam)
    a_om = math.exp(-lam)
    # v = Phi(s) d(-ln r) x
    v0 = x[0] * a_th if x[0] != 0.0 else 0.0
    v1 = x[1] * a_th if x[1] != 0.0 else 0.0
    v2 = x[2] * a_th if x[2] != 0.0 else 0.0
    w0 = x[3] * a_om if x[3] != 0.0 else 0.0
    w1 = x[4] * a_om if x[4] != 0.0 else 0.0
    w2 = x[5] * a_om if x[5] != 0.0 else 0.0
    v0 += s * w0
    v1 += s * w1
    v2 += s * w2
    if not (math.isfinite(v0) and math.isfinite(v1) and math.isfinite(v2) and math.isfinite(w0)
            and math.isfinite(w1) and math.isfinite(w2) and math.isfinite(s)):
        return math.inf
    q = 1.0 + s * k2
    c = s * s / (2.0 * q)
    c2 = c * k2
    b0, b1, b2 = v0 - c2 * w0, v1 - c2 * w1, v2 - c2 * w2
    # (I + c K1) z_theta = b, Cramer's rule on the 3x3 (K1 symmetric positive definite)
    m00, m01, m02 = 1.0 + c * K1[0, 0], c * K1[0, 1], c * K1[0, 2]
    m10, m11, m12 = c * K1[1, 0], 1.0 + c * K1[1, 1], c * K1[1, 2]
    m20, m21, m22 = c * K1[2, 0], c * K1[2, 1], 1.0 + c * K1[2, 2]
    c00 = m11 * m22 - m12 * m21
    c01 = m12 * m20 - m10 * m22
    c02 = m10 * m21 - m11 * m20
    det = m00 * c00 + m01 * c01 + m02 * c02
    if not (math.isfinite(det) and det != 0.0):
        return math.inf
    z[0] = (b0 * c00 + b1 * (m02 * m21 - m01 * m22) + b2 * (m01 * m12 - m02 * m11)) / det
    z[1] = (b0 * c01 + b1 * (m00 * m22 - m02 * m20) + b2 * (m02 * m10 - m00 * m12)) / det
    z[2] = (b0 * c02 + b1 * (m01 * m20 - m00 * m21) + b2 * (m00 * m11 - m01 * m10)) / det
    z[3] = (w0 - s * (K1[0, 0] * z[0] + K1[0, 1] * z[1] + K1[0, 2] * z[2])) / q
    z[4] = (w1 - s * (K1[1, 0] * z[0] + K1[1, 1] * z[1] + K1[1, 2] * z[2])) / q
    z[5] = (w2 - s * (K1[2, 0] * z[0] + K1[2, 1] * z[1] + K1[2, 2] * z[2])) / q
    acc = 0.0
    for i in range(6):
        row = 0.0
        for j in range(6):
            row += P[i, j] * z[j]
        acc += z[i] * row
    if not math.isfinite(acc):
        return math.inf
    return acc - 1.0


# not inlined (unlike _level): it is called twice in implicit_control, and each inlined copy
# brought five of _level's -- 20 s more compile time for 5 % less run time
@jit(internal=True)
def _solve_level(mu, K1, k2, P, h, x, z, guess):
    """``ln r`` with ``z(r)^T P z(r) = 1`` (F decreases in ln r from +inf to -1); z at the root."""
    lo = guess - 0.5
    hi = guess + 0.5
    f_lo = _level(lo, mu, K1, k2, P, h, x, z)
    step = 1.0
    while f_lo <= 0.0 and step < 4096.0:  # move left until F > 0
        hi = lo
        lo -= step
        step *= 2.0
        f_lo = _level(lo, mu, K1, k2, P, h, x, z)
    f_hi = _level(hi, mu, K1, k2, P, h, x, z)
    step = 1.0
    while f_hi > 0.0 and step < 4096.0:  # move right until F <= 0
        lo, f_lo = hi, f_hi
        hi += step
        step *= 2.0
        f_hi = _level(hi, mu, K1, k2, P, h, x, z)
    if not (f_lo > 0.0 and f_hi <= 0.0):
        return math.nan
    # Illinois regula falsi, bisection when F is infinite at an end; |step| < 1e-14 in ln r
    side = 0
    lam = hi
    for _ in range(200):
        if math.isfinite(f_lo):
            lam = hi - f_hi * (hi - lo) / (f_hi - f_lo)
            if not (lo < lam < hi):
                lam = 0.5 * (lo + hi)
        else:
            lam = 0.5 * (lo + hi)
        f = _level(lam, mu, K1, k2, P, h, x, z)
        if f > 0.0:
            lo, f_lo = lam, f
            if side == -1 and math.isfinite(f_hi):
                f_hi *= 0.5
            side = -1
        else:
            hi, f_hi = lam, f
            if side == 1 and math.isfinite(f_lo):
                f_lo *= 0.5
            side = 1
        if hi - lo < 1e-14 * max(1.0, abs(lam)) or f == 0.0:
            break
    _level(lam, mu, K1, k2, P, h, x, z)
    return lam


@jit
def implicit_control(p, xi, u, memory):
    """``u <- u`` solving ``u = u_hom(Phi xi + Gamma u)`` (``p.semi``: at the scale ``||xi||_d`` of the
    measured state, no scalar equation); returns ``||xi||_d`` (continuous norm)."""
    y = memory[MEMORY - 6:MEMORY]
    if p.switched and quadratic_form(p.norm, xi) >= 1.0:  # the switched norm of Corollary 2
        _, value = norm_solve(p.norm_outer, xi, y, memory)
    else:
        _, value = norm_solve(p.norm, xi, y, memory)
    zero = True
    for i in range(6):
        if xi[i] != 0.0:
            zero = False
    if zero:
        u[0] = 0.0
        u[1] = 0.0
        u[2] = 0.0
        return 0.0
    z = memory[_WARM - 6:_WARM]
    guess = memory[_WARM]
    if not math.isfinite(guess):
        guess = math.log(value) if value > 0.0 else 0.0
    mu = p.mu
    P = p.P
    if p.semi:  # the scale of the measured state; z(r) of the implicit law at it
        lam = math.log(value)
        if not math.isfinite(_level(lam, mu, p.K1, p.k2, P, p.h, xi, z)):
            lam = math.nan  # r too small to scale the prediction: the explicit law below
    else:
        lam = _solve_level(mu, p.K1, p.k2, P, p.h, xi, z, guess)
        if p.switched and lam >= 0.0:  # the predicted state lies outside the unit level set: outer law
            mu = p.mu_outer
            P = p.P_outer
            lam = _solve_level(mu, p.K1, p.k2, P, p.h, xi, z, guess)
    if math.isfinite(lam):
        memory[_WARM] = lam
        scale = math.exp((1.0 + mu) * lam)
    else:
        # no bracket found (an error far outside the scheme's range): the explicit law at xi,
        # from the projection norm_solve left in y, rather than a NaN torque
        memory[_WARM] = math.nan
        mu = p.mu_outer if p.switched and value >= 1.0 else p.mu
        for i in range(6):
            z[i] = y[i]
        scale = value ** (1.0 + mu)
    for a in range(3):
        acc = 0.0
        for j in range(3):
            acc -= p.K1[a, j] * z[j]
        u[a] = scale * (acc - p.k2 * z[3 + a])
    return value


CONTROL_LAWS.register(ImplicitRecord)(implicit_control)


def _period(control_period) -> float:
    return positive_number(control_period, "control_period")


class ImplicitHomogeneousController(Controller):
    """Implicit digital u_hom for a loop that holds its torque for ``control_period`` s (see the
    module doc): ``AttitudeTracker(ImplicitHomogeneousController(design, 1e-3), ...)`` called every
    1 ms, or ``simulate(..., control_period=1e-3)`` (zero-order hold).  Same gains and Lyapunov
    function as :class:`~homatt.controllers.HomogeneousController`."""

    name = "u_hom(implicit)"
    _semi = False

    def __init__(self, design: AttitudeDesign, control_period: float):
        if not isinstance(design, AttitudeDesign):
            raise TypeError(f"{type(self).__name__} needs an AttitudeDesign (see design_attitude)")
        self.design = design
        self.norm = design.norm
        self.control_period = _period(control_period)
        assert norm_work_size(design.norm.tables) <= _WARM - 6
        P = np.ascontiguousarray(design.P)
        self._record = ImplicitRecord(float(design.mu), np.ascontiguousarray(design.K1), float(design.k2), P,
                                      self.control_period, False, float(design.mu), P, design.norm.tables,
                                      design.norm.tables, self._semi)

    def record(self) -> ImplicitRecord:
        return self._record


class ImplicitFixedTimeController(Controller):
    """Implicit digital u_fxt (Corollary 2): the inner law (mu2) where the predicted state lies
    inside the unit level set, the outer (mu1) outside."""

    name = "u_fxt(implicit)"

    def __init__(self, design: FixedTimeDesign, control_period: float):
        if not isinstance(design, FixedTimeDesign):
            raise TypeError("ImplicitFixedTimeController needs a FixedTimeDesign (see design_fixed_time)")
        self.design = design
        self.norm = design.lyapunov_function
        self.control_period = _period(control_period)
        inner, outer = design.inner, design.outer
        assert norm_work_size(inner.norm.tables) <= _WARM - 6
        self._record = ImplicitRecord(float(design.mu2), np.ascontiguousarray(inner.K1), float(inner.k2),
                                      np.ascontiguousarray(inner.P), self.control_period, True, float(design.mu1),
                                      np.ascontiguousarray(outer.P), inner.norm.tables, outer.norm.tables)

    def record(self) -> ImplicitRecord:
        return self._record


class SemiImplicitHomogeneousController(ImplicitHomogeneousController):
    """Semi-implicit digital u_hom for a loop holding its torque for ``control_period`` s (see the
    module doc): the implicit law's linear part at the measured state's scale.  Same gains and
    Lyapunov function as :class:`~homatt.controllers.HomogeneousController`."""

    name = "u_hom(semi-implicit)"
    _semi = True


# the digital laws for the scenario's control period (their guarantee is the practical one of the
# real loop, not Theorem 3's: homatt verify does not take them)
register_controller_kind(ControllerKind(
    "u_hom_implicit", "the implicit (consistent) digital u_hom for the control period", DESIGN_PARAMETERS,
    lambda p, context: (ImplicitHomogeneousController(attitude_design_of(p), context.control_period), None)))
register_controller_kind(ControllerKind(
    "u_hom_semi_implicit", "the semi-implicit digital u_hom for the control period", DESIGN_PARAMETERS,
    lambda p, context: (SemiImplicitHomogeneousController(attitude_design_of(p), context.control_period), None)))
register_controller_kind(ControllerKind(
    "u_fxt_implicit", "the implicit digital u_fxt for the control period", FIXED_TIME_PARAMETERS,
    lambda p, context: (ImplicitFixedTimeController(fixed_time_design_of(p), context.control_period), None)))
