"""Desired attitude trajectories: R_d(t), omega_d(t) and d omega_d/dt (t).

A reference is a :class:`Reference`: ``evaluate(t) -> (R_d, omega_d, domega_d)``, batched over
``t`` (shapes ``t.shape + (3, 3)``, ``t.shape + (3,)``, ``t.shape + (3,)``), where ``omega_d`` is
the desired *body* angular velocity, ``dR_d/dt = R_d hat(omega_d)``.  What a user's callables
return is checked (shape, NaN/inf, rotation) on every evaluation.

* :class:`ConstantAttitude` -- fixed R_d, omega_d = 0;
* :class:`IntegratedReference` -- R_d from accurate integration of ``dR_d/dt = R_d hat(omega_d)``;
* :class:`PolynomialRate` -- ``omega_d(t)`` as a polynomial in t (exact derivative);
* :func:`homatt.experiments.constants.paper_reference` -- Section 5's trajectory (an
  ``IntegratedReference``; also ``homatt.paper_reference``);
* :class:`FunctionReference` -- all three given by user callables.

A simulation tabulates its reference once, on the integrator's grid, before the loop
(:meth:`Reference.tabulate`).  References whose evaluation is compiled (:meth:`Reference.record`:
constant attitude, integrated reference with a polynomial rate) let the real-time tracker
evaluate them inside its one compiled call.
"""

from __future__ import annotations

import math
import weakref
from typing import Callable, NamedTuple

import numpy as np

from .._checks import as_float_array, positive_number, real_number
from .._jit import LawRegistry, jit, run_chunked
from ..so3 import exp, log, matrix_to_quaternion, quaternion_to_matrix_into, validate_rotation

__all__ = [
    "Reference",
    "sample_reference",
    "reference_table",
    "ConstantAttitude",
    "EigenaxisSlew",
    "IntegratedReference",
    "PolynomialRate",
    "FunctionReference",
    "REFERENCE_LAWS",
    "reference_at",
]

REFERENCE_LAWS = LawRegistry("reference", ("p", "t", "Rd", "wd", "dwd"))


def reference_at(p, t, Rd, wd, dwd):
    """``(Rd, wd, dwd) <- reference at t`` for a compiled reference record; False if ``t`` is
    outside its domain."""
    return REFERENCE_LAWS[type(p)](p, t, Rd, wd, dwd)


REFERENCE_LAWS.overload(reference_at)


def _times(t) -> np.ndarray:
    t = as_float_array(t, "t")
    if not np.isfinite(t).all():
        raise ValueError("t contains NaN or inf")
    return t


def _checked(value, shape, name: str) -> np.ndarray:
    """A user callable's output as float64 of ``shape`` (reshaped if the size matches)."""
    arr = as_float_array(value, name)
    if arr.shape != shape:
        if arr.size != math.prod(shape):
            raise ValueError(f"{name} returned shape {arr.shape}, expected {shape}")
        arr = arr.reshape(shape)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} returned NaN or inf")
    return arr


def sample_reference(reference, t):
    """``reference.evaluate(t)`` as C-contiguous float64 ``(R_d, omega_d, domega_d)`` of shapes
    ``t.shape + (3, 3)``, ``t.shape + (3,)``, ``t.shape + (3,)``.

    What a reference returns is checked here, once per call of a run or of a batched tracker step
    (a tuple of three arrays of those shapes, finite, R_d rotations), so a user's reference that
    returns NaN, a non-rotation or a wrong shape is named, not used.  References with a compiled
    record (homatt's own) produce checked values and are not checked again.
    """
    t = np.asarray(t, dtype=np.float64)
    out = reference.evaluate(t)
    name = type(reference).__name__
    if isinstance(reference, Reference) and reference.record() is not None:
        return tuple(np.ascontiguousarray(a, dtype=np.float64) for a in out)
    if not isinstance(out, (tuple, list)) or len(out) != 3:
        raise TypeError(f"reference {name}.evaluate(t) must return (R_d, omega_d, domega_d), got "
                        f"{type(out).__name__}")
    R = _checked(out[0], t.shape + (3, 3), f"reference {name}: R_d")
    R = validate_rotation(R, f"reference {name}: R_d(t)")
    w = _checked(out[1], t.shape + (3,), f"reference {name}: omega_d")
    dw = _checked(out[2], t.shape + (3,), f"reference {name}: domega_d")
    return tuple(np.ascontiguousarray(a, dtype=np.float64) for a in (R, w, dw))


