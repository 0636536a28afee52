/* homatt flight library, see homatt.h.  Each function names the paper's equation it ports and
 * the homatt function it must equal (tests/test_flight_c.py checks the equality). */
#include "homatt.h"

#include <math.h>

#ifdef HOMATT_REAL_FLOAT
#define HM_SQRT sqrtf
#define HM_EXP expf
#define HM_LOG logf
#define HM_ATAN2 atan2f
#define HM_FABS fabsf
#define HM_TAN tanf
#define HM_HYPOT hypotf
#define HM_COS cosf
#define HM_SIN sinf
#define HM_TOL 1e-6f
#define HM_SQUARES_LO 1e-30f /* |v|^2 within these: sqrt, else hypot (so3.angle3) */
#define HM_SQUARES_HI 1e30f
#else
#define HM_SQRT sqrt
#define HM_EXP exp
#define HM_LOG log
#define HM_ATAN2 atan2
#define HM_FABS fabs
#define HM_TAN tan
#define HM_HYPOT hypot
#define HM_COS cos
#define HM_SIN sin
#define HM_TOL 1e-14
#define HM_SQUARES_LO 1e-290
#define HM_SQUARES_HI 1e290
#endif
#define HR(x) ((homatt_real)(x))

void homatt_init(homatt_state *s)
{
    s->s_prev[0] = HR(0.0);
    s->s_prev[1] = HR(0.0);
    s->have_prev[0] = 0;
    s->have_prev[1] = 0;
    s->last_iterations = 0;
    s->last_degree = 0;
    s->last_norm = HR(0.0);
}

static int finite_all(const homatt_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(x[i] == x[i]) || HM_FABS(x[i]) > HR(1e30)) { /* NaN, inf, or beyond any physical value */
            return 0;
        }
    }
    return 1;
}

/* unit quaternion (w, x, y, z) -> rotation matrix (row-major), body to inertial */
static void quat_to_matrix(const homatt_real q[4], homatt_real R[9])
{
    homatt_real w = q[0], x = q[1], y = q[2], z = q[3];
    R[0] = HR(1.0) - HR(2.0) * (y * y + z * z);
    R[1] = HR(2.0) * (x * y - w * z);
    R[2] = HR(2.0) * (x * z + w * y);
    R[3] = HR(2.0) * (x * y + w * z);
    R[4] = HR(1.0) - HR(2.0) * (x * x + z * z);
    R[5] = HR(2.0) * (y * z - w * x);
    R[6] = HR(2.0) * (x * z - w * y);
    R[7] = HR(2.0) * (y * z + w * x);
    R[8] = HR(1.0) - HR(2.0) * (x * x + y * y);
}

