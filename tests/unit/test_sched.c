/* cmocka tests of the mode table (sched.h) and of scheduled shaping in the controller
 * (ctl.h "Scheduled shaping"): table checks, interpolation against double, the elbow angle;
 * a scheduled move pends while its first part is designed, both joints start together, the
 * shaped reference ends exactly at the target, the design steps per tick are bounded, a stop
 * cancels, refusals of bad tables keep the controller as it was. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <cmocka.h>

#include "ctl.h"
#include "sched.h"

#define TEST_PI 3.14159265358979323846

static int32_t q(double v, int n) { return (int32_t)llround(v * (double)(1LL << n)); }

static ctl_t ctl;
static ctl_params_t prm;

/* the emulated two-link arm's modes (joints in their velocity loops) at 45..180 deg */
static const double T_ELBOW[4] = {45.0, 90.0, 135.0, 180.0};
static const double T_F[4][2] = {{1.1774, 2.3575}, {1.1334, 2.3880}, {1.0880, 2.5127}, {1.0695, 2.5878}};
static const double T_Z[4][2] = {{0.1107, 0.1473}, {0.1123, 0.1468}, {0.1161, 0.1446}, {0.1181, 0.1432}};

static void table(sched_table_t *t)
{
    unsigned char *b = (unsigned char *)t;
    for (size_t i = 0; i < sizeof *t; i++) {
        b[i] = 0;
    }
    t->points = 4;
    t->parts = 3;
    for (unsigned k = 0; k < 4; k++) {
        t->elbow_q27[k] = q(T_ELBOW[k] * TEST_PI / 180.0, 27);
        for (unsigned m = 0; m < 2; m++) {
            t->mode[k][m].freq_q16 = (uint32_t)llround(T_F[k][m] * 65536.0);
            t->mode[k][m].zeta_q30 = q(T_Z[k][m], 30);
        }
    }
}

static void test_check(void **state)
{
    sched_table_t t;
    (void)state;
    table(&t);
    assert_int_equal(sched_check(&t), SCHED_OK);
    t.points = 1;
    assert_int_equal(sched_check(&t), SCHED_E_POINTS);
    t.points = 0;
    assert_int_equal(sched_check(&t), SCHED_OK); /* no table */
    table(&t);
    t.parts = 0;
    assert_int_equal(sched_check(&t), SCHED_E_POINTS);
    table(&t);
    t.elbow_q27[2] = t.elbow_q27[1];
    assert_int_equal(sched_check(&t), SCHED_E_ORDER);
    table(&t);
    t.elbow_q27[3] = SCHED_PI_Q27 + 1;
    assert_int_equal(sched_check(&t), SCHED_E_ORDER);
    table(&t);
    t.mode[2][1].freq_q16 = 0;
    assert_int_equal(sched_check(&t), SCHED_E_SLOTS);
    table(&t);
    for (unsigned k = 0; k < 4; k++) {
        t.mode[k][0].freq_q16 = 0; /* slot 1 unused */
    }
    assert_int_equal(sched_check(&t), SCHED_E_SLOTS);
}

