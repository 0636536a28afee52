"""A homogeneous rate-setpoint law for cascades (the attitude loop of PX4-style autopilots).

A cascade's attitude loop does not command a torque: it gives the body-rate setpoint that an
inner rate loop (its own integrator and gyro filtering, at a higher rate) tracks.  With an
ideal rate loop, ``omega = omega_sp``, the error kinematics of paper eq. (19),
``d theta_e/dt = J_r^{-1}(theta_e) omega_e`` with ``omega_e = R_d (omega - omega_d)``, are the
whole loop, and the law::

    omega_e = v(theta_e) = -min(k |theta_e|^(1+mu), w_max) theta_e / |theta_e|,
    omega_sp = omega_d + R_d^T v(theta_e)

(``mu`` in [-1, 0], gain ``k`` in (rad/s) / rad^(1+mu), rate limit ``w_max``) makes it homogeneous
of degree ``mu`` for the standard dilation (``v(l theta) = l^(1+mu) v(theta)`` below the rate
limit).  Since ``J_r^{-1}(theta)^T theta = theta``, ``d|theta_e|/dt = theta_e . v / |theta_e| =
-min(k |theta_e|^(1+mu), w_max)`` exactly, on the whole ball ``|theta_e| <= pi`` (at ``|theta_e| = pi``
the error map jumps to ``-theta_e``, the angle does not): the angle falls at the rate limit
down to ``theta* = (w_max/k)^(1/(1+mu))``, then reaches 0 within ``theta*^(-mu) / (-mu k)`` for
``mu < 0`` (finite time; exponentially, rate ``k``, for ``mu = 0``, PX4's proportional law).
:meth:`HomogeneousRateLaw.time_to` is that guarantee; it holds for the ideal rate loop only, and
``docs/multirotor.md`` measures it with RotorPy's real one.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import number_in, positive_number
from .._jit import jit, run_chunked
from ..so3 import log_into, validate_rotation, validate_vectors

__all__ = ["HomogeneousRateLaw", "error_rate_into", "body_rate_setpoint_into", "axis_rate_setpoint_into"]


@jit(hot=True)
def error_rate_into(gain, mu, rate_limit, theta, out):
    """``out <- v(theta) = -min(k |theta|^(1+mu), w_max) theta/|theta|`` (0 at theta = 0)."""
    t = math.sqrt(theta[0] * theta[0] + theta[1] * theta[1] + theta[2] * theta[2])
    if t == 0.0:
        out[0] = out[1] = out[2] = 0.0
        return
    speed = min(gain * t ** (1.0 + mu), rate_limit)
    for i in range(3):
        out[i] = -speed * theta[i] / t


@jit(hot=True)
def _attitude_error_into(R, Rd, work):
    """``work`` rows 0-2 <- ``R R_d^T``, row 3 <- ``theta_e = Log(R R_d^T)``; returns ``|theta_e|``."""
    Re = work[:3]
    for i in range(3):
        for j in range(3):
            Re[i, j] = R[i, 0] * Rd[j, 0] + R[i, 1] * Rd[j, 1] + R[i, 2] * Rd[j, 2]
    theta = work[3]
    log_into(Re, theta)
    return math.sqrt(theta[0] * theta[0] + theta[1] * theta[1] + theta[2] * theta[2])


@jit(hot=True)
def body_rate_setpoint_into(gain, mu, rate_limit, R, Rd, wd, out, work):
    """``out <- omega_d + R_d^T v(Log(R R_d^T))`` (module docstring); ``work`` (5, 3): rows 0-2 the
    matrix ``R R_d^T``, row 3 ``theta_e``, row 4 ``v``.  Returns ``|theta_e|``."""
    t = _attitude_error_into(R, Rd, work)
    theta, v = work[3], work[4]
    error_rate_into(gain, mu, rate_limit, theta, v)
    for i in range(3):
        out[i] = wd[i] + Rd[0, i] * v[0] + Rd[1, i] * v[1] + Rd[2, i] * v[2]
    return t


@jit(hot=True)
def axis_rate_setpoint_into(gains, mu, rate_limit, axis_limits, yaw_rate, R, Rd, wd, out, work):
    """The per-axis law (PX4's parameters): ``theta_b = R_d^T Log(R R_d^T)`` (the error in the
    reference's body axes), ``v_b = -|theta_e|^mu diag(gains) theta_b`` scaled down to
    ``|v_b| <= rate_limit``, ``out <- omega_d + v_b + yaw_rate R^T e_3`` (a yaw-rate feed-forward
    about the world z axis, PX4's ``yawspeed_setpoint``), then each component clipped to
    ``+-axis_limits`` (the feed-forward inside the limits).  ``work`` (5, 3) as for
    :func:`body_rate_setpoint_into`.  Returns ``|theta_e|``."""
    t = _attitude_error_into(R, Rd, work)
    theta, v = work[3], work[4]
    v[0] = v[1] = v[2] = 0.0
    if t > 0.0:
        s = t ** mu
        n2 = 0.0
        for i in range(3):
            v[i] = -s * gains[i] * (Rd[0, i] * theta[0] + Rd[1, i] * theta[1] + Rd[2, i] * theta[2])
            n2 += v[i] * v[i]
        n = math.sqrt(n2)
        if n > rate_limit:
            for i in range(3):
                v[i] *= rate_limit / n
    for i in range(3):
        w = wd[i] + v[i] + yaw_rate * R[2, i]
        if w > axis_limits[i]:
            w = axis_limits[i]
        elif w < -axis_limits[i]:
            w = -axis_limits[i]
        out[i] = w
    return t


@jit
def _axis_rate_rows(gains, mu, rate_limit, axis_limits, yaw_rate, R, Rd, wd, out, work):
    for k in range(R.shape[0]):
        axis_rate_setpoint_into(gains, mu, rate_limit, axis_limits, yaw_rate, R[k], Rd[k], wd[k], out[k], work)


@jit
def _error_rate_rows(gain, mu, rate_limit, X, out):
    for k in range(X.shape[0]):
        error_rate_into(gain, mu, rate_limit, X[k], out[k])


@jit
def _body_rate_rows(gain, mu, rate_limit, R, Rd, wd, out, work):
    for k in range(R.shape[0]):
        body_rate_setpoint_into(gain, mu, rate_limit, R[k], Rd[k], wd[k], out[k], work)


class HomogeneousRateLaw:
    """The rate-setpoint law ``omega_sp = omega_d + R_d^T v(theta_e)`` of the module docstring.

    Parameters
    ----------
    gain : float
        ``k`` > 0, (rad/s) per rad^(1+mu): the error's closing rate at ``|theta_e| = 1 rad``.
    mu : float
        Homogeneity degree in [-1, 0]: finite time for ``mu < 0``, PX4's proportional law at 0.
    rate_limit : float
        ``w_max`` (rad/s) > 0, the largest ``|omega_e|`` commanded (inf: none).
    """

    def __init__(self, gain, mu=-0.2, rate_limit=math.inf, *, axis_gains=None, axis_rate_limits=None):
        self.gain = positive_number(gain, "gain")
        self.mu = number_in(mu, "mu", -1.0, 0.0)
        rl = float(rate_limit) if isinstance(rate_limit, (int, float)) and not isinstance(rate_limit, bool) else None
        if rl is None or math.isnan(rl) or rl <= 0.0:
            raise ValueError(f"rate_limit must be a number > 0 (inf: none), got {rate_limit!r}")
        self.rate_limit = rl
        self.axis_gains = None if axis_gains is None else self._three(axis_gains, "axis_gains", inf_ok=False)
        self.axis_rate_limits = None if axis_rate_limits is None else self._three(axis_rate_limits, "axis_rate_limits")

    @staticmethod
    def _three(values, name, inf_ok: bool = True) -> np.ndarray:
        arr = np.asarray(values, dtype=float) if not isinstance(values, str) else np.full(0, np.nan)
        ok = arr.shape == (3,) and not np.isnan(arr).any() and (arr > 0).all() and (inf_ok or np.isfinite(arr).all())
        if not ok:
            raise ValueError(f"{name} must be 3 numbers > 0 (roll, pitch, yaw{'; inf: none' if inf_ok else ''}), "
                             f"got {values!r}")
        arr = arr.copy()
        arr.setflags(write=False)
        return arr

    @classmethod
    def from_px4(cls, params: dict, mu: float = 0.0, rate_limit: float = math.inf) -> "HomogeneousRateLaw":
        """The law with PX4's multicopter attitude parameters: ``MC_ROLL_P``, ``MC_PITCH_P``,
        ``MC_YAW_P`` (1/s) as the per-axis gains and ``MC_ROLLRATE_MAX``, ``MC_PITCHRATE_MAX``,
        ``MC_YAWRATE_MAX`` (deg/s, as PX4 stores them) as the per-axis limits of the setpoint; degree
        ``mu`` (0: PX4's proportional law on the rotation vector).  Missing names are a ValueError
        naming them."""
        if not isinstance(params, dict):
            raise TypeError(f"params must be a dict of PX4 parameter names to values, got {type(params).__name__}")
        names = ("MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P", "MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX")
        missing = [n for n in names if n not in params]
        if missing:
            raise ValueError(f"params: missing {', '.join(missing)} (PX4's multicopter attitude parameters)")
        gains = [positive_number(params[n], n) for n in names[:3]]
        limits = [math.radians(positive_number(params[n], n)) for n in names[3:]]
        return cls(min(gains), mu, rate_limit, axis_gains=gains, axis_rate_limits=limits)

    @property
    def per_axis(self) -> bool:
        """True when per-axis gains or limits are set (the PX4 form, :func:`axis_rate_setpoint_into`)."""
        return self.axis_gains is not None or self.axis_rate_limits is not None

    def setpoint_into(self, R, Rd, wd, out, work, yaw_rate: float = 0.0) -> float:
        """One setpoint into ``out`` (compiled): the isotropic law, or the per-axis one with its
        yaw-rate feed-forward (``R``, ``Rd`` (3, 3), ``wd`` (3,), ``work`` (5, 3))."""
        if not self.per_axis and yaw_rate == 0.0:
            return body_rate_setpoint_into(self.gain, self.mu, self.rate_limit, R, Rd, wd, out, work)
        return axis_rate_setpoint_into(self._gains3, self.mu, self.rate_limit, self._limits3, float(yaw_rate), R, Rd,
                                       wd, out, work)

    @property
    def _gains3(self) -> np.ndarray:
        return np.full(3, self.gain) if self.axis_gains is None else np.ascontiguousarray(self.axis_gains)

    @property
    def _limits3(self) -> np.ndarray:
        return np.full(3, np.inf) if self.axis_rate_limits is None else np.ascontiguousarray(self.axis_rate_limits)

    def __repr__(self) -> str:
        extra = "" if self.axis_gains is None else f", axis_gains={self.axis_gains.tolist()}"
        extra += "" if self.axis_rate_limits is None else f", axis_rate_limits={self.axis_rate_limits.tolist()}"
        return f"HomogeneousRateLaw(gain={self.gain:g}, mu={self.mu:g}, rate_limit={self.rate_limit:g}{extra})"

    @property
    def knee(self) -> float:
        """``theta* = (w_max/k)^(1/(1+mu))`` (rad): above it the rate limit acts (inf: never)."""
        if not math.isfinite(self.rate_limit):
            return math.inf
        if self.mu == -1.0:
            return 0.0 if self.rate_limit <= self.gain else math.inf
        return (self.rate_limit / self.gain) ** (1.0 / (1.0 + self.mu))

    def error_rate(self, theta_e) -> np.ndarray:
        """``v(theta_e)`` (rad/s, ``(..., 3)``), the commanded ``omega_e``."""
        x = validate_vectors(theta_e, "theta_e")
        X = np.ascontiguousarray(x.reshape(-1, 3))
        out = np.empty_like(X)
        _error_rate_rows(self.gain, self.mu, self.rate_limit, X, out)
        return out.reshape(x.shape)

    def body_rate(self, R, R_d, omega_d=None, yaw_rate: float = 0.0) -> np.ndarray:
        """The body-rate setpoint ``omega_d + R_d^T v(Log(R R_d^T))`` (rad/s, body frame), batched
        over ``R (..., 3, 3)`` (body to world), ``R_d`` and ``omega_d`` (the reference's body rate;
        default 0).  With per-axis gains or limits, or a ``yaw_rate`` feed-forward (rad/s about the
        world z axis), the per-axis law :func:`axis_rate_setpoint_into`."""
        R = validate_rotation(R, "R")
        R_d = validate_rotation(R_d, "R_d")
        wd = np.zeros(3) if omega_d is None else validate_vectors(omega_d, "omega_d")
        try:
            shape = np.broadcast_shapes(R.shape[:-2], R_d.shape[:-2], wd.shape[:-1])
        except ValueError:
            raise ValueError(f"R {R.shape}, R_d {R_d.shape} and omega_d {wd.shape} do not broadcast together") from None
        A = np.ascontiguousarray(np.broadcast_to(R, shape + (3, 3)).reshape(-1, 3, 3))
        B = np.ascontiguousarray(np.broadcast_to(R_d, shape + (3, 3)).reshape(-1, 3, 3))
        W = np.ascontiguousarray(np.broadcast_to(wd, shape + (3,)).reshape(-1, 3))
        out = np.empty_like(W)

        y = float(yaw_rate)
        if not math.isfinite(y):
            raise ValueError(f"yaw_rate must be a finite number (rad/s), got {yaw_rate!r}")

        def run(lo, hi):
            if self.per_axis or y != 0.0:
                _axis_rate_rows(self._gains3, self.mu, self.rate_limit, self._limits3, y, A[lo:hi], B[lo:hi],
                                W[lo:hi], out[lo:hi], np.empty((5, 3)))
            else:
                _body_rate_rows(self.gain, self.mu, self.rate_limit, A[lo:hi], B[lo:hi], W[lo:hi], out[lo:hi],
                                np.empty((5, 3)))

        run_chunked(run, len(W), 1 << 15)
        return out.reshape(shape + (3,))

    def time_to(self, angle, accuracy: float = 0.0) -> float:
        """With an ideal rate loop: the time after which ``|theta_e| <= accuracy`` for good, from
        ``|theta_e(0)| = angle`` (rad, in [0, pi]): the rate-limited phase down to :attr:`knee`,
        then ``(a^-mu - b^-mu)/(-mu k)`` (``ln(a/b)/k`` for mu = 0, inf with accuracy 0).
        Exact (the module docstring's ``d|theta_e|/dt``), not a bound; for the isotropic law only (a
        law with per-axis gains or limits is a ValueError: its error does not close at one rate)."""
        if self.per_axis:
            raise ValueError("time_to is the isotropic law's (one gain, one limit); this law has per-axis gains or "
                             "limits, whose closing rate depends on the error's direction")
        a = number_in(angle, "angle", 0.0, math.pi)
        b = number_in(accuracy, "accuracy", 0.0, math.pi)
        if a <= b:
            return 0.0
        knee = self.knee
        t = 0.0
        if a > knee:
            t += (a - max(knee, b)) / self.rate_limit
            a = max(knee, b)
            if a <= b:
                return t
        if self.mu == 0.0:
            return t + (math.inf if b == 0.0 else math.log(a / b) / self.gain)
        m = -self.mu
        return t + (a ** m - b ** m) / (m * self.gain)