@jit
def _table_into(p, t, out):
    """``out[k] <- (R_d (3 rows), omega_d, domega_d)`` at ``t[k]`` for a compiled reference
    record; False if a time lies outside its domain."""
    ok = True
    for k in range(t.shape[0]):
        row = out[k]
        ok = reference_at(p, t[k], row[0:3], row[3], row[4]) and ok
    return ok


#: the largest table a reference keeps for its next run (bytes): 16 MB is ~110 s at 1 ms with RKMK4
TABLE_CACHE_BYTES = 16 * 2 ** 20

# reference -> (grid key, its record, table): beside the references, not in them, so that a reference
# pickled (to a Dask worker, say) does not carry megabytes of table, and one collected drops its own
_TABLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def reference_table(reference, t, key=None) -> np.ndarray:
    """The reference at times ``t`` (1-D) as one C-contiguous ``(len(t), 5, 3)`` table: ``R_d``'s
    three rows, ``omega_d``, ``domega_d`` -- the engine's layout.  A reference with a compiled
    record is evaluated straight into it (the same kernels as its ``evaluate``); any other through
    :func:`sample_reference`, checked.

    ``key`` (hashable) names the grid ``t`` exactly (the simulator passes its integrator's
    subdivisions per step, the number of steps and the step): the last table of a reference with a
    compiled record (up to :data:`TABLE_CACHE_BYTES`) is then kept beside it, weakly, and returned
    for the same key and record, as a batch's rows share one table -- so a loop of single runs
    tabulates once.  Records are read-only by contract (nothing of homatt writes them); the table is
    read by the engine, never written, and results receive copies.  A reference that cannot be a
    weak dictionary key (unhashable, or without weak references) is tabulated every time."""
    t = np.ascontiguousarray(t, dtype=np.float64)
    record = reference.record() if isinstance(reference, Reference) else None
    if record is None:
        R, w, dw = sample_reference(reference, t)
        return np.ascontiguousarray(np.concatenate([R, w[:, None], dw[:, None]], axis=1))
    try:
        cached = _TABLES.get(reference) if key is not None else None
    except TypeError:  # unhashable, or no weak references: no cache
        cached, key = None, None
    if cached is not None and cached[0] == key and cached[1] is record:
        return cached[2]
    table = np.empty((t.shape[0], 5, 3))
    if not _table_into(record, t, table):
        raise ValueError(f"reference {type(reference).__name__}: a time of the grid lies outside its domain")
    if key is not None and table.nbytes <= TABLE_CACHE_BYTES:
        _TABLES[reference] = (key, record, table)
    return table


class Reference:
    """Base class of references (see module doc)."""

    def evaluate(self, t):  # pragma: no cover - abstract
        """``(R_d, omega_d, domega_d)`` at times ``t``: shapes ``t.shape + (3, 3)``, ``(3,)``, ``(3,)``."""
        raise NotImplementedError

    def tabulate(self, times: np.ndarray):
        """``(R_d, omega_d, domega_d)`` on a time grid, as C-contiguous float64 arrays (checked:
        see :func:`sample_reference`)."""
        return sample_reference(self, times)

    def record(self):
        """A compiled-evaluation record (see :func:`reference_at`), or None."""
        return None


# ------------------------------------------------------------------------- constant attitude
class ConstantRecord(NamedTuple):
    R: np.ndarray


@REFERENCE_LAWS.register(ConstantRecord)
@jit(hot=True)
def _constant_at(p, t, Rd, wd, dwd):
    for a in range(3):
        wd[a] = 0.0
        dwd[a] = 0.0
        for b in range(3):
            Rd[a, b] = p.R[a, b]
    return True


