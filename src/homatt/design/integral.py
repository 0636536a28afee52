"""Homogeneous integral action: the attitude error's chain extended by the integral of theta_e
(``docs/integral.md``).

With ``z = int theta_e dt`` the error system near the origin is the triple chain (per axis)

    dz/dt = theta_e,   d theta_e/dt = J_r^{-1}(theta_e) omega_e ~ omega_e,   d omega_e/dt = u + d,

``eta = [z; theta_e; omega_e]`` (9), ``d`` a constant disturbance (a body torque ``tau`` seen in
the error frame: ``d = R_d J^{-1} tau``, constant while the reference is).  For the chain,
``A eta + B u`` with ``A = [[0, I, 0], [0, 0, I], [0, 0, 0]]``, ``B = [0; 0; I]``, the dilation's
generator is ``G = diag((1 - 2 mu) I, (1 - mu) I, I)`` (the weights make ``dz/dt = theta_e`` and
``d theta_e/dt = omega_e`` homogeneous of degree mu: ``r_z + mu = r_theta``, ``r_theta + mu =
r_omega = 1``), and the law

    u = ||eta||_d^{1 + mu} K d(-ln ||eta||_d) eta,   K = [-k_i I, -k_p I, -k_d I]

is homatt's :func:`~homatt.design.linear_design.lpc2hpc` of the PID ``u = -k_i z - k_p theta_e
- k_d omega_e``: equal to it on the unit sphere ``||eta||_d = 1``, with ``P`` solving ``A_cl^T P
+ P A_cl + rho (P G + G P) <= 0`` (the norm decreases at rate ``rho`` along the linear chain).
Where the law holds ``d omega_e/dt + d = 0`` at rest (``z`` converges to the value whose torque
cancels ``d``) the steady attitude error is zero under any constant disturbance the actuator
can cancel.

What is proven and what is not: the LMI certifies the *chain*; the attitude system differs from
it by ``J_r^{-1}(theta_e) - I = O(|theta_e|)`` and by the disturbance, which moves the
equilibrium to ``z* != 0`` where the law is smooth, so convergence there is asymptotic (not in
finite time) and its region is not certified.  homatt states this design's guarantee as
*verified by simulation* (``docs/integral.md``), never as certified.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .._checks import number_in, positive_number, real_number
from ..homogeneous import HomogeneousNorm
from .linear_design import _rate as chain_rate
from .linear_design import lpc2hpc

__all__ = ["IntegralDesign", "design_integral", "integral_design_from_dict", "integral_chain", "DEFAULT_PID"]

#: the PID the default design upgrades: the paper's u_2 (k_p = 12, k_d = 6) with k_i = 8, i.e. the
#: characteristic polynomial (s + 2)^3 of the chain (a triple pole, no overshoot of the linear loop)
DEFAULT_PID = (8.0, 12.0, 6.0)


def integral_chain() -> tuple:
    """``(A, B)`` of the extended chain ``eta = [z; theta_e; omega_e]`` (9 states, 3 inputs)."""
    I = np.eye(3)
    Z = np.zeros((3, 3))
    A = np.block([[Z, I, Z], [Z, Z, I], [Z, Z, Z]])
    B = np.vstack([Z, Z, I])
    return A, B


@dataclass(frozen=True)
class IntegralDesign:
    """A homogeneous PID design (module doc): degree ``mu``, the PID ``(ki, kp, kd)`` it equals on
    the unit sphere, the generator ``G`` and ``P`` of its norm (9x9), the gain ``K`` (3x9), the
    chain's rate ``rho`` and ``norm`` (:class:`~homatt.homogeneous.HomogeneousNorm` of ``eta``);
    ``integral_limit`` bounds each component of ``z`` (rad s; inf: none), ``windup_limit`` stops the
    integration while ``max_i |u_i|`` exceeds it (rad/s^2; inf: never).  Records only."""

    mu: float
    ki: float
    kp: float
    kd: float
    G: np.ndarray
    P: np.ndarray
    K: np.ndarray
    rho: float
    norm: HomogeneousNorm
    integral_limit: float = math.inf
    windup_limit: float = math.inf

    def summary(self) -> dict:
        """The design's numbers as JSON-ready values (:func:`integral_design_from_dict` reads them)."""
        return {"mu": self.mu, "ki": self.ki, "kp": self.kp, "kd": self.kd, "rho": self.rho,
                "K": self.K.tolist(), "P": self.P.tolist(), "integral_limit": self.integral_limit,
                "windup_limit": self.windup_limit}


