/* homatt flight library: the generalized homogeneous attitude controller (Zhou, Polyakov, Zheng,
 * "Generalized Homogeneous Rigid-Body Attitude Control", Theorem 3 and Corollary 2) as one
 * tracker step in C99.
 *
 * A port of homatt's AttitudeTracker for flight computers, kept equal to the Python package by its
 * tests (tests/test_flight_c.py); the package never calls it.  No malloc, no recursion, no global
 * mutable state, only <math.h>; the caller owns every struct.
 *
 * Conventions (as homatt's): q = (w, x, y, z) is the unit quaternion of R, which maps body to
 * inertial frame; omega is the body rate [rad/s]; R_e = R R_d^T = Exp(theta_e), |theta_e| <= pi
 * (the rotation vector of the error quaternion with w >= 0; w == 0: largest component positive);
 * omega_e = R_d (omega - omega_d); SI units.
 *
 * Real type: double unless HOMATT_REAL_FLOAT is defined (then float, as on most microcontrollers).
 */
#ifndef HOMATT_H
#define HOMATT_H

#ifdef HOMATT_REAL_FLOAT
typedef float homatt_real;
#else
typedef double homatt_real;
#endif

/* return codes of homatt_torque */
#define HOMATT_OK 0
#define HOMATT_ERR_NONFINITE (-1)   /* NaN or inf in an input */
#define HOMATT_ERR_QUATERNION (-2)  /* q or q_d far from unit norm (| |q| - 1 | > HOMATT_QUAT_TOL) or zero */

#define HOMATT_QUAT_TOL 1e-3

/* controller kinds */
#define HOMATT_U_HOM 0 /* Theorem 3: one degree mu */
#define HOMATT_U_FXT 1 /* Corollary 2: mu1 where xi^T P xi >= 1, mu2 inside */

/* one degree of the homogeneous norm: G_d = diag((1 - mu) I, I), P = [[I, eps I], [eps I, K1^-1]];
 * slope_min/slope_max bound d/ds ln ||d(-s) xi||_P^2 (generalised eigenvalues of (P G + G^T P, P)) */
typedef struct {
    homatt_real mu;
    homatt_real slope_min;
    homatt_real slope_max;
} homatt_degree;

typedef struct {
    int kind;                   /* HOMATT_U_HOM or HOMATT_U_FXT */
    homatt_degree degree[2];    /* u_hom: degree[0]; u_fxt: degree[0] = mu2 (inside), degree[1] = mu1 (outside) */
    homatt_real K1[9];          /* row-major, symmetric positive definite */
    homatt_real K1_inv[9];
    homatt_real k2;
    homatt_real epsilon;
    homatt_real inertia[9];     /* J, row-major [kg m^2] */
    homatt_real torque_limit[3];/* per-axis |M_i| <= limit_i [N m]; a value <= 0 means no limit */
    int max_iterations;         /* Newton budget of the norm solve */
} homatt_params;

typedef struct {
    homatt_real s_prev[2];      /* warm start of ln ||xi||_d per degree (0: none yet) */
    int have_prev[2];
    int last_iterations;        /* Newton iterations of the last call */
    int last_degree;            /* the degree used by the last call (0 or 1) */
    homatt_real last_norm;      /* ||xi||_d of the last call */
} homatt_state;

void homatt_init(homatt_state *s);

/* One control period: torque of eq. (att_control), M = J [R_d^T u - omega_d x omega + domega_d]
 * + omega x J omega, with u = u_hom (eq. (hom_con_Q)) or u_fxt, then per-axis saturation.
 * Returns HOMATT_OK, or a negative code (torque set to 0, state unchanged). */
int homatt_torque(const homatt_params *p, homatt_state *s,
                  const homatt_real q[4], const homatt_real omega[3],
                  const homatt_real q_d[4], const homatt_real omega_d[3],
                  const homatt_real domega_d[3], homatt_real torque[3]);

/* homatt_torque for a vehicle with reaction wheels of total angular momentum h_w (body axes,
 * N m s, e.g. sum of G_s J_s (Omega + g_s . omega)): the gyroscopic term is omega x (J omega + h_w).
 * h_w == NULL is homatt_torque. */
int homatt_torque_wheels(const homatt_params *p, homatt_state *s,
                         const homatt_real q[4], const homatt_real omega[3],
                         const homatt_real q_d[4], const homatt_real omega_d[3],
                         const homatt_real domega_d[3], const homatt_real h_w[3], homatt_real torque[3]);

/* The virtual control u(xi) alone (xi = [theta_e; omega_e]), for hosts that apply their own
 * torque law; returns HOMATT_OK or HOMATT_ERR_NONFINITE. */
int homatt_control(const homatt_params *p, homatt_state *s, const homatt_real xi[6], homatt_real u[3]);

/* The homogeneous PID u_hom_pi (homatt.controllers.integral, docs/integral.md): u_hom's law on
 * eta = [z; theta_e; omega_e], z = int theta_e dt, G_d = diag((1 - 2 mu) I, (1 - mu) I, I),
 * u = ||eta||_d^(1+mu) K d(-ln ||eta||_d) eta with K = [-ki I, -kp I, -kd I]; z advances once per
 * call by z <- z + period theta_e (after u), clamped to integral_limit and not advanced while
 * max |u_i| > windup_limit (either <= 0: none).  The state keeps z across calls and across the
 * jump of theta_e at pi. */