class ConstantAttitude(Reference):
    """Constant desired attitude (regulation): ``R_d(t) = R_d``, ``omega_d = 0``."""

    def __init__(self, R_d=None):
        self.R_d = np.eye(3) if R_d is None else validate_rotation(R_d, "R_d")
        if self.R_d.shape != (3, 3):
            raise ValueError("ConstantAttitude takes one rotation matrix (3, 3)")
        self._record = ConstantRecord(np.array(self.R_d))

    def __repr__(self) -> str:
        return f"ConstantAttitude(R_d={self.R_d.tolist()})"

    def evaluate(self, t):
        t = _times(t)
        R = np.broadcast_to(self.R_d, t.shape + (3, 3)).copy()
        z = np.zeros(t.shape + (3,))
        return R, z, z.copy()

    def record(self) -> ConstantRecord:
        return self._record


# ------------------------------------------------------------------------ eigenaxis slew
@jit
def _bang_bang_rows(angle, alpha, v0, t, out):
    """``out[k] <- (phi, phi', phi'')`` of the minimum-time bang-bang profile at ``t[k]`` from
    ``phi = 0``, ``phi' = v0`` to rest at ``angle`` with ``|phi''| <= alpha``: ``+alpha`` up to the
    switch ``t_s = (v_p - v0)/alpha`` at the peak rate ``v_p = sqrt(alpha angle + v0^2/2)``, ``-alpha``
    until ``T = t_s + v_p/alpha``, then at rest (``v0 <= 0``: moving away from the target at the start,
    or at rest; ``v0 > 0`` only up to ``sqrt(2 alpha angle)``, where no acceleration phase is left)."""
    vp = math.sqrt(alpha * angle + 0.5 * v0 * v0)
    ts = (vp - v0) / alpha
    T = ts + vp / alpha
    for k in range(t.shape[0]):
        s = t[k]
        if s <= 0.0:
            out[k, 0], out[k, 1], out[k, 2] = 0.0, v0, alpha
        elif s < ts:
            out[k, 0], out[k, 1], out[k, 2] = v0 * s + 0.5 * alpha * s * s, v0 + alpha * s, alpha
        elif s < T:
            r = T - s
            out[k, 0], out[k, 1], out[k, 2] = angle - 0.5 * alpha * r * r, alpha * r, -alpha
        else:
            out[k, 0], out[k, 1], out[k, 2] = angle, 0.0, 0.0


