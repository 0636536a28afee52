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

__all__ = ["HomogeneousRateLaw", "error_rate_into", "body_rate_setpoint_into"]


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
def body_rate_setpoint_into(gain, mu, rate_limit, R, Rd, wd, out, work):
    """``out <- omega_d + R_d^T v(Log(R R_d^T))`` (module docstring); ``work`` (5, 3): rows 0-2 the
    matrix ``R R_d^T``, row 3 ``theta_e``, row 4 ``v``.  Returns ``|theta_e|``."""
    Re = work[:3]
    for i in range(3):
        for j in range(3):
            Re[i, j] = R[i, 0] * Rd[j, 0] + R[i, 1] * Rd[j, 1] + R[i, 2] * Rd[j, 2]
    theta, v = work[3], work[4]
    log_into(Re, theta)
    error_rate_into(gain, mu, rate_limit, theta, v)
    for i in range(3):
        out[i] = wd[i] + Rd[0, i] * v[0] + Rd[1, i] * v[1] + Rd[2, i] * v[2]
    return math.sqrt(theta[0] * theta[0] + theta[1] * theta[1] + theta[2] * theta[2])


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

    def __init__(self, gain, mu=-0.2, rate_limit=math.inf):
        self.gain = positive_number(gain, "gain")
        self.mu = number_in(mu, "mu", -1.0, 0.0)
        rl = float(rate_limit) if isinstance(rate_limit, (int, float)) and not isinstance(rate_limit, bool) else None
        if rl is None or math.isnan(rl) or rl <= 0.0:
            raise ValueError(f"rate_limit must be a number > 0 (inf: none), got {rate_limit!r}")
        self.rate_limit = rl

    def __repr__(self) -> str:
        return f"HomogeneousRateLaw(gain={self.gain:g}, mu={self.mu:g}, rate_limit={self.rate_limit:g})"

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

    def body_rate(self, R, R_d, omega_d=None) -> np.ndarray:
        """The body-rate setpoint ``omega_d + R_d^T v(Log(R R_d^T))`` (rad/s, body frame), batched
        over ``R (..., 3, 3)`` (body to world), ``R_d`` and ``omega_d`` (the reference's body rate;
        default 0)."""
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

        def run(lo, hi):
            _body_rate_rows(self.gain, self.mu, self.rate_limit, A[lo:hi], B[lo:hi], W[lo:hi], out[lo:hi],
                            np.empty((5, 3)))

        run_chunked(run, len(W), 1 << 15)
        return out.reshape(shape + (3,))

    def time_to(self, angle, accuracy: float = 0.0) -> float:
        """With an ideal rate loop: the time after which ``|theta_e| <= accuracy`` for good, from
        ``|theta_e(0)| = angle`` (rad, in [0, pi]): the rate-limited phase down to :attr:`knee`,
        then ``(a^-mu - b^-mu)/(-mu k)`` (``ln(a/b)/k`` for mu = 0, inf with accuracy 0).
        Exact (the module docstring's ``d|theta_e|/dt``), not a bound."""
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