typedef struct {
    homatt_real mu;
    homatt_real slope_min;       /* bounds of -d/ds ln ||d(-s) eta||_P^2 (homatt's norm tables) */
    homatt_real slope_max;
    homatt_real P[81];           /* row-major 9x9, symmetric positive definite */
    homatt_real ki, kp, kd;
    homatt_real period;          /* the control period h [s] the integral is advanced by */
    homatt_real integral_limit;  /* |z_i| <= integral_limit [rad s]; <= 0: none */
    homatt_real windup_limit;    /* [rad/s^2]; <= 0: none */
    homatt_real inertia[9];
    homatt_real torque_limit[3];
    int max_iterations;
} homatt_pi_params;

typedef struct {
    homatt_real z[3];            /* the integral of theta_e [rad s] */
    homatt_real s_prev;          /* warm start of ln ||eta||_d */
    int have_prev;
    int last_iterations;
    homatt_real last_norm;
} homatt_pi_state;

void homatt_pi_init(homatt_pi_state *s);

/* u of the homogeneous PID for xi = [theta_e; omega_e], advancing the integral once. */
int homatt_pi_control(const homatt_pi_params *p, homatt_pi_state *s, const homatt_real xi[6], homatt_real u[3]);

/* homatt_torque for the homogeneous PID (eq. (att_control) with its u, then saturation). */
int homatt_pi_torque(const homatt_pi_params *p, homatt_pi_state *s,
                     const homatt_real q[4], const homatt_real omega[3],
                     const homatt_real q_d[4], const homatt_real omega_d[3],
                     const homatt_real domega_d[3], homatt_real torque[3]);

/* The rate-setpoint law for cascades (homatt.controllers.rate_setpoint.HomogeneousRateLaw, with
 * homatt.multirotor.tilt_priority_attitude when yaw_weight < 1):
 * omega_sp = omega_d + R_w^T v(theta_e), theta_e = Log(R R_w^T),
 * v = -min(gain |theta_e|^(1+mu), rate_limit) theta_e / |theta_e|, R_w = R_d or its tilt-first share. */
#define HOMATT_ERR_PARAMS (-3)      /* a parameter out of its range (gain <= 0, mu outside [-1, 0], ...) */

typedef struct {
    homatt_real gain;            /* k > 0 [(rad/s) / rad^(1+mu)] */
    homatt_real mu;              /* homogeneity degree in [-1, 0] */
    homatt_real rate_limit;      /* largest |omega_e| commanded [rad/s]; <= 0: none */
    homatt_real yaw_weight;      /* in [0, 1]: share of the yaw error corrected with the tilt (1: all) */
    /* PX4's per-axis form (HomogeneousRateLaw(axis_gains=, axis_rate_limits=), .from_px4): when all
     * three axis_gain > 0, v_b = -|theta_e|^mu diag(axis_gain) R_w^T theta_e (|v_b| <= rate_limit)
     * replaces gain; each axis_rate_limit > 0 clips that component of the setpoint, feed-forward
     * included (<= 0: none).  Zero-initialised (an older params header): the isotropic law. */
    homatt_real axis_gain[3];
    homatt_real axis_rate_limit[3];
} homatt_rate_params;

/* The body-rate setpoint [rad/s, body frame] for the attitude q, the reference q_d and its body rate
 * omega_d.  Returns HOMATT_OK, or a negative code (setpoint set to 0). */
int homatt_rate_setpoint(const homatt_rate_params *p, const homatt_real q[4], const homatt_real q_d[4],
                         const homatt_real omega_d[3], homatt_real omega_sp[3]);

/* homatt_rate_setpoint with a yaw-rate feed-forward yaw_rate [rad/s] about the world z axis (PX4's
 * yawspeed_setpoint), added as yaw_rate R^T e_3 before the per-axis limits. */
int homatt_rate_setpoint_yaw(const homatt_rate_params *p, const homatt_real q[4], const homatt_real q_d[4],
                             const homatt_real omega_d[3], homatt_real yaw_rate, homatt_real omega_sp[3]);

/* A planned slew's reference (homatt.loop.trajectories.EigenaxisSlew, homatt design --objective
 * slew): R_d(t) = R_start Exp(phi(t) e), omega_d = phi' e, domega_d = phi'' e (body frame), phi the
 * bang-bang profile from phi = 0, phi' = start_rate to rest at angle with |phi''| = acceleration:
 * + until the switch (v_p - start_rate)/a, - until switch + v_p/a, then at rest at R_target, with
 * v_p = sqrt(a angle + start_rate^2/2). */
typedef struct {
    homatt_real q_start[4];      /* (w, x, y, z) of R_start, body to inertial */
    homatt_real axis[3];         /* unit e, body frame of R_start */
    homatt_real angle;           /* in (0, pi] [rad] */
    homatt_real acceleration;    /* a > 0 [rad/s^2] */
    homatt_real start_rate;      /* phi'(0) [rad/s], at most sqrt(2 a angle) */
} homatt_slew;

/* The reference at time t [s from the slew's start]: q_d (w, x, y, z), omega_d, domega_d.
 * Returns HOMATT_OK, or HOMATT_ERR_NONFINITE / HOMATT_ERR_PARAMS (outputs set to the start, at rest). */
int homatt_slew_reference(const homatt_slew *s, homatt_real t, homatt_real q_d[4], homatt_real omega_d[3],
                          homatt_real domega_d[3]);

/* The error map alone: xi = [theta_e; omega_e] from q, omega, q_d, omega_d. */
int homatt_tracking_error(const homatt_real q[4], const homatt_real omega[3], const homatt_real q_d[4],
                          const homatt_real omega_d[3], homatt_real xi[6]);

#endif
