/* cmocka tests of firmware/core/butter: design vs double formulas, DC gain, ordering,
 * refusals, retune without transient, precision versus a double cascade. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "butter.h"

#define TEST_PI 3.14159265358979323846
#define Q30 1073741824.0

static butter_t g_f;

static uint32_t hz_q16(double hz) { return (uint32_t)lround(hz * 65536.0); }

/* |H(e^{jw})| of the quantised cascade, in double */
static double gain_at(const butter_sos_t *s, uint32_t ns, double f, double fs)
{
    double w = 2.0 * TEST_PI * f / fs;
    double g = 1.0;
    uint32_t i;
    for (i = 0; i < ns; i++) {
        double c1 = cos(w), s1 = sin(w), c2 = cos(2 * w), s2 = sin(2 * w);
        double nr = s[i].b0 / Q30 + s[i].b1 / Q30 * c1 + s[i].b2 / Q30 * c2;
        double ni = -(s[i].b1 / Q30 * s1 + s[i].b2 / Q30 * s2);
        double dr = 1.0 + s[i].a1 / Q30 * c1 + s[i].a2 / Q30 * c2;
        double di = -(s[i].a1 / Q30 * s1 + s[i].a2 / Q30 * s2);
        g *= sqrt((nr * nr + ni * ni) / (dr * dr + di * di));
    }
    return g;
}

