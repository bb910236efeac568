/* cmocka tests of firmware/core/shaper: design vs closed forms, rounding, refusals, real time. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "shaper.h"

#define TEST_PI 3.14159265358979323846

static shaper_t g_s; /* 18 KB: keep off the stack */
static shaper_seq_t g_seq;

static shaper_mode_t mode(double f_hz, double zeta)
{
    shaper_mode_t m;
    m.freq_q16 = (uint32_t)lround(f_hz * 65536.0);
    m.zeta_q30 = (int32_t)lround(zeta * 1073741824.0);
    return m;
}

static double fq(const shaper_mode_t *m) { return m->freq_q16 / 65536.0; }
static double zq(const shaper_mode_t *m) { return m->zeta_q30 / 1073741824.0; }

static int64_t amp_sum(const shaper_seq_t *q)
{
    int64_t s = 0;
    uint32_t i;
    for (i = 0; i < q->count; i++) {
        s += q->amp_q30[i];
    }
    return s;
}

static void test_zv_zvd_closed_form(void **state)
{
    shaper_mode_t m = mode(2.5, 0.065);
    double z = zq(&m);
    double f = fq(&m);
    double k = exp(-z * TEST_PI / sqrt(1.0 - z * z));
    double t1 = 1000.0 / (2.0 * f * sqrt(1.0 - z * z)); /* ticks at 1 kHz, eq. 5 */
    (void)state;

    assert_int_equal(shaper_design(&g_seq, SHAPER_NIMPULSE, &m, 1, 2, 1000), SHAPER_OK);
    assert_int_equal(g_seq.count, 2);
    /* eqs. 8, 9 */
    assert_true(fabs(g_seq.amp_q30[0] - 1073741824.0 / (1.0 + k)) <= 1.0);
    assert_true(fabs(g_seq.amp_q30[1] - 1073741824.0 * k / (1.0 + k)) <= 1.0);
    assert_true(g_seq.amp_q30[0] > g_seq.amp_q30[1]);
    assert_true(fabs((double)g_seq.time_q24[1] / 16777216.0 - t1) < 1e-6);
    assert_int_equal(g_seq.tick[1], (uint32_t)lround(t1));
    assert_true(amp_sum(&g_seq) == (1 << 30));

    /* eqs. 16-20 */
    assert_int_equal(shaper_design(&g_seq, SHAPER_NIMPULSE, &m, 1, 3, 1000), SHAPER_OK);
    assert_int_equal(g_seq.count, 3);
    {
        double den = 1.0 + 2.0 * k + k * k;
        assert_true(fabs(g_seq.amp_q30[0] - 1073741824.0 / den) <= 1.0);
        assert_true(fabs(g_seq.amp_q30[1] - 1073741824.0 * 2.0 * k / den) <= 1.0);
        assert_true(fabs(g_seq.amp_q30[2] - 1073741824.0 * k * k / den) <= 1.0);
    }
    assert_true(fabs((double)g_seq.time_q24[2] / 16777216.0 - 2.0 * t1) < 1e-6);
    assert_true(amp_sum(&g_seq) == (1 << 30));
}

static void test_nimpulse_decreasing_and_sum(void **state)
{
    uint32_t n;
    double z;
    (void)state;
    for (n = 2; n <= SHAPER_MAX_N; n++) {
        for (z = 0.01; z < 0.6; z += 0.07) {
            shaper_mode_t m = mode(4.0, z);
            uint32_t j;
            double binom = 1.0;
            double prev = 1e30;
            assert_int_equal(shaper_design(&g_seq, SHAPER_NIMPULSE, &m, 1, n, 1000), SHAPER_OK);
            assert_int_equal(g_seq.count, n);
            assert_true(amp_sum(&g_seq) == (1 << 30));
            for (j = 0; j < n; j++) {
                double per = g_seq.amp_q30[j] / binom; /* A_j / C(N-1, j) = K^j / (1+K)^(N-1) */
                if (g_seq.amp_q30[j] > 1000) {
                    assert_true(per < prev);
                }
                prev = per;
                binom = binom * (double)(n - 1u - j) / (double)(j + 1u);
            }
        }
    }
}

