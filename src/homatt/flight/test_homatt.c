/* make test: the exported library against torques homatt computed for the same design at export
 * time (homatt_cases.h), and the error codes of bad input.  Prints "N passed, N failed". */
#include <math.h>
#include <stdio.h>

#include "homatt.h"
#include "homatt_params.h"
#include "homatt_cases.h"

static int check(int ok, const char *what, int *passed, int *failed)
{
    if (ok) {
        ++*passed;
    } else {
        ++*failed;
        printf("FAIL %s\n", what);
    }
    return ok;
}

/* the exported law: u_hom / u_fxt (each case from a fresh state), the homatt PID (HOMATT_PI:
 * the cases are one sequence of calls, the integral carried from each to the next), or the
 * rate-setpoint law (HOMATT_RATE) */
#if defined(HOMATT_RATE)
/* the rate-setpoint law: each case's "torque" is the body-rate setpoint homatt gave for q, q_d, omega_d */
typedef int law_state;
#define LAW_INIT(s) (*(s) = 0)
#define LAW_TORQUE(s, q, w, qd, wd, dwd, M) homatt_rate_setpoint(&HOMATT_RATE_PARAMS, q, qd, wd, M)
#define FRESH_STATE_PER_CASE 1
#elif defined(HOMATT_PI)
typedef homatt_pi_state law_state;
#define LAW_INIT(s) homatt_pi_init(s)
#define LAW_TORQUE(s, q, w, qd, wd, dwd, M) homatt_pi_torque(&HOMATT_PI_PARAMS, s, q, w, qd, wd, dwd, M)
#define FRESH_STATE_PER_CASE 0
#else
typedef homatt_state law_state;
#define LAW_INIT(s) homatt_init(s)
#define LAW_TORQUE(s, q, w, qd, wd, dwd, M) homatt_torque(&HOMATT_PARAMS, s, q, w, qd, wd, dwd, M)
#define FRESH_STATE_PER_CASE 1
#endif

int main(void)
{
    int passed = 0, failed = 0, k, i;
    law_state st;
    homatt_real M[3];
    double worst = 0.0;
    LAW_INIT(&st);
    for (k = 0; k < HOMATT_N_CASES; ++k) {
        const homatt_case *c = &HOMATT_CASES[k];
        double scale = 0.0, err = 0.0;
        if (FRESH_STATE_PER_CASE) {
            LAW_INIT(&st);
        }
#ifdef HOMATT_SLEW_PLAN
        {
            /* the profile at the case's time, against homatt's (q_d up to its sign) */
            homatt_real qd[4], wd[3], dwd[3];
            double dq_plus = 0.0, dq_minus = 0.0, dw = 0.0;
            if (homatt_slew_reference(&HOMATT_SLEW, c->t, qd, wd, dwd) != HOMATT_OK) {
                check(0, "the slew's reference returned an error code", &passed, &failed);
                continue;
            }
            for (i = 0; i < 4; ++i) {
                dq_plus = fmax(dq_plus, fabs((double)qd[i] - (double)c->q_d[i]));
                dq_minus = fmax(dq_minus, fabs((double)qd[i] + (double)c->q_d[i]));
            }
            for (i = 0; i < 3; ++i) {
                dw = fmax(dw, fabs((double)wd[i] - (double)c->omega_d[i]));
                dw = fmax(dw, fabs((double)dwd[i] - (double)c->domega_d[i]));
            }
            check(fmin(dq_plus, dq_minus) <= 10.0 * HOMATT_CASE_TOLERANCE
                  && dw <= 10.0 * HOMATT_CASE_TOLERANCE * (1.0 + fabs((double)HOMATT_SLEW.acceleration)),
                  "the slew's reference", &passed, &failed);
            if (LAW_TORQUE(&st, c->q, c->omega, qd, wd, dwd, M) != HOMATT_OK) {
                check(0, "a valid state returned an error code", &passed, &failed);
                continue;
            }
        }
#else
        if (LAW_TORQUE(&st, c->q, c->omega, c->q_d, c->omega_d, c->domega_d, M) != HOMATT_OK) {
            check(0, "a valid state returned an error code", &passed, &failed);
            continue;
        }
#endif
        for (i = 0; i < 3; ++i) {
            double d = (double)M[i] - c->torque[i];
            scale = fmax(scale, fabs(c->torque[i]));
            err = fmax(err, fabs(d));
        }
        err = scale > 0.0 ? err / scale : err;
        worst = fmax(worst, err);
        check(err <= HOMATT_CASE_TOLERANCE, c->name, &passed, &failed);
    }
    {
        const homatt_case *c = &HOMATT_CASES[0];
        homatt_real bad_q[4] = {0, 0, 0, 0}, far_q[4] = {2, 0, 0, 0};
        homatt_real nan_w[3];
        nan_w[0] = (homatt_real)NAN;
        nan_w[1] = 0;
        nan_w[2] = 0;
        LAW_INIT(&st);
        check(LAW_TORQUE(&st, bad_q, c->omega, c->q_d, c->omega_d, c->domega_d, M)
              == HOMATT_ERR_QUATERNION, "zero quaternion", &passed, &failed);
        check(LAW_TORQUE(&st, far_q, c->omega, c->q_d, c->omega_d, c->domega_d, M)
              == HOMATT_ERR_QUATERNION, "non-unit quaternion", &passed, &failed);
        check(LAW_TORQUE(&st, c->q, nan_w, c->q_d, nan_w, c->domega_d, M)
              == HOMATT_ERR_NONFINITE, "NaN rate", &passed, &failed);
        check(M[0] == 0 && M[1] == 0 && M[2] == 0, "torque zeroed on error", &passed, &failed);
        check(LAW_TORQUE(&st, c->q, c->omega, c->q_d, c->omega_d, c->domega_d, M) == HOMATT_OK,
              "state usable after errors", &passed, &failed);
    }
    printf("worst relative difference from homatt: %.3g (tolerance %.3g)\n", worst, HOMATT_CASE_TOLERANCE);
    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
