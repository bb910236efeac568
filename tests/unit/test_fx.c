/* cmocka tests of firmware/core/fx: saturation, rounding, design-time math vs libm. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <cmocka.h>

#include "fx.h"
#include "fx_signals.h"
#include "prm_table.h"

#define TEST_PI 3.14159265358979323846

static double w56_to_d(int64_t w) { return (double)w / 72057594037927936.0; }
static int64_t d_to_w56(double d) { return (int64_t)llround(d * 72057594037927936.0); }

/* Checks that print what they compared: the expression and both values, signed decimal
 * (cmocka's assert_int_equal prints unsigned hex, assert_true nothing). */
#define assert_i64_equal(got, want) assert_i64_near_at((got), (want), 0, #got, __FILE__, __LINE__)
#define assert_i64_near(got, want, tol) assert_i64_near_at((got), (want), (tol), #got, __FILE__, __LINE__)
#define assert_double_near(got, want, tol) assert_double_near_at((got), (want), (tol), #got, __FILE__, __LINE__)

static void assert_i64_near_at(int64_t got, int64_t want, int64_t tol, const char *expr, const char *file,
                               int line)
{
    /* |got - want| without overflow: both are int64, the difference may not be */
    uint64_t diff = got >= want ? (uint64_t)got - (uint64_t)want : (uint64_t)want - (uint64_t)got;
    if (diff > (uint64_t)tol) {
        print_error("%s = %lld, expected %lld (+-%lld)\n", expr, (long long)got, (long long)want,
                    (long long)tol);
        _fail(file, line);
    }
}

static void assert_double_near_at(double got, double want, double tol, const char *expr, const char *file,
                                  int line)
{
    if (!(fabs(got - want) <= tol)) {
        print_error("%s = %.17g, expected %.17g (+-%g)\n", expr, got, want, tol);
        _fail(file, line);
    }
}

static void test_saturation(void **state)
{
    (void)state;
    assert_int_equal(fx_sat32((int64_t)INT32_MAX + 1), INT32_MAX);
    assert_int_equal(fx_sat32((int64_t)INT32_MIN - 1), INT32_MIN);
    assert_int_equal(fx_sat32(-5), -5);
    assert_int_equal(fx_add_sat(INT32_MAX, 1), INT32_MAX);
    assert_int_equal(fx_add_sat(INT32_MIN, -1), INT32_MIN);
    assert_int_equal(fx_add_sat(100, -300), -200);
    assert_int_equal(fx_sub_sat(INT32_MIN, 1), INT32_MIN);
    assert_int_equal(fx_sub_sat(INT32_MAX, -1), INT32_MAX);
    assert_int_equal(fx_neg_sat(INT32_MIN), INT32_MAX);
    assert_int_equal(fx_abs_sat(INT32_MIN), INT32_MAX);
    assert_int_equal(fx_abs_sat(-7), 7);
    assert_true(fx_add_sat64(INT64_MAX, 1) == INT64_MAX);
    assert_true(fx_add_sat64(INT64_MIN, -1) == INT64_MIN);
    assert_true(fx_sub_sat64(INT64_MIN, 1) == INT64_MIN);
    assert_true(fx_sub_sat64(INT64_MAX, -1) == INT64_MAX);
    assert_true(fx_mac(INT64_MAX - 3, 2, 2) == INT64_MAX);
    assert_true(fx_mac(10, -3, 4) == -2);
    assert_int_equal(fx_lshift_sat(1 << 20, 11), INT32_MAX);
    assert_int_equal(fx_lshift_sat(-(1 << 20), 11), INT32_MIN);
    assert_int_equal(fx_lshift_sat(-3, 4), -48);
}