static int normalised(const homatt_real q[4], homatt_real out[4])
{
    homatt_real n = HM_SQRT(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    int i;
    if (!(HM_FABS(n - HR(1.0)) <= HR(HOMATT_QUAT_TOL))) {
        return 0;
    }
    for (i = 0; i < 4; ++i) {
        out[i] = q[i] / n;
    }
    return 1;
}

/* theta_e = Log(R R_d^T) and omega_e = R_d (omega - omega_d), by the package's own route
 * (homatt.tracking_error): R from q as homatt.so3.quaternion_to_matrix, R_e = R R_d^T entry by
 * entry, then Log by the largest-pivot quaternion of R_e (so3.matrix_to_quaternion_parts_unnormalised
 * and so3.log_into).  The same operations in the same order give the same theta_e, bit for bit in
 * double and with the same sign at exactly pi, where theta and -theta are one rotation and a
 * quaternion product would decide the sign by its own rounding. */
static void error_map(const homatt_real q[4], const homatt_real omega[3], const homatt_real qd[4],
                      const homatt_real omega_d[3], const homatt_real Rd[9], homatt_real xi[6])
{
    homatt_real R[9], Re[9], dw[3], f[4], qx, qy, qz, qw, best, nv, s, factor;
    int a, b, k;
    (void)qd;
    quat_to_matrix(q, R);
    for (a = 0; a < 3; ++a) {
        for (b = 0; b < 3; ++b) {
            Re[3 * a + b] = R[3 * a] * Rd[3 * b] + R[3 * a + 1] * Rd[3 * b + 1] + R[3 * a + 2] * Rd[3 * b + 2];
        }
    }
    f[0] = Re[0] + Re[4] + Re[8];
    f[1] = HR(1.0) + HR(2.0) * Re[0] - f[0];
    f[2] = HR(1.0) + HR(2.0) * Re[4] - f[0];
    f[3] = HR(1.0) + HR(2.0) * Re[8] - f[0];
    f[0] = HR(1.0) + f[0];
    k = 0;
    best = f[0];
    for (a = 1; a < 4; ++a) {
        if (f[a] > best) {
            k = a;
            best = f[a];
        }
    }
    if (k == 0) {
        qx = Re[7] - Re[5]; qy = Re[2] - Re[6]; qz = Re[3] - Re[1]; qw = best;
    } else if (k == 1) {
        qx = best; qy = Re[1] + Re[3]; qz = Re[2] + Re[6]; qw = Re[7] - Re[5];
    } else if (k == 2) {
        qx = Re[1] + Re[3]; qy = best; qz = Re[5] + Re[7]; qw = Re[2] - Re[6];
    } else {
        qx = Re[2] + Re[6]; qy = Re[5] + Re[7]; qz = best; qw = Re[3] - Re[1];
    }
    if (qw < HR(0.0)) {
        qx = -qx; qy = -qy; qz = -qz; qw = -qw;
    }
    s = qx * qx + qy * qy + qz * qz;
    nv = (s > HM_SQUARES_LO && s < HM_SQUARES_HI) ? HM_SQRT(s) : HM_HYPOT(HM_HYPOT(qx, qy), qz);
    if (nv < HR(1e-8) * qw) { /* 2 atan2(|v|, w)/|v| = (2/w)(1 - |v|^2/(3 w^2)) */
        factor = HR(2.0) / qw * (HR(1.0) - (nv / qw) * (nv / qw) / HR(3.0));
    } else {
        factor = HR(2.0) * HM_ATAN2(nv, qw) / nv;
    }
    xi[0] = qx * factor;
    xi[1] = qy * factor;
    xi[2] = qz * factor;
    for (a = 0; a < 3; ++a) {
        dw[a] = omega[a] - omega_d[a];
    }
    for (a = 0; a < 3; ++a) {
        xi[3 + a] = Rd[3 * a] * dw[0] + Rd[3 * a + 1] * dw[1] + Rd[3 * a + 2] * dw[2];
    }
}

/* What every entry point does first: the torque zeroed, the inputs checked (finite, unit
 * quaternions; h_w may be 0), then R_d and the error xi of the normalised quaternions. */
static int checked_error(const homatt_real q[4], const homatt_real omega[3], const homatt_real q_d[4],
                         const homatt_real omega_d[3], const homatt_real domega_d[3], const homatt_real h_w[3],
                         homatt_real Rd[9], homatt_real xi[6], homatt_real torque[3])
{
    homatt_real qn[4], qdn[4];
    torque[0] = torque[1] = torque[2] = HR(0.0);
    if (!finite_all(q, 4) || !finite_all(omega, 3) || !finite_all(q_d, 4) || !finite_all(omega_d, 3)
        || !finite_all(domega_d, 3) || (h_w != 0 && !finite_all(h_w, 3))) {
        return HOMATT_ERR_NONFINITE;
    }
    if (!normalised(q, qn) || !normalised(q_d, qdn)) {
        return HOMATT_ERR_QUATERNION;
    }
    quat_to_matrix(qdn, Rd);
    error_map(qn, omega, qdn, omega_d, Rd, xi);
    return HOMATT_OK;
}

int homatt_tracking_error(const homatt_real q[4], const homatt_real omega[3], const homatt_real q_d[4],
                          const homatt_real omega_d[3], homatt_real xi[6])
{
    homatt_real Rd[9], zero[3] = {HR(0.0), HR(0.0), HR(0.0)}, unused[3];
    return checked_error(q, omega, q_d, omega_d, zero, 0, Rd, xi, unused);
}

/* h(s) = ln sum_t c_t e^{-a_t s}: the squared P-norm of d(-s) x as a sum of exponentials, one per
 * pair of blocks of equal weight (c_t may be negative for a cross term, the sum is positive); its
 * derivative in *dh.  For u_hom, g = 1 - mu: h(s) = ln(A e^{-2 g s} + 2 B e^{-(1 + g) s} + C e^{-2 s}),
 * A = |theta|^2, B = eps theta.omega, C = omega^T K1^-1 omega (eq. (P)).  Evaluated in the log
 * domain so that |x| from 1e-150 to 1e150 neither overflows nor underflows. */
#define HM_MAX_TERMS 6
static homatt_real log_norm_terms(int n, const homatt_real c[], const homatt_real a[], homatt_real s,
                                  homatt_real *dh)
{
    homatt_real l[HM_MAX_TERMS], m = -HR(1e30), f = HR(0.0), df = HR(0.0);
    int t;
    for (t = 0; t < n; ++t) {
        l[t] = c[t] != HR(0.0) ? HM_LOG(HM_FABS(c[t])) - a[t] * s : -HR(1e30);
        if (l[t] > m) {
            m = l[t];
        }
    }
    for (t = 0; t < n; ++t) {
        homatt_real e = c[t] != HR(0.0) ? (c[t] > HR(0.0) ? HM_EXP(l[t] - m) : -HM_EXP(l[t] - m)) : HR(0.0);
        f += e;
        df -= a[t] * e;
    }
    *dh = df / f;
    return m + HM_LOG(f);
}

/* ln ||x||_d: the root of h(s) = 0 (Definition 1), bracketed by the slope bounds
 * (h' in [-slope_max, -slope_min], so s* lies between h(0)/slope_max and h(0)/slope_min) and found
 * by Newton steps kept inside the bracket (bisection when a step leaves it), at most
 * max_iterations of them: homatt.homogeneous's solver, ported. */
static homatt_real solve_log_norm(homatt_real slope_min, homatt_real slope_max, int n, const homatt_real c[],
                                  const homatt_real a[], int budget, homatt_real warm, int have_warm, int *iterations)
{
    homatt_real dh, h0 = log_norm_terms(n, c, a, HR(0.0), &dh);
    homatt_real lo, hi, s, h;
    int k;
    if (h0 >= HR(0.0)) {
        lo = h0 / slope_max;
        hi = h0 / slope_min;
    } else {
        lo = h0 / slope_min;
        hi = h0 / slope_max;
    }
    s = (have_warm && warm > lo && warm < hi) ? warm : HR(0.5) * (lo + hi);
    for (k = 0; k < budget; ++k) {
        homatt_real step;
        h = log_norm_terms(n, c, a, s, &dh);
        if (h > HR(0.0)) { /* h decreases in s: the root is above s */
            lo = s;
        } else {
            hi = s;
        }
        if (HM_FABS(h) <= HM_TOL || hi - lo <= HM_TOL * (HR(1.0) + HM_FABS(s))) {
            *iterations = k + 1;
            return s;
        }
        step = s - h / dh;
        s = (step > lo && step < hi) ? step : HR(0.5) * (lo + hi);
    }
    *iterations = budget;
    return s;
}

int homatt_control(const homatt_params *p, homatt_state *st, const homatt_real xi[6], homatt_real u[3])
{
    const homatt_real *th = xi, *om = xi + 3;
    homatt_real A, B, C, Kw[3], s, r2mu, rmu, g, c[3], a[3];
    int which = 0, i, it = 0;
    if (!finite_all(xi, 6)) {
        return HOMATT_ERR_NONFINITE;
    }
    for (i = 0; i < 3; ++i) {
        Kw[i] = p->K1_inv[3 * i] * om[0] + p->K1_inv[3 * i + 1] * om[1] + p->K1_inv[3 * i + 2] * om[2];
    }
    A = th[0] * th[0] + th[1] * th[1] + th[2] * th[2];
    B = p->epsilon * (th[0] * om[0] + th[1] * om[1] + th[2] * om[2]);
    C = om[0] * Kw[0] + om[1] * Kw[1] + om[2] * Kw[2];
    if (A == HR(0.0) && C == HR(0.0)) { /* xi = 0 */
        u[0] = u[1] = u[2] = HR(0.0);
        st->last_iterations = 0;
        st->last_norm = HR(0.0);
        return HOMATT_OK;
    }
    if (p->kind == HOMATT_U_FXT && A + HR(2.0) * B + C >= HR(1.0)) {
        which = 1; /* Corollary 2: the outer degree mu1 where xi^T P xi >= 1 */
    }
    g = HR(1.0) - p->degree[which].mu;
    c[0] = A;
    c[1] = HR(2.0) * B;
    c[2] = C;
    a[0] = HR(2.0) * g;
    a[1] = HR(1.0) + g;
    a[2] = HR(2.0);
    s = solve_log_norm(p->degree[which].slope_min, p->degree[which].slope_max, 3, c, a, p->max_iterations,
                       st->s_prev[which], st->have_prev[which], &it);
    st->s_prev[which] = s;
    st->have_prev[which] = 1;
    st->last_iterations = it;
    st->last_degree = which;
    st->last_norm = HM_EXP(s);
    /* eq. (hom_con_Q): u = r^(1+mu) K d(-ln r) xi = -r^(2 mu) K1 theta - k2 r^mu omega, r = e^s */
    r2mu = HM_EXP(HR(2.0) * p->degree[which].mu * s);
    rmu = HM_EXP(p->degree[which].mu * s);
    for (i = 0; i < 3; ++i) {
        u[i] = -r2mu * (p->K1[3 * i] * th[0] + p->K1[3 * i + 1] * th[1] + p->K1[3 * i + 2] * th[2])
               - p->k2 * rmu * om[i];
    }
    return HOMATT_OK;
}

/* eq. (att_control) after u: a = R_d^T u - omega_d x omega + domega_d, M = J a + omega x (J omega + h_w)
 * (h_w: the wheels' momentum, or 0), then the per-axis saturation (a limit <= 0: none) */
static void torque_of_u(const homatt_real J[9], const homatt_real limit[3], const homatt_real Rd[9],
                        const homatt_real w[3], const homatt_real wd[3], const homatt_real domega_d[3],
                        const homatt_real h_w[3], const homatt_real u[3], homatt_real torque[3])
{
    homatt_real a[3], Jw[3];
    int i;
    /* eq. (att_control): a = R_d^T u - omega_d x omega + domega_d; M = J a + omega x J omega */
    a[0] = Rd[0] * u[0] + Rd[3] * u[1] + Rd[6] * u[2] - (wd[1] * w[2] - wd[2] * w[1]) + domega_d[0];
    a[1] = Rd[1] * u[0] + Rd[4] * u[1] + Rd[7] * u[2] - (wd[2] * w[0] - wd[0] * w[2]) + domega_d[1];
    a[2] = Rd[2] * u[0] + Rd[5] * u[1] + Rd[8] * u[2] - (wd[0] * w[1] - wd[1] * w[0]) + domega_d[2];
    for (i = 0; i < 3; ++i) {
        Jw[i] = J[3 * i] * w[0] + J[3 * i + 1] * w[1] + J[3 * i + 2] * w[2];
    }
    /* reaction wheels: the body's angular momentum is J omega + h_w, the gyroscopic term
     * omega x (J omega + h_w); homatt's add_wheel_momentum adds omega x h_w in the same place */
    if (h_w != 0) {
        for (i = 0; i < 3; ++i) {
            Jw[i] += h_w[i];
        }
    }
    torque[0] = J[0] * a[0] + J[1] * a[1] + J[2] * a[2] + (w[1] * Jw[2] - w[2] * Jw[1]);
    torque[1] = J[3] * a[0] + J[4] * a[1] + J[5] * a[2] + (w[2] * Jw[0] - w[0] * Jw[2]);
    torque[2] = J[6] * a[0] + J[7] * a[1] + J[8] * a[2] + (w[0] * Jw[1] - w[1] * Jw[0]);
    for (i = 0; i < 3; ++i) {
        homatt_real lim = limit[i];
        if (lim > HR(0.0)) {
            if (torque[i] > lim) {
                torque[i] = lim;
            } else if (torque[i] < -lim) {
                torque[i] = -lim;
            }
        }
    }
}

int homatt_torque(const homatt_params *p, homatt_state *st,
                  const homatt_real q[4], const homatt_real omega[3],
                  const homatt_real q_d[4], const homatt_real omega_d[3],
                  const homatt_real domega_d[3], homatt_real torque[3])
{
    return homatt_torque_wheels(p, st, q, omega, q_d, omega_d, domega_d, 0, torque);
}

int homatt_torque_wheels(const homatt_params *p, homatt_state *st,
                         const homatt_real q[4], const homatt_real omega[3],
                         const homatt_real q_d[4], const homatt_real omega_d[3],
                         const homatt_real domega_d[3], const homatt_real h_w[3], homatt_real torque[3])
{
    homatt_real Rd[9], xi[6], u[3];
    int code = checked_error(q, omega, q_d, omega_d, domega_d, h_w, Rd, xi, torque);
    if (code != HOMATT_OK) {
        return code;
    }
    code = homatt_control(p, st, xi, u);
    if (code != HOMATT_OK) {
        return code;
    }
    torque_of_u(p->inertia, p->torque_limit, Rd, omega, omega_d, domega_d, h_w, u, torque);
    return HOMATT_OK;
}

/* ----------------------------------------------------------- the homogeneous PID (u_hom_pi) */
void homatt_pi_init(homatt_pi_state *s)
{
    s->z[0] = s->z[1] = s->z[2] = HR(0.0);
    s->s_prev = HR(0.0);
    s->have_prev = 0;
    s->last_iterations = 0;
    s->last_norm = HR(0.0);
}

/* homatt.controllers.integral._law: the 9-state norm of eta = [z; theta; omega] with three blocks
 * of weights (1 - 2 mu, 1 - mu, 1): eta^T d(-s) P d(-s) eta = sum over block pairs b <= c of
 * Q_bc e^{-(g_b + g_c) s} (Q_bc doubled off the diagonal) */
int homatt_pi_control(const homatt_pi_params *p, homatt_pi_state *st, const homatt_real xi[6], homatt_real u[3])
{
    homatt_real eta[9], Q[3][3], g[3], c[HM_MAX_TERMS], a[HM_MAX_TERMS], s, scale, e[3], peak = HR(0.0);
    int i, j, b, t = 0, it = 0, zero = 1;
    if (!finite_all(xi, 6)) {
        return HOMATT_ERR_NONFINITE;
    }
    for (i = 0; i < 3; ++i) {
        eta[i] = st->z[i];
    }
    for (i = 0; i < 6; ++i) {
        eta[3 + i] = xi[i];
    }
    for (i = 0; i < 9; ++i) {
        zero = zero && eta[i] == HR(0.0);
    }
    g[0] = HR(1.0) - HR(2.0) * p->mu;
    g[1] = HR(1.0) - p->mu;
    g[2] = HR(1.0);
    if (zero) {
        u[0] = u[1] = u[2] = HR(0.0);
        st->last_iterations = 0;
        st->last_norm = HR(0.0);
        return HOMATT_OK; /* theta_e = 0: the integral does not move */
    }
    for (b = 0; b < 3; ++b) {
        for (j = 0; j < 3; ++j) {
            Q[b][j] = HR(0.0);
        }
    }
    for (i = 0; i < 9; ++i) {
        for (j = 0; j < 9; ++j) {
            Q[i / 3][j / 3] += eta[i] * p->P[9 * i + j] * eta[j];
        }
    }
    for (b = 0; b < 3; ++b) {
        for (j = b; j < 3; ++j) {
            c[t] = b == j ? Q[b][j] : Q[b][j] + Q[j][b];
            a[t] = g[b] + g[j];
            ++t;
        }
    }
    s = solve_log_norm(p->slope_min, p->slope_max, t, c, a, p->max_iterations, st->s_prev, st->have_prev, &it);
    st->s_prev = s;
    st->have_prev = 1;
    st->last_iterations = it;
    st->last_norm = HM_EXP(s);
    /* u = r^(1+mu) K d(-ln r) eta = -r^(1+mu) (ki r^-g0 z + kp r^-g1 theta + kd r^-g2 omega), r = e^s */
    scale = HM_EXP((HR(1.0) + p->mu) * s);
    for (b = 0; b < 3; ++b) {
        e[b] = HM_EXP(-g[b] * s);
    }
    for (i = 0; i < 3; ++i) {
        u[i] = -scale * (p->ki * e[0] * eta[i] + p->kp * e[1] * eta[3 + i] + p->kd * e[2] * eta[6 + i]);
        peak = HM_FABS(u[i]) > peak ? HM_FABS(u[i]) : peak;
    }
    if (!(p->windup_limit > HR(0.0)) || peak <= p->windup_limit) { /* conditional integration */
        for (i = 0; i < 3; ++i) {
            homatt_real z = st->z[i] + p->period * xi[i];
            if (p->integral_limit > HR(0.0)) {
                z = z > p->integral_limit ? p->integral_limit : (z < -p->integral_limit ? -p->integral_limit : z);
            }
            st->z[i] = z;
        }
    }
    return HOMATT_OK;
}

int homatt_pi_torque(const homatt_pi_params *p, homatt_pi_state *st,
                     const homatt_real q[4], const homatt_real omega[3],
                     const homatt_real q_d[4], const homatt_real omega_d[3],
                     const homatt_real domega_d[3], homatt_real torque[3])
{
    homatt_real Rd[9], xi[6], u[3];
    int code = checked_error(q, omega, q_d, omega_d, domega_d, 0, Rd, xi, torque);
    if (code != HOMATT_OK) {
        return code;
    }
    code = homatt_pi_control(p, st, xi, u);
    if (code != HOMATT_OK) {
        return code;
    }
    torque_of_u(p->inertia, p->torque_limit, Rd, omega, omega_d, domega_d, 0, u, torque);
    return HOMATT_OK;
}

/* Hamilton product a * b of (w, x, y, z) quaternions */
static void quat_multiply(const homatt_real a[4], const homatt_real b[4], homatt_real out[4])
{
    homatt_real w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    homatt_real x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    homatt_real y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    homatt_real z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
    out[0] = w;
    out[1] = x;
    out[2] = y;
    out[3] = z;
}

/* homatt.multirotor.tilt_priority_into with quaternions: Q the shortest arc from b3 = R e3 to
 * b3_d = R_d e3 (the half turn about the body x axis for opposite axes), q_red = Q * q,
 * alpha the yaw of conj(q_red) * q_d (a rotation about z), q_w = q_red * Rz(weight alpha). */
static void tilt_priority(const homatt_real q[4], const homatt_real qd[4], homatt_real weight, homatt_real out[4])
{
    homatt_real R[9], Rd[9], k[3], s, c, r, ch, sh, qQ[4], qred[4], conj[4], m[4], t, yaw[4];
    quat_to_matrix(q, R);
    quat_to_matrix(qd, Rd);
    k[0] = R[5] * Rd[8] - R[8] * Rd[5];
    k[1] = R[8] * Rd[2] - R[2] * Rd[8];
    k[2] = R[2] * Rd[5] - R[5] * Rd[2];
    s = HM_SQRT(k[0] * k[0] + k[1] * k[1] + k[2] * k[2]);
    c = R[2] * Rd[2] + R[5] * Rd[5] + R[8] * Rd[8];
    /* cos and sin of phi/2, phi = atan2(s, c) in [0, pi], without trigonometry (a compiler may fuse
     * sin and cos of one argument into the non-C99 sincos): each from the better-conditioned formula */
    r = HM_SQRT(s * s + c * c);
    ch = HM_SQRT(HR(0.5) * (HR(1.0) + c / r));
    sh = ch > HR(0.5) ? HR(0.5) * (s / r) / ch : HM_SQRT(HR(0.5) * (HR(1.0) - c / r));
    qQ[0] = ch;
    if (s > HR(0.0)) {
        qQ[1] = sh * k[0] / s;
        qQ[2] = sh * k[1] / s;
        qQ[3] = sh * k[2] / s;
    } else if (c < HR(0.0)) {
        qQ[1] = sh * R[0];
        qQ[2] = sh * R[3];
        qQ[3] = sh * R[6];
    } else {
        qQ[0] = HR(1.0);
        qQ[1] = qQ[2] = qQ[3] = HR(0.0);
    }
    quat_multiply(qQ, q, qred);
    conj[0] = qred[0];
    conj[1] = -qred[1];
    conj[2] = -qred[2];
    conj[3] = -qred[3];
    quat_multiply(conj, qd, m);
    if (m[0] < HR(0.0)) { /* the same rotation with w >= 0: alpha in [-pi, pi] */
        m[0] = -m[0];
        m[3] = -m[3];
    }
    /* Rz(weight alpha) from t = tan(weight alpha / 4), |weight alpha / 4| <= pi/4 */
    t = HM_TAN(HR(0.5) * weight * HM_ATAN2(m[3], m[0]));
    yaw[0] = (HR(1.0) - t * t) / (HR(1.0) + t * t);
    yaw[1] = yaw[2] = HR(0.0);
    yaw[3] = HR(2.0) * t / (HR(1.0) + t * t);
    quat_multiply(qred, yaw, out);
}

int homatt_rate_setpoint(const homatt_rate_params *p, const homatt_real q[4], const homatt_real q_d[4],
                         const homatt_real omega_d[3], homatt_real omega_sp[3])
{
    return homatt_rate_setpoint_yaw(p, q, q_d, omega_d, HR(0.0), omega_sp);
}

int homatt_rate_setpoint_yaw(const homatt_rate_params *p, const homatt_real q[4], const homatt_real q_d[4],
                             const homatt_real omega_d[3], homatt_real yaw_rate, homatt_real omega_sp[3])
{
    homatt_real qn[4], qdn[4], qw[4], Rw[9], R[9], xi[6], zero[3] = {HR(0.0), HR(0.0), HR(0.0)}, v[3], t, speed, n, s;
    int i, axes;
    omega_sp[0] = omega_sp[1] = omega_sp[2] = HR(0.0);
    axes = p->axis_gain[0] > HR(0.0) && p->axis_gain[1] > HR(0.0) && p->axis_gain[2] > HR(0.0);
    if (!(p->gain > HR(0.0)) || !(p->mu >= HR(-1.0) && p->mu <= HR(0.0)) || !(p->yaw_weight >= HR(0.0)
        && p->yaw_weight <= HR(1.0)) || !(p->rate_limit == p->rate_limit) || !finite_all(&p->gain, 1)
        || !finite_all(p->axis_gain, 3) || !(p->axis_rate_limit[0] == p->axis_rate_limit[0])
        || !(p->axis_rate_limit[1] == p->axis_rate_limit[1]) || !(p->axis_rate_limit[2] == p->axis_rate_limit[2])) {
        return HOMATT_ERR_PARAMS;
    }
    if (!finite_all(q, 4) || !finite_all(q_d, 4) || !finite_all(omega_d, 3) || !finite_all(&yaw_rate, 1)) {
        return HOMATT_ERR_NONFINITE;
    }
    if (!normalised(q, qn) || !normalised(q_d, qdn)) {
        return HOMATT_ERR_QUATERNION;
    }
    if (p->yaw_weight < HR(1.0)) {
        tilt_priority(qn, qdn, p->yaw_weight, qw);
    } else {
        for (i = 0; i < 4; ++i) {
            qw[i] = qdn[i];
        }
    }
    quat_to_matrix(qw, Rw);
    error_map(qn, zero, qw, zero, Rw, xi);
    t = HM_SQRT(xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2]);
    v[0] = v[1] = v[2] = HR(0.0);
    if (!axes) {
        if (t > HR(0.0)) {
            speed = p->gain * HM_EXP((HR(1.0) + p->mu) * HM_LOG(t)); /* k |theta_e|^(1+mu) */
            if (p->rate_limit > HR(0.0) && speed > p->rate_limit) {
                speed = p->rate_limit;
            }
            for (i = 0; i < 3; ++i) {
                v[i] = -speed * xi[i] / t;
            }
        }
        for (i = 0; i < 3; ++i) { /* omega_d + R_w^T v */
            omega_sp[i] = omega_d[i] + Rw[i] * v[0] + Rw[3 + i] * v[1] + Rw[6 + i] * v[2];
        }
    } else {
        /* homatt.controllers.rate_setpoint.axis_rate_setpoint_into: in the reference's body axes */
        if (t > HR(0.0)) {
            s = HM_EXP(p->mu * HM_LOG(t)); /* |theta_e|^mu */
            n = HR(0.0);
            for (i = 0; i < 3; ++i) {
                v[i] = -s * p->axis_gain[i] * (Rw[i] * xi[0] + Rw[3 + i] * xi[1] + Rw[6 + i] * xi[2]);
                n += v[i] * v[i];
            }
            n = HM_SQRT(n);
            if (p->rate_limit > HR(0.0) && n > p->rate_limit) {
                for (i = 0; i < 3; ++i) {
                    v[i] *= p->rate_limit / n;
                }
            }
        }
        for (i = 0; i < 3; ++i) {
            omega_sp[i] = omega_d[i] + v[i];
        }
    }
    if (yaw_rate != HR(0.0)) { /* yaw_rate R^T e_3 */
        quat_to_matrix(qn, R);
        for (i = 0; i < 3; ++i) {
            omega_sp[i] += yaw_rate * R[6 + i];
        }
    }
    for (i = 0; i < 3; ++i) {
        if (p->axis_rate_limit[i] > HR(0.0)) {
            if (omega_sp[i] > p->axis_rate_limit[i]) {
                omega_sp[i] = p->axis_rate_limit[i];
            } else if (omega_sp[i] < -p->axis_rate_limit[i]) {
                omega_sp[i] = -p->axis_rate_limit[i];
            }
        }
    }
    return HOMATT_OK;
}