static void test_rounding_to_nearest_tick(void **state)
{
    /* f = 1/(2 * 0.1006) Hz, zeta 0: t1 = 100.6 ticks -> 101 (truncation would give 100) */
    shaper_mode_t m = mode(1.0 / (2.0 * 0.1006), 0.0);
    (void)state;
    assert_int_equal(shaper_design(&g_seq, SHAPER_NIMPULSE, &m, 1, 3, 1000), SHAPER_OK);
    assert_int_equal(g_seq.tick[1], 101);
    assert_int_equal(g_seq.tick[2], 201); /* 201.2 */
    /* zeta 0: binomial 1/4, 1/2, 1/4 exactly */
    assert_int_equal(g_seq.amp_q30[0], 1 << 28);
    assert_int_equal(g_seq.amp_q30[1], 1 << 29);
    assert_int_equal(g_seq.amp_q30[2], 1 << 28);
    m = mode(1.0 / (2.0 * 0.1004), 0.0); /* 100.4 -> 100 */
    assert_int_equal(shaper_design(&g_seq, SHAPER_NIMPULSE, &m, 1, 2, 1000), SHAPER_OK);
    assert_int_equal(g_seq.tick[1], 100);
}

static void test_convolution_eq23(void **state)
{
    shaper_mode_t ms[2];
    shaper_seq_t a;
    shaper_seq_t b;
    uint32_t i;
    uint32_t j;
    (void)state;
    ms[0] = mode(1.07, 0.11);
    ms[1] = mode(2.33, 0.065);
    assert_int_equal(shaper_design(&a, SHAPER_NIMPULSE, &ms[0], 1, 2, 1000), SHAPER_OK);
    assert_int_equal(shaper_design(&b, SHAPER_NIMPULSE, &ms[1], 1, 2, 1000), SHAPER_OK);
    assert_int_equal(shaper_design(&g_seq, SHAPER_NIMPULSE, ms, 2, 2, 1000), SHAPER_OK);
    assert_int_equal(g_seq.count, 4);
    assert_true(amp_sum(&g_seq) == (1 << 30));
    /* every product alpha_i beta_j at time t_a,i + t_b,j is present (order by time) */
    for (i = 0; i < 2; i++) {
        for (j = 0; j < 2; j++) {
            double amp = (double)a.amp_q30[i] * (double)b.amp_q30[j] / 1073741824.0;
            int64_t t = a.time_q24[i] + b.time_q24[j];
            uint32_t k;
            int found = 0;
            for (k = 0; k < 4; k++) {
                if (llabs(g_seq.time_q24[k] - t) <= 2 && fabs(g_seq.amp_q30[k] - amp) <= 2.0) {
                    found = 1;
                }
            }
            assert_true(found);
        }
    }
    for (i = 1; i < 4; i++) {
        assert_true(g_seq.tick[i] >= g_seq.tick[i - 1]);
    }
    assert_int_equal(g_seq.duration_ticks, g_seq.tick[3]);
}

static void test_mzv(void **state)
{
    shaper_mode_t m = mode(2.0, 0.0);
    (void)state;
    assert_int_equal(shaper_design(&g_seq, SHAPER_MZV, &m, 1, 3, 1000), SHAPER_OK);
    assert_int_equal(g_seq.count, 3);
    assert_int_equal(g_seq.tick[1], 188); /* 0.75 * 250 = 187.5 -> 188 */
    assert_int_equal(g_seq.tick[2], 375);
    assert_true(fabs(g_seq.amp_q30[0] / 1073741824.0 - (1.0 - 1.0 / sqrt(2.0))) < 2e-9);
    assert_true(fabs(g_seq.amp_q30[1] / 1073741824.0 - (sqrt(2.0) - 1.0)) < 2e-9);
    assert_true(amp_sum(&g_seq) == (1 << 30));
    /* a fixed-count type ignores n */
    assert_int_equal(shaper_design(&g_seq, SHAPER_MZV, &m, 1, 2, 1000), SHAPER_OK);
    assert_int_equal(g_seq.count, 3);
}

