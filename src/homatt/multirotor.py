"""A multirotor's attitude geometry: the attitude a thrust vector asks for and its rates, the
tilt-before-yaw split of an attitude error, and the body moments the rotors can give.

Conventions as everywhere in homatt: ``R`` maps body to inertial (world) frame, rates are in the
body frame; the thrust acts along the body z axis ``b3 = R e3``; world z points up (gravity
``-g e3``), as RotorPy and Lee et al. have it.

**The thrust attitude** (Lee, Leok, McClamroch, CDC 2010, eq. (4)-(6); Mellinger & Kumar, ICRA 2011
for the rates).  For a thrust vector ``a`` (mass-normalised, world frame; ``a = x_ddot + g e3`` for a
reference, or a position loop's ``F_des / m``) and a yaw angle ``psi``:
``b3 = a/|a|``, ``c1 = (cos psi, sin psi, 0)``, ``b2 = (b3 x c1)/|b3 x c1|``, ``b1 = b2 x b3``,
``R_d = [b1 b2 b3]``.  Since ``db_i/dt = (R_d omega_d) x b_i``, the body rates are
``omega_d = (b3 . db2/dt, b1 . db3/dt, b2 . db1/dt)`` and their derivatives
``domega_d = (d2b2 . b3 + db2 . db3, db1 . db3 + b1 . d2b3, db2 . db1 + b2 . d2b1)``, with the
derivatives of a normalised vector ``n/|n|``: ``(I - b b^T) n'/|n|`` and its own derivative
(:func:`_unit_derivatives`).  ``a' = jerk`` and ``a'' = snap`` of the reference (a position loop's
feedback terms have derivatives that need the measured acceleration: the hosts use the
reference's).

**Tilt before yaw** (the reduced-attitude idea of PX4's attitude controller, Brescianini &
D'Andrea's "tilt-prioritized" attitude control): the rotation ``Q`` that takes the body's thrust
axis ``b3 = R e3`` to the desired one ``R_d e3`` by the shortest arc gives the attitude
``R_red = Q R`` with the right thrust axis and the body's own yaw; ``R_red^T R_d = Rz(alpha)`` is
the remaining yaw error, and ``R_w = R_red Rz(w alpha)`` the reference with only the share ``w``
of it.  ``w = 1`` is ``R_d`` itself; with ``w < 1`` the reference depends on the state, so
Theorem 3's guarantee does not cover the loop (``docs/multirotor.md`` says what is measured).

**Attitude before thrust** (PX4's "airmode" idea): rotor thrusts ``f = B^+ [T; M]`` for a
collective ``T`` and moment ``M`` must lie in ``[f_min, f_max]``.  With ``u = B^+ e_1`` (the
thrusts of a unit collective, positive) and ``f_M = B^+ [0; M]``, every collective in
``[max_i (f_min - f_M)_i / u_i, min_i (f_max - f_M)_i / u_i]`` fits the moment; the collective
asked for is moved into that interval.  Where the interval is empty the yaw moment is scaled down
first, then roll and pitch (the largest share that fits), so the thrust axis turns before the
heading and the collective gives way to both (:func:`mix_attitude_first_into`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.optimize

from ._checks import as_float_array, number_in, positive_number, real_number
from ._jit import jit, run_chunked
from .so3 import exp_into, validate_rotation, validate_vectors

__all__ = ["thrust_attitude", "tilt_priority_attitude", "moment_limits", "allocation_matrix",
           "thrust_attitude_into", "tilt_priority_into", "MIN_THRUST_ACCELERATION", "mix_attitude_first",
           "mix_attitude_first_into"]

#: below this ``|a|`` (m/s^2) the thrust vector names no direction: the thrust attitude is undefined
MIN_THRUST_ACCELERATION = 1e-6
# below this |b3 x c1| the yaw direction is along the thrust axis (a 90 degree pitch): undefined
_MIN_HEADING = 1e-9


@jit(hot=True)
def _dot(x, y):
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


@jit(hot=True)
def _cross_into(x, y, out):
    o0 = x[1] * y[2] - x[2] * y[1]
    o1 = x[2] * y[0] - x[0] * y[2]
    o2 = x[0] * y[1] - x[1] * y[0]
    out[0], out[1], out[2] = o0, o1, o2


@jit(hot=True)
def _cross_derivatives(x, dx, ddx, y, dy, ddy, out, dout, ddout):
    """``out <- x x y`` and its first two time derivatives by the product rule,
    ``x' x y + x x y'`` and ``x'' x y + 2 x' x y' + x x y''`` (outputs distinct from the inputs)."""
    _cross_into(x, y, out)
    _cross_into(dx, y, dout)
    t0, t1, t2 = dout[0], dout[1], dout[2]
    _cross_into(x, dy, dout)
    dout[0] += t0
    dout[1] += t1
    dout[2] += t2
    _cross_into(ddx, y, ddout)
    t0, t1, t2 = ddout[0], ddout[1], ddout[2]
    _cross_into(dx, dy, ddout)
    t0, t1, t2 = t0 + 2.0 * ddout[0], t1 + 2.0 * ddout[1], t2 + 2.0 * ddout[2]
    _cross_into(x, ddy, ddout)
    ddout[0] += t0
    ddout[1] += t1
    ddout[2] += t2


@jit(hot=True)
def _unit_derivatives(n, dn, ddn, b, db, ddb):
    """``b = n/|n|`` and its first two time derivatives from ``n, n', n''``; returns ``|n|``.
    ``b' = (n' - b (b . n'))/|n|``; ``b'' = (n'' - b (b . n'') - b' (b . n') - b (b' . n'))/|n|
    - b' (b . n')/|n|`` (the derivative of the projection ``I - b b^T`` and of ``1/|n|``)."""
    r = math.sqrt(_dot(n, n))
    for i in range(3):
        b[i] = n[i] / r
    bn1 = _dot(b, dn)
    for i in range(3):
        db[i] = (dn[i] - b[i] * bn1) / r
    bn2 = _dot(b, ddn)
    dbn1 = _dot(db, dn)
    for i in range(3):
        ddb[i] = (ddn[i] - b[i] * bn2 - db[i] * bn1 - b[i] * dbn1) / r - db[i] * bn1 / r
    return r


@jit(hot=True)
def _undefined(R, w, dw):
    R[:, :] = math.nan
    w[:] = math.nan
    dw[:] = math.nan
    return 1


@jit(hot=True)
def thrust_attitude_into(a, da, dda, psi, dpsi, ddpsi, R, w, dw, work):
    """``R_d, omega_d, domega_d`` (into ``R`` (3, 3), ``w``, ``dw``) of the thrust vector ``a`` with
    derivatives ``da, dda`` and the yaw ``psi, dpsi, ddpsi`` (module docstring); ``work`` (12, 3).
    Returns 0, or 1 where the attitude is undefined (``|a|`` below :data:`MIN_THRUST_ACCELERATION`
    or the heading along the thrust axis); the outputs are then NaN."""
    if math.sqrt(_dot(a, a)) < MIN_THRUST_ACCELERATION:
        return _undefined(R, w, dw)
    b3, db3, ddb3 = work[0], work[1], work[2]
    c1, dc1, ddc1 = work[3], work[4], work[5]
    n, dn, ddn = work[6], work[7], work[8]
    b2, db2, ddb2 = work[9], work[10], work[11]
    _unit_derivatives(a, da, dda, b3, db3, ddb3)
    c, s = math.cos(psi), math.sin(psi)
    c1[0], c1[1], c1[2] = c, s, 0.0
    dc1[0], dc1[1], dc1[2] = -s * dpsi, c * dpsi, 0.0
    ddc1[0], ddc1[1], ddc1[2] = -s * ddpsi - c * dpsi * dpsi, c * ddpsi - s * dpsi * dpsi, 0.0
    # n = b3 x c1 and its derivatives; the heading's rows (work 3-5) then take b1 = b2 x b3
    _cross_derivatives(b3, db3, ddb3, c1, dc1, ddc1, n, dn, ddn)
    if math.sqrt(_dot(n, n)) < _MIN_HEADING:
        return _undefined(R, w, dw)
    _unit_derivatives(n, dn, ddn, b2, db2, ddb2)
    b1, db1, ddb1 = c1, dc1, ddc1
    _cross_derivatives(b2, db2, ddb2, b3, db3, ddb3, b1, db1, ddb1)
    for i in range(3):
        R[i, 0], R[i, 1], R[i, 2] = b1[i], b2[i], b3[i]
    w[0] = _dot(db2, b3)
    w[1] = _dot(b1, db3)
    w[2] = _dot(b2, db1)
    dw[0] = _dot(ddb2, b3) + _dot(db2, db3)
    dw[1] = _dot(db1, db3) + _dot(b1, ddb3)
    dw[2] = _dot(db2, db1) + _dot(b2, ddb1)
    return 0


@jit
def _thrust_attitude_rows(A, Y, R, W, DW, status, work):
    for k in range(A.shape[0]):
        status[k] = thrust_attitude_into(A[k, 0], A[k, 1], A[k, 2], Y[k, 0], Y[k, 1], Y[k, 2], R[k], W[k], DW[k],
                                         work)


def thrust_attitude(acceleration, jerk=None, snap=None, yaw=0.0, yaw_rate=0.0, yaw_acceleration=0.0):
    """``(R_d, omega_d, domega_d)`` of a thrust vector and a yaw (module docstring), batched.

    Parameters
    ----------
    acceleration, jerk, snap : (..., 3)
        The mass-normalised thrust vector ``a`` (m/s^2, world frame, e.g. ``x_ddot + g e3``) and
        its first two time derivatives (default 0).
    yaw, yaw_rate, yaw_acceleration : float or (...,)
        ``psi`` (rad) and its derivatives.

    Returns
    -------
    R_d, omega_d, domega_d
        ``(..., 3, 3)`` (body to world) and ``(..., 3)`` (body frame).

    Raises
    ------
    ValueError
        Where the attitude is undefined (a thrust vector below :data:`MIN_THRUST_ACCELERATION`, or
        a heading along the thrust axis)."""
    a = validate_vectors(acceleration, "acceleration")
    da = np.zeros_like(a) if jerk is None else validate_vectors(jerk, "jerk")
    dda = np.zeros_like(a) if snap is None else validate_vectors(snap, "snap")
    yaws = [as_float_array(v, name) for v, name in ((yaw, "yaw"), (yaw_rate, "yaw_rate"),
                                                    (yaw_acceleration, "yaw_acceleration"))]
    for v, name in zip(yaws, ("yaw", "yaw_rate", "yaw_acceleration")):
        if not np.isfinite(v).all():
            raise ValueError(f"{name} must be finite, got {v.tolist()}")
    try:
        shape = np.broadcast_shapes(a.shape[:-1], da.shape[:-1], dda.shape[:-1], *(v.shape for v in yaws))
    except ValueError:
        raise ValueError(f"acceleration {a.shape}, jerk {da.shape}, snap {dda.shape} and the yaw arrays "
                         f"{[v.shape for v in yaws]} do not broadcast together") from None
    A = np.ascontiguousarray(np.stack([np.broadcast_to(x, shape + (3,)) for x in (a, da, dda)], axis=-2)
                             .reshape(-1, 3, 3))
    Y = np.ascontiguousarray(np.stack([np.broadcast_to(v, shape) for v in yaws], axis=-1).reshape(-1, 3))
    n = A.shape[0]
    R, W, DW = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    status = np.zeros(n, dtype=np.int64)

    def run(lo, hi):
        _thrust_attitude_rows(A[lo:hi], Y[lo:hi], R[lo:hi], W[lo:hi], DW[lo:hi], status[lo:hi], np.empty((12, 3)))

    run_chunked(run, n, 1 << 15)
    if status.any():
        k = int(np.flatnonzero(status)[0])
        raise ValueError(f"acceleration: the thrust attitude is undefined at item {k} (a = {A[k, 0].tolist()}, "
                         f"yaw {Y[k, 0]:g}): |a| < {MIN_THRUST_ACCELERATION:g} m/s^2 or the heading lies along "
                         "the thrust axis")
    return R.reshape(shape + (3, 3)), W.reshape(shape + (3,)), DW.reshape(shape + (3,))


@jit(hot=True)
def tilt_priority_into(R, Rd, weight, out, work):
    """``out <- R_red Rz(weight alpha)`` (module docstring): the reference with the whole tilt
    correction and the share ``weight`` of the yaw correction; ``work`` (4, 3).  The shortest arc
    from ``b3 = R e3`` to ``R_d e3`` is ``Exp(phi k)`` with ``k`` the unit of ``b3 x b3_d``, ``phi =
    atan2(|b3 x b3_d|, b3 . b3_d)``; for opposite axes (``|b3 x b3_d| = 0``, ``b3 . b3_d < 0``) it is
    the half turn about the body's x axis.  ``weight = 1`` is ``R_d`` itself, exactly (as the C
    port takes it: a product that rounds would move ``R R_d^T`` off a half turn)."""
    if weight >= 1.0:
        for i in range(3):
            for j in range(3):
                out[i, j] = Rd[i, j]
        return
    x0 = R[1, 2] * Rd[2, 2] - R[2, 2] * Rd[1, 2]
    x1 = R[2, 2] * Rd[0, 2] - R[0, 2] * Rd[2, 2]
    x2 = R[0, 2] * Rd[1, 2] - R[1, 2] * Rd[0, 2]
    s = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    c = R[0, 2] * Rd[0, 2] + R[1, 2] * Rd[1, 2] + R[2, 2] * Rd[2, 2]
    phi = math.atan2(s, c)
    v = work[3]
    if s > 0.0:
        v[0], v[1], v[2] = phi * x0 / s, phi * x1 / s, phi * x2 / s
    elif c < 0.0:
        v[0], v[1], v[2] = math.pi * R[0, 0], math.pi * R[1, 0], math.pi * R[2, 0]
    else:
        v[0], v[1], v[2] = 0.0, 0.0, 0.0
    Q = work[:3]
    exp_into(v, Q)
    # R_red = Q R into out, then Rz(alpha) = R_red^T R_d: alpha from its first column
    for i in range(3):
        r0 = Q[i, 0] * R[0, 0] + Q[i, 1] * R[1, 0] + Q[i, 2] * R[2, 0]
        r1 = Q[i, 0] * R[0, 1] + Q[i, 1] * R[1, 1] + Q[i, 2] * R[2, 1]
        r2 = Q[i, 0] * R[0, 2] + Q[i, 1] * R[1, 2] + Q[i, 2] * R[2, 2]
        out[i, 0], out[i, 1], out[i, 2] = r0, r1, r2
    m00 = out[0, 0] * Rd[0, 0] + out[1, 0] * Rd[1, 0] + out[2, 0] * Rd[2, 0]
    m10 = out[0, 1] * Rd[0, 0] + out[1, 1] * Rd[1, 0] + out[2, 1] * Rd[2, 0]
    alpha = weight * math.atan2(m10, m00)
    ca, sa = math.cos(alpha), math.sin(alpha)
    for i in range(3):
        r0, r1 = out[i, 0], out[i, 1]
        out[i, 0] = ca * r0 + sa * r1
        out[i, 1] = -sa * r0 + ca * r1


@jit
def _tilt_rows(R, Rd, weight, out, work):
    for k in range(R.shape[0]):
        tilt_priority_into(R[k], Rd[k], weight, out[k], work)


def tilt_priority_attitude(R, R_d, yaw_weight: float) -> np.ndarray:
    """The tilt-prioritised reference ``R_red Rz(yaw_weight alpha)`` (module docstring), batched:
    the attitude with ``R_d``'s thrust axis and the share ``yaw_weight`` in [0, 1] of the yaw
    correction from ``R`` (1: ``R_d`` itself; 0: the body's own yaw, tilt only)."""
    R = validate_rotation(R, "R")
    R_d = validate_rotation(R_d, "R_d")
    weight = number_in(yaw_weight, "yaw_weight", 0.0, 1.0)
    try:
        shape = np.broadcast_shapes(R.shape[:-2], R_d.shape[:-2])
    except ValueError:
        raise ValueError(f"R {R.shape} and R_d {R_d.shape} do not broadcast together") from None
    A = np.ascontiguousarray(np.broadcast_to(R, shape + (3, 3)).reshape(-1, 3, 3))
    B = np.ascontiguousarray(np.broadcast_to(R_d, shape + (3, 3)).reshape(-1, 3, 3))
    out = np.empty_like(A)
    _tilt_rows(A, B, weight, out, np.empty((4, 3)))
    return out.reshape(shape + (3, 3))


def allocation_matrix(rotor_positions, rotor_directions, torque_coefficient: float) -> np.ndarray:
    """``(4, n)``: rotor thrusts (N, along body z) to ``[collective thrust; M_x; M_y; M_z]`` for rotors at
    ``rotor_positions`` (n, 3) (m, from the centre of mass, body axes) turning in ``rotor_directions``
    (n,) (+1/-1: the sign of each rotor's reaction torque about z per unit thrust, times
    ``torque_coefficient`` = yaw moment / thrust, m).  ``M = r x (f e3)`` gives ``(y f, -x f)``."""
    pos = as_float_array(rotor_positions, "rotor_positions")
    if pos.ndim != 2 or pos.shape[1] != 3 or len(pos) < 3 or not np.isfinite(pos).all():
        raise ValueError(f"rotor_positions must be finite (n, 3) with n >= 3 rotors, got shape {pos.shape}")
    dirs = as_float_array(rotor_directions, "rotor_directions")
    if dirs.shape != (len(pos),) or not np.isin(dirs, (-1.0, 1.0)).all():
        raise ValueError(f"rotor_directions must be {len(pos)} values of +1 or -1, got {dirs.tolist()}")
    k = positive_number(torque_coefficient, "torque_coefficient")
    return np.vstack([np.ones(len(pos)), pos[:, 1], -pos[:, 0], k * dirs])


def moment_limits(allocation, thrust_max, collective: float, thrust_min=0.0) -> np.ndarray:
    """Per-axis moment limits (N m, (3,)): for each body axis the largest ``|M_i|`` the rotors
    give in both signs with the collective thrust at ``collective`` (N) and the other two moments
    zero, each rotor's thrust within ``[thrust_min, thrust_max]`` (N): two linear programs per axis
    (scipy's HiGHS).  Raises ``ValueError`` if the rotors cannot hold ``collective`` with zero moment."""
    B = as_float_array(allocation, "allocation")
    if B.ndim != 2 or B.shape[0] != 4 or not np.isfinite(B).all():
        raise ValueError(f"allocation must be a finite (4, n) matrix, got shape {B.shape}")
    n = B.shape[1]
    hi = np.broadcast_to(as_float_array(thrust_max, "thrust_max"), (n,))
    lo = np.broadcast_to(as_float_array(thrust_min, "thrust_min"), (n,))
    if not (np.isfinite(hi).all() and np.isfinite(lo).all() and (lo >= 0).all() and (hi > lo).all()):
        raise ValueError(f"thrust_min and thrust_max must be finite with 0 <= min < max, got {lo.tolist()}, "
                         f"{hi.tolist()}")
    T = positive_number(collective, "collective")
    out = np.empty(3)
    for axis in range(3):
        best = math.inf
        others = [1 + j for j in range(3) if j != axis]
        for sign in (1.0, -1.0):
            res = scipy.optimize.linprog(-sign * B[1 + axis], A_eq=B[[0] + others], b_eq=[T, 0.0, 0.0],
                                         bounds=list(zip(lo, hi)), method="highs")
            if res.status != 0:
                raise ValueError(f"collective: the rotors cannot give {T:g} N with zero moment within thrusts "
                                 f"[{lo.min():g}, {hi.max():g}] N ({res.message})")
            best = min(best, sign * float(B[1 + axis] @ res.x))
        out[axis] = best
    return out


@jit(hot=True)
def _collective_interval(Binv, lo, hi, m0, m1, m2):
    """``(T_lo, T_hi)``: the collectives whose thrusts fit ``[lo, hi]`` with the moment ``m``."""
    t_lo, t_hi = -math.inf, math.inf
    for i in range(Binv.shape[0]):
        fm = Binv[i, 1] * m0 + Binv[i, 2] * m1 + Binv[i, 3] * m2
        u = Binv[i, 0]
        a, b = (lo[i] - fm) / u, (hi[i] - fm) / u
        if a > t_lo:
            t_lo = a
        if b < t_hi:
            t_hi = b
    return t_lo, t_hi


@jit(hot=True)
def _largest_share(Binv, lo, hi, b0, b1, b2, z0, z1, z2):
    """The largest ``c`` in [0, 1] for which some collective gives the moment ``b + c z`` within the
    thrusts (``b`` itself fits): per pair of rotors ``(i, j)`` the interval's bounds
    ``(lo_i - f_i(c)) / u_i <= (hi_j - f_j(c)) / u_j`` are linear in ``c`` (closed form, exact for
    any size of ``z``)."""
    c = 1.0
    n = Binv.shape[0]
    for i in range(n):
        ui = Binv[i, 0]
        bi = Binv[i, 1] * b0 + Binv[i, 2] * b1 + Binv[i, 3] * b2
        zi = Binv[i, 1] * z0 + Binv[i, 2] * z1 + Binv[i, 3] * z2
        for j in range(n):
            uj = Binv[j, 0]
            bj = Binv[j, 1] * b0 + Binv[j, 2] * b1 + Binv[j, 3] * b2
            zj = Binv[j, 1] * z0 + Binv[j, 2] * z1 + Binv[j, 3] * z2
            coef = zj / uj - zi / ui
            if coef > 0.0:
                bound = ((hi[j] - bj) / uj - (lo[i] - bi) / ui) / coef
                if bound < c:
                    c = bound
    return max(c, 0.0)


@jit(hot=True)
def mix_attitude_first_into(Binv, lo, hi, thrust, moment, out):
    """``out <- (T, M_x, M_y, M_z)`` realisable by rotors of thrusts ``[lo, hi]`` (module doc,
    "Attitude before thrust"): ``Binv`` is the allocation's pseudo-inverse ``(n, 4)`` whose first
    column is positive; the collective ``thrust`` is moved into the interval that fits the
    moment, the yaw moment (then roll and pitch) scaled down by the largest share that fits
    (:func:`_largest_share`) where no collective fits it."""
    m0, m1, m2 = moment[0], moment[1], moment[2]
    t_lo, t_hi = _collective_interval(Binv, lo, hi, m0, m1, m2)
    if not t_lo <= t_hi:
        t_lo, t_hi = _collective_interval(Binv, lo, hi, m0, m1, 0.0)
        if t_lo <= t_hi:  # roll and pitch fit: keep the share of the yaw that does
            m2 = _largest_share(Binv, lo, hi, m0, m1, 0.0, 0.0, 0.0, m2) * m2
        else:  # no yaw, and the share of roll and pitch that fits (hover fits)
            c = _largest_share(Binv, lo, hi, 0.0, 0.0, 0.0, m0, m1, 0.0)
            m0, m1, m2 = c * m0, c * m1, 0.0
        t_lo, t_hi = _collective_interval(Binv, lo, hi, m0, m1, m2)
        if not t_lo <= t_hi:  # the share's rounding: the nearest collective of the boundary
            t_hi = t_lo
    T = thrust
    if T < t_lo:
        T = t_lo
    if T > t_hi:
        T = t_hi
    out[0], out[1], out[2], out[3] = T, m0, m1, m2


def mix_attitude_first(allocation, thrust_max, thrust, moment, thrust_min=0.0) -> np.ndarray:
    """``(T, M)`` (4,) the rotors of ``allocation`` (4, n) give within ``[thrust_min, thrust_max]``
    (N) for the collective ``thrust`` (N) and body ``moment`` (3,) asked for: the moment kept
    before the collective, yaw given up before roll and pitch (module doc)."""
    B = as_float_array(allocation, "allocation")
    if B.ndim != 2 or B.shape[0] != 4 or not np.isfinite(B).all():
        raise ValueError(f"allocation must be a finite (4, n) matrix, got shape {B.shape}")
    n = B.shape[1]
    hi, lo = as_float_array(thrust_max, "thrust_max"), as_float_array(thrust_min, "thrust_min")
    for a, name in ((hi, "thrust_max"), (lo, "thrust_min")):
        if a.shape not in ((), (n,)):
            raise ValueError(f"{name} must be one number or {n} (one per rotor), got shape {a.shape}")
    hi = np.ascontiguousarray(np.broadcast_to(hi, (n,)), dtype=float)
    lo = np.ascontiguousarray(np.broadcast_to(lo, (n,)), dtype=float)
    if not (np.isfinite(hi).all() and np.isfinite(lo).all() and (lo >= 0).all() and (hi > lo).all()):
        raise ValueError(f"thrust_min and thrust_max must be finite with 0 <= min < max, got {lo.tolist()}, {hi.tolist()}")
    Binv = np.ascontiguousarray(np.linalg.pinv(B))
    if not (Binv[:, 0] > 0).all():
        raise ValueError("allocation: a unit collective must load every rotor (the pseudo-inverse's first column > 0)")
    M = validate_vectors(moment, "moment")
    if M.shape != (3,):
        raise ValueError(f"moment must be 3 numbers (N m), got shape {M.shape}")
    T = real_number(thrust, "thrust")
    out = np.empty(4)
    mix_attitude_first_into(Binv, lo, hi, T, np.ascontiguousarray(M, dtype=float), out)
    return out
