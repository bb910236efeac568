/* cmocka tests of the single laws: xn numbers, PD, acceleration feedback (eqs. 24-25),
 * shaped slew; expected values from double-precision formulas. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <cmocka.h>

#include "accfb.h"
#include "ctl_status.h"
#include "pd.h"
#include "slew.h"
#include "xn.h"

#define TEST_PI 3.14159265358979323846

static int32_t q(double v, int n) { return (int32_t)llround(v * (double)(1LL << n)); }
static double dq(int64_t v, int n) { return (double)v / (double)(1LL << n); }
static double xd(xn_t a) { return ldexp((double)a.m, a.e); }

static void test_xn_arithmetic(void **state)
{
    (void)state;
    xn_t a = xn_from_q(q(3.25, 16), 16), b = xn_from_q(q(-0.0078125, 24), 24);
    assert_true(fabs(xd(a) - 3.25) < 1e-12);
    assert_true(fabs(xd(xn_mul(a, b)) - 3.25 * -0.0078125) < 1e-12);
    assert_true(fabs(xd(xn_div(a, b)) / (3.25 / -0.0078125) - 1.0) < 1e-8);
    assert_true(fabs(xd(xn_add(a, b)) - (3.25 - 0.0078125)) < 1e-9);
    assert_true(fabs(xd(xn_sub(a, a))) == 0.0);
    xn_t big = xn_mul(xn_from_q(q(2.0e4, 8), 8), xn_from_q(q(3.0e3, 8), 8)); /* 6e7, far above any Q range */
    assert_true(fabs(xd(big) / 6.0e7 - 1.0) < 1e-8);
    assert_true(fabs(xd(xn_ratio(1, 1000)) - 0.001) < 1e-12);
    assert_int_equal(xn_cmp(a, b), 1);
    assert_int_equal(xn_sign(xn_neg(a)), -1);
    bool sat = false;
    assert_int_equal(xn_to_q(big, 16, &sat), INT32_MAX);
    assert_true(sat);
    assert_int_equal(xn_to_q(a, 20, &sat), q(3.25, 20));
    assert_false(sat);
    /* the per-tick coefficient multiply, rounded once */
    xn_t c = xn_from_q(q(0.3, 30), 30);
    int32_t x = q(1.7, 27);
    assert_true(fabs(dq(xn_apply(c, x, 27, 20), 20) - xd(c) * dq(x, 27)) <= 0.5 / (1 << 20) + 1e-15);
    assert_int_equal(xn_apply(big, q(1.0, 16), 16, 20), INT32_MAX);
    assert_int_equal(xn_apply(xn_neg(big), q(1.0, 16), 16, 20), INT32_MIN);
    assert_int_equal(xn_to_q(xn_zero(), 30, NULL), 0);
}

static void test_pd_law(void **state)
{
    (void)state;
    pd_t pd;
    pd_params_t p = {q(2500.0 * 0.3, 16), q(100.0 * 0.3, 16), q(1.5, 16), q(0.3, 16)};
    assert_int_equal(pd_configure(&pd, &p, 20u), CTL_OK);
    double e = 0.01, ev = -0.2, wd = 0.7, ad = 3.0;
    int32_t u = pd_step(&pd, q(0.5 + e, 27), q(0.5, 27), q(wd, 24), q(wd - ev, 24), q(ad, 20), true);
    double want = 750.0 * e + 30.0 * ev + 1.5 * wd + 0.3 * ad;
    assert_true(fabs(dq(u, 20) - want) < 2e-5);
    u = pd_step(&pd, q(0.5 + e, 27), q(0.5, 27), q(wd, 24), q(wd - ev, 24), q(ad, 20), false);
    assert_true(fabs(dq(u, 20) - (want - 0.3 * ad)) < 2e-5);
    /* velocity-amplifier output format */
    assert_int_equal(pd_configure(&pd, &p, 24u), CTL_OK);
    u = pd_step(&pd, q(e, 27), 0, 0, 0, 0, false);
    assert_true(fabs(dq(u, 24) - 750.0 * dq(q(e, 27), 27)) < 1e-7);
    /* saturation to int32 instead of wrap */
    u = pd_step(&pd, q(15.0, 27), q(-15.0, 27), 0, 0, 0, false);
    assert_int_equal(u, INT32_MAX);
    /* refused */
    pd_params_t bad = p;
    bad.kp = -1;
    assert_int_equal(pd_configure(&pd, &bad, 20u), CTL_ERR_PARAM);
    assert_int_equal(pd_configure(&pd, &p, 16u), CTL_ERR_ARG);
}