class EigenaxisSlew(Reference):
    """A slew about one axis to rest at a target, planned as the eigenaxis bang-bang profile:
    ``R_d(t) = R_start Exp(phi(t) e)`` with ``e`` the unit axis (body frame of ``R_start``) of
    ``R_start^T R_target = Exp(angle e)``, ``omega_d = phi'(t) e``, ``domega_d = phi''(t) e`` (body
    frame); ``phi'' = +alpha`` until the switch, ``-alpha`` until ``duration``, then at rest at
    ``R_target``.  From rest (``start_rate = 0``) the switch is at ``T/2`` and ``T = 2 sqrt(angle/alpha)``;
    from a rate ``phi'(0) = start_rate`` along ``e`` (negative: turning away from the target) the
    double integrator's minimum-time profile.  The feed-forward torque of eq. (23) along it is
    ``J e phi'' + phi'^2 e x J e``.

    Parameters
    ----------
    R_start, R_target : (3, 3)
        Body to inertial, at the start and at the end; the angle between them lies in (0, pi].
    acceleration : float
        ``alpha`` (rad/s^2) > 0 about the axis.
    start_rate : float
        ``phi'(0)`` (rad/s) about the axis, at most ``sqrt(2 alpha angle)`` (beyond it even full
        braking overshoots the target); the body starts with ``omega = start_rate e``.
    """

    def __init__(self, R_start, R_target, acceleration: float, start_rate: float = 0.0):
        self.R_start = validate_rotation(R_start, "R_start")
        self.R_target = validate_rotation(R_target, "R_target")
        if self.R_start.shape != (3, 3) or self.R_target.shape != (3, 3):
            raise ValueError("EigenaxisSlew takes one rotation matrix each for R_start and R_target (3, 3)")
        self.alpha = positive_number(acceleration, "acceleration")
        v = log(self.R_start.T @ self.R_target)
        self.angle = float(np.linalg.norm(v))
        if self.angle < 1e-9:
            raise ValueError("R_start and R_target are the same attitude: nothing to slew")
        self.axis = v / self.angle
        self.start_rate = real_number(start_rate, "start_rate")
        if self.start_rate > math.sqrt(2.0 * self.alpha * self.angle):
            raise ValueError(f"start_rate = {self.start_rate:g} rad/s towards the target exceeds sqrt(2 alpha angle) = "
                             f"{math.sqrt(2.0 * self.alpha * self.angle):.6g}: even full braking overshoots")
        peak = math.sqrt(self.alpha * self.angle + 0.5 * self.start_rate ** 2)
        self.switch = (peak - self.start_rate) / self.alpha
        self.duration = self.switch + peak / self.alpha

    @property
    def breakpoints(self) -> tuple:
        """The instants where the acceleration jumps, ``(switch, duration)``, and where the rate passes
        through zero (``-start_rate/alpha`` for a start turning away): sampled exactly by
        :meth:`~homatt.design.set_bounds.VehicleSpecs.with_reference`.  Between them ``phi''`` is
        constant and ``phi'`` affine, so each of eq. (23)'s feed-forward coefficients,
        ``c_i = phi'^2 (e x J e)_i + phi'' (J e)_i`` (a quadratic in t whose vertex is where ``phi' = 0``)
        and ``|g_i|`` (proportional to ``|phi'|``), takes its largest magnitude over any window of
        samples at one of them: the windows' sampled maxima are their maxima."""
        out = (self.switch, self.duration)
        return ((-self.start_rate / self.alpha,) + out) if self.start_rate < 0.0 else out

    def profile_parameters(self) -> dict:
        """The profile's numbers (``VehicleSpecs.reference_profile``: the certificate encloses the
        feed-forward from them in interval arithmetic)."""
        return {"axis": self.axis.tolist(), "angle": self.angle, "acceleration": self.alpha,
                "start_rate": self.start_rate, "switch": self.switch, "duration": self.duration}

    def __repr__(self) -> str:
        return (f"EigenaxisSlew(angle={self.angle:.6g} rad, axis={self.axis.round(6).tolist()}, "
                f"acceleration={self.alpha:g}, start_rate={self.start_rate:g}, duration={self.duration:.6g} s)")

    def profile(self, t) -> np.ndarray:
        """``(phi, phi', phi'')`` at ``t`` (``t.shape + (3,)``)."""
        t = _times(t)
        flat = np.ascontiguousarray(t.reshape(-1))
        out = np.empty((len(flat), 3))
        _bang_bang_rows(self.angle, self.alpha, self.start_rate, flat, out)
        return out.reshape(t.shape + (3,))

    def evaluate(self, t):
        t = _times(t)
        p = self.profile(t)
        R = self.R_start @ exp(p[..., 0, None] * self.axis)
        return R, p[..., 1, None] * self.axis, p[..., 2, None] * self.axis


# ------------------------------------------------------------------------ polynomial rate
@jit(hot=True)
def _polynomial(c, t, out, derivative):
    """``out <- sum_k c_k t^k`` (or its derivative) by Horner's rule, ``c (d + 1, 3)``."""
    d = c.shape[0] - 1
    for a in range(3):
        if derivative:
            acc = d * c[d, a] if d > 0 else 0.0
            for k in range(d - 1, 0, -1):
                acc = acc * t + k * c[k, a]
        else:
            acc = c[d, a]
            for k in range(d - 1, -1, -1):
                acc = acc * t + c[k, a]
        out[a] = acc


@jit
def _polynomial_rows(c, t, out, derivative):
    for k in range(t.shape[0]):
        _polynomial(c, t[k], out[k], derivative)


