"""SO(3) and so(3): hat, vee, Exp, Log, right Jacobian and its inverse.

Conventions (used throughout homatt)
------------------------------------
* ``R`` maps body-frame vectors to the inertial frame; ``omega`` is the body angular velocity,
  ``dR/dt = R hat(omega)`` (paper eq. (dyn1)).
* ``hat(x)`` is the skew matrix of the paper's Notation section, ``hat(x) y = x x y``.
* ``exp(x) = Exp(x)`` is the matrix exponential of ``hat(x)`` (Rodrigues' formula, paper eq.
  (exp_log)); ``log(R) = Log(R)`` returns the rotation vector ``theta`` with ``|theta| <= pi``.
* ``right_jacobian(x)`` is ``J_r`` of the Appendix, eq. (J_r): ``d/dt Exp(x) = Exp(x)
  hat(J_r(x) dx/dt)``.  The paper's appendix calls it the "left" Jacobian; its formula and the
  kinematics ``d theta_e/dt = J_r^{-1}(theta_e) omega_e`` are those of the right Jacobian
  (SPEC-NOTES, Conventions).

Every function is batched over leading dimensions: vectors are ``(..., 3)``, matrices
``(..., 3, 3)``; all arithmetic is float64.

Numerical branches
------------------
Each coefficient that is 0/0 at angle 0 or at angle pi is written in a form that is exact there,
with its Taylor series below a threshold chosen so that the truncation error is below 1e-16
relative (series of ``x cot x``: Abramowitz & Stegun 4.3.70).
"""

from __future__ import annotations

import numpy as np

from . import _kernels

__all__ = [
    "hat",
    "vee",
    "cross",
    "exp",
    "log",
    "right_jacobian",
    "right_jacobian_inv",
    "validate_rotation",
    "validate_vectors",
    "rotation_angle",
    "quaternion_to_matrix",
    "matrix_to_quaternion",
    "from_scipy",
    "to_scipy",
    "ROTATION_TOLERANCE",
]

#: Largest accepted orthogonality defect ``max|R^T R - I|`` and determinant error ``|det R - 1|``
#: of an input rotation matrix.  Smaller defects are re-orthonormalised (polar projection).
ROTATION_TOLERANCE = 1e-6

# Below this angle the Taylor series of sinc are used (truncation error < 1e-17 relative).
_SMALL_ANGLE = 1e-2
# Coefficients whose closed form cancels (t - sin t, 1 - (t/2) cot(t/2)) switch to their series
# below this angle, where the closed form's relative error would exceed ~1e-13.
_CANCELLATION_ANGLE = 0.2


# --------------------------------------------------------------------------------------------
# validation helpers (public boundary)
# --------------------------------------------------------------------------------------------
def as_float_array(x, name: str, copy: bool = False) -> np.ndarray:
    """``x`` as a float64 array, or ``TypeError`` naming ``name`` (strings, objects, complex...)."""
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{name} must be an array of numbers, got {type(x).__name__}")
    try:
        return np.array(x, dtype=np.float64) if copy else np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers: {exc}") from None


def validate_vectors(x, name: str = "x", size: int = 3) -> np.ndarray:
    """Return ``x`` as a float64 array of shape ``(..., size)``; raise on bad shape or NaN/inf."""
    arr = as_float_array(x, name)
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def validate_rotation(R, name: str = "R", tol: float = ROTATION_TOLERANCE) -> np.ndarray:
    """Check that ``R`` (shape ``(..., 3, 3)``) holds rotation matrices and return it as float64.

    Raises ``ValueError`` if the shape is wrong, an entry is NaN/inf, or the orthogonality defect
    ``max|R^T R - I|`` or ``|det R - 1|`` exceeds ``tol`` (default :data:`ROTATION_TOLERANCE`).
    Matrices whose defect is between 1e-12 and ``tol`` are replaced by their nearest rotation
    (polar factor, via SVD), so that later products do not accumulate the defect.
    """
    arr = as_float_array(R, name)
    if arr.ndim < 2 or arr.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got {arr.shape}")
    if arr.ndim == 2 and _kernels.AVAILABLE:  # one matrix: a compiled check (real-time path)
        ortho, det = _kernels.rotation_defect(arr)
        if ortho <= 1e-12 and abs(det - 1.0) <= tol:
            return arr
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    gram = np.swapaxes(arr, -1, -2) @ arr
    ortho = np.abs(gram - np.eye(3)).max(axis=(-1, -2))
    det = np.linalg.det(arr)
    bad = (ortho > tol) | (np.abs(det - 1.0) > tol)
    if np.any(bad):
        idx = np.argwhere(np.atleast_1d(bad))[0]
        o = np.atleast_1d(ortho)[tuple(idx)]
        d = np.atleast_1d(det)[tuple(idx)]
        raise ValueError(
            f"{name} is not a rotation matrix (entry {tuple(int(i) for i in idx)}: "
            f"max|R^T R - I| = {o:.3g}, det = {d:.6g}; allowed defect {tol:g}); "
            "a rotation satisfies R^T R = I and det R = +1"
        )
    fix = ortho > 1e-12
    if np.any(fix):
        arr = arr.copy()
        u, _, vt = np.linalg.svd(arr[fix])
        arr[fix] = u @ vt
    return arr