/* ------------------------------------------------------------------- a planned slew's reference */
int homatt_slew_reference(const homatt_slew *s, homatt_real t, homatt_real q_d[4], homatt_real omega_d[3],
                          homatt_real domega_d[3])
{
    homatt_real a = s->acceleration, v0 = s->start_rate, angle = s->angle, vp, ts, T, phi, dphi, ddphi, r, c, sn;
    homatt_real e[3], step[4], numbers[4];
    int i;
    for (i = 0; i < 4; ++i) {
        q_d[i] = s->q_start[i];
    }
    for (i = 0; i < 3; ++i) {
        omega_d[i] = domega_d[i] = HR(0.0);
    }
    numbers[0] = t;
    numbers[1] = angle;
    numbers[2] = a;
    numbers[3] = v0;
    if (!finite_all(s->q_start, 4) || !finite_all(s->axis, 3) || !finite_all(numbers, 4)) {
        return HOMATT_ERR_NONFINITE;
    }
    if (!(a > HR(0.0)) || !(angle > HR(0.0)) || !(v0 * v0 <= HR(2.0) * a * angle)) {
        return HOMATT_ERR_PARAMS;
    }
    vp = HM_SQRT(a * angle + HR(0.5) * v0 * v0);
    ts = (vp - v0) / a;
    T = ts + vp / a;
    if (t <= HR(0.0)) {
        phi = HR(0.0);
        dphi = v0;
        ddphi = a;
    } else if (t < ts) {
        phi = v0 * t + HR(0.5) * a * t * t;
        dphi = v0 + a * t;
        ddphi = a;
    } else if (t < T) {
        r = T - t;
        phi = angle - HR(0.5) * a * r * r;
        dphi = a * r;
        ddphi = -a;
    } else {
        phi = angle;
        dphi = HR(0.0);
        ddphi = HR(0.0);
    }
    c = HM_COS(HR(0.5) * phi);
    sn = HM_SIN(HR(0.5) * phi);
    for (i = 0; i < 3; ++i) {
        e[i] = s->axis[i];
        omega_d[i] = dphi * e[i];
        domega_d[i] = ddphi * e[i];
    }
    step[0] = c;
    step[1] = sn * e[0];
    step[2] = sn * e[1];
    step[3] = sn * e[2];
    quat_multiply(s->q_start, step, q_d);
    return HOMATT_OK;
}