class PolynomialRate:
    """``omega_d(t) = sum_k c_k t^k`` (body frame), ``coefficients`` of shape ``(degree + 1, 3)``.

    Callable (vectorised over ``t``); :meth:`derivative` is the exact ``d omega_d/dt``.
    """

    def __init__(self, coefficients):
        c = as_float_array(coefficients, "coefficients", copy=True)
        if c.ndim == 1 and c.shape == (3,):
            c = c[None]
        if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] < 1:
            raise ValueError(f"coefficients must have shape (degree + 1, 3), got {c.shape}")
        if not np.isfinite(c).all():
            raise ValueError("coefficients contain NaN or inf")
        self.coefficients = np.ascontiguousarray(c)

    def __repr__(self) -> str:
        return f"PolynomialRate({self.coefficients.tolist()})"

    def _eval(self, t, derivative: bool) -> np.ndarray:
        t = _times(t)
        flat = np.ascontiguousarray(t.reshape(-1))
        out = np.empty((len(flat), 3))
        _polynomial_rows(self.coefficients, flat, out, derivative)
        return out.reshape(t.shape + (3,))

    def __call__(self, t) -> np.ndarray:
        return self._eval(t, False)

    def derivative(self, t) -> np.ndarray:
        """The derivative, a PolynomialRate."""
        return self._eval(t, True)


# ---------------------------------------------------------------------- integrated reference
class HermiteRecord(NamedTuple):
    q: np.ndarray  # (n, 4) unit quaternions (w, x, y, z) on the table grid
    dq: np.ndarray  # (n, 4) their exact derivatives q * (0, omega_d)/2
    step: float
    horizon: float
    rate: np.ndarray  # (d + 1, 3) polynomial omega_d


@jit(hot=True)
def hermite_attitude(q, dq, step, horizon, t, out):
    """``out <-`` R_d(t) by cubic Hermite interpolation of the quaternion table (renormalised);
    False if t is outside ``[0, horizon]``."""
    if not (t >= -1e-12 and t <= horizon * (1.0 + 1e-12)):
        return False
    u = min(max(t, 0.0), horizon) / step
    k = min(int(u), q.shape[0] - 2)
    s = u - k
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = (s3 - 2.0 * s2 + s) * step
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = (s3 - s2) * step
    qw = h00 * q[k, 0] + h10 * dq[k, 0] + h01 * q[k + 1, 0] + h11 * dq[k + 1, 0]
    qx = h00 * q[k, 1] + h10 * dq[k, 1] + h01 * q[k + 1, 1] + h11 * dq[k + 1, 1]
    qy = h00 * q[k, 2] + h10 * dq[k, 2] + h01 * q[k + 1, 2] + h11 * dq[k + 1, 2]
    qz = h00 * q[k, 3] + h10 * dq[k, 3] + h01 * q[k + 1, 3] + h11 * dq[k + 1, 3]
    quaternion_to_matrix_into(qw, qx, qy, qz, out)
    return True


@REFERENCE_LAWS.register(HermiteRecord)
@jit(hot=True)
def _hermite_at(p, t, Rd, wd, dwd):
    if not hermite_attitude(p.q, p.dq, p.step, p.horizon, t, Rd):
        return False
    _polynomial(p.rate, t, wd, False)
    _polynomial(p.rate, t, dwd, True)
    return True


@jit
def _hermite_rows(q, dq, step, horizon, t, out):
    ok = True
    for k in range(t.shape[0]):
        ok = hermite_attitude(q, dq, step, horizon, t[k], out[k]) and ok
    return ok