static void test_rounding(void **state)
{
    (void)state;
    /* ties toward +inf, nearest otherwise */
    assert_true(fx_rshift_round64(5, 1) == 3);   /* 2.5 -> 3 */
    assert_true(fx_rshift_round64(-5, 1) == -2); /* -2.5 -> -2 */
    assert_true(fx_rshift_round64(-7, 2) == -2); /* -1.75 -> -2 */
    assert_true(fx_rshift_round64(7, 2) == 2);   /* 1.75 -> 2 */
    assert_true(fx_rshift_round64(6, 2) == 2);   /* 1.5 -> 2 */
    assert_true(fx_rshift_round64(5, 2) == 1);   /* 1.25 -> 1 */
    assert_true(fx_rshift_round64(INT64_MAX, 1) == ((int64_t)1 << 62));
    assert_true(fx_rshift_round64(INT64_MIN, 62) == -2);
    assert_true(fx_rshift_round64(12345, 0) == 12345);
    assert_int_equal(fx_rshift_round_sat(INT64_MAX, 2), INT32_MAX);
    /* mul: 0.5 * 0.5 in Q30 and a rounding case */
    assert_int_equal(fx_mul_q(1 << 29, 1 << 29, 30), 1 << 28);
    assert_int_equal(fx_mul_q(3, 1, 1), 2);
    assert_int_equal(fx_mul_q(-3, 1, 1), -1);
    assert_int_equal(fx_mul_q(INT32_MIN, INT32_MIN, 30), INT32_MAX);
    /* conversions */
    assert_int_equal(fx_q_convert(FX_ONE(27), 27, 30), FX_ONE(30));
    assert_int_equal(fx_q_convert(FX_ONE(27) * 4, 27, 30), INT32_MAX); /* 4.0 does not fit Q30 */
    assert_int_equal(fx_q_convert(3, 2, 0), 1);                        /* 0.75 -> 1 */
    assert_int_equal(fx_q_convert(-3, 2, 0), -1);                      /* -0.75 -> -1 */
}

static void test_division(void **state)
{
    (void)state;
    assert_int_equal(fx_div_q(1, 3, 30), 357913941);       /* 2^30/3 = 357913941.33 */
    assert_int_equal(fx_div_q(2, 3, 30), 715827883);       /* 715827882.67 */
    assert_int_equal(fx_div_q(-2, 3, 30), -715827883);
    assert_int_equal(fx_div_q(1, 2, 0), 1);                /* 0.5 -> away from zero */
    assert_int_equal(fx_div_q(-1, 2, 0), -1);
    assert_int_equal(fx_div_q(5, 0, 16), INT32_MAX);
    assert_int_equal(fx_div_q(-5, 0, 16), INT32_MIN);
    assert_int_equal(fx_div_q(0, 0, 16), 0);
    assert_int_equal(fx_div_q(1 << 20, 1, 16), INT32_MAX);
    assert_int_equal(fx_recip_q(FX_ONE(16) * 4, 16), FX_ONE(16) / 4);
    assert_int_equal(fx_recip_q(0, 16), INT32_MAX);
}

static void test_sqrt(void **state)
{
    uint64_t x;
    (void)state;
    assert_int_equal(fx_isqrt64(0), 0);
    assert_int_equal(fx_isqrt64(15), 3);
    assert_int_equal(fx_isqrt64(16), 4);
    assert_true(fx_isqrt64(UINT64_MAX) == 4294967295u);
    for (x = 1; x < 5000000000000ull; x = x * 3 + 7) {
        uint64_t r = fx_isqrt64(x);
        assert_true(r * r <= x && (r + 1) * (r + 1) > x);
    }
    assert_int_equal(fx_sqrt_q(FX_ONE(16) * 4, 16), FX_ONE(16) * 2);
    assert_int_equal(fx_sqrt_q(-1, 16), 0);
    assert_int_equal(fx_sqrt_q(2, 0), 1);  /* 1.414 */
    assert_int_equal(fx_sqrt_q(3, 0), 2);  /* 1.732 */
    assert_true(fabs(fx_sqrt_q(FX_ONE(30) / 2, 30) - sqrt(0.5) * 1073741824.0) <= 0.5);
    assert_true(fabs(w56_to_d(fx_w56_sqrt(d_to_w56(2.0))) - sqrt(2.0)) < 1e-15);
    assert_true(fabs(w56_to_d(fx_w56_sqrt(d_to_w56(1e-9))) - sqrt(w56_to_d(d_to_w56(1e-9)))) < 1e-16);
    assert_true(fx_w56_sqrt(-5) == 0);
}