static void test_interpolation(void **state)
{
    sched_table_t t;
    shaper_mode_t m[SCHED_MODES];
    (void)state;
    table(&t);
    for (int i = -20; i <= 200; i++) {
        double e = (double)i;
        int32_t eq = q(e * TEST_PI / 180.0, 27);
        uint32_t n = sched_modes_at(&t, eq, 3u, m);
        assert_int_equal(n, 2);
        /* double reference on the quantised table */
        double ed = (double)eq;
        unsigned k = 0;
        double w = 0.0;
        if (ed >= (double)t.elbow_q27[3]) {
            k = 3;
        } else if (ed > (double)t.elbow_q27[0]) {
            while (ed >= (double)t.elbow_q27[k + 1]) {
                k++;
            }
            w = (ed - t.elbow_q27[k]) / ((double)t.elbow_q27[k + 1] - t.elbow_q27[k]);
        }
        for (unsigned s = 0; s < 2; s++) {
            double fa = t.mode[k][s].freq_q16, za = t.mode[k][s].zeta_q30;
            double fb = k < 3 ? (double)t.mode[k + 1][s].freq_q16 : fa;
            double zb = k < 3 ? (double)t.mode[k + 1][s].zeta_q30 : za;
            assert_true(fabs((double)m[s].freq_q16 - (fa + w * (fb - fa))) <= 1.0);
            assert_true(fabs((double)m[s].zeta_q30 - (za + w * (zb - za))) <= 1.0);
        }
    }
    /* exact at a breakpoint; a mask picks slots */
    assert_int_equal(sched_modes_at(&t, t.elbow_q27[1], 2u, m), 1);
    assert_int_equal(m[0].freq_q16, t.mode[1][1].freq_q16);
    assert_int_equal(sched_impulses(&t, SHAPER_NIMPULSE, 2, 3u), 4);
    assert_int_equal(sched_impulses(&t, SHAPER_EI3, 0, 3u), 25);
    assert_int_equal(sched_impulses(&t, SHAPER_ZVD, 0, 1u), 3);
}

static void test_elbow(void **state)
{
    (void)state;
    assert_int_equal(sched_elbow(0), SCHED_PI_Q27);
    assert_int_equal(sched_elbow(-q(TEST_PI / 2, 27)), SCHED_PI_Q27 - q(TEST_PI / 2, 27));
    assert_int_equal(sched_elbow(q(TEST_PI / 2, 27)), SCHED_PI_Q27 - q(TEST_PI / 2, 27));
    assert_int_equal(sched_elbow(q(4.0, 27)), 0);
}

static void sched_params(ctl_params_t *p)
{
    unsigned char *b = (unsigned char *)p;
    for (size_t i = 0; i < sizeof *p; i++) {
        b[i] = 0;
    }
    p->n_joints = 2;
    for (unsigned j = 0; j < 2; j++) {
        ctl_joint_params_t *jp = &p->joint[j];
        jp->amp = CTL_AMP_VELOCITY;
        jp->out_limit = q(10.0, 24);
        jp->vel_filter_hz_q16 = 50u << 16;
        jp->pd.kp = q(3.0, 16);
        jp->pd.kff_v = q(1.0, 16);
        jp->slew_enabled = true;
        jp->slew.type = SHAPER_NIMPULSE;
        jp->slew.n_impulses = 2;
        jp->slew.n_modes = 2;
        jp->slew.mask = 3;
        jp->slew.modes[0].freq_q16 = (uint32_t)llround(1.07 * 65536.0);
        jp->slew.modes[0].zeta_q30 = q(0.11, 30);
        jp->slew.modes[1].freq_q16 = (uint32_t)llround(2.33 * 65536.0);
        jp->slew.modes[1].zeta_q30 = q(0.065, 30);
    }
    table(&p->sched);
}

static void step(uint32_t k, const int32_t *theta, ctl_outputs_t *out)
{
    static ctl_inputs_t in;
    in.theta[0] = theta[0];
    in.theta[1] = theta[1];
    in.valid = CTL_IN_THETA(0) | CTL_IN_THETA(1);
    assert_int_equal(ctl_step(&ctl, k, &in, out), CTL_OK);
}

