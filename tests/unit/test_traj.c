/* cmocka tests of firmware/core/traj: profiles vs double formulas, exact ends, refusals. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <cmocka.h>

#include "traj.h"

#define TEST_PI 3.14159265358979323846
#define Q27 134217728.0
#define Q24 16777216.0
#define Q20 1048576.0

static void ref_point(traj_type_t type, double s, double d, double tt, double *p, double *v, double *a)
{
    if (type == TRAJ_CYCLOID) {
        *p = d * (s - sin(2 * TEST_PI * s) / (2 * TEST_PI));
        *v = d / tt * (1 - cos(2 * TEST_PI * s));
        *a = d / (tt * tt) * 2 * TEST_PI * sin(2 * TEST_PI * s);
    } else if (type == TRAJ_QUINTIC) {
        *p = d * (10 * pow(s, 3) - 15 * pow(s, 4) + 6 * pow(s, 5));
        *v = d / tt * (30 * s * s - 60 * pow(s, 3) + 30 * pow(s, 4));
        *a = d / (tt * tt) * (60 * s - 180 * s * s + 120 * pow(s, 3));
    } else {
        *p = d * s;
        *v = d / tt;
        *a = 0;
    }
}

static void check_profile(traj_type_t type, int32_t p0, int32_t dist, uint32_t n, uint32_t fs, uint32_t k0)
{
    traj_t t;
    traj_point_t pt;
    uint32_t k;
    double tt = (double)n / fs;
    assert_int_equal(traj_init(&t, type, k0, n, fs, p0, dist), TRAJ_OK);
    for (k = 0; k <= n; k++) {
        double p, v, a;
        ref_point(type, (double)k / n, dist / Q27, tt, &p, &v, &a);
        traj_eval(&t, k0 + k, &pt);
        if (k == n) {
            break;
        }
        assert_true(fabs(pt.pos_q27 - (p0 + p * Q27)) <= 1.0);
        assert_true(fabs(pt.vel_q24 - v * Q24) <= 1.0);
        if (type != TRAJ_PULSE || k > 0) {
            assert_true(fabs(pt.acc_q20 - a * Q20) <= 1.0);
        }
    }
    /* exact ends: start (before and at k0) and end */
    traj_eval(&t, k0 - 1u, &pt);
    assert_int_equal(pt.pos_q27, p0);
    assert_int_equal(pt.vel_q24, 0);
    assert_int_equal(pt.acc_q20, 0);
    traj_eval(&t, k0 + n, &pt);
    assert_int_equal(pt.pos_q27, p0 + dist);
    assert_int_equal(pt.vel_q24, 0);
    if (type != TRAJ_PULSE) {
        assert_int_equal(pt.acc_q20, 0);
        traj_eval(&t, k0, &pt);
        assert_int_equal(pt.pos_q27, p0);
        assert_int_equal(pt.vel_q24, 0);
        assert_int_equal(pt.acc_q20, 0);
    }
    traj_eval(&t, k0 + n + 12345u, &pt);
    assert_int_equal(pt.pos_q27, p0 + dist);
    assert_int_equal(pt.acc_q20, 0);
    assert_true(traj_done(&t, k0 + n));
    assert_false(traj_done(&t, k0 + n - 1u));
    assert_false(traj_done(&t, k0 - 5u));
}

static void test_de_luca_siciliano_profile(void **state)
{
    /* section 5: 0 -> 90 deg in T = 2 s, 1 ms sampling */
    traj_t t;
    traj_point_t pt;
    int32_t d = (int32_t)lround(TEST_PI / 2 * Q27);
    (void)state;
    check_profile(TRAJ_CYCLOID, 0, d, 2000, 1000, 0);
    assert_int_equal(traj_init(&t, TRAJ_CYCLOID, 100, 2000, 1000, 0, d), TRAJ_OK);
    traj_eval(&t, 1100, &pt); /* t = T/2: v = 2D/T = 90 deg/s, p = D/2, a = 0 */
    assert_true(fabs(pt.vel_q24 / Q24 - TEST_PI / 2) < 1e-7);
    assert_true(abs(pt.pos_q27 - d / 2) <= 1);
    assert_true(abs(pt.acc_q20) <= 1);
}