/* The damped EI of Singhose et al. (V = 5 %) at 40 Hz, zeta = 0.1: a1 = 0.35488, middle
 * impulse at t2 t_d = 12.681 ms (t2 = 0.504698, t_d = 1 / (40 sqrt(0.99)) s). */
static void test_ei_published_fit(void **state)
{
    shaper_mode_t m = mode(40.0, 0.1);
    double zeta = zq(&m);
    double td = 1.0 / (fq(&m) * sqrt(1.0 - zeta * zeta));
    double v = 0.05;
    double a1 = (0.24968 + 0.24961 * v) + ((0.80008 + 1.23328 * v) + (0.49599 + 3.17316 * v) * zeta) * zeta;
    double a3 = (0.25149 + 0.21474 * v) + ((-0.83249 + 1.41498 * v) + (0.85181 - 4.90094 * v) * zeta) * zeta;
    double t2 = 0.4999 + (((0.46159 + 8.57843 * v) * v) +
                          (((4.26169 - 108.644 * v) * v) + ((1.75601 + 336.989 * v) * v) * zeta) * zeta) * zeta;
    uint32_t n = 0;
    int32_t lim = 0;
    (void)state;
    assert_int_equal(shaper_design(&g_seq, SHAPER_EI, &m, 1, 0, 1000), SHAPER_OK);
    assert_int_equal(g_seq.count, 3);
    assert_true(fabs(g_seq.amp_q30[0] / 1073741824.0 - a1) < 2e-9);
    assert_true(fabs(g_seq.amp_q30[2] / 1073741824.0 - a3) < 2e-9);
    assert_true(fabs(a1 - 0.35488) < 1e-5);
    assert_true(fabs((double)g_seq.time_q24[1] / 16777216.0 / 1000.0 - t2 * td) < 1e-9);
    assert_true(fabs(t2 * td - 0.012681) < 1e-6);
    assert_true(fabs((double)g_seq.time_q24[2] / 16777216.0 / 1000.0 - td) < 1e-9);
    assert_true(amp_sum(&g_seq) == (1 << 30));
    /* range: zeta <= 0.4 */
    assert_true(shaper_type_info(SHAPER_EI, &n, &lim));
    assert_int_equal(n, 3);
    m.zeta_q30 = lim - 1;
    assert_int_equal(shaper_design(&g_seq, SHAPER_EI, &m, 1, 3, 1000), SHAPER_OK);
    m.zeta_q30 = lim;
    assert_int_equal(shaper_design(&g_seq, SHAPER_EI, &m, 1, 3, 1000), SHAPER_E_ZETA);
    assert_false(shaper_type_info(SHAPER_TYPE_COUNT, &n, &lim));
}

/* 2-hump and 3-hump EI: 4 and 5 impulses, zeta limits 0.3 and 0.2, times in undamped periods */
static void test_multi_hump_ei(void **state)
{
    shaper_mode_t m = mode(10.0, 0.0);
    uint32_t n = 0;
    int32_t lim = 0;
    (void)state;
    assert_int_equal(shaper_design(&g_seq, SHAPER_EI2, &m, 1, 0, 1000), SHAPER_OK);
    assert_int_equal(g_seq.count, 4);
    /* zeta = 0: t = (0, 0.49890, 0.99748, 1.49920) / f, A = (0.16054, 0.33911, 0.34089, 0.15997) / 1.00051 */
    assert_true(fabs((double)g_seq.time_q24[3] / 16777216.0 - 149.920) < 1e-6);
    assert_true(fabs(g_seq.amp_q30[0] / 1073741824.0 - 0.16054 / 1.00051) < 2e-9);
    assert_true(shaper_type_info(SHAPER_EI2, &n, &lim));
    assert_int_equal(n, 4);
    assert_int_equal(lim, 322122548);
    assert_int_equal(shaper_design(&g_seq, SHAPER_EI3, &m, 1, 0, 1000), SHAPER_OK);
    assert_int_equal(g_seq.count, 5);
    assert_true(fabs((double)g_seq.time_q24[4] / 16777216.0 - 199.960) < 1e-6);
    assert_true(amp_sum(&g_seq) == (1 << 30));
    m = mode(10.0, 0.2001);
    assert_int_equal(shaper_design(&g_seq, SHAPER_EI3, &m, 1, 0, 1000), SHAPER_E_ZETA);
    assert_int_equal(shaper_design(&g_seq, SHAPER_EI2, &m, 1, 0, 1000), SHAPER_OK);
    m = mode(10.0, 0.3001);
    assert_int_equal(shaper_design(&g_seq, SHAPER_EI2, &m, 1, 0, 1000), SHAPER_E_ZETA);
    assert_int_equal(shaper_design(&g_seq, (shaper_type_t)SHAPER_TYPE_COUNT, &m, 1, 0, 1000), SHAPER_E_TYPE);
}