static void test_scheduled_move(void **state)
{
    ctl_outputs_t out;
    int32_t theta[2] = {0, -q(TEST_PI / 2, 27)};
    int32_t target[2] = {q(TEST_PI / 4, 27), 0};
    uint32_t k = 0, start = 0;
    (void)state;
    sched_params(&prm);
    ctl_init(&ctl);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    step(k++, theta, &out);
    for (unsigned j = 0; j < 2; j++) {
        assert_int_equal(ctl_set_mode(&ctl, j, CTL_MODE_SHAPED, k), CTL_OK);
    }
    step(k++, theta, &out);
    for (unsigned j = 0; j < 2; j++) {
        assert_int_equal(ctl_move(&ctl, j, target[j], 500, CTL_PROFILE_VPULSE, k), CTL_OK);
        assert_true(ctl_moving(&ctl, j));
    }
    /* pending: the reference waits for the first part's design; flagged moving */
    for (; k < 200 && !ctl.j[0].ref_moving; k++) {
        uint32_t before = shaper_job_steps(&ctl.job);
        step(k, theta, &out);
        assert_true(shaper_job_steps(&ctl.job) - before <= CTL_SCHED_STEPS || ctl.job_joint < 0);
        if (!ctl.j[0].ref_moving) {
            assert_int_equal(out.j[0].theta_ref, theta[0]);
            assert_true((out.j[0].flags & CTL_OF_MOVING) != 0u);
        } else {
            start = k;
        }
    }
    assert_true(start > 3 && start < 80);           /* a few tens of ticks of design */
    assert_true(ctl.j[1].ref_moving);                /* both started in the same tick */
    assert_int_equal(ctl.j[0].traj.start_tick, ctl.j[1].traj.start_tick);
    for (; k < 3000; k++) {
        step(k, theta, &out);
    }
    for (unsigned j = 0; j < 2; j++) {
        assert_int_equal(out.j[j].theta_ref, target[j]);
        assert_int_equal(out.j[j].theta_sref, target[j]); /* exactly, through every part */
        assert_int_equal(ctl.j[j].sj.next, ctl.j[j].sj.parts);
        assert_int_equal(ctl.j[j].slew.sh.n_parts, 0);  /* every earlier sequence retired */
        assert_false(ctl_moving(&ctl, j));
    }
    /* a stop while the design runs: nothing starts */
    assert_int_equal(ctl_move(&ctl, 0, 0, 500, CTL_PROFILE_VPULSE, k), CTL_OK);
    step(k++, theta, &out);
    assert_int_equal(ctl_stop(&ctl, 0, k), CTL_OK);
    for (uint32_t i = 0; i < 200; i++, k++) {
        step(k, theta, &out);
    }
    assert_int_equal(out.j[0].theta_ref, target[0]);
    assert_false(ctl_moving(&ctl, 0));
}

static void test_bad_tables_refused(void **state)
{
    (void)state;
    sched_params(&prm);
    ctl_init(&ctl);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    ctl_params_t bad = prm;
    bad.sched.elbow_q27[2] = bad.sched.elbow_q27[1] - 1;           /* not increasing */
    assert_int_equal(ctl_reconfigure(&ctl, &bad, 10), CTL_ERR_PARAM);
    bad = prm;
    bad.sched.points = 1;
    assert_int_equal(ctl_reconfigure(&ctl, &bad, 10), CTL_ERR_PARAM);
    bad = prm;
    bad.sched.mode[0][0].freq_q16 = 3277u;                         /* 0.05 Hz: longer than the history */
    assert_int_equal(ctl_reconfigure(&ctl, &bad, 10), CTL_ERR_DEPENDENCY);
    bad = prm;
    bad.joint[0].slew.type = SHAPER_EI;
    bad.joint[1].slew.type = SHAPER_EI;
    bad.sched.mode[3][1].zeta_q30 = q(0.45, 30);                   /* EI's fit holds to 0.4 */
    assert_int_equal(ctl_reconfigure(&ctl, &bad, 10), CTL_ERR_DEPENDENCY);
    bad = prm;
    bad.joint[0].slew.n_impulses = 6;                              /* 36 impulses > 32 */
    assert_int_equal(ctl_reconfigure(&ctl, &bad, 10), CTL_ERR_PARAM);
    bad = prm;
    bad.n_joints = 1;                                              /* the elbow is joint 1 */
    assert_int_equal(ctl_reconfigure(&ctl, &bad, 10), CTL_ERR_PARAM);
    /* the controller kept its table */
    assert_int_equal(ctl.p.sched.points, 4);
    assert_int_equal(ctl.p.sched.elbow_q27[2], prm.sched.elbow_q27[2]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_check),
        cmocka_unit_test(test_interpolation),
        cmocka_unit_test(test_elbow),
        cmocka_unit_test(test_scheduled_move),
        cmocka_unit_test(test_bad_tables_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
