"""Integrators of the plant on SO(3) x R^3: explicit Runge-Kutta-Munthe-Kaas methods.

Over one step ``R(t) = R_n Exp(sigma(t))`` with ``d sigma/dt = J_r^{-1}(sigma) omega`` (the exact
``dexp^{-1}`` on so(3)), and an explicit Runge-Kutta tableau ``(a, b, c)`` is applied to
``(sigma, omega)`` with ``sigma(0) = 0`` (Munthe-Kaas 1998, "Runge-Kutta methods on Lie
groups"; Iserles et al. 2000, "Lie-group methods", Section 5).  Every stage and the update are
``R_n Exp(.)`` products, so R stays on SO(3) to rounding without re-orthonormalisation.

One integrator object carries its tableau; its nodes ``c`` also fix the grid on which the
reference is tabulated (stage times ``t_k + c_i dt``) and its weights ``b`` are the quadrature of
the control energy when the controller is evaluated at every stage.  :data:`RKMK4` (classical
RK4 tableau, order 4) is the default; :data:`LIE_EULER` (one stage, order 1) is the cheapest.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..so3 import exp_into, jr_inv_times

__all__ = ["ExplicitRKMK", "RKMK4", "LIE_EULER", "Tableau", "stage_state", "finish_step"]


class Tableau(NamedTuple):
    """Compiled form of a tableau: ``a (s, s)``, weights ``b = b_num / b_den``, stage nodes
    ``c_i = c_index_i / subdivisions`` (integers: indices into the reference grid)."""

    a: np.ndarray
    b_num: np.ndarray
    b_den: float
    c_index: np.ndarray
    subdivisions: int


class ExplicitRKMK:
    """An explicit RKMK method given by its Butcher tableau (exact fractions).

    ``a``: strictly lower-triangular ``s x s`` coefficients, ``b``: weights, ``c``: nodes (each
    in ``[0, 1]``; ``c_i = sum_j a_ij``).  ``order`` is informative.
    """

    def __init__(self, name: str, a, b, c, order: int):
        a = [[Fraction(v) for v in row] for row in a]
        b = [Fraction(v) for v in b]
        c = [Fraction(v) for v in c]
        s = len(b)
        if len(a) != s or any(len(row) != s for row in a) or len(c) != s:
            raise ValueError("a must be s x s and b, c of length s")
        if any(a[i][j] != 0 for i in range(s) for j in range(i, s)):
            raise ValueError("an explicit method has a strictly lower-triangular a")
        if sum(b) != 1 or any(sum(a[i]) != c[i] for i in range(s)) or any(not 0 <= ci <= 1 for ci in c):
            raise ValueError("inconsistent tableau: need sum(b) = 1, c_i = sum_j a_ij in [0, 1]")
        self.name, self.order, self.stages = name, order, s
        self.a, self.b, self.c = a, b, c
        den = math.lcm(*(w.denominator for w in b))
        sub = math.lcm(*(ci.denominator for ci in c), 1)
        self._record = Tableau(
            np.array([[float(v) for v in row] for row in a], dtype=np.float64),
            np.array([float(w * den) for w in b], dtype=np.float64),
            float(den),
            np.array([int(ci * sub) for ci in c], dtype=np.int64),
            int(sub),
        )

    def __repr__(self) -> str:
        return f"ExplicitRKMK({self.name!r}, order {self.order}, {self.stages} stages)"

    def record(self) -> Tableau:
        """The tableau as the engine's compiled record."""
        return self._record

    @property
    def subdivisions(self) -> int:
        """Reference grid points per step (RK4: 2, the half steps)."""
        return self._record.subdivisions

    def grid(self, n_steps: int, dt: float) -> np.ndarray:
        """Times at which the reference is tabulated: ``j dt / subdivisions``."""
        sub = self._record.subdivisions
        return np.arange(sub * n_steps + 1) * (dt / sub) if sub > 1 else np.arange(n_steps + 1) * dt

    def describe(self) -> str:
        """One line naming the method and its order."""
        return f"{self.name} (Lie-group Runge-Kutta-Munthe-Kaas, order {self.order})"

    def energy_quadrature(self, sampling: str) -> str:
        """How the control energy is summed over a step for a sampling mode (``zoh`` or ``stage``)."""
        if sampling == "zoh":
            return "exact sum of |M_k|^2 dt (zero-order hold)"
        weights = ", ".join(str(int(v)) for v in self._record.b_num)
        return f"stage weights ({weights})/{int(self._record.b_den)} on |M|^2"


RKMK4 = ExplicitRKMK("RKMK4", [[0, 0, 0, 0], ["1/2", 0, 0, 0], [0, "1/2", 0, 0], [0, 0, 1, 0]],
                     ["1/6", "1/3", "1/3", "1/6"], [0, "1/2", "1/2", 1], order=4)
LIE_EULER = ExplicitRKMK("Lie-Euler", [[0]], [1], [0], order=1)


@jit(hot=True)
def stage_state(tab, s, h, w, Kv, ka, sig, ws):
    """Stage ``s``: ``sig <- h sum_j a_sj Kv_j`` and ``ws <- w + h sum_j a_sj ka_j``; returns
    ``J_r^{-1}(sig) ws`` (the stage's so(3) velocity) as three scalars."""
    g0 = g1 = g2 = 0.0
    v0 = v1 = v2 = 0.0
    for j in range(s):  # one pass over the earlier stages, the sums in registers
        a = tab.a[s, j]
        if a != 0.0:
            ha = h * a
            g0 += ha * Kv[j, 0]
            g1 += ha * Kv[j, 1]
            g2 += ha * Kv[j, 2]
            v0 += ha * ka[j, 0]
            v1 += ha * ka[j, 1]
            v2 += ha * ka[j, 2]
    sig[0], sig[1], sig[2] = g0, g1, g2
    v0 += w[0]
    v1 += w[1]
    v2 += w[2]
    ws[0], ws[1], ws[2] = v0, v1, v2
    if s == 0:  # sigma = 0: J_r^{-1}(0) w = w exactly
        return v0, v1, v2
    return jr_inv_times(g0, g1, g2, v0, v1, v2)


@jit(hot=True)
def finish_step(tab, h, R, w, Kv, ka, R_new, w_new, sig, E):
    """``R_new = R Exp(h sum_s b_s Kv_s)``, ``w_new = w + h sum_s b_s ka_s`` (E: 3x3 scratch)."""
    c = h / tab.b_den
    n = tab.b_num.shape[0]
    for comp in range(3):
        sg = 0.0
        acc = 0.0
        for s in range(n):
            b = tab.b_num[s]
            sg += b * Kv[s, comp]
            acc += b * ka[s, comp]
        sig[comp] = c * sg
        w_new[comp] = w[comp] + c * acc
    exp_into(sig, E)
    rotate_into(R, E, R_new)


@jit(hot=True)
def rotate_into(R, E, out):
    """``out <- R E`` for 3x3 matrices."""
    for a in range(3):
        for b in range(3):
            out[a, b] = R[a, 0] * E[0, b] + R[a, 1] * E[1, b] + R[a, 2] * E[2, b]