static void test_refusals_keep_previous(void **state)
{
    shaper_mode_t good = mode(2.0, 0.05);
    shaper_mode_t bad;
    shaper_mode_t many[5];
    shaper_seq_t before;
    uint32_t i;
    (void)state;

    shaper_init(&g_s, 0);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &good, 1, 3, 1000), SHAPER_OK);
    memcpy(&before, &g_s.seq, sizeof before);

    bad = mode(2.0, -0.01);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &bad, 1, 2, 1000), SHAPER_E_ZETA);
    bad = mode(2.0, 0.99);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &bad, 1, 2, 1000), SHAPER_E_ZETA);
    bad.zeta_q30 = SHAPER_ZETA_MAX_Q30 - 1; /* just below 0.99: accepted by zeta check */
    assert_int_equal(shaper_design(&g_seq, SHAPER_NIMPULSE, &bad, 1, 2, 1000), SHAPER_OK);
    bad = mode(0.0, 0.1);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &bad, 1, 2, 1000), SHAPER_E_FREQ);
    bad.freq_q16 = 250u * 65536u + 1u; /* just above fs/4 */
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &bad, 1, 2, 1000), SHAPER_E_FREQ);
    bad.freq_q16 = 250u * 65536u; /* fs/4 exactly is allowed */
    assert_int_equal(shaper_design(&g_seq, SHAPER_NIMPULSE, &bad, 1, 2, 1000), SHAPER_OK);
    assert_int_equal(g_seq.tick[1], 2);
    bad = mode(0.1, 0.0); /* t1 = 5 s > history */
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &bad, 1, 2, 1000), SHAPER_E_DURATION);
    bad = mode(0.3, 0.0); /* t1 = 1.667 s; N = 3: 3.33 s ok, N = 4: 5 s refused */
    assert_int_equal(shaper_design(&g_seq, SHAPER_NIMPULSE, &bad, 1, 3, 1000), SHAPER_OK);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &bad, 1, 4, 1000), SHAPER_E_DURATION);
    bad = mode(1e-5, 0.0); /* tiny frequency: no overflow, refused */
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &bad, 1, 16, 100000), SHAPER_E_DURATION);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &good, 1, 1, 1000), SHAPER_E_N);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &good, 1, SHAPER_MAX_N + 1, 1000), SHAPER_E_N);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &good, 0, 2, 1000), SHAPER_E_MODES);
    for (i = 0; i < 5; i++) {
        many[i] = mode(20.0 + i, 0.05);
    }
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, many, 5, 2, 1000), SHAPER_E_MODES);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, many, 4, 3, 1000), SHAPER_OK);
    memcpy(&before, &g_s.seq, sizeof before);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, many, 2, 16, 1000), SHAPER_E_IMPULSES);
    assert_int_equal(shaper_configure(&g_s, (shaper_type_t)9, &good, 1, 2, 1000), SHAPER_E_TYPE);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &good, 1, 2, 0), SHAPER_E_FS);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &good, 1, 2, SHAPER_FS_MAX + 1), SHAPER_E_FS);
    assert_memory_equal(&before, &g_s.seq, sizeof before);
}

