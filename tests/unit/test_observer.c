/* cmocka tests of firmware/core/observer: a rigid joint (double integrator,
 * n = 2) with poles placed by hand, the integer observer against the same
 * equations in double, the stability check and parameter refusals. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <cmocka.h>

#include "ctl_status.h"
#include "observer.h"

static int32_t q(double v, int n) { return (int32_t)llround(v * (double)(1LL << n)); }
static double dq(int64_t v, int n) { return (double)v / (double)(1LL << n); }

#define DT 0.001
#define J 0.5

/* current-estimator gain for eig(Phi - Phi M C) = {0.95, 0.95}: Lp = (0.1, 2.5), M = Phi^-1 Lp */
static const double M0 = 0.1 - DT * 2.5, M1 = 2.5;

static observer_params_t params(void)
{
    observer_params_t p = {0};
    p.n_modes = 0;
    p.n_outputs = 1;
    p.out_kind[0] = OBS_Y_THETA;
    p.u_q = 20;
    p.x_q[0] = 27;
    p.x_q[1] = 24;
    p.phi_q = 28;
    p.gam_q = 30;
    p.c_q = 30;
    p.d_q = 0;
    p.m_q = 30;
    /* raw-integer matrices: S Phi S^-1, S Gam / 2^u_q, Y C S^-1, S M Y^-1 (observer.h) */
    p.phi[0][0] = q(1.0, 28);
    p.phi[0][1] = q(8.0 * DT, 28);
    p.phi[1][1] = q(1.0, 28);
    p.gam[0] = q(128.0 * DT * DT / 2.0 / J, 30);
    p.gam[1] = q(16.0 * DT / J, 30);
    p.c[0][0] = q(1.0, 30);
    p.m[0][0] = q(M0, 30);
    p.m[1][0] = q(M1 / 8.0, 30);
    return p;
}

static void test_tracks_double_reference(void **state)
{
    (void)state;
    observer_t o;
    observer_params_t p = params();
    assert_int_equal(observer_configure(&o, &p, q(0.1, 27)), CTL_OK);
    /* true joint: theta'' = u / J; double observer with the same (dequantized) matrices */
    double th = 0.1, w = 0.0, xd[2] = {0.1, 0.0};
    double phi01 = dq(p.phi[0][1], 28) / 8.0, g0 = dq(p.gam[0], 30) * 1048576.0 / 134217728.0,
           g1 = dq(p.gam[1], 30) * 1048576.0 / 16777216.0;
    double m0 = dq(p.m[0][0], 30), m1 = dq(p.m[1][0], 30) * 8.0;
    double u_prev = 0.0, worst = 0.0, err_true = 0.0;
    for (int k = 0; k < 3000; k++) {
        double u = 0.2 * sin(2.0 * 3.14159 * 1.5 * k * DT);
        int32_t y[OBS_MAX_OUTPUTS] = {q(th, 27), 0, 0};
        observer_correct(&o, y, q(u_prev, 20));
        double inn = dq(y[0], 27) - xd[0];
        xd[0] += m0 * inn;
        xd[1] += m1 * inn;
        worst = fmax(worst, fabs(dq(observer_theta(&o), 27) - xd[0]));
        worst = fmax(worst, fabs(dq(observer_theta_dot(&o), 24) - xd[1]));
        if (k > 1000) {
            err_true = fmax(err_true, fabs(dq(observer_theta_dot(&o), 24) - w));
        }
        int32_t uq = q(u, 20);
        observer_predict(&o, uq);
        double ud = dq(uq, 20);
        double x0 = xd[0] + phi01 * xd[1] + g0 * ud, x1 = xd[1] + g1 * ud;
        xd[0] = x0;
        xd[1] = x1;
        th += w * DT + ud / J * DT * DT / 2.0;
        w += ud / J * DT;
        u_prev = u;
    }
    assert_true(worst < 1e-5); /* rad, rad/s: tens of LSB of the Q24 rate after 3000 ticks */
    assert_true(err_true < 1e-4); /* the model is exact: the rate estimate converges to the truth */
    assert_int_equal(observer_delta(&o, 0), 0);
}

static void test_refusals(void **state)
{
    (void)state;
    observer_t o;
    observer_params_t p = params();
    observer_params_t b = p;
    b.m[0][0] = 0;
    b.m[1][0] = 0; /* no correction: the double pole at z = 1 never decays */
    assert_int_equal(observer_configure(&o, &b, 0), CTL_ERR_UNSTABLE);
    b = p;
    b.m[1][0] = -b.m[1][0]; /* pushes a pole outside the unit circle */
    assert_int_equal(observer_configure(&o, &b, 0), CTL_ERR_UNSTABLE);
    b = p;
    b.u_q = 16;
    assert_int_equal(observer_configure(&o, &b, 0), CTL_ERR_PARAM);
    b = p;
    b.n_modes = OBS_MAX_MODES + 1;
    assert_int_equal(observer_configure(&o, &b, 0), CTL_ERR_PARAM);
    b = p;
    b.n_outputs = 2;
    b.out_kind[1] = OBS_Y_THETA; /* the same measurement twice */
    assert_int_equal(observer_configure(&o, &b, 0), CTL_ERR_PARAM);
    b = p;
    b.x_q[1] = 31;
    assert_int_equal(observer_configure(&o, &b, 0), CTL_ERR_PARAM);
    assert_int_equal(observer_configure(NULL, &p, 0), CTL_ERR_ARG);
    assert_int_equal(observer_configure(&o, &p, 0), CTL_OK);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tracks_double_reference),
        cmocka_unit_test(test_refusals),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
