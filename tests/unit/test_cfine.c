/* cmocka tests of firmware/core/cfine: a hand-built one-element observer (n-hat = 1,
 * 4 states per axis: [U', theta', U_dot, theta_dot]) whose coarse model is a rigid
 * joint (double integrator) and whose fine model is a plain decay; the coarse law
 * against the same equations in double, the rate integration, delta (eq. 58), the
 * switch (eq. 70), the transmission time, N-hat (eqs. 47, 49) and the initial estimate of
 * the coarse observer with it (eq. 25 at phi(0)), and the refusals. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <cmocka.h>

#include "cfine.h"
#include "ctl_status.h"

static int32_t q(double v, int n) { return (int32_t)llround(v * (double)(1LL << n)); }
static double dq(int64_t v, int n) { return (double)v / (double)(1LL << n); }

#define U 0 /* state indices for n-hat = 1 */
#define THP 1
#define UD 2
#define THD 3

static cfine_params_t params(unsigned period)
{
    static cfine_params_t p;
    double h = 0.001 * period;
    for (unsigned i = 0; i < sizeof p; i++) {
        ((unsigned char *)&p)[i] = 0u;
    }
    p.n_hat = 1;
    p.period_ticks = (uint8_t)period;
    p.theta_f = q(0.5, 27);
    p.phi_f = q(1.0, 27);
    p.l_plus_d = q(3.0, 24);
    p.uz_f_tip = q(-0.1, 24);
    for (unsigned a = 0; a < CF_AXES; a++) {
        cfine_axis_params_t *ax = &p.ax[a];
        ax->x_q[0] = 27;
        ax->x_q[1] = 27;
        ax->x_q[2] = 24;
        ax->x_q[3] = 24;
        ax->phic_q = 24;
        ax->gamc_q = 28;
        ax->phif_q = 24;
        ax->gamfu_q = 30;
        ax->gamfd_q = 24;
        ax->k_q = 24;
        ax->rest_q = 27;
        for (unsigned i = 0; i < 4u; i++) {
            ax->phic[i][i] = q(1.0, 24);
            ax->phif[i][i] = q(0.9, 24);
        }
        /* raw: theta'(Q27) += h * theta_dot(Q24) * 2^3 + h^2/2 * u(Q20) * 2^7 */
        ax->phic[THP][THD] = q(8.0 * h, 24);
        ax->gamc[THP] = q(h * h / 2.0 * 128.0, 28);
        ax->gamc[THD] = q(h * 16.0, 28);
        ax->gamfd[U] = q(0.01, 24);
        ax->k[THP] = q(1.0 / 128.0, 24); /* u = -theta' (1/s^2) */
        ax->rest[THP] = q(1.0, 27);
        ax->c_pd = q(40.0, 16);
        ax->d_pd = q(40.0, 16);
        ax->sw = q(5.0 * 3.14159265358979323846 / 180.0, 27);
    }
    return p;
}

/* the coarse law (eqs. 68-69) on a rigid joint, in double, as cfine runs it: u held over
 * the period, the estimate propagated exactly, the rate integrated per tick */
static void test_coarse_tracks_double(void **state)
{
    (void)state;
    for (unsigned period = 1; period <= 20; period += 19) {
        static cfine_t c;
        cfine_params_t p = params(period);
        assert_int_equal(cfine_configure(&c, &p), CTL_OK);
        int32_t th0[2] = {0, q(1.5, 27)}, w0[2] = {0, 0}, w[2];
        cfine_start(&c, 7u, th0, w0);
        double x[2] = {0.0 - 0.5, 1.5 - 1.0}, xd[2] = {0.0, 0.0}, u[2] = {0.0, 0.0}, wd[2] = {0.0, 0.0};
        double h = 0.001 * period;
        double maxerr = 0.0, used[2] = {0.0, 0.0};
        for (uint32_t k = 7; k < 7 + 3000; k++) {
            assert_int_equal(cfine_step(&c, k, NULL, false, w), CF_PHASE_COARSE); /* no tracker: no switch */
            if (k % period == 0u && k != 7u) { /* the updates after the start tick */
                for (int a = 0; a < 2; a++) {
                    used[a] = x[a];
                    u[a] = -40.0 * x[a] - 40.0 * xd[a];
                    x[a] += h * xd[a] + h * h / 2.0 * u[a];
                    xd[a] += h * u[a];
                }
            }
            for (int a = 0; a < 2; a++) {
                wd[a] += u[a] * 0.001;
                maxerr = fmax(maxerr, fabs(dq(w[a], 24) - wd[a]));
            }
        }
        assert_true(maxerr < 1e-5);
        assert_true(fabs(dq(cfine_est_angle(&c, 0), 27) - (0.5 + used[0])) < 1e-6);
        assert_true(fabs(dq(cfine_est_angle(&c, 1), 27) - (1.0 + used[1])) < 1e-6);
    }
}

