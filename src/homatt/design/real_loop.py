"""The real loop's specs and its practical guarantee, in a spec sheet's terms.

Theorem 3's guarantees (:mod:`homatt.design.set_bounds`, certified by
:mod:`homatt.design.certificate`) are for the continuous-time loop with the exact inertia, exact
measurements and no disturbance.  A flown loop has a control period ``h`` (and maybe one period
of computation delay), a digital law, bounded measurement noise, an inertia known to a
fraction, and a disturbance torque.  It does not converge to zero: it reaches a neighbourhood
of the origin and stays there.  :class:`LoopSpecs` states that loop; :class:`PracticalGuarantee`
states what it achieves for every initial error of the set: the time ``T`` after which
``|theta_e| <= attitude_accuracy`` and ``|omega_e| <= rate_accuracy`` hold, and the peak torque
over the whole run.

``docs/real-loop.md`` derives the structure from homogeneity (the sampled loop at homogeneous
scale ``r`` is the loop at scale 1 with period ``h r^mu``; a time-scaled design with gains
``(l^2 K1, l k2, eps/l)`` at period ``h`` is the design at scale 1 with period ``l h``; noise
and disturbance enter through the ISS gains of Theorem 4) and gives the exponents.  The numbers
of a :class:`PracticalGuarantee` are **verified**, not certified: they are the worst values
measured by simulating the sampled loop (:mod:`homatt.studies.real_loop`) over the set's
corners and random points, the inertia set's vertices and random members, worst-sign and random
noise and disturbance directions, and by an adversary that searches the admissible inputs for
the worst run (:mod:`homatt.studies.falsify`: square-wave, sinusoidal, switched,
state-dependent and impulse-response noise, switching disturbances in either frame, inertias anywhere in
the interval, starts anywhere in the set), times stated margins; ``method`` says so and
``checked`` holds what was measured and searched.  No bound is proven for every admissible
sequence.  This module holds only the records (pure data, no simulation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._checks import number_in, real_number

__all__ = ["LoopSpecs", "PracticalGuarantee", "DIGITAL_LAWS", "gaussian_bound", "inertia_vertices",
           "ACCURACY_MARGIN", "TIME_MARGIN", "TORQUE_MARGIN"]

#: the digital laws a design can be flown with: the explicit zero-order hold of u_hom, and the
#: implicit and semi-implicit laws of :mod:`homatt.controllers.implicit` (``auto``: the design
#: search tries all three)
DIGITAL_LAWS = ("zoh", "implicit", "semi-implicit", "auto")

#: a verified bound is the worst the check and the adversary measured times these margins
#: (docs/real-loop.md, "Margins"): the adversary's worst is a lower bound on the supremum, and
#: 2x covers what a second adversary of another seed found beyond the first on the vehicles of
#: docs/real-loop.md; the time bound is the latest exit over the runs, 1.25x plus two periods
ACCURACY_MARGIN = 2.0
TIME_MARGIN = 1.25
TORQUE_MARGIN = 1.1


def _nonnegative(value, name: str) -> float:
    v = real_number(value, name, text=True)
    if v < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {v:g}")
    return v


def gaussian_bound(sigma: float, k: float = 3.0) -> tuple[float, float]:
    """A bound for :class:`LoopSpecs` from a Gaussian noise's standard deviation: ``(k sigma, p)``
    with ``p = erf(k / sqrt 2)`` the probability that one component of one sample lies within
    it (3 sigma: 0.9973; over ``n`` samples of 3 components the bound holds with ``p^(3n)``).
    A bounded-noise guarantee says nothing of the samples outside the bound."""
    sigma = _nonnegative(sigma, "sigma")
    k = real_number(k, "k")
    if not k > 0.0:
        raise ValueError(f"k must be > 0 (a k-sigma bound), got {k:g}")
    return k * sigma, math.erf(k / math.sqrt(2.0))


@dataclass(frozen=True)
class LoopSpecs:
    """The loop as flown (SI units).

    ``control_period`` h (s): the torque is computed every h and held (zero-order hold);
    ``delay``: 0, or 1 for one period of computation delay (the torque computed from the
    measurement of ``t_k`` acts from ``t_{k+1}``);
    ``digital_law``: ``"zoh"`` (u_hom held), ``"implicit"`` (homatt's implicit digital law,
    :class:`~homatt.controllers.ImplicitHomogeneousController`), ``"semi-implicit"``
    (:class:`~homatt.controllers.SemiImplicitHomogeneousController`) or ``"auto"`` (the design picks);
    ``attitude_noise`` (rad) and ``rate_noise`` (rad/s): bounds on each component of the
    measurement errors ``n_R`` (``R~ = Exp(n_R) R``) and ``n_w`` (``omega~ = omega + n_w``), the
    set of sequences a guarantee is verified over (:func:`gaussian_bound` maps a sigma);
    ``inertia_uncertainty`` D in [0, 0.5): the true inertia is any J with
    ``(1 - D) J0 <= J <= (1 + D) J0`` (Loewner order) while the torque law uses J0;
    ``disturbance_torque`` (N m): body torques of at most that norm, constant or varying.
    """

    control_period: float = 1e-3
    delay: int = 0
    digital_law: str = "zoh"
    attitude_noise: float = 0.0
    rate_noise: float = 0.0
    inertia_uncertainty: float = 0.0
    disturbance_torque: float = 0.0

    def __post_init__(self):
        h = real_number(self.control_period, "control_period", text=True)
        if not h > 0.0:
            raise ValueError(f"control_period must be > 0 s, got {h:g}")
        object.__setattr__(self, "control_period", h)
        if isinstance(self.delay, bool) or self.delay not in (0, 1):
            raise ValueError(f"delay must be 0 or 1 (control periods of computation delay), got {self.delay!r}")
        object.__setattr__(self, "delay", int(self.delay))
        if self.digital_law not in DIGITAL_LAWS:
            raise ValueError(f"digital_law must be one of {', '.join(DIGITAL_LAWS)}, got {self.digital_law!r}")
        for name in ("attitude_noise", "rate_noise", "disturbance_torque"):
            object.__setattr__(self, name, _nonnegative(getattr(self, name), name))
        if self.attitude_noise > 0.1:
            raise ValueError(f"attitude_noise must be at most 0.1 rad per component (a bounded sensor error), got "
                             f"{self.attitude_noise:g}")
        D = number_in(real_number(self.inertia_uncertainty, "inertia_uncertainty", text=True), "inertia_uncertainty",
                      0.0, 0.5)
        if D >= 0.5:
            raise ValueError(f"inertia_uncertainty must lie in [0, 0.5), got {D:g}")
        object.__setattr__(self, "inertia_uncertainty", D)

    @property
    def ideal(self) -> bool:
        """True if nothing but the sampling separates this loop from Theorem 3's."""
        return (self.delay == 0 and self.attitude_noise == 0.0 and self.rate_noise == 0.0
                and self.inertia_uncertainty == 0.0 and self.disturbance_torque == 0.0)

    @property
    def has_inputs(self) -> bool:
        """True when an adversary has inputs to choose besides the start: noise, a disturbance or
        an inertia error (a delay alone is deterministic)."""
        return bool(self.attitude_noise > 0.0 or self.rate_noise > 0.0 or self.disturbance_torque > 0.0
                    or self.inertia_uncertainty > 0.0)

    def as_dict(self) -> dict:
        """The specs as JSON-ready data."""
        return {"control_period": self.control_period, "delay": self.delay, "digital_law": self.digital_law,
                "attitude_noise": self.attitude_noise, "rate_noise": self.rate_noise,
                "inertia_uncertainty": self.inertia_uncertainty, "disturbance_torque": self.disturbance_torque}

    @classmethod
    def from_dict(cls, d: dict) -> "LoopSpecs":
        """The specs from the dict :meth:`as_dict` wrote (a saved design's ``"practical"``); an
        unknown key is a ValueError naming it, a missing one takes its default."""
        keys = ("control_period", "delay", "digital_law", "attitude_noise", "rate_noise", "inertia_uncertainty",
                "disturbance_torque")
        unknown = sorted(set(d) - set(keys))
        if unknown:
            raise ValueError(f"loop specs: unknown key {unknown[0]!r} (allowed: {', '.join(keys)})")
        return cls(**d)


