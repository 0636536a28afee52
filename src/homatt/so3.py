"""SO(3) and so(3): hat, vee, Exp, Log, the right Jacobian and its inverse, quaternions.

Conventions (used throughout homatt)
------------------------------------
* ``R`` maps body-frame vectors to the inertial frame; ``omega`` is the body angular velocity,
  ``dR/dt = R hat(omega)`` (paper eq. (1a)).
* ``hat(x)`` is the skew matrix of the paper's Notation section, ``hat(x) y = x x y``.
* ``exp(x) = Exp(x)`` is the matrix exponential of ``hat(x)`` (Rodrigues' formula, paper eq.
  (37)); ``log(R) = Log(R)`` returns the rotation vector ``theta`` with ``|theta| <= pi``.
* ``right_jacobian(x)`` is ``J_r`` of the Appendix, eq. (38): ``d/dt Exp(x) = Exp(x)
  hat(J_r(x) dx/dt)``.  The paper's appendix calls it the "left" Jacobian; its formula and the
  kinematics ``d theta_e/dt = J_r^{-1}(theta_e) omega_e`` are those of the right Jacobian
  (``docs/interpretation.md``, "Conventions").
* Quaternions: the quaternion maps take the order explicitly, ``order="wxyz"`` (scalar first:
  homatt's C library and scenario files, MuJoCo, Basilisk's Euler parameters, PX4) or
  ``order="xyzw"`` (scipy, RotorPy); without it ``(x, y, z, w)`` with a FutureWarning.
* Modified Rodrigues parameters (Basilisk's attitude states): Basilisk's ``sigma_BN`` describes
  the direction cosine matrix ``[BN]`` (inertial components to body components), so homatt's
  ``R = [NB] = [BN]^T``.  With ``R = Exp(phi e)``, ``sigma = e tan(phi/4)`` (Schaub & Junkins,
  *Analytical Mechanics of Space Systems*, the MRP section); ``|sigma| <= 1`` (the short set) is
  ``phi <= pi``, and the shadow set ``-sigma/|sigma|^2`` is the same rotation.

Every public function is batched over leading dimensions (vectors ``(..., 3)``, matrices
``(..., 3, 3)``), float64, and a thin wrapper over one compiled kernel per formula, which the
simulator and the tracker call directly.  One naming scheme: a map is ``exp``, ``log``, a
conversion ``source_to_target`` (``matrix_to_quaternion``); its kernel is the same name with
``_into`` when it writes its result into ``out`` (``exp_into``, ``quaternion_to_matrix_into``) or
``_parts`` when it returns the components (``matrix_to_quaternion_parts``: x, y, z, w).  The
kernels' names of 0.3.0 (``matrix_of_quaternion``, ``matrix_of_mrp``, ``mrp_of_matrix_into``,
``quaternion_of``, ``quaternion_of_unnormalised``) still read, with a ``FutureWarning``.

Numerical branches
------------------
Each coefficient that is 0/0 at angle 0 or at angle pi is written in a form that is exact there,
with its Taylor series below a threshold where the truncation error is below 1e-16 relative:

* ``sin t / t``: ``1 - t^2/6 + t^4/120 - t^6/5040`` below ``SMALL_ANGLE = 1e-2`` (next term
  ``t^8/362880 < 3e-22``);
* ``(1 - cos t)/t^2 = sinc(t/2)^2 / 2``: no cancellation anywhere;
* ``(t - sin t)/t^3 = sum_k (-1)^k t^(2k)/(2k+3)!``: 6 terms below ``CANCELLATION_ANGLE = 0.2``
  (the closed form loses ``~6 eps/t^2`` there);
* ``1/t^2 - (1 + cos t)/(2 t sin t)`` of ``J_r^{-1}``: printed as 0/0 at ``t = pi``; since
  ``(1 + cos t)/sin t = cot(t/2)`` it equals ``(1 - (t/2) cot(t/2))/t^2``, finite on ``[0, pi]``
  (``1/pi^2`` at pi); below 0.2 the series of ``x cot x`` (Abramowitz & Stegun 4.3.70):
  ``1/12 + t^2/720 + t^4/30240 + t^6/1209600 + t^8/47900160 + 691 t^10/1307674368000``.
* Log never forms ``acos`` or ``1 - cos``: largest-pivot quaternion (Shepperd 1978), then
  ``|theta| = 2 atan2(|v|, w)``, accurate to 1e-16 up to and at pi and for angles down to 1e-300.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from ._checks import as_float_array
from ._compat import renamed_names
from ._jit import jit, run_chunked

__all__ = [
    "hat",
    "vee",
    "exp",
    "log",
    "right_jacobian",
    "right_jacobian_inv",
    "validate_rotation",
    "validate_vectors",
    "rotation_angle",
    "quaternion_to_matrix",
    "matrix_to_quaternion",
    "quaternion_order",
    "QUATERNION_ORDERS",
    "from_scipy",
    "to_scipy",
    "mrp_to_matrix",
    "matrix_to_mrp",
    "ROTATION_TOLERANCE",
]

#: Largest accepted orthogonality defect ``max|R^T R - I|`` and determinant error ``|det R - 1|``
#: of an input rotation matrix.  Defects between 1e-12 and this are re-orthonormalised.
ROTATION_TOLERANCE = 1e-6
#: Below this defect a matrix is used as given.
EXACT_ROTATION_DEFECT = 1e-12
SMALL_ANGLE = 1e-2
CANCELLATION_ANGLE = 0.2
# Above this angle the squares of the components of x would overflow: Exp uses the unit axis.
_HUGE_ANGLE = 1e100
# Batches above this many items go to the thread pool in chunks of this size.
_CHUNK = 1 << 15


# ============================================================================ scalar kernels
@jit(hot=True)
def angle3(x0, x1, x2):
    """Euclidean norm of a 3-vector, without overflow or underflow of the squares."""
    s = x0 * x0 + x1 * x1 + x2 * x2
    if 1e-290 < s < 1e290:
        return math.sqrt(s)
    return math.hypot(math.hypot(x0, x1), x2)


@jit(hot=True)
def sinc(t):
    """``sin(t)/t`` (Taylor series below SMALL_ANGLE)."""
    if t < SMALL_ANGLE:  # (constant reciprocals, folded by Python: multiplications, not divisions)
        t2 = t * t
        return 1.0 - t2 * (1.0 / 6.0) * (1.0 - t2 * (1.0 / 20.0) * (1.0 - t2 * (1.0 / 42.0)))
    return math.sin(t) / t


@jit(hot=True)
def one_minus_cos_over_t2(t):
    """``(1 - cos t)/t^2 = sinc(t/2)^2/2``."""
    s = sinc(0.5 * t)
    return 0.5 * s * s


@jit
def t_minus_sin_over_t3(t):
    """``(t - sin t)/t^3`` (series below CANCELLATION_ANGLE, truncation < 1e-20 at 0.2)."""
    if t < CANCELLATION_ANGLE:
        t2 = t * t
        return (1.0 / 6.0) * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0 * (
            1.0 - t2 / 110.0 * (1.0 - t2 / 156.0)))))
    return (t - math.sin(t)) / (t * t * t)


@jit(hot=True)
def _jr_inv_series(t2):
    """The series of :func:`jr_inv_coefficient` in ``t2 = t^2`` (below CANCELLATION_ANGLE)."""
    return 1.0 / 12.0 + t2 * (1.0 / 720.0 + t2 * (1.0 / 30240.0 + t2 * (
        1.0 / 1209600.0 + t2 * (1.0 / 47900160.0 + t2 * (691.0 / 1307674368000.0)))))


@jit(hot=True)
def jr_inv_coefficient(t):
    """Coefficient of ``hat(x)^2`` in ``J_r^{-1}``: ``(1 - (t/2) cot(t/2))/t^2`` (see module doc)."""
    if t < CANCELLATION_ANGLE:
        return _jr_inv_series(t * t)
    h = 0.5 * t
    return (1.0 - h * math.cos(h) / math.sin(h)) / (t * t)


# ========================================================================= vector kernels
@jit(hot=True)
def exp_into(x, out):
    """``out (3, 3) <- Exp(x)``: ``I + sinc|x| hat(x) + (1 - cos|x|)/|x|^2 hat(x)^2``."""
    x0, x1, x2 = x[0], x[1], x[2]
    t = angle3(x0, x1, x2)
    if t > _HUGE_ANGLE:  # squares overflow: the same formula on the unit axis
        a = math.sin(t)
        b = 1.0 - math.cos(t)
        x0, x1, x2 = x0 / t, x1 / t, x2 / t
        t2 = 1.0
    else:
        a = sinc(t)
        b = one_minus_cos_over_t2(t)
        t2 = t * t
    rodrigues_fill(x0, x1, x2, t2, a, b, out)


@jit(hot=True)
def rodrigues_fill(x0, x1, x2, t2, a, b, out):
    """``out (3, 3) <- I + a hat(x) + b hat(x)^2`` with ``t2 = |x|^2``: the form of Exp, J_r and
    J_r^{-1} (``hat(x)^2 = x x^T - |x|^2 I``), written once."""
    out[0, 0] = 1.0 + b * (x0 * x0 - t2)
    out[1, 1] = 1.0 + b * (x1 * x1 - t2)
    out[2, 2] = 1.0 + b * (x2 * x2 - t2)
    out[0, 1] = -a * x2 + b * x0 * x1
    out[1, 0] = a * x2 + b * x0 * x1
    out[0, 2] = a * x1 + b * x0 * x2
    out[2, 0] = -a * x1 + b * x0 * x2
    out[1, 2] = -a * x0 + b * x1 * x2
    out[2, 1] = a * x0 + b * x1 * x2


@jit(hot=True)
def matrix_to_quaternion_parts_unnormalised(R):
    """``c (x, y, z, w)`` with ``c > 0``: the unit quaternion of a rotation matrix times a scale.

    Largest-pivot extraction (Shepperd 1978): the pivot, the largest of ``1 + trace R`` and the
    ``1 + 2 R_ii - trace R``, equals ``4 c q_k^2`` and the other components follow from sums and
    differences of off-diagonal entries, without cancellation at any angle (pi included).  Log is
    invariant under the scale ``c``, so it needs no square root or division here."""
    r00, r11, r22 = R[0, 0], R[1, 1], R[2, 2]
    tr = r00 + r11 + r22
    f0 = 1.0 + tr
    f1 = 1.0 + 2.0 * r00 - tr
    f2 = 1.0 + 2.0 * r11 - tr
    f3 = 1.0 + 2.0 * r22 - tr
    k = 0
    best = f0
    if f1 > best:
        k, best = 1, f1
    if f2 > best:
        k, best = 2, f2
    if f3 > best:
        k, best = 3, f3
    d21 = R[2, 1] - R[1, 2]
    d02 = R[0, 2] - R[2, 0]
    d10 = R[1, 0] - R[0, 1]
    if k == 0:
        return d21, d02, d10, best
    if k == 1:
        return best, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0], d21
    if k == 2:
        return R[0, 1] + R[1, 0], best, R[1, 2] + R[2, 1], d02
    return R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], best, d10


@jit(hot=True)
def matrix_to_quaternion_parts(R):
    """Unit quaternion ``(x, y, z, w)`` of a rotation matrix, ``w >= 0`` (see
    :func:`matrix_to_quaternion_parts_unnormalised`; at ``w == 0``, exactly pi, the pivot component is
    positive)."""
    qx, qy, qz, qw = matrix_to_quaternion_parts_unnormalised(R)
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if qw < 0.0:
        n = -n
    return qx / n, qy / n, qz / n, qw / n


@jit(hot=True)
def log_into(R, out):
    """``out (3,) <- Log(R)``, ``|theta| <= pi`` (quaternion route, see module doc).

    Sign rule at ``|theta| = pi`` (theta and -theta are the same rotation): theta follows the
    quaternion with ``w >= 0``; at ``w == 0`` exactly, its largest-magnitude component is positive.
    """
    qx, qy, qz, qw = matrix_to_quaternion_parts_unnormalised(R)
    if qw < 0.0:
        qx, qy, qz, qw = -qx, -qy, -qz, -qw
    nv = angle3(qx, qy, qz)
    if nv < 1e-8 * qw:  # 2 atan2(|v|, w)/|v| = (2/w)(1 - |v|^2/(3 w^2)); w > 0.99 |q| here
        factor = 2.0 / qw * (1.0 - (nv / qw) ** 2 / 3.0)
    else:
        factor = 2.0 * math.atan2(nv, qw) / nv
    out[0] = qx * factor
    out[1] = qy * factor
    out[2] = qz * factor


@jit(hot=True)
def jr_inv_times(s0, s1, s2, w0, w1, w2):
    """``J_r^{-1}(s) w = w + s x w / 2 + c(|s|) s x (s x w)`` on scalars (eq. (38)).

    An integrator stage's ``s`` is small (``|omega| dt``): the series then takes ``|s|^2`` as it
    is, with no square root."""
    t2 = s0 * s0 + s1 * s1 + s2 * s2
    if t2 < CANCELLATION_ANGLE * CANCELLATION_ANGLE:
        c = _jr_inv_series(t2)
    else:
        c = jr_inv_coefficient(angle3(s0, s1, s2))
    a0 = s1 * w2 - s2 * w1
    a1 = s2 * w0 - s0 * w2
    a2 = s0 * w1 - s1 * w0
    return (w0 + 0.5 * a0 + c * (s1 * a2 - s2 * a1),
            w1 + 0.5 * a1 + c * (s2 * a0 - s0 * a2),
            w2 + 0.5 * a2 + c * (s0 * a1 - s1 * a0))


@jit
def jacobian_into(x, out, inverse):
    """``out (3, 3) <- J_r(x)``, or ``J_r^{-1}(x)`` if ``inverse`` (eq. (38))."""
    t = angle3(x[0], x[1], x[2])
    if inverse:
        a = 0.5
        b = jr_inv_coefficient(t)
    else:
        a = -one_minus_cos_over_t2(t)
        b = t_minus_sin_over_t3(t)
    rodrigues_fill(x[0], x[1], x[2], t * t, a, b, out)


@jit(hot=True)
def quaternion_to_matrix_into(w, x, y, z, out):
    """``out (3, 3) <-`` the rotation of the quaternion ``(w, x, y, z)`` (normalised here)."""
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    out[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[0, 1] = 2.0 * (x * y - z * w)
    out[0, 2] = 2.0 * (x * z + y * w)
    out[1, 0] = 2.0 * (x * y + z * w)
    out[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[1, 2] = 2.0 * (y * z - x * w)
    out[2, 0] = 2.0 * (x * z - y * w)
    out[2, 1] = 2.0 * (y * z + x * w)
    out[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@jit(hot=True)
def mrp_to_matrix_into(s0, s1, s2, out):
    """``out (3, 3) <- R = [BN]^T`` for the MRP ``sigma = sigma_BN`` (any set, ``|sigma| < inf``).

    Schaub & Junkins (MRP to DCM): ``[BN] = I + (8 S^2 - 4 (1 - |s|^2) S) / (1 + |s|^2)^2`` with
    ``S = hat(sigma)``; transposed, ``R = I + (8 S^2 + 4 (1 - |s|^2) S) / (1 + |s|^2)^2``."""
    q = s0 * s0 + s1 * s1 + s2 * s2
    d = 1.0 / ((1.0 + q) * (1.0 + q))
    a = 8.0 * d
    b = 4.0 * (1.0 - q) * d
    # S^2 = sigma sigma^T - |sigma|^2 I
    out[0, 0] = 1.0 + a * (s0 * s0 - q)
    out[1, 1] = 1.0 + a * (s1 * s1 - q)
    out[2, 2] = 1.0 + a * (s2 * s2 - q)
    out[0, 1] = a * s0 * s1 - b * s2
    out[1, 0] = a * s0 * s1 + b * s2
    out[0, 2] = a * s0 * s2 + b * s1
    out[2, 0] = a * s0 * s2 - b * s1
    out[1, 2] = a * s1 * s2 - b * s0
    out[2, 1] = a * s1 * s2 + b * s0


@jit
def matrix_to_mrp_into(R, out):
    """``out (3,) <- sigma_BN`` of ``R = [BN]^T`` in the short set ``|sigma| <= 1``: the unit
    quaternion ``(v, w)`` of R with ``w >= 0`` gives ``sigma = v / (1 + w)`` (no 0/0 anywhere)."""
    x, y, z, w = matrix_to_quaternion_parts(R)
    c = 1.0 / (1.0 + w)
    out[0] = x * c
    out[1] = y * c
    out[2] = z * c


@jit
def rotation_defect(R):
    """``(max |R^T R - I|, det R)`` of one 3x3 matrix; the defect is inf if an entry is NaN/inf."""
    worst = 0.0
    for a in range(3):
        for b in range(3):
            v = R[0, a] * R[0, b] + R[1, a] * R[1, b] + R[2, a] * R[2, b] - (1.0 if a == b else 0.0)
            if not math.isfinite(v):
                return math.inf, math.nan
            if abs(v) > worst:
                worst = abs(v)
    det = (R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
           - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
           + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0]))
    return worst, det


@jit
def nearest_rotation_into(R, out):
    """``out <-`` the rotation nearest to ``R`` (its orthogonal polar factor), for ``det R > 0``.

    Newton's iteration for the polar decomposition, ``X <- (X + X^{-T})/2`` (Higham 1986,
    "Computing the polar decomposition"), converges quadratically: a defect of 1e-6 reaches
    rounding in three steps.
    """
    for a in range(3):
        for b in range(3):
            out[a, b] = R[a, b]
    for _ in range(30):
        c00 = out[1, 1] * out[2, 2] - out[1, 2] * out[2, 1]
        c01 = out[1, 2] * out[2, 0] - out[1, 0] * out[2, 2]
        c02 = out[1, 0] * out[2, 1] - out[1, 1] * out[2, 0]
        c10 = out[0, 2] * out[2, 1] - out[0, 1] * out[2, 2]
        c11 = out[0, 0] * out[2, 2] - out[0, 2] * out[2, 0]
        c12 = out[0, 1] * out[2, 0] - out[0, 0] * out[2, 1]
        c20 = out[0, 1] * out[1, 2] - out[0, 2] * out[1, 1]
        c21 = out[0, 2] * out[1, 0] - out[0, 0] * out[1, 2]
        c22 = out[0, 0] * out[1, 1] - out[0, 1] * out[1, 0]
        det = out[0, 0] * c00 + out[0, 1] * c01 + out[0, 2] * c02
        # X^{-T} = cofactor(X) / det X
        change = 0.0
        for a, row in enumerate(((c00, c01, c02), (c10, c11, c12), (c20, c21, c22))):
            for b in range(3):
                new = 0.5 * (out[a, b] + row[b] / det)
                change = max(change, abs(new - out[a, b]))
                out[a, b] = new
        if change <= 1e-16:
            break


# ========================================================================== batch kernels
@jit
def _exp_rows(X, out):
    for k in range(X.shape[0]):
        exp_into(X[k], out[k])


@jit
def _log_rows(R, out):
    for k in range(R.shape[0]):
        log_into(R[k], out[k])


@jit
def _jacobian_rows(X, out, inverse):
    for k in range(X.shape[0]):
        jacobian_into(X[k], out[k], inverse)


@jit
def _quaternion_rows(R, out, scalar_first):
    for k in range(R.shape[0]):
        qx, qy, qz, qw = matrix_to_quaternion_parts(R[k])
        if scalar_first:
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = qw, qx, qy, qz
        else:
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = qx, qy, qz, qw


@jit
def _matrix_rows(Q, out, scalar_first):
    for k in range(Q.shape[0]):
        if scalar_first:
            quaternion_to_matrix_into(Q[k, 0], Q[k, 1], Q[k, 2], Q[k, 3], out[k])
        else:
            quaternion_to_matrix_into(Q[k, 3], Q[k, 0], Q[k, 1], Q[k, 2], out[k])


@jit
def _mrp_matrix_rows(S, out):
    for k in range(S.shape[0]):
        mrp_to_matrix_into(S[k, 0], S[k, 1], S[k, 2], out[k])


@jit
def _matrix_mrp_rows(R, out):
    for k in range(R.shape[0]):
        matrix_to_mrp_into(R[k], out[k])


@jit
def _defect_rows(R, ortho, det):
    for k in range(R.shape[0]):
        ortho[k], det[k] = rotation_defect(R[k])


@jit
def _nearest_rows(R, fix, out):
    for k in range(R.shape[0]):
        if fix[k]:
            nearest_rotation_into(R[k], out[k])


def _rows(kernel, inputs, out_shape, *extra):
    """Run a row kernel over a flattened batch (chunked on the thread pool when large)."""
    out = np.empty(out_shape)
    n = inputs.shape[0]

    def run(a, b):
        kernel(inputs[a:b], out[a:b], *extra)

    run_chunked(run, n, _CHUNK)
    return out


# ============================================================================ validation
def validate_vectors(x, name: str = "x", size: int = 3) -> np.ndarray:
    """Return ``x`` as a float64 array of shape ``(..., size)``; raise on bad shape or NaN/inf."""
    arr = as_float_array(x, name)
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def validate_rotation(R, name: str = "R", tol: float = ROTATION_TOLERANCE) -> np.ndarray:
    """Check that ``R`` (shape ``(..., 3, 3)``) holds rotation matrices and return it as float64.

    Raises ``ValueError`` if the shape is wrong, an entry is NaN/inf, or the orthogonality defect
    ``max|R^T R - I|`` or ``|det R - 1|`` exceeds ``tol`` (default :data:`ROTATION_TOLERANCE`).
    Matrices whose defect is between 1e-12 and ``tol`` are replaced by their nearest rotation
    (polar factor), so that later products do not accumulate the defect.
    """
    arr = as_float_array(R, name)
    if arr.ndim < 2 or arr.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got {arr.shape}")
    flat = np.ascontiguousarray(arr.reshape(-1, 3, 3))
    ortho = np.empty(len(flat))
    det = np.empty(len(flat))
    _defect_rows(flat, ortho, det)
    bad = (ortho > tol) | ~(np.abs(det - 1.0) <= tol)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        where = np.unravel_index(k, arr.shape[:-2]) if arr.ndim > 2 else ()
        if not np.isfinite(flat[k]).all():
            raise ValueError(f"{name} contains NaN or inf" + (f" (entry {where})" if where else ""))
        raise ValueError(
            f"{name} is not a rotation matrix" + (f" (entry {tuple(int(i) for i in where)})" if where else "")
            + f": max|R^T R - I| = {ortho[k]:.3g}, det = {det[k]:.6g} (allowed defect {tol:g}); "
            "a rotation satisfies R^T R = I and det R = +1"
        )
    fix = ortho > EXACT_ROTATION_DEFECT
    if fix.any():
        fixed = flat.copy()
        _nearest_rows(flat, fix, fixed)
        return fixed.reshape(arr.shape)
    return arr


# =============================================================================== public
def hat(x) -> np.ndarray:
    """Skew-symmetric matrix of ``x`` (shape ``(..., 3)`` -> ``(..., 3, 3)``), ``hat(x) y = x x y``."""
    x = validate_vectors(x, "x")
    out = np.zeros(x.shape + (3,))
    out[..., 0, 1] = -x[..., 2]
    out[..., 0, 2] = x[..., 1]
    out[..., 1, 0] = x[..., 2]
    out[..., 1, 2] = -x[..., 0]
    out[..., 2, 0] = -x[..., 1]
    out[..., 2, 1] = x[..., 0]
    return out


def vee(X) -> np.ndarray:
    """Inverse of :func:`hat`: ``(..., 3, 3) -> (..., 3)``, from the skew part ``(X - X^T)/2``."""
    X = as_float_array(X, "X")
    if X.ndim < 2 or X.shape[-2:] != (3, 3):
        raise ValueError(f"vee expects shape (..., 3, 3), got {X.shape}")
    return 0.5 * np.stack(
        [X[..., 2, 1] - X[..., 1, 2], X[..., 0, 2] - X[..., 2, 0], X[..., 1, 0] - X[..., 0, 1]],
        axis=-1,
    )


def rotation_angle(x) -> np.ndarray:
    """Euclidean norm of rotation vectors (``(..., 3) -> (...)``), overflow-safe (np.hypot)."""
    x = np.asarray(x, dtype=np.float64)
    return np.hypot(np.hypot(x[..., 0], x[..., 1]), x[..., 2])


def _flat_vectors(x, name):
    x = validate_vectors(x, name)
    return x, np.ascontiguousarray(x.reshape(-1, 3))


def exp(x) -> np.ndarray:
    """Exp: rotation vector ``(..., 3)`` -> rotation matrix ``(..., 3, 3)`` (Rodrigues, eq. exp_log).

    Both coefficients are evaluated without cancellation, so tiny angles (down to 1e-300) keep
    full relative accuracy; angles above 1e100 use the unit axis (no overflow of the squares).
    """
    x, flat = _flat_vectors(x, "x")
    return _rows(_exp_rows, flat, (len(flat), 3, 3)).reshape(x.shape + (3,))


def log(R) -> np.ndarray:
    """Log: rotation matrix ``(..., 3, 3)`` -> rotation vector ``theta`` with ``|theta| <= pi``.

    Absolute error ~1e-16 on (0, pi] (the acos/sin formula of eq. (37) loses 1e-8..1e-4 near
    pi), relative error ~1e-16 for angles down to 1e-300.  Sign rule at pi: see :func:`log_into`.
    Input is validated (shape, NaN/inf, rotation defect; see :func:`validate_rotation`).
    """
    R = validate_rotation(R)
    flat = np.ascontiguousarray(R.reshape(-1, 3, 3))
    return _rows(_log_rows, flat, (len(flat), 3)).reshape(R.shape[:-2] + (3,))


def _jacobian(x, inverse: bool) -> np.ndarray:
    x, flat = _flat_vectors(x, "x")
    if inverse:
        t = rotation_angle(flat)
        if (t >= 2.0 * np.pi * (1.0 - 1e-12)).any():
            raise ValueError(
                "right_jacobian_inv is singular at |x| = 2 pi and defined here for |x| < 2 pi "
                f"(got |x| = {t.max():.6g}); homatt uses it on the ball |theta| <= pi"
            )
    return _rows(_jacobian_rows, flat, (len(flat), 3, 3), inverse).reshape(x.shape + (3,))


def right_jacobian(x) -> np.ndarray:
    """Right Jacobian ``J_r(x) = I - (1-cos t)/t^2 hat(x) + (t - sin t)/t^3 hat(x)^2``, eq. (38)."""
    return _jacobian(x, False)


def right_jacobian_inv(x) -> np.ndarray:
    """Inverse right Jacobian ``J_r^{-1}(x) = I + hat(x)/2 + c(t) hat(x)^2``, eq. (38).

    ``c(t) = 1/t^2 - (1 + cos t)/(2 t sin t)`` is evaluated as ``(1 - (t/2)cot(t/2))/t^2``, finite
    and accurate on ``[0, pi]`` (``c(pi) = 1/pi^2``) and on to ``2 pi``, where ``J_r`` is singular:
    ``|x| >= 2 pi`` raises ``ValueError``.
    """
    return _jacobian(x, True)


#: the quaternion orders a public entry takes: scalar first (the C library's, TOML's, MuJoCo's,
#: Basilisk's Euler parameters, PX4's) or last (scipy's, RotorPy's)
QUATERNION_ORDERS = ("wxyz", "xyzw")


def quaternion_order(order=None, scalar_first=None, where: str = "quaternion") -> bool:
    """True for ``(w, x, y, z)``: the order given as ``order`` (``"wxyz"`` / ``"xyzw"``) or as
    ``scalar_first``; neither is today's ``(x, y, z, w)`` with a FutureWarning (from 0.4 the order
    is required, since homatt's C library and scenario files are scalar first)."""
    if order is not None:
        if order not in QUATERNION_ORDERS:
            raise ValueError(f"{where}: order must be 'wxyz' (scalar first) or 'xyzw' (scalar last), got {order!r}")
        first = order == "wxyz"
        if scalar_first is not None and bool(scalar_first) != first:
            raise ValueError(f"{where}: order={order!r} and scalar_first={scalar_first!r} disagree")
        return first
    if scalar_first is None:
        warnings.warn(f"{where}: give the quaternion order (order='xyzw', today's default and scipy's, or "
                      f"order='wxyz', the C library's and the scenario files'); from homatt 0.4 it is required",
                      FutureWarning, stacklevel=3)
        return False
    return bool(scalar_first)