/* w(k) = w(k-1) + u dt exactly: u is held between updates and the rate is its sum */
static void test_rate_is_the_sum_of_u(void **state)
{
    (void)state;
    static cfine_t c;
    cfine_params_t p = params(5);
    assert_int_equal(cfine_configure(&c, &p), CTL_OK);
    int32_t th0[2] = {q(0.2, 27), q(0.9, 27)}, w0[2] = {q(0.25, 24), q(-0.5, 24)}, w[2];
    cfine_start(&c, 0u, th0, w0);
    int64_t sum[2] = {0, 0};
    for (uint32_t k = 0; k < 50; k++) {
        (void)cfine_step(&c, k, NULL, false, w);
        for (int a = 0; a < 2; a++) {
            sum[a] += c.u[a];
            double expect = dq(w0[a], 24) + dq(sum[a], 20) * 0.001;
            assert_true(fabs(dq(w[a], 24) - expect) < 2e-7);
        }
    }
    /* the estimate's joint rate started at the command in effect (the first update uses it) */
    cfine_start(&c, 100u, th0, w0);
    for (uint32_t k = 100; k <= 105u; k++) {  /* the first update: tick 105 (not the start tick) */
        (void)cfine_step(&c, k, NULL, false, w);
    }
    assert_true(fabs(dq(cfine_est_rate(&c, 0), 24) - 0.25) < 1e-6);
    assert_true(fabs(dq(cfine_est_rate(&c, 1), 24) + 0.5) < 1e-6);
}

/* eq. 58: the target gives delta = 0; an offset along the final frame's y axis is delta_y;
 * fine control from the first update that meets eq. 70 with a tracker reading */
static void test_delta_and_switch(void **state)
{
    (void)state;
    static cfine_t c;
    cfine_params_t p = params(1);
    assert_int_equal(cfine_configure(&c, &p), CTL_OK);
    double th = 0.5, ph = 1.0, lpd = 3.0, uz = -0.1;
    /* target = Q^f [l + d, 0, U_z^f(n)] (eq. 56) */
    double tx = sin(ph) * cos(th) * lpd - cos(ph) * cos(th) * uz;
    double ty = sin(ph) * sin(th) * lpd - cos(ph) * sin(th) * uz;
    double tz = cos(ph) * lpd + sin(ph) * uz;
    double off = 0.02; /* along the y axis of the final frame: (-sin th, cos th, 0) */
    int32_t trk[3] = {q(tx - off * sin(th), 24), q(ty + off * cos(th), 24), q(tz, 24)};
    int32_t th0[2] = {q(0.5 + 0.01, 27), q(1.0 - 0.01, 27)}, w0[2] = {0, 0}, w[2];
    cfine_start(&c, 0u, th0, w0);
    assert_int_equal(cfine_step(&c, 0u, NULL, false, w), CF_PHASE_COARSE); /* in the band, no reading yet */
    assert_int_equal(cfine_step(&c, 1u, trk, true, w), CF_PHASE_FINE);
    assert_int_equal(c.switch_tick, 1u);
    assert_true(fabs(dq(c.delta[0], 24)) < 1e-6);
    assert_true(fabs(dq(c.delta[1], 24) - off) < 1e-6);
    assert_true(fabs(dq(c.delta[2], 24)) < 1e-6);
    /* out of the band on one axis: no switch */
    int32_t far[2] = {q(0.5 + 0.2, 27), q(1.0, 27)};
    cfine_start(&c, 10u, far, w0);
    assert_int_equal(cfine_step(&c, 10u, trk, true, w), CF_PHASE_COARSE);
    assert_int_equal(cfine_step(&c, 11u, trk, true, w), CF_PHASE_COARSE);
}

static void test_refusals(void **state)
{
    (void)state;
    static cfine_t c;
    cfine_params_t good = params(1);
    assert_int_equal(cfine_configure(&c, &good), CTL_OK);
    cfine_params_t p = good;
    p.n_hat = 0;
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_PARAM);
    p.n_hat = CF_MAX_ELEMS + 1;
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_PARAM);
    p = good;
    p.period_ticks = 0;
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_PARAM);
    p.period_ticks = CF_MAX_PERIOD + 1;
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_PARAM);
    p = good;
    p.ax[1].phif[0][1] = 1 << CF_ENTRY_BITS;
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_PARAM);
    p = good;
    p.ax[0].x_q[2] = 31;
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_PARAM);
    p = good;
    p.ax[0].c_pd = -1;
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_PARAM);
    p = good;
    p.nhat = 2;
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_PARAM);
    p = good;
    p.ax[0].gamn[UD][0] = 1 << CF_ENTRY_BITS;
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_PARAM);
    p = good;
    p.xd[0] = -(1 << CF_ENTRY_BITS);
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_PARAM);
    /* fine error dynamics that do not decay: identity, and a slow growth */
    p = good;
    for (unsigned i = 0; i < 4u; i++) {
        p.ax[1].phif[i][i] = q(1.0, 24);
    }
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_UNSTABLE);
    p.ax[1].phif[0][0] = q(1.0001, 24);
    assert_int_equal(cfine_configure(&c, &p), CTL_ERR_UNSTABLE);
    /* nothing changed by the refusals */
    assert_int_equal(c.p.period_ticks, good.period_ticks);
    assert_int_equal(c.p.ax[1].phif[0][0], good.ax[1].phif[0][0]);
    assert_int_equal(cfine_configure(NULL, &good), CTL_ERR_ARG);
}