/* frequency where the gain crosses 1/sqrt(2), by bisection */
static double minus3db(const butter_sos_t *s, uint32_t ns, double fc, double fs)
{
    double lo = fc * 0.9, hi = fc * 1.1 < fs / 2 ? fc * 1.1 : fs / 2 * 0.999;
    int i;
    for (i = 0; i < 80; i++) {
        double mid = 0.5 * (lo + hi);
        if (gain_at(s, ns, mid, fs) > sqrt(0.5)) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return 0.5 * (lo + hi);
}

static void test_design_matches_formulas(void **state)
{
    butter_sos_t s[BUTTER_MAX_SECTIONS];
    uint32_t ns = 0;
    uint32_t order;
    (void)state;
    for (order = 1; order <= 8; order++) {
        double fc = 7.0, fs = 1000.0;
        double w = tan(TEST_PI * (hz_q16(fc) / 65536.0) / fs);
        uint32_t i;
        uint32_t k = 1;
        assert_int_equal(butter_design(s, &ns, order, hz_q16(fc), 1000), BUTTER_OK);
        assert_int_equal(ns, (order + 1) / 2);
        for (i = 0; i < ns; i++) {
            /* exact unity DC gain as integers */
            assert_true((int64_t)s[i].b0 + s[i].b1 + s[i].b2 == ((int64_t)1 << 30) + s[i].a1 + s[i].a2);
            if ((order & 1u) && i == 0) {
                assert_true(fabs(s[i].a1 - Q30 * (w - 1) / (w + 1)) <= 1.0);
                assert_int_equal(s[i].a2, 0);
                assert_int_equal(s[i].b2, 0);
            } else {
                double th = TEST_PI * ((order & 1u) ? 2.0 * k : 2.0 * k - 1.0) / (2.0 * order);
                double z = cos(th);
                double d = 1 + 2 * z * w + w * w;
                assert_true(fabs(s[i].a1 - Q30 * 2 * (w * w - 1) / d) <= 1.0);
                assert_true(fabs(s[i].a2 - Q30 * (1 - 2 * z * w + w * w) / d) <= 1.0);
                assert_true(abs(s[i].b1 - 2 * s[i].b0) <= 2 && s[i].b0 == s[i].b2);
                k++;
                /* least damped last: pole radius^2 = a2 grows */
                if (i > 0 && s[i - 1].a2 != 0) {
                    assert_true(s[i].a2 > s[i - 1].a2);
                }
            }
        }
        assert_true(fabs(gain_at(s, ns, 0.0, fs) - 1.0) < 1e-12);
        assert_true(fabs(minus3db(s, ns, fc, fs) / (hz_q16(fc) / 65536.0) - 1.0) < 1e-4);
    }
}

static void test_minus3db_range(void **state)
{
    butter_sos_t s[BUTTER_MAX_SECTIONS];
    uint32_t ns = 0;
    const double fcs[] = {1.0, 3.3, 7.0, 20.0, 61.7, 150.0, 250.0};
    uint32_t order;
    size_t i;
    (void)state;
    for (order = 1; order <= 8; order++) {
        for (i = 0; i < sizeof fcs / sizeof fcs[0]; i++) {
            double fq = hz_q16(fcs[i]) / 65536.0;
            assert_int_equal(butter_design(s, &ns, order, hz_q16(fcs[i]), 1000), BUTTER_OK);
            assert_true(fabs(minus3db(s, ns, fq, 1000.0) / fq - 1.0) < 1e-4);
        }
    }
}

static void test_refusals_keep_previous(void **state)
{
    butter_t before;
    (void)state;
    butter_init(&g_f, 0);
    assert_int_equal(butter_configure(&g_f, 8, hz_q16(7.0), 1000), BUTTER_OK);
    memcpy(&before, &g_f, sizeof before);
    assert_int_equal(butter_configure(&g_f, 0, hz_q16(7.0), 1000), BUTTER_E_ORDER);
    assert_int_equal(butter_configure(&g_f, 9, hz_q16(7.0), 1000), BUTTER_E_ORDER);
    assert_int_equal(butter_configure(&g_f, 4, 0, 1000), BUTTER_E_CUTOFF);
    assert_int_equal(butter_configure(&g_f, 4, hz_q16(0.99), 1000), BUTTER_E_CUTOFF);
    assert_int_equal(butter_configure(&g_f, 4, hz_q16(250.01), 1000), BUTTER_E_CUTOFF);
    assert_int_equal(butter_configure(&g_f, 4, hz_q16(7.0), 0), BUTTER_E_FS);
    assert_int_equal(butter_configure(&g_f, 4, hz_q16(7.0), BUTTER_FS_MAX + 1), BUTTER_E_FS);
    assert_memory_equal(&before, &g_f, sizeof before);
    assert_int_equal(butter_configure(&g_f, 4, hz_q16(1.0), 1000), BUTTER_OK);   /* edges allowed */
    assert_int_equal(butter_configure(&g_f, 4, hz_q16(250.0), 1000), BUTTER_OK);
}

/* double DF-I cascade with the same coefficients */
typedef struct {
    double x1[BUTTER_MAX_SECTIONS], x2[BUTTER_MAX_SECTIONS], y1[BUTTER_MAX_SECTIONS], y2[BUTTER_MAX_SECTIONS];
} dstate_t;

static double dstep(const butter_sos_t *s, uint32_t ns, dstate_t *d, double x)
{
    uint32_t i;
    for (i = 0; i < ns; i++) {
        double y = (s[i].b0 * x + s[i].b1 * d->x1[i] + s[i].b2 * d->x2[i] - s[i].a1 * d->y1[i] - s[i].a2 * d->y2[i]) / Q30;
        d->x2[i] = d->x1[i];
        d->x1[i] = x;
        d->y2[i] = d->y1[i];
        d->y1[i] = y;
        x = y;
    }
    return x;
}

static void test_precision_vs_double(void **state)
{
    dstate_t d;
    double sig = 0, err = 0, bias = 0;
    uint32_t k;
    const uint32_t n = 20000;
    uint32_t seed = 12345;
    (void)state;
    butter_init(&g_f, 0);
    assert_int_equal(butter_configure(&g_f, 8, hz_q16(7.0), 1000), BUTTER_OK);
    memset(&d, 0, sizeof d);
    for (k = 0; k < n; k++) {
        double t = k / 1000.0;
        double u;
        int32_t x;
        int32_t y;
        double yr;
        seed = seed * 1103515245u + 12345u;
        u = 0.45 * sin(2 * TEST_PI * 1.2 * t) + 0.3 * sin(2 * TEST_PI * 2.5 * t) + 0.15 * sin(2 * TEST_PI * 50 * t) +
            0.1 * ((double)(seed >> 8) / 16777216.0 - 0.5);
        x = (int32_t)lround(u * 1e-3 * 2147483648.0); /* 1e-3 full scale */
        y = butter_step(&g_f, x);
        yr = dstep(g_f.sos, g_f.n_sections, &d, x);
        sig += yr * yr;
        err += (y - yr) * (y - yr);
        bias += y - yr;
    }
    assert_true(10.0 * log10(sig / err) > 110.0);
    assert_true(fabs(bias / n) / 2147483648.0 < 1e-8);
}

static void test_retune_without_transient(void **state)
{
    int32_t y = 0;
    uint32_t k;
    const int32_t u = 300000000;
    dstate_t d;
    (void)state;
    butter_init(&g_f, 0);
    assert_int_equal(butter_step(&g_f, 777), 777); /* identity before configuration */
    assert_int_equal(butter_configure(&g_f, 8, hz_q16(7.0), 1000), BUTTER_OK);
    for (k = 0; k < 3000; k++) {
        y = butter_step(&g_f, u);
    }
    assert_true(abs(y - u) <= 1);
    /* retune with a steady input: output stays exactly at the input */
    assert_int_equal(butter_configure(&g_f, 5, hz_q16(20.0), 1000), BUTTER_OK);
    for (k = 0; k < 500; k++) {
        assert_int_equal(butter_step(&g_f, u), u);
    }
    /* step after retune = the new filter's step response from u */
    assert_int_equal(butter_configure(&g_f, 3, hz_q16(11.0), 1000), BUTTER_OK);
    memset(&d, 0, sizeof d);
    for (k = 0; k < BUTTER_MAX_SECTIONS; k++) {
        d.x1[k] = d.x2[k] = d.y1[k] = d.y2[k] = u;
    }
    for (k = 0; k < 500; k++) {
        double yr = dstep(g_f.sos, g_f.n_sections, &d, -u);
        y = butter_step(&g_f, -u);
        assert_true(fabs(y - yr) < 4.0);
    }
}

static void test_saturation_full_scale(void **state)
{
    int32_t y = 0;
    int32_t ymax = INT32_MIN;
    int32_t ymin = INT32_MAX;
    uint32_t k;
    (void)state;
    butter_init(&g_f, INT32_MIN);
    assert_int_equal(butter_configure(&g_f, 8, hz_q16(7.0), 1000), BUTTER_OK);
    /* full-scale step: the response overshoots, the output must clip, never wrap */
    for (k = 0; k < 2000; k++) {
        y = butter_step(&g_f, INT32_MAX);
        ymax = y > ymax ? y : ymax;
        ymin = y < ymin ? y : ymin;
        assert_true(k < 5 || y > 0 || ymax < 0); /* no sign flip once it rose */
    }
    assert_int_equal(ymax, INT32_MAX);
    assert_true(y > INT32_MAX - 10);
    (void)ymin;
}

static void test_run_block_equals_steps(void **state)
{
    int32_t in[300];
    int32_t out[300];
    butter_t g2;
    uint32_t k;
    (void)state;
    for (k = 0; k < 300; k++) {
        in[k] = (int32_t)((k * 7919u) % 100000u) * 1000 - 50000000;
    }
    butter_init(&g_f, 0);
    butter_init(&g2, 0);
    assert_int_equal(butter_configure(&g_f, 6, hz_q16(30.0), 1000), BUTTER_OK);
    assert_int_equal(butter_configure(&g2, 6, hz_q16(30.0), 1000), BUTTER_OK);
    butter_run(&g_f, in, out, 300);
    for (k = 0; k < 300; k++) {
        assert_int_equal(out[k], butter_step(&g2, in[k]));
    }
}

static void test_install_checks(void **state)
{
    butter_sos_t s[BUTTER_MAX_SECTIONS];
    butter_sos_t bad[1];
    butter_t before;
    uint32_t ns = 0;
    uint32_t k;
    butter_t ref;
    (void)state;
    butter_init(&g_f, 5);
    butter_init(&ref, 5);
    assert_int_equal(butter_design(s, &ns, 7, hz_q16(12.0), 1000), BUTTER_OK);
    assert_int_equal(butter_install(&g_f, s, ns), BUTTER_OK);
    assert_int_equal(g_f.order, 7);
    assert_int_equal(butter_configure(&ref, 7, hz_q16(12.0), 1000), BUTTER_OK);
    for (k = 0; k < 200; k++) {
        int32_t x = (int32_t)(k * 100003u % 2000000u) - 1000000;
        assert_int_equal(butter_step(&g_f, x), butter_step(&ref, x));
    }
    memcpy(&before, &g_f, sizeof before);
    assert_int_equal(butter_install(&g_f, s, 0), BUTTER_E_SECTIONS);
    assert_int_equal(butter_install(&g_f, s, BUTTER_MAX_SECTIONS + 1), BUTTER_E_SECTIONS);
    bad[0] = s[1];
    bad[0].a2 = 1 << 30; /* pole on the unit circle */
    bad[0].b1 += (1 << 30) - s[1].a2;
    assert_int_equal(butter_install(&g_f, bad, 1), BUTTER_E_UNSTABLE);
    bad[0] = s[1];
    bad[0].a1 = -(int32_t)((1 << 30) + s[1].a2); /* |a1| = 1 + a2: real pole at z = 1 */
    assert_int_equal(butter_install(&g_f, bad, 1), BUTTER_E_UNSTABLE);
    bad[0] = s[1];
    bad[0].b1 += 1; /* DC gain 1 + 2^-30 */
    assert_int_equal(butter_install(&g_f, bad, 1), BUTTER_E_COEFS);
    /* stable, unity DC, but |coefficients| sum to 3.8 > 3: accumulator could overflow */
    bad[0].a1 = -(1 << 29);                  /* -0.5 */
    bad[0].a2 = 322122547;                   /* 0.3 */
    bad[0].b0 = 2040109465;                  /* 1.9 */
    bad[0].b1 = -(1 << 29);                  /* -0.5 */
    bad[0].b2 = (int32_t)(((int64_t)1 << 30) + bad[0].a1 + bad[0].a2 - bad[0].b0 - bad[0].b1);
    assert_int_equal(butter_install(&g_f, bad, 1), BUTTER_E_COEFS);
    assert_memory_equal(&before, &g_f, sizeof before);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_design_matches_formulas), cmocka_unit_test(test_minus3db_range),
        cmocka_unit_test(test_refusals_keep_previous),  cmocka_unit_test(test_precision_vs_double),
        cmocka_unit_test(test_retune_without_transient), cmocka_unit_test(test_saturation_full_scale),
        cmocka_unit_test(test_run_block_equals_steps), cmocka_unit_test(test_install_checks),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