# --------------------------------------------------------------------------------------------
# hat / vee
# --------------------------------------------------------------------------------------------
def hat(x) -> np.ndarray:
    """Skew-symmetric matrix of ``x`` (shape ``(..., 3)`` -> ``(..., 3, 3)``), ``hat(x) y = x x y``."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 0 or x.shape[-1] != 3:
        raise ValueError(f"hat expects shape (..., 3), got {x.shape}")
    out = np.zeros(x.shape + (3,))
    x1, x2, x3 = x[..., 0], x[..., 1], x[..., 2]
    out[..., 0, 1] = -x3
    out[..., 0, 2] = x2
    out[..., 1, 0] = x3
    out[..., 1, 2] = -x1
    out[..., 2, 0] = -x2
    out[..., 2, 1] = x1
    return out


def cross(a, b) -> np.ndarray:
    """``a x b`` over the last axis (broadcasting), without ``np.cross``'s per-call overhead."""
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1], axis=-1)


def vee(X) -> np.ndarray:
    """Inverse of :func:`hat`: ``(..., 3, 3) -> (..., 3)``.

    Uses the skew part ``(X - X^T)/2``, so a matrix that is skew up to rounding maps consistently.
    """
    X = np.asarray(X, dtype=np.float64)
    if X.ndim < 2 or X.shape[-2:] != (3, 3):
        raise ValueError(f"vee expects shape (..., 3, 3), got {X.shape}")
    return 0.5 * np.stack(
        [X[..., 2, 1] - X[..., 1, 2], X[..., 0, 2] - X[..., 2, 0], X[..., 1, 0] - X[..., 0, 1]],
        axis=-1,
    )


# --------------------------------------------------------------------------------------------
# scalar coefficient functions of the angle, each exact at 0 (and at pi where relevant)
# --------------------------------------------------------------------------------------------
def _sinc(t: np.ndarray) -> np.ndarray:
    """sin(t)/t; Taylor 1 - t^2/6 + t^4/120 - t^6/5040 below _SMALL_ANGLE."""
    small = t < _SMALL_ANGLE
    ts = np.where(small, 1.0, t)
    t2 = t * t
    series = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0))
    return np.where(small, series, np.sin(ts) / ts)


def _one_minus_cos_over_t2(t: np.ndarray) -> np.ndarray:
    """(1 - cos t)/t^2 = sinc(t/2)^2 / 2: no cancellation at any angle."""
    s = _sinc(0.5 * t)
    return 0.5 * s * s


def _t_minus_sin_over_t3(t: np.ndarray) -> np.ndarray:
    """(t - sin t)/t^3 = sum_k (-1)^k t^(2k)/(2k+3)!.

    The direct form loses ~6 eps/t^2 relative to cancellation, so the series (6 terms,
    truncation < 1e-20 at t = 0.2) is used below _CANCELLATION_ANGLE = 0.2.
    """
    small = t < _CANCELLATION_ANGLE
    ts = np.where(small, 1.0, t)
    t2 = t * t
    series = (1.0 / 6.0) * (
        1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0 * (1.0 - t2 / 110.0 * (1.0 - t2 / 156.0))))
    )
    return np.where(small, series, (ts - np.sin(ts)) / (ts * ts * ts))


def _jr_inv_coefficient(t: np.ndarray) -> np.ndarray:
    """Coefficient of hat(x)^2 in J_r^{-1}: 1/t^2 - (1 + cos t)/(2 t sin t).

    The printed form is 0/0 at t = pi.  Since (1 + cos t)/sin t = cot(t/2), it equals
    (1 - (t/2) cot(t/2))/t^2, which is finite on [0, pi] (1/pi^2 at pi, because cot(pi/2) = 0).
    The closed form loses ~12 eps/t^2 relative to cancellation, so below
    _CANCELLATION_ANGLE = 0.2 the series -sum_{n>=1} (-1)^n B_2n t^(2n-2)/(2n)! is used
    (x cot x, A&S 4.3.70): 1/12 + t^2/720 + t^4/30240 + t^6/1209600 + t^8/47900160
    + 691 t^10/1307674368000; truncation < 1e-19 relative at t = 0.2.
    """
    small = t < _CANCELLATION_ANGLE
    ts = np.where(small, 1.0, t)
    half = 0.5 * ts
    t2 = t * t
    series = 1.0 / 12.0 + t2 * (
        1.0 / 720.0
        + t2 * (1.0 / 30240.0 + t2 * (1.0 / 1209600.0 + t2 * (1.0 / 47900160.0 + t2 * (691.0 / 1307674368000.0))))
    )
    exact = (1.0 - half * np.cos(half) / np.sin(half)) / (ts * ts)
    return np.where(small, series, exact)