static void test_exp(void **state)
{
    double x;
    (void)state;
    for (x = -40.0; x < 4.8; x += 0.173) {
        double ref = exp(x);
        double got = w56_to_d(fx_w56_exp(d_to_w56(x)));
        assert_true(fabs(got - ref) <= 1e-15 * ref + 2e-17);
    }
    assert_true(fx_w56_exp(d_to_w56(5.0)) == INT64_MAX);
    assert_true(fx_w56_exp(d_to_w56(-60.0)) == 0);
    /* int32 wrapper: exp(-zeta pi / sqrt(1 - zeta^2)) style arguments in Q24 */
    for (x = -30.0; x < 0.69; x += 0.0731) { /* exp(x) < 2 fits Q30 */
        int32_t q = fx_exp_q((int32_t)lround(x * 16777216.0), 24, 30);
        double ref = exp(round(x * 16777216.0) / 16777216.0) * 1073741824.0;
        assert_true(fabs((double)q - ref) <= 0.5 + 1e-6);
    }
    assert_int_equal(fx_exp_q(FX_ONE(24) * 11, 24, 16), INT32_MAX); /* 59874 > 32768 */
    assert_true(fabs(fx_exp_q(FX_ONE(24) * 10, 24, 16) - exp(10.0) * 65536.0) <= 0.5 + 1e-6);
    assert_int_equal(fx_exp_q(FX_ONE(16) * 30, 16, 0), INT32_MAX);
    assert_int_equal(fx_exp_q(-FX_ONE(16) * 30000, 16, 30), 0);
    assert_int_equal(fx_exp_q(0, 24, 30), FX_ONE(30));
}

static void test_trig(void **state)
{
    double a;
    (void)state;
    for (a = -15.9; a < 15.9; a += 0.0377) {
        int32_t aq = (int32_t)lround(a * 134217728.0);
        double ad = aq / 134217728.0;
        assert_true(fabs(fx_sin_q30(aq) - sin(ad) * 1073741824.0) <= 0.5 + 1e-5);
        assert_true(fabs(fx_cos_q30(aq) - cos(ad) * 1073741824.0) <= 0.5 + 1e-5);
        assert_true(fabs(w56_to_d(fx_w56_sin(d_to_w56(a))) - sin(a)) < 1e-15);
        assert_true(fabs(w56_to_d(fx_w56_cos(d_to_w56(a))) - cos(a)) < 1e-15);
    }
    assert_true(fabs(w56_to_d(fx_w56_tan(d_to_w56(0.7))) - tan(0.7)) < 1e-15);
    {
        int64_t s;
        int64_t c;
        fx_w56_sincos(d_to_w56(-2.5), &s, &c);
        assert_true(s == fx_w56_sin(d_to_w56(-2.5)) && c == fx_w56_cos(d_to_w56(-2.5)));
        assert_true(fabs(w56_to_d(FX_W56_INV_2PI) - 1.0 / (2.0 * TEST_PI)) < 1e-16);
    }
    for (a = -3.14; a < 3.14; a += 0.0517) {
        double y = sin(a) * 1000.0;
        double x = cos(a) * 1000.0;
        int32_t t = fx_atan2_q27((int32_t)lround(y * 1000.0), (int32_t)lround(x * 1000.0));
        double ref = atan2(round(y * 1000.0), round(x * 1000.0));
        assert_true(fabs(t - ref * 134217728.0) <= 0.5 + 1e-5);
        assert_true(fabs(w56_to_d(fx_w56_atan2(d_to_w56(y / 1000.0), d_to_w56(x / 1000.0))) -
                         atan2(y / 1000.0, x / 1000.0)) < 2e-15);
    }
    assert_int_equal(fx_atan2_q27(0, 0), 0);
    assert_int_equal(fx_atan2_q27(0, -5), (int32_t)lround(TEST_PI * 134217728.0));
    assert_int_equal(fx_atan2_q27(5, 0), (int32_t)lround(TEST_PI / 2 * 134217728.0));
    assert_int_equal(fx_atan2_q27(-5, 0), -(int32_t)lround(TEST_PI / 2 * 134217728.0));
}

static void test_wide(void **state)
{
    (void)state;
    assert_i64_equal(fx_w56_mul(FX_W56_ONE * 100, FX_W56_ONE * 100), INT64_MAX);
    assert_i64_equal(fx_w56_mul(-FX_W56_ONE * 100, FX_W56_ONE * 100), -INT64_MAX);
    assert_i64_equal(fx_w56_mul(FX_W56_ONE / 2, -FX_W56_ONE * 3), -(FX_W56_ONE * 3) / 2);
    assert_i64_equal(fx_w56_div(FX_W56_ONE, 3 * FX_W56_ONE), (FX_W56_ONE + 1) / 3);
    assert_i64_equal(fx_w56_div(FX_W56_ONE * 100, FX_W56_ONE / 100), INT64_MAX);
    assert_i64_equal(fx_w56_div(5, 0), INT64_MAX);
    assert_i64_near(fx_w56_ratio(7, 1000), d_to_w56(0.007), 1);
    assert_i64_equal(fx_w56_from_q(1 << 20, 0), INT64_MAX);
    assert_i64_equal(fx_w56_from_q(-(1 << 20), 0), INT64_MIN);
    assert_i64_equal(fx_w56_from_q(FX_ONE(16), 16), FX_W56_ONE);
    assert_i64_equal(fx_w56_to_q(FX_W56_PI, 27), lround(TEST_PI * 134217728.0));
    assert_i64_equal(fx_w56_to_q(FX_W56_ONE * 100, 30), INT32_MAX);
    assert_double_near(w56_to_d(FX_W56_LN2), log(2.0), 1e-16);
}