def matrix_to_quaternion(R, *, order: str | None = None, scalar_first: bool | None = None) -> np.ndarray:
    """Unit quaternion ``(..., 4)`` of rotation matrices (validated), with ``w >= 0``.

    ``order``: ``"wxyz"`` (scalar first: homatt's C library, scenario files, MuJoCo, Basilisk's
    Euler parameters, PX4) or ``"xyzw"`` (scalar last: scipy, RotorPy); ``scalar_first=True`` is
    ``"wxyz"``.  Give one: without, ``"xyzw"`` with a FutureWarning (required from 0.4).
    """
    first = quaternion_order(order, scalar_first, "matrix_to_quaternion")
    R = validate_rotation(R)
    flat = np.ascontiguousarray(R.reshape(-1, 3, 3))
    return _rows(_quaternion_rows, flat, (len(flat), 4), first).reshape(R.shape[:-2] + (4,))


def quaternion_to_matrix(q, *, order: str | None = None, scalar_first: bool | None = None) -> np.ndarray:
    """Rotation matrices of quaternions ``(..., 4)`` (normalised here), ``order`` as for
    :func:`matrix_to_quaternion`."""
    first = quaternion_order(order, scalar_first, "quaternion_to_matrix")
    q = validate_vectors(q, "q", size=4)
    flat = np.ascontiguousarray(q.reshape(-1, 4))
    if (np.abs(flat).max(axis=-1, initial=0.0) == 0.0).any():
        raise ValueError("q contains a zero quaternion, which is no rotation")
    return _rows(_matrix_rows, flat, (len(flat), 3, 3), first).reshape(q.shape[:-1] + (3, 3))