def rotation_angle(x) -> np.ndarray:
    """Euclidean norm of rotation vectors (``(..., 3) -> (...)``), overflow-safe (np.hypot)."""
    x = np.asarray(x, dtype=np.float64)
    return np.hypot(np.hypot(x[..., 0], x[..., 1]), x[..., 2])


# --------------------------------------------------------------------------------------------
# Exp / Log
# --------------------------------------------------------------------------------------------
def exp(x) -> np.ndarray:
    """Exp: rotation vector ``(..., 3)`` -> rotation matrix ``(..., 3, 3)`` (Rodrigues, eq. exp_log).

    ``Exp(x) = I + sinc|x| hat(x) + (1 - cos|x|)/|x|^2 hat(x)^2``; both coefficients are evaluated
    without cancellation, so tiny angles (down to 1e-300) keep full relative accuracy.
    """
    x = np.asarray(x, dtype=np.float64)
    if _kernels.AVAILABLE and x.ndim >= 1 and x.shape[-1] == 3:
        flat = np.ascontiguousarray(x.reshape(-1, 3))
        out = np.empty((flat.shape[0], 3, 3))
        _kernels.exp_batch(flat, out)
        return out.reshape(x.shape + (3,))
    return _exp_numpy(x)


def _exp_numpy(x: np.ndarray) -> np.ndarray:
    """NumPy path of :func:`exp` (also the reference the compiled kernel is tested against)."""
    t = rotation_angle(x)
    a = _sinc(t)[..., None, None]
    b = _one_minus_cos_over_t2(t)[..., None, None]
    X = hat(x)
    return np.eye(3) + a * X + b * (X @ X)


def matrix_to_quaternion(R, *, scalar_first: bool = False, canonical: bool = True) -> np.ndarray:
    """Unit quaternion of a rotation matrix by largest-pivot extraction (Shepperd 1978).

    The pivot (the largest of ``trace R, R_11, R_22, R_33``) keeps the divisor at least 1/2, so
    every component is accurate to a few ulp at all angles, pi included.  ``canonical`` makes the
    scalar part ``w >= 0`` (the quaternion of the rotation vector with ``|theta| <= pi``).
    Output order ``(x, y, z, w)`` (scipy's) or ``(w, x, y, z)`` if ``scalar_first``.
    No validation: call :func:`validate_rotation` first at a public boundary.
    """
    R = np.asarray(R, dtype=np.float64)
    r00, r11, r22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = r00 + r11 + r22
    d21 = R[..., 2, 1] - R[..., 1, 2]
    d02 = R[..., 0, 2] - R[..., 2, 0]
    d10 = R[..., 1, 0] - R[..., 0, 1]
    s01 = R[..., 0, 1] + R[..., 1, 0]
    s02 = R[..., 0, 2] + R[..., 2, 0]
    s12 = R[..., 1, 2] + R[..., 2, 1]
    # 4 p^2 for the pivot component p in (w, x, y, z): 1 + tr, 1 + 2 R_ii - tr
    four_sq = np.stack([1.0 + tr, 1.0 + 2.0 * r00 - tr, 1.0 + 2.0 * r11 - tr, 1.0 + 2.0 * r22 - tr], axis=-1)
    k = np.argmax(four_sq, axis=-1)[..., None]
    p4 = 2.0 * np.sqrt(np.maximum(np.take_along_axis(four_sq, k, axis=-1)[..., 0], 0.0))  # = 4 p
    k = k[..., 0]
    # the four candidate quaternions (x, y, z, w) times 4p, each exact for its own pivot
    num = np.empty(R.shape[:-2] + (4,))
    p2 = 0.25 * p4 * p4  # = 4 p^2
    num[..., 0] = np.choose(k, [d21, p2, s01, s02])
    num[..., 1] = np.choose(k, [d02, s01, p2, s12])
    num[..., 2] = np.choose(k, [d10, s02, s12, p2])
    num[..., 3] = np.choose(k, [p2, d21, d02, d10])
    q = num / p4[..., None]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    if canonical:
        q = np.where(q[..., 3:4] < 0.0, -q, q)
    if scalar_first:
        q = np.concatenate([q[..., 3:4], q[..., :3]], axis=-1)
    return q