static void test_accfb_law_eq24(void **state)
{
    (void)state;
    accfb_t a;
    /* joint 1 of the paper mapped to SI: kp = 0.0025 V/count * 1145.9 count/rad * 1 rad/s/V,
     * ka = -0.04 V/V / 9.80665 (m/s^2)/V * 1 rad/s/V */
    double kp = 0.0025 * 7200.0 / (2.0 * TEST_PI), ka = -0.04 / 9.80665;
    accfb_params_t p = {q(kp, 16), q(ka, ACCFB_KA_Q), 0u, 0u};
    assert_int_equal(accfb_configure(&a, &p, 24u), CTL_OK);
    (void)accfb_filter(&a, q(2.5, 24));
    int32_t u = accfb_law(&a, q(0.7853981, 27), q(0.5, 27));
    double want = dq(p.kp, 16) * (0.7853981 - 0.5) - dq(p.ka, 20) * 2.5;
    assert_true(fabs(dq(u, 24) - want) < 1e-6);
    assert_true(want > 0.0 && dq(u, 24) > 0.0);
    /* with the paper's 8th-order 7 Hz Butterworth: DC gain 1, high frequency rejected */
    accfb_params_t pf = p;
    pf.filter_order = 8u;
    pf.filter_cutoff_q16 = 7u << 16;
    assert_int_equal(accfb_configure(&a, &pf, 24u), CTL_OK);
    int32_t y = 0;
    for (int k = 0; k < 3000; k++) {
        y = accfb_filter(&a, q(1.0, 24));
    }
    assert_true(fabs(dq(y, 24) - 1.0) < 1e-5);
    double peak = 0.0;
    for (int k = 0; k < 2000; k++) {
        y = accfb_filter(&a, q(1.0 + sin(2.0 * TEST_PI * 50.0 * k / 1000.0), 24));
        if (k > 1000) {
            peak = fmax(peak, fabs(dq(y, 24) - 1.0));
        }
    }
    assert_true(peak < 1e-4); /* 50 Hz is 8 * 20 log10(50/7) = -137 dB down */
    /* refused */
    pf.filter_order = 9u;
    assert_int_equal(accfb_configure(&a, &pf, 24u), CTL_ERR_PARAM);
    pf.filter_order = 8u;
    pf.filter_cutoff_q16 = 400u << 16; /* above fs/4 */
    assert_int_equal(accfb_configure(&a, &pf, 24u), CTL_ERR_DEPENDENCY);
    pf = p;
    pf.kp = -5;
    assert_int_equal(accfb_configure(&a, &pf, 24u), CTL_ERR_PARAM);
}

/* field by field: accfb_params_t has padding after filter_order */
static void assert_accfb_equal(const accfb_t *a, const accfb_t *b)
{
    assert_int_equal(a->p.kp, b->p.kp);
    assert_int_equal(a->p.ka, b->p.ka);
    assert_int_equal(a->p.filter_order, b->p.filter_order);
    assert_int_equal(a->p.filter_cutoff_q16, b->p.filter_cutoff_q16);
    assert_int_equal(a->out_q, b->out_q);
    assert_memory_equal(&a->filt, &b->filt, sizeof a->filt); /* int32/uint32 only */
    assert_int_equal(a->acc_f, b->acc_f);
}

/* a gain change on the same filter: no redesign, the same filter state, the new gains;
 * bit-identical to configuring afresh and carrying the filter state over */