static void test_realtime_step_and_lag(void **state)
{
    shaper_mode_t m = mode(2.0, 0.05);
    int32_t y;
    int64_t cum = 0;
    uint32_t k;
    uint32_t i;
    const int32_t step = 100000000; /* 0.745 rad in Q27 */
    (void)state;

    shaper_init(&g_s, 0);
    assert_int_equal(shaper_step(&g_s, 12345), 12345); /* identity shaper */
    shaper_reset(&g_s, 0);
    assert_int_equal(shaper_configure(&g_s, SHAPER_NIMPULSE, &m, 1, 3, 1000), SHAPER_OK);
    for (k = 0; k <= g_s.seq.duration_ticks + 5u; k++) {
        y = shaper_step(&g_s, step);
        cum = 0;
        for (i = 0; i < g_s.seq.count; i++) {
            if (g_s.seq.tick[i] <= k) {
                cum += g_s.seq.amp_q30[i];
            }
        }
        /* staircase: the step times the sum of the impulses already applied */
        assert_true(llabs((int64_t)y - ((cum * step + (1 << 29)) >> 30)) <= 1);
    }
    assert_int_equal(y, step); /* exact final value: amplitudes sum to 2^30 */
    assert_int_equal(shaper_duration_ticks(&g_s), g_s.seq.tick[2]);

    /* ramp: the output lags by the centroid (in ticks) once the shaper is full */
    shaper_reset(&g_s, 0);
    for (k = 0; k < 2000u; k++) {
        y = shaper_step(&g_s, (int32_t)(k * 1000u));
    }
    {
        double lag = ((double)(1999u * 1000u) - y) / 1000.0;
        assert_true(fabs(lag - shaper_centroid_q16(&g_s) / 65536.0) < 1e-3);
    }
    /* extremes: no overflow, saturating round */
    shaper_reset(&g_s, INT32_MAX);
    assert_int_equal(shaper_step(&g_s, INT32_MAX), INT32_MAX);
    shaper_reset(&g_s, INT32_MIN);
    assert_int_equal(shaper_step(&g_s, INT32_MIN), INT32_MIN);
}

static void test_install_checks(void **state)
{
    shaper_seq_t q;
    (void)state;
    shaper_init(&g_s, 0);
    memset(&q, 0, sizeof q);
    q.count = 2;
    q.tick[0] = 0;
    q.tick[1] = 10;
    q.amp_q30[0] = 1 << 29;
    q.amp_q30[1] = 1 << 29;
    assert_int_equal(shaper_install(&g_s, &q), SHAPER_OK);
    assert_int_equal(shaper_duration_ticks(&g_s), 10);
    assert_int_equal(shaper_centroid_q16(&g_s), 5u << 16);
    q.amp_q30[1] = (1 << 29) + 1; /* sum 2^30 + 1 */
    assert_int_equal(shaper_install(&g_s, &q), SHAPER_E_SEQUENCE);
    q.amp_q30[0] = (1 << 30) + 1;
    q.amp_q30[1] = -1; /* negative */
    assert_int_equal(shaper_install(&g_s, &q), SHAPER_E_SEQUENCE);
    q.amp_q30[0] = 1 << 29;
    q.amp_q30[1] = 1 << 29;
    q.tick[1] = SHAPER_HISTORY; /* too long */
    assert_int_equal(shaper_install(&g_s, &q), SHAPER_E_DURATION);
    q.tick[0] = 1; /* must start at 0 */
    q.tick[1] = 10;
    assert_int_equal(shaper_install(&g_s, &q), SHAPER_E_SEQUENCE);
    q.tick[0] = 0;
    q.count = 0;
    assert_int_equal(shaper_install(&g_s, &q), SHAPER_E_SEQUENCE);
    assert_int_equal(shaper_duration_ticks(&g_s), 10); /* still the first one */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_zv_zvd_closed_form),  cmocka_unit_test(test_nimpulse_decreasing_and_sum),
        cmocka_unit_test(test_rounding_to_nearest_tick), cmocka_unit_test(test_convolution_eq23),
        cmocka_unit_test(test_mzv),
        cmocka_unit_test(test_ei_published_fit),
        cmocka_unit_test(test_multi_hump_ei),
        cmocka_unit_test(test_refusals_keep_previous),
        cmocka_unit_test(test_realtime_step_and_lag), cmocka_unit_test(test_install_checks),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