def log(R) -> np.ndarray:
    """Log: rotation matrix ``(..., 3, 3)`` -> rotation vector ``theta`` with ``|theta| <= pi``.

    Route: largest-pivot quaternion ``q = (v, w)`` with ``w >= 0``, then
    ``|theta| = 2 atan2(|v|, w)`` and ``theta = |theta| v/|v|``.  Absolute error ~1e-16 on (0, pi]
    (the acos/sin formula of eq. (exp_log) loses ~1e-8..1e-4 near pi); relative error ~1e-16 for
    angles down to 1e-300, since ``theta = v * 2 atan2(|v|, w)/|v|`` never forms ``1 - cos``.

    Sign rule at |theta| = pi (where theta and -theta give the same rotation): theta follows the
    sign of the quaternion with ``w >= 0``; if ``w`` is exactly 0 the returned theta has its
    largest-magnitude component positive (the pivot component, extracted as a positive root).

    Input is validated (shape, NaN/inf, rotation defect; see :func:`validate_rotation`).
    """
    R = validate_rotation(R)
    return _log_unchecked(R)


def _log_unchecked(R: np.ndarray) -> np.ndarray:
    """:func:`log` without input validation (for hot loops whose inputs are rotations by construction)."""
    if _kernels.AVAILABLE:
        flat = np.ascontiguousarray(np.asarray(R, dtype=np.float64).reshape(-1, 3, 3))
        out = np.empty((flat.shape[0], 3))
        _kernels.log_batch(flat, out)
        return out.reshape(np.shape(R)[:-2] + (3,))
    return _log_numpy(R)


def _log_numpy(R: np.ndarray) -> np.ndarray:
    q = matrix_to_quaternion(R, canonical=True)
    v = q[..., :3]
    w = q[..., 3]
    nv = rotation_angle(v)
    angle = 2.0 * np.arctan2(nv, w)
    # factor = angle/|v| = 2 atan2(|v|, w)/|v|: at |v| -> 0 it is 2/w (w -> 1), Taylor below.
    small = nv < 1e-8  # then w > 0.99, so 1/w is safe
    nvs = np.where(small, 1.0, nv)
    ws = np.where(small, w, 1.0)
    factor = np.where(small, 2.0 / ws * (1.0 - (nv / ws) ** 2 / 3.0), angle / nvs)
    return v * factor[..., None]


# --------------------------------------------------------------------------------------------
# Jacobians
# --------------------------------------------------------------------------------------------
def right_jacobian(x) -> np.ndarray:
    """Right Jacobian ``J_r(x) = I - (1-cos t)/t^2 hat(x) + (t - sin t)/t^3 hat(x)^2``, eq. (J_r)."""
    x = np.asarray(x, dtype=np.float64)
    t = rotation_angle(x)
    X = hat(x)
    a = _one_minus_cos_over_t2(t)[..., None, None]
    b = _t_minus_sin_over_t3(t)[..., None, None]
    return np.eye(3) - a * X + b * (X @ X)


def right_jacobian_inv(x) -> np.ndarray:
    """Inverse right Jacobian ``J_r^{-1}(x) = I + hat(x)/2 + c(t) hat(x)^2``, eq. (J_r).

    ``c(t) = 1/t^2 - (1 + cos t)/(2 t sin t)`` is evaluated as ``(1 - (t/2)cot(t/2))/t^2``, finite
    and accurate on all of [0, pi] (``c(pi) = 1/pi^2``); Taylor series near 0.  It is singular
    only at t = 2 pi, outside the ball ``|theta| <= pi`` where homatt uses it.
    """
    x = np.asarray(x, dtype=np.float64)
    t = rotation_angle(x)
    X = hat(x)
    c = _jr_inv_coefficient(t)[..., None, None]
    return np.eye(3) + 0.5 * X + c * (X @ X)


# --------------------------------------------------------------------------------------------
# conversions
# --------------------------------------------------------------------------------------------
def quaternion_to_matrix(q, *, scalar_first: bool = False) -> np.ndarray:
    """Rotation matrix of a quaternion ``(..., 4)`` (normalised here; order as in scipy unless
    ``scalar_first``, e.g. MuJoCo's ``(w, x, y, z)``)."""
    q = validate_vectors(q, "q", size=4)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise ValueError("q contains a zero quaternion, which is no rotation")
    q = q / n
    if scalar_first:
        w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    else:
        x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def from_scipy(rotation) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of a ``scipy.spatial.transform.Rotation``."""
    from scipy.spatial.transform import Rotation

    if not isinstance(rotation, Rotation):
        raise TypeError(f"expected scipy.spatial.transform.Rotation, got {type(rotation).__name__}")
    return rotation.as_matrix()


def to_scipy(R):
    """``scipy.spatial.transform.Rotation`` of rotation matrices ``(..., 3, 3)`` (validated)."""
    from scipy.spatial.transform import Rotation

    R = validate_rotation(R)
    return Rotation.from_matrix(R.reshape(-1, 3, 3) if R.ndim > 3 else R)