static void test_accfb_set_gains_keeps_the_filter(void **state)
{
    (void)state;
    accfb_params_t p = {q(3.4, 16), q(-0.005, ACCFB_KA_Q), 8u, 7u << 16};
    accfb_t a, b;
    assert_int_equal(accfb_configure(&a, &p, 24u), CTL_OK);
    for (int k = 0; k < 200; k++) {
        (void)accfb_filter(&a, q(sin(0.01 * k), 24));
    }
    accfb_params_t g = p;
    g.kp = q(1.7, 16);
    g.ka = q(-0.02, ACCFB_KA_Q);
    assert_int_equal(accfb_configure(&b, &g, 20u), CTL_OK);
    b.filt = a.filt;
    b.acc_f = a.acc_f;
    assert_int_equal(accfb_set_gains(&a, &g, 20u), CTL_OK);
    assert_accfb_equal(&a, &b);
    assert_int_equal(accfb_law(&a, q(0.3, 27), q(0.1, 27)), accfb_law(&b, q(0.3, 27), q(0.1, 27)));
    /* refused, nothing changed: another filter, kp < 0, a bad output format */
    accfb_params_t bad = g;
    bad.filter_cutoff_q16 = 8u << 16;
    assert_int_equal(accfb_set_gains(&a, &bad, 20u), CTL_ERR_PARAM);
    bad = g;
    bad.filter_order = 4u;
    assert_int_equal(accfb_set_gains(&a, &bad, 20u), CTL_ERR_PARAM);
    bad = g;
    bad.kp = -1;
    assert_int_equal(accfb_set_gains(&a, &bad, 20u), CTL_ERR_PARAM);
    assert_int_equal(accfb_set_gains(&a, &g, 16u), CTL_ERR_ARG);
    assert_accfb_equal(&a, &b);
}

static void test_slew_shaped_velocity_integrates(void **state)
{
    (void)state;
    static slew_t s; /* large: ring buffer */
    slew_params_t p = {0};
    p.type = SHAPER_NIMPULSE;
    p.n_impulses = 2u;
    p.n_modes = 2u;
    p.modes[0].freq_q16 = (uint32_t)llround(1.07 * 65536.0);
    p.modes[0].zeta_q30 = q(0.11, 30);
    p.modes[1].freq_q16 = (uint32_t)llround(2.33 * 65536.0);
    p.modes[1].zeta_q30 = q(0.065, 30);
    assert_int_equal(slew_configure(&s, &p, 0), CTL_OK);
    uint32_t dur = slew_duration_ticks(&s);
    /* t1 = 1/(2 f sqrt(1 - z^2)) per mode (eq. 5), total of both */
    double t_exp = 1.0 / (2 * 1.07 * sqrt(1 - 0.11 * 0.11)) + 1.0 / (2 * 2.33 * sqrt(1 - 0.065 * 0.065));
    assert_true(fabs((double)dur - 1000.0 * t_exp) <= 1.0);
    /* velocity pulse (ramp) of 0.5 rad over 500 ticks: shaped velocity sums exactly to the distance */
    int64_t integ = 0;
    int32_t target = q(0.5, 27);
    double vmax = 0.0;
    for (uint32_t k = 0; k < 500u + dur + 10u; k++) {
        uint32_t kn = k + 1u;
        int32_t r_next = kn >= 500u ? target : (int32_t)((int64_t)target * kn / 500);
        slew_step(&s, r_next);
        integ += slew_vel(&s);
        vmax = fmax(vmax, dq(slew_vel(&s), 24));
    }
    /* sum(w_s) dt = theta_s(end) - theta_s(0) */
    assert_true(fabs(dq(integ, 24) / 1000.0 - 0.5) < 1e-5);
    assert_int_equal(slew_pos(&s), target);
    assert_true(vmax <= 1.0 + 1e-6 && vmax > 0.5); /* never faster than the unshaped pulse (1 rad/s) */
    /* bad design refused */
    p.modes[0].zeta_q30 = q(0.995, 30);
    assert_int_equal(slew_configure(&s, &p, 0), CTL_ERR_DEPENDENCY);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_xn_arithmetic),
        cmocka_unit_test(test_pd_law),
        cmocka_unit_test(test_accfb_law_eq24),
        cmocka_unit_test(test_accfb_set_gains_keeps_the_filter),
        cmocka_unit_test(test_slew_shaped_velocity_integrates),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