static void test_profiles_vs_double(void **state)
{
    (void)state;
    check_profile(TRAJ_CYCLOID, -100000000, 300000000, 777, 1000, 4000000000u); /* tick wrap */
    check_profile(TRAJ_QUINTIC, 5000, -400000000, 1500, 1000, 7);
    check_profile(TRAJ_QUINTIC, 0, INT32_MAX, 3000, 1000, 0);
    check_profile(TRAJ_PULSE, 1000, 200000000, 500, 1000, 3);
    check_profile(TRAJ_CYCLOID, 0, 13, 10, 1000, 0); /* tiny move */
}

static void test_pulse_edges(void **state)
{
    traj_t t;
    traj_point_t pt;
    int32_t v;
    (void)state;
    assert_int_equal(traj_init(&t, TRAJ_PULSE, 10, 400, 1000, 0, 100000000), TRAJ_OK);
    traj_eval(&t, 10, &pt);
    v = pt.vel_q24;
    assert_true(fabs(v - 100000000 / Q27 / 0.4 * Q24) <= 1.0);
    assert_true(abs(pt.acc_q20 - (int32_t)lround(v / 16.0 * 1000.0)) <= 1);
    traj_eval(&t, 410, &pt);
    assert_int_equal(pt.vel_q24, 0);
    assert_true(abs(pt.acc_q20 + (int32_t)lround(v / 16.0 * 1000.0)) <= 1);
    traj_eval(&t, 200, &pt);
    assert_int_equal(pt.acc_q20, 0);
}

static void test_refusals_and_saturation(void **state)
{
    traj_t t;
    traj_t before;
    traj_point_t pt;
    (void)state;
    assert_int_equal(traj_init(&t, TRAJ_CYCLOID, 0, 1000, 1000, 0, 1000), TRAJ_OK);
    before = t;
    assert_int_equal(traj_init(&t, (traj_type_t)7, 0, 1000, 1000, 0, 1), TRAJ_E_TYPE);
    assert_int_equal(traj_init(&t, TRAJ_CYCLOID, 0, 0, 1000, 0, 1), TRAJ_E_DURATION);
    assert_int_equal(traj_init(&t, TRAJ_CYCLOID, 0, 0x80000000u, 1000, 0, 1), TRAJ_E_DURATION);
    assert_int_equal(traj_init(&t, TRAJ_CYCLOID, 0, 10, 0, 0, 1), TRAJ_E_FS);
    assert_int_equal(traj_init(&t, TRAJ_CYCLOID, 0, 10, TRAJ_FS_MAX + 1u, 0, 1), TRAJ_E_FS);
    assert_int_equal(traj_init(&t, TRAJ_CYCLOID, 0, 10, 1000, INT32_MAX, 1), TRAJ_E_RANGE);
    assert_int_equal(traj_init(&t, TRAJ_CYCLOID, 0, 10, 1000, INT32_MIN, -1), TRAJ_E_RANGE);
    assert_memory_equal(&t, &before, sizeof t);
    /* 2 rad in 4 ticks: velocity and acceleration beyond their formats saturate */
    assert_int_equal(traj_init(&t, TRAJ_CYCLOID, 0, 4, 1000, 0, 2 * (1 << 27)), TRAJ_OK);
    traj_eval(&t, 2, &pt);
    assert_int_equal(pt.vel_q24, INT32_MAX);
    traj_eval(&t, 1, &pt);
    assert_int_equal(pt.acc_q20, INT32_MAX);
    traj_eval(&t, 3, &pt);
    assert_int_equal(pt.acc_q20, INT32_MIN);
    assert_int_equal(traj_init(&t, TRAJ_QUINTIC, 0, 1, 100000, INT32_MIN, -1), TRAJ_E_RANGE);
    assert_int_equal(traj_init(&t, TRAJ_QUINTIC, 0, 1, 100000, INT32_MIN, INT32_MAX), TRAJ_OK);
    traj_eval(&t, 0, &pt);
    assert_int_equal(pt.pos_q27, INT32_MIN);
    traj_eval(&t, 1, &pt);
    assert_int_equal(pt.pos_q27, -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_de_luca_siciliano_profile),
        cmocka_unit_test(test_profiles_vs_double),
        cmocka_unit_test(test_pulse_edges),
        cmocka_unit_test(test_refusals_and_saturation),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