/* N-hat (eqs. 47, 49) held over Delta t: with Gam_n = h on the deflection-rate row, one coarse
 * update from rest adds N-hat * h to U_dot on each axis; N-hat at the start (rates 0, U' at the
 * rest of eq. 25) in double: N1 = [(sin phi^f - sin phi)(X + d) + (cos phi - cos phi^f) U_z^f] u1,
 * N2 = -g (sin phi - sin phi^f - cos phi^f phi') (U_y = 0); and the initial estimate
 * U'(0) = rest * (sin phi(0) - sin phi^f) */
static void test_nhat_and_rest(void **state)
{
    (void)state;
    static cfine_t c;
    const double h = 0.002, xd = 3.0, uzf = -0.1, g = 9.81, phif = 1.0, rest = -0.05;
    cfine_params_t p = params(2);
    p.nhat = 1;
    p.grav = q(g, 24);
    p.xd[0] = q(xd, 24);
    p.uzf[0] = q(uzf, 24);
    for (unsigned a = 0; a < CF_AXES; a++) {
        p.ax[a].gamn[UD][0] = q(h * 16.0, 24); /* in phic_q (24): U_dot (Q24) per N (Q20): h * 2^4 */
        p.ax[a].gamcn[THP] = q(h * h / 2.0 * 128.0, 24); /* Gam_c in phic_q */
        p.ax[a].gamcn[THD] = q(h * 16.0, 24);
    }
    p.ax[1].rest[U] = q(rest, 27);   /* U' (Q27) per unit of sin phi(0) - sin phi^f (Q27) */
    assert_int_equal(cfine_configure(&c, &p), CTL_OK);
    const double th0 = 0.2;
    int32_t th[2], w0[2] = {0, 0}, w[2];
    /* phi(0) over all four quarter turns (the firmware's own sin/cos, cf_sincos) */
    for (double ph0 = -3.1; ph0 < 3.2; ph0 += 0.37) {
        th[0] = q(th0, 27);
        th[1] = q(ph0, 27);
        cfine_start(&c, 1u, th, w0); /* the first update: tick 2 */
        double uz0 = rest * (sin(ph0) - sin(phif));
        assert_true(fabs(dq(c.x[1][U], 27) - uz0) < 2e-8); /* 3 LSB of Q27 */
        assert_true(fabs(dq(c.x[1][THP], 27) - (ph0 - phif)) < 1e-8);
        assert_int_equal(c.x[0][U], 0);
        (void)cfine_step(&c, 1u, NULL, false, w);
        (void)cfine_step(&c, 2u, NULL, false, w);
        double u1 = dq(c.u[0], 20);
        assert_true(fabs(u1 + 40.0 * (th0 - 0.5)) < 1e-5);
        double sp = sin(ph0), cp = cos(ph0), spf = sin(phif), cpf = cos(phif);
        double uz = uzf + uz0;
        double n1 = ((spf - sp) * xd + cp * uz - cpf * uzf) * u1;
        double n2 = -g * (sp - spf - cpf * (ph0 - phif));
        assert_true(fabs(dq(c.x[0][UD], 24) - n1 * h) < 1e-6 * fabs(n1 * h) + 1.2e-7); /* 2 LSB of Q24 */
        assert_true(fabs(dq(c.x[1][UD], 24) - n2 * h) < 1e-6 * fabs(n2 * h) + 1.2e-7);
    }
    const double ph0 = 1.5;
    th[1] = q(ph0, 27);
    /* without N-hat the same step leaves U_dot at 0 and starts from the linear rest */
    p.nhat = 0;
    assert_int_equal(cfine_configure(&c, &p), CTL_OK);
    cfine_start(&c, 1u, th, w0);
    assert_true(fabs(dq(c.x[1][U], 27) - rest * (ph0 - phif)) < 1e-8);
    (void)cfine_step(&c, 1u, NULL, false, w);
    (void)cfine_step(&c, 2u, NULL, false, w);
    assert_int_equal(c.x[0][UD], 0);
    assert_int_equal(c.x[1][UD], 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_coarse_tracks_double),
        cmocka_unit_test(test_rate_is_the_sum_of_u),
        cmocka_unit_test(test_delta_and_switch),
        cmocka_unit_test(test_refusals),
        cmocka_unit_test(test_nhat_and_rest),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