/* Largest magnitude an int32 in Q q holds: 2^(31 - q). */
static double q_range(int q) { return ldexp(1.0, 31 - q); }

static void test_signal_table(void **state)
{
    (void)state;
    /* each format holds the range its row of fx_signals.h documents (and the LSB) */
    assert_double_near(q_range(FXS_ANGLE_Q), 16.0, 0.0);
    assert_double_near(q_range(FXS_ANG_VEL_Q), 128.0, 0.0);
    assert_double_near(q_range(FXS_ANG_ACC_Q), 2048.0, 0.0);
    assert_double_near(q_range(FXS_LIN_ACC_Q), 128.0, 0.0);
    assert_double_near(q_range(FXS_TORQUE_Q), 2048.0, 0.0);
    assert_double_near(q_range(FXS_GAIN_Q), 32768.0, 0.0);
    assert_double_near(ldexp(1.0, -FXS_ANGLE_Q), 7.5e-9, 0.05e-9);
    assert_double_near(ldexp(1.0, -FXS_ANG_VEL_Q), 6.0e-8, 0.05e-8);
    /* and those ranges hold what goes through them: a full turn either way of a joint
     * angle, the accelerometers' +-5 g full scale as tip acceleration, an impulse
     * amplitude of 1 (one shaper's amplitudes sum to 2^30), SOS coefficients |a1| < 2 */
    assert_true(q_range(FXS_ANGLE_Q) > 2.0 * TEST_PI);
    assert_true(q_range(FXS_LIN_ACC_Q) > 5.0 * 9.80665);
    assert_true(ldexp(1.0, FXS_SHAPER_AMP_Q) <= (double)INT32_MAX);
    assert_true(ldexp(2.0, FXS_FILTER_COEF_Q) - 1.0 <= (double)INT32_MAX);
    assert_int_equal(FXS_ANGLE_TO_ANG_VEL_SHIFT, FXS_ANGLE_Q - FXS_ANG_VEL_Q);
    assert_true(FXS_ANGLE_TO_ANG_VEL_SHIFT > 0);
    assert_int_equal(FXS_TICK_HZ * FXS_TICK_US, 1000000u);
    /* the parameters the node hands to the core or compares with its signals unconverted
     * are declared (protocol/params.toml) in the signal's format */
    static const struct {
        unsigned idx;
        int q;
    } same[] = {
        {PRM_CTL_POS_MIN_J1, FXS_ANGLE_Q},         {PRM_CTL_POS_MAX_J3, FXS_ANGLE_Q},
        {PRM_SUP_FOLLOW_MAX, FXS_ANGLE_Q},         {PRM_CONV_ACC_PER_COUNT_J1, FXS_LIN_ACC_Q},
        {PRM_CONV_TACH_PER_COUNT_J2, FXS_ANG_VEL_Q}, {PRM_CTL_KP_J1, FXS_GAIN_Q},
        {PRM_CTL_KV_J2, FXS_GAIN_Q},               {PRM_SHAPER_F1_HZ, FXS_SHAPER_FREQ_Q},
        {PRM_SHAPER_Z1, FXS_SHAPER_ZETA_Q},        {PRM_FILTER_CUTOFF_HZ, FXS_FILTER_FREQ_Q},
    };
    for (unsigned k = 0; k < sizeof same / sizeof same[0]; k++) {
        assert_int_equal(prm_table[same[k].idx].q, same[k].q);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_saturation), cmocka_unit_test(test_rounding), cmocka_unit_test(test_division),
        cmocka_unit_test(test_sqrt),       cmocka_unit_test(test_exp),      cmocka_unit_test(test_trig),
        cmocka_unit_test(test_wide),       cmocka_unit_test(test_signal_table),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