def design_integral(mu=-0.2, ki: float = DEFAULT_PID[0], kp: float = DEFAULT_PID[1], kd: float = DEFAULT_PID[2],
                    integral_limit: float = math.inf, windup_limit: float = math.inf) -> IntegralDesign:
    """The homogeneous version of the PID ``u = -ki z - kp theta_e - kd omega_e`` of degree ``mu``
    (module doc; needs cvxpy: ``pip install "homatt[lmi]"``).

    The PID must stabilise the chain: ``ki > 0``, ``kp > 0``, ``kd > 0`` and ``kd kp > ki`` (Routh
    for ``s^3 + kd s^2 + kp s + ki``), else ValueError naming the condition.  ``mu`` in
    ``[-1, 0]`` (0: the PID itself; a mu for which no P exists is lpc2hpc's ValueError)."""
    mu = number_in(mu, "mu", -1.0, 0.0, text=True)
    ki, kp, kd = (positive_number(v, name, text=True) for v, name in ((ki, "ki"), (kp, "kp"), (kd, "kd")))
    if not kd * kp > ki:
        raise ValueError(f"the PID (ki, kp, kd) = ({ki:g}, {kp:g}, {kd:g}) does not stabilise the chain: "
                         f"it needs kd kp > ki (Routh), got {kd * kp:g} <= {ki:g}")
    integral_limit, windup_limit = (math.inf if (isinstance(v, float) and v == math.inf) else real_number(v, name, text=True)
                                    for v, name in ((integral_limit, "integral_limit"), (windup_limit, "windup_limit")))
    for value, name in ((integral_limit, "integral_limit"), (windup_limit, "windup_limit")):
        if not value > 0:
            raise ValueError(f"{name} must be > 0 (or inf for none), got {value:g}")
    A, B = integral_chain()
    I = np.eye(3)
    K_pid = np.hstack([-ki * I, -kp * I, -kd * I])
    # the LMI is solved for the PID time-scaled to ki = 1 (c = ki^(1/3)): a slow vehicle's gains
    # (ki ~ 1e-8) are below the solver's tolerances.  The chain's solutions scale as
    # (z, theta, omega)(t) = (z0 / c, theta0, c omega0)(c t), i.e. eta = S eta0 with
    # S = diag(I / c, I, c I), which commutes with G: P = S^-1 P0 S^-1 keeps the dilation monotone
    # and the norm decreasing (at c times the rate, recomputed below for P itself)
    c = ki ** (1.0 / 3.0)
    hpc = lpc2hpc(A, B, np.hstack([-(ki / c ** 3) * I, -(kp / c ** 2) * I, -(kd / c) * I]), mu)
    S_inv = np.diag(np.repeat([c, 1.0, 1.0 / c], 3))
    hpc = replace(hpc, P=S_inv @ hpc.P @ S_inv)
    if np.abs(hpc.K0).max() > 1e-9:  # the chain needs no linear part (G0 B = 0, A G0 - G0 A = A)
        raise ValueError(f"unexpected linear part K0 of the chain's homogeneous design: {hpc.K0}")
    # the generator exactly (lpc2hpc's comes from a least-squares solve, equal to it to rounding,
    # and equal weights must be equal for the norm's blocks), and the chain's rate for it
    G = np.diag(np.repeat([1.0 - 2.0 * mu, 1.0 - mu, 1.0], 3))
    if np.abs(G - hpc.G).max() > 1e-9:
        raise ValueError(f"unexpected generator of the chain's dilation: {np.diag(hpc.G)}")
    rho = chain_rate(A + B @ K_pid, G, hpc.P)
    # K is the PID's own (lpc2hpc's K - K0 differs from it by K0's rounding, 1e-16)
    return IntegralDesign(float(mu), ki, kp, kd, G, hpc.P, K_pid, rho, HomogeneousNorm(G, hpc.P),
                          float(integral_limit), float(windup_limit))


#: what a saved integral design's ``"kind"`` says (``homatt design --integral --save``)
INTEGRAL_KIND = "u_hom_pi"


def integral_design_from_dict(d: dict) -> IntegralDesign:
    """The design a :meth:`IntegralDesign.summary` describes (a saved file), without solving the LMI
    again: its ``P`` and gains as written (``homatt certify`` then rechecks them); missing keys,
    a P of the wrong shape, a P that is not positive definite or whose dilation is not monotone
    are ValueErrors."""
    missing = [k for k in ("mu", "ki", "kp", "kd", "rho", "P") if k not in d]
    if missing:
        raise ValueError(f"integral design: missing {', '.join(missing)}")
    mu = number_in(d["mu"], "mu", -1.0, 0.0, text=True)
    ki, kp, kd = (positive_number(d[k], k) for k in ("ki", "kp", "kd"))
    P = np.asarray(d["P"], dtype=np.float64)
    if P.shape != (9, 9) or not np.isfinite(P).all():
        raise ValueError(f"integral design: P must be 9x9 finite numbers, got shape {P.shape}")
    G = np.diag(np.repeat([1.0 - 2.0 * mu, 1.0 - mu, 1.0], 3))
    K = np.hstack([-ki * np.eye(3), -kp * np.eye(3), -kd * np.eye(3)])
    limits = [math.inf if d.get(k) is None or d.get(k) == math.inf else positive_number(d[k], k)
              for k in ("integral_limit", "windup_limit")]
    return IntegralDesign(mu, ki, kp, kd, G, P, K, real_number(d["rho"], "rho"), HomogeneousNorm(G, P), *limits)