def inertia_vertices(J0, D: float) -> np.ndarray:
    """``(8, 3, 3)``: the inertias ``S (I + D diag(s)) S`` with ``S = J0^(1/2)`` and every sign
    pattern ``s`` in ``{-1, 1}^3`` -- the vertices of the Loewner interval ``(1 - D) J0 <= J <=
    (1 + D) J0`` along J0's principal axes (``(1 +- D) J0`` among them)."""
    J0 = np.asarray(J0, dtype=np.float64).reshape(3, 3)
    w, Q = np.linalg.eigh(J0)
    S = (Q * np.sqrt(w)) @ Q.T
    signs = np.array([[sa, sb, sc] for sa in (-1, 1) for sb in (-1, 1) for sc in (-1, 1)], dtype=np.float64)
    M = np.einsum("ij,kj,jl->kil", Q, 1.0 + D * signs, Q.T)  # Q diag(1 + D s) Q^T
    out = S @ M @ S
    return 0.5 * (out + np.swapaxes(out, 1, 2))


@dataclass(frozen=True)
class PracticalGuarantee:
    """What the real loop achieves over the initial set, the inertia interval, the noise box and
    the disturbance bound, as far as ``method`` and ``checked`` say (verified: measured on the
    check's runs and against an adversary's search, never proven for every member):

    ``time_to_accuracy`` T (s): from T on, ``|theta_e| <= attitude_accuracy`` (rad) and
    ``|omega_e| <= rate_accuracy`` (rad/s); ``torque_bound`` (3,) N m: the largest ``|M_i|`` the
    controller commands over the whole run (with saturation at the limit, never above it;
    ``saturated``: the limit was reached in some run, so the guarantee is for the saturated
    loop); ``method``: ``"verified"`` -- measured on ``checked["runs"]`` simulated runs and the
    adversary's ``checked["adversary"]["runs"]`` up to ``checked["horizon"]`` s, times the margins
    in ``margins`` -- never ``"certified"`` (no part of the sampled loop's guarantee is proven in
    interval arithmetic yet); ``checked``: the measured worst values beside each bound
    (``checked["sampled"]``: the check's alone; ``checked["adversary"]``: the search's budget,
    seed and worst inputs, None if no adversary ran)."""

    loop: LoopSpecs
    time_to_accuracy: float
    attitude_accuracy: float
    rate_accuracy: float
    torque_bound: np.ndarray
    saturated: bool
    method: str
    checked: dict
    margins: dict = field(default_factory=lambda: {"accuracy": ACCURACY_MARGIN, "time": TIME_MARGIN,
                                                   "torque": TORQUE_MARGIN})

    def __post_init__(self):
        if self.method not in ("verified",):
            raise ValueError(f"method must be 'verified' (the sampled loop's bounds rest on simulation), got "
                             f"{self.method!r}")
        tb = np.array(self.torque_bound, dtype=np.float64).reshape(3)
        tb.setflags(write=False)
        object.__setattr__(self, "torque_bound", tb)

    def as_dict(self) -> dict:
        """The guarantee as JSON-ready data (the ``"practical"`` object of ``homatt design --json``)."""
        out = dict(self.loop.as_dict())
        out.update({
            "time_to_accuracy": self.time_to_accuracy, "attitude_accuracy": self.attitude_accuracy,
            "attitude_accuracy_deg": math.degrees(self.attitude_accuracy), "rate_accuracy": self.rate_accuracy,
            "torque_bound": self.torque_bound.tolist(), "saturated": self.saturated, "method": self.method,
            "margins": dict(self.margins), "checked": dict(self.checked),
        })
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "PracticalGuarantee":
        """The guarantee from the dict :meth:`as_dict` wrote (its loop specs included)."""
        keys = ("control_period", "delay", "digital_law", "attitude_noise", "rate_noise", "inertia_uncertainty",
                "disturbance_torque")
        loop = LoopSpecs.from_dict({k: d[k] for k in keys})
        return cls(loop, float(d["time_to_accuracy"]), float(d["attitude_accuracy"]), float(d["rate_accuracy"]),
                   np.asarray(d["torque_bound"], dtype=float), bool(d["saturated"]), d["method"], dict(d["checked"]),
                   dict(d.get("margins", {})))

    def lines(self) -> list[str]:
        """The guarantee in words, one line per bound with the measured worst beside it."""
        c = self.checked
        n = c["runs"]
        adv = c.get("adversary")
        over = ("square-wave, sinusoidal, switched, state-dependent and impulse-response noise, switching disturbances, "
                "inertias and starts") if self.loop.has_inputs else \
            "starts in the set; no noise, disturbance or inertia error to choose"
        searched = (f"{n} simulated runs of the sampled loop and an adversary's {adv['runs']} (differential evolution "
                    f"over {over}; seed {adv['seed']})") if adv else \
            f"{n} simulated runs of the sampled loop (no adversary searched the inputs)"
        return [
            f"  practical guarantee   verified (not certified) on {searched}, up to t = {c['horizon']:.6g} s",
            f"  pointing accuracy     |theta_e| <= {math.degrees(self.attitude_accuracy):.4g} deg "
            f"({self.attitude_accuracy:.4g} rad); worst measured {math.degrees(c['worst_attitude_error']):.4g} deg",
            f"  rate stability        |omega_e| <= {self.rate_accuracy:.4g} rad/s; worst measured "
            f"{c['worst_rate_error']:.4g} rad/s",
            f"  time to both          {self.time_to_accuracy:.6g} s after the start in the runs above; latest measured "
            f"{c['worst_time']:.6g} s",
            f"  peak torque           [{', '.join(f'{v:.4g}' for v in self.torque_bound)}] N m over the whole run; "
            f"measured [{', '.join(f'{v:.4g}' for v in c['peak_torque'])}]"
            + ("; the limit is reached: the guarantee is for the saturated loop" if self.saturated else ""),
        ]