def quaternion_rate(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``q * (0, w) / 2`` (Hamilton product, scalar first, body-frame rate), batched."""
    qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return 0.5 * np.stack([
        -qx * w[:, 0] - qy * w[:, 1] - qz * w[:, 2],
        qw * w[:, 0] + qy * w[:, 2] - qz * w[:, 1],
        qw * w[:, 1] - qx * w[:, 2] + qz * w[:, 0],
        qw * w[:, 2] + qx * w[:, 1] - qy * w[:, 0],
    ], axis=1)


_GAUSS_C = (0.5 - math.sqrt(3.0) / 6.0, 0.5 + math.sqrt(3.0) / 6.0)


@jit
def magnus_quaternions(q0, w1, w2, h, substeps, out):
    """``out[k]`` = q at ``t = k substeps h`` for ``dq/dt = q * (0, omega)/2`` (body-frame rate):
    the fourth-order Magnus integrator with Gauss-Legendre nodes, ``w1[j], w2[j]`` = omega at
    ``(j + 1/2 -+ sqrt(3)/6) h``: ``q_(j+1) = q_j * Exp(Omega_j)``,
    ``Omega_j = h/2 (w1 + w2) + sqrt(3)/12 h^2 (w1 x w2)`` (Iserles and Norsett; for the right
    action ``dR/dt = R hat(omega)`` the commutator term is ``+ w1 x w2``).  Unit norm is kept to
    rounding by construction and restored after each step."""
    c = math.sqrt(3.0) / 12.0 * h * h
    a, b, cq, d = q0[0], q0[1], q0[2], q0[3]
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = a, b, cq, d
    n = w1.shape[0]
    for j in range(n):
        x = 0.5 * h * (w1[j, 0] + w2[j, 0]) + c * (w1[j, 1] * w2[j, 2] - w1[j, 2] * w2[j, 1])
        y = 0.5 * h * (w1[j, 1] + w2[j, 1]) + c * (w1[j, 2] * w2[j, 0] - w1[j, 0] * w2[j, 2])
        z = 0.5 * h * (w1[j, 2] + w2[j, 2]) + c * (w1[j, 0] * w2[j, 1] - w1[j, 1] * w2[j, 0])
        ang = math.sqrt(x * x + y * y + z * z)
        half = 0.5 * ang
        cw = math.cos(half)
        # sin(half)/ang, with its series where ang is tiny
        sk = 0.5 - ang * ang / 48.0 if ang < 1e-4 else math.sin(half) / ang
        ex, ey, ez = sk * x, sk * y, sk * z
        a, b, cq, d = (a * cw - b * ex - cq * ey - d * ez, a * ex + b * cw + cq * ez - d * ey,
                       a * ey - b * ez + cq * cw + d * ex, a * ez + b * ey - cq * ex + d * cw)
        inv = 1.0 / math.sqrt(a * a + b * b + cq * cq + d * d)
        a, b, cq, d = a * inv, b * inv, cq * inv, d * inv
        if (j + 1) % substeps == 0:
            k = (j + 1) // substeps
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = a, b, cq, d
    return out


class IntegratedReference(Reference):
    """``R_d(t)`` from ``dR_d/dt = R_d hat(omega_d(t))``, ``R_d(0) = R_d0``, on ``[0, horizon]``.

    Integrated once, at construction, as the unit-quaternion ODE ``dq/dt = q * (0, omega_d)/2``
    by the compiled fourth-order Magnus integrator :func:`magnus_quaternions` (``substeps`` steps
    per table interval, omega_d evaluated in one vectorised call at all Gauss nodes), tabulated
    every ``table_step`` (default 0.25 ms) with the exact derivative.  ``evaluate`` interpolates the table by cubic Hermite polynomials (error
    <= h^4 max|d^4 q/dt^4|/384, ~1e-14 for the paper's trajectory) and renormalises, so ``R_d`` is
    a rotation to rounding and within 1e-10 of the exact solution (tested against an independent
    integration of the 9-entry matrix ODE).

    ``omega_d`` is a :class:`PolynomialRate` (then ``domega_d`` may be omitted and the whole
    evaluation is compiled, for the real-time tracker) or a callable of ``t`` vectorised over
    ``t``, with ``domega_d`` its derivative.
    """

    SUBSTEPS = 1  # Magnus steps per table interval: global error 2e-12 over 10 s on the paper's trajectory

    def __init__(self, omega_d: Callable, domega_d: Callable | None = None, R_d0=None,
                 horizon: float = 30.0, table_step: float = 2.5e-4):
        if not callable(omega_d):
            raise TypeError("omega_d must be a PolynomialRate or a callable of t")
        if domega_d is None:
            if not isinstance(omega_d, PolynomialRate):
                raise TypeError("domega_d is needed unless omega_d is a PolynomialRate")
            domega_d = omega_d.derivative
        if not callable(domega_d):
            raise TypeError("domega_d must be a callable of t")
        horizon = positive_number(horizon, "horizon")
        table_step = positive_number(table_step, "table_step")
        R0 = np.eye(3) if R_d0 is None else validate_rotation(R_d0, "R_d0")
        if R0.shape != (3, 3):
            raise ValueError("R_d0 must be one rotation matrix (3, 3)")
        self._w, self._dw = omega_d, domega_d
        self.horizon = horizon
        q0 = matrix_to_quaternion(R0, scalar_first=True)

        n = int(np.ceil(horizon / table_step)) + 1
        self._step = horizon / (n - 1)
        grid = np.arange(n) * self._step
        sub = self.SUBSTEPS
        h = self._step / sub
        starts = np.arange((n - 1) * sub) * h
        nodes = np.concatenate([starts + _GAUSS_C[0] * h, starts + _GAUSS_C[1] * h])
        w_nodes = _checked(omega_d(nodes), (len(nodes), 3), "omega_d(t)")
        m = len(starts)
        q = magnus_quaternions(q0, np.ascontiguousarray(w_nodes[:m]), np.ascontiguousarray(w_nodes[m:]), h, sub,
                               np.empty((n, 4)))
        w = _checked(omega_d(grid), (n, 3), "omega_d(t)")
        self._q = np.ascontiguousarray(q)
        self._dq = np.ascontiguousarray(quaternion_rate(q, w))
        self._record = None
        if isinstance(omega_d, PolynomialRate) and domega_d == omega_d.derivative:
            self._record = HermiteRecord(self._q, self._dq, float(self._step), float(horizon),
                                         omega_d.coefficients)

    def record(self):
        return self._record

    def _check_range(self, t: np.ndarray) -> None:
        if (t < -1e-12).any() or (t > self.horizon * (1 + 1e-12)).any():
            raise ValueError(
                f"t must lie in [0, horizon = {self.horizon:g}] s for this reference "
                "(build it with a larger horizon)"
            )

    def attitude(self, t) -> np.ndarray:
        """``R_d(t)`` alone (the table interpolation), batched."""
        t = _times(t)
        self._check_range(t)
        flat = np.ascontiguousarray(t.reshape(-1))
        out = np.empty((len(flat), 3, 3))

        def run(a, b):
            _hermite_rows(self._q, self._dq, self._step, self.horizon, flat[a:b], out[a:b])

        run_chunked(run, len(flat), 1 << 15)
        return out.reshape(t.shape + (3, 3))

    def evaluate(self, t):
        t = _times(t)
        R = self.attitude(t)
        w = _checked(self._w(t), t.shape + (3,), "omega_d(t)")
        dw = _checked(self._dw(t), t.shape + (3,), "domega_d(t)")
        return R, w, dw


class FunctionReference(Reference):
    """A reference given by three callables ``R_d(t)``, ``omega_d(t)``, ``domega_d(t)``
    (vectorised over ``t``; the caller is responsible for their consistency).  Their outputs
    are checked on every evaluation: shapes, NaN/inf, and that ``R_d(t)`` are rotations."""

    def __init__(self, R_d: Callable, omega_d: Callable, domega_d: Callable):
        for f, name in ((R_d, "R_d"), (omega_d, "omega_d"), (domega_d, "domega_d")):
            if not callable(f):
                raise TypeError(f"{name} must be callable")
        self._R, self._w, self._dw = R_d, omega_d, domega_d

    def evaluate(self, t):
        t = _times(t)
        R = validate_rotation(_checked(self._R(t), t.shape + (3, 3), "R_d(t)"), "R_d(t)")
        w = _checked(self._w(t), t.shape + (3,), "omega_d(t)")
        dw = _checked(self._dw(t), t.shape + (3,), "domega_d(t)")
        return R, w, dw