def mrp_to_matrix(sigma) -> np.ndarray:
    """homatt's ``R`` (body to inertial, ``(..., 3, 3)``) of Basilisk MRPs ``sigma_BN (..., 3)``.

    ``sigma_BN`` parametrises ``[BN]``, which maps inertial components to body components, so
    ``R = [BN]^T``; any set is accepted (``sigma`` and its shadow ``-sigma/|sigma|^2`` give the
    same R).  For a relative attitude: ``mrp_to_matrix(sigma_BR) = [RB]``."""
    sigma = validate_vectors(sigma, "sigma")
    flat = np.ascontiguousarray(sigma.reshape(-1, 3))
    return _rows(_mrp_matrix_rows, flat, (len(flat), 3, 3)).reshape(sigma.shape[:-1] + (3, 3))


def matrix_to_mrp(R) -> np.ndarray:
    """Basilisk's ``sigma_BN (..., 3)`` of homatt rotations ``R = [NB]`` (validated), in the short
    set ``|sigma| <= 1`` (``|sigma| = tan(|Log R|/4)``)."""
    R = validate_rotation(R)
    flat = np.ascontiguousarray(R.reshape(-1, 3, 3))
    return _rows(_matrix_mrp_rows, flat, (len(flat), 3)).reshape(R.shape[:-2] + (3,))


def from_scipy(rotation) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of a ``scipy.spatial.transform.Rotation``."""
    if not isinstance(rotation, Rotation):
        raise TypeError(f"expected scipy.spatial.transform.Rotation, got {type(rotation).__name__}")
    return rotation.as_matrix()


def to_scipy(R):
    """``scipy.spatial.transform.Rotation`` of rotation matrices ``(..., 3, 3)`` (validated)."""
    R = validate_rotation(R)
    return Rotation.from_matrix(R.reshape(-1, 3, 3) if R.ndim > 3 else R)


# the kernels' names of homatt 0.3.0 (one naming scheme since: see the module doc)
__getattr__ = renamed_names(__name__, {
    "matrix_of_quaternion": "quaternion_to_matrix_into", "matrix_of_mrp": "mrp_to_matrix_into",
    "mrp_of_matrix_into": "matrix_to_mrp_into", "quaternion_of": "matrix_to_quaternion_parts",
    "quaternion_of_unnormalised": "matrix_to_quaternion_parts_unnormalised"})
