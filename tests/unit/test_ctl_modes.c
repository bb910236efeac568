/* cmocka tests of the controller (ctl.h): configuration refusals, every mode,
 * mode transitions (bumpless), moves while moving, stop, composite switch at
 * t = T, saturation, rate limit, invalid inputs, rest without limit cycles. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <cmocka.h>

#include "ctl.h"

#define TEST_PI 3.14159265358979323846

static int32_t q(double v, int n) { return (int32_t)llround(v * (double)(1LL << n)); }
static double dq(int64_t v, int n) { return (double)v / (double)(1LL << n); }

static ctl_t ctl;          /* large (shaper histories): static */
static ctl_params_t prm;

static void zero_params(ctl_params_t *p)
{
    unsigned char *b = (unsigned char *)p;
    for (size_t i = 0; i < sizeof *p; i++) {
        b[i] = 0;
    }
}

/* two-link style: velocity amplifiers, feedback and shaping on both joints */
static void velocity_params(ctl_params_t *p)
{
    zero_params(p);
    p->n_joints = 2;
    for (unsigned j = 0; j < 2; j++) {
        ctl_joint_params_t *jp = &p->joint[j];
        jp->amp = CTL_AMP_VELOCITY;
        jp->out_limit = q(10.0, 24);
        jp->rate_limit = 0;
        jp->bumpless_ticks = 50;
        jp->vel_filter_hz_q16 = 50u << 16;
        jp->pd.kp = q(5.0, 16);
        jp->pd.kv = 0;
        jp->pd.kff_v = q(1.0, 16);
        jp->pd.kff_a = q(0.02, 16);
        jp->fb_enabled = true;
        jp->fb.kp = q(j == 0 ? 2.865 : 3.18, 16);
        jp->fb.ka = q(j == 0 ? -0.0041 : -0.0265, ACCFB_KA_Q);
        jp->fb.filter_order = 8;
        jp->fb.filter_cutoff_q16 = 7u << 16;
        jp->slew_enabled = true;
        jp->slew.type = SHAPER_NIMPULSE;
        jp->slew.n_impulses = 2;
        jp->slew.n_modes = 2;
        jp->slew.modes[0].freq_q16 = (uint32_t)llround(1.07 * 65536.0);
        jp->slew.modes[0].zeta_q30 = q(0.11, 30);
        jp->slew.modes[1].freq_q16 = (uint32_t)llround(2.33 * 65536.0);
        jp->slew.modes[1].zeta_q30 = q(0.065, 30);
    }
}

/* one-link style: torque amplifier with the inversion law on joint 0 */
static void torque_params(ctl_params_t *p)
{
    zero_params(p);
    p->n_joints = 1;
    ctl_joint_params_t *jp = &p->joint[0];
    jp->amp = CTL_AMP_TORQUE;
    jp->out_limit = q(20.0, 20);
    jp->bumpless_ticks = 0;
    jp->vel_filter_hz_q16 = 100u << 16;
    jp->pd.kp = q(2500.0 * 0.336, 16);
    jp->pd.kv = q(100.0 * 0.336, 16);
    jp->pd.kff_a = q(0.336, 16);
    p->inv_enabled = true;
    inversion_params_t *ip = &p->inv;
    ip->n_modes = 2;
    ip->b11_0 = q(0.3357, 24);
    ip->m_link = q(0.3472, 24);
    ip->m_load = q(0.01892, 24);
    ip->length = q(1.2192, 24);
    ip->phi_e[0] = q(2.0, 28);
    ip->phi_e[1] = q(-2.0, 28);
    ip->dphi_e[0] = q(2.2, 28);
    ip->dphi_e[1] = q(-5.0, 28);
    ip->sigma[0] = q(0.26, 24);
    ip->sigma[1] = q(-0.05, 24);
    ip->k[0] = q(80.85, 12);
    ip->k[1] = q(2897.8, 12);
    ip->gamma_margin = q(0.05, 30);
    ip->kp = q(2500.0, 16);
    ip->kv = q(100.0, 16);
}

static ctl_inputs_t inputs(double th0, double th1)
{
    ctl_inputs_t in;
    unsigned char *b = (unsigned char *)&in;
    for (size_t i = 0; i < sizeof in; i++) {
        b[i] = 0;
    }
    in.theta[0] = q(th0, 27);
    in.theta[1] = q(th1, 27);
    in.valid = CTL_IN_THETA(0) | CTL_IN_THETA(1) | CTL_IN_ACC(0) | CTL_IN_ACC(1);
    return in;
}

static void test_refused_configurations(void **state)
{
    (void)state;
    ctl_outputs_t out;
    ctl_inputs_t in = inputs(0, 0);
    ctl_init(&ctl);
    assert_int_equal(ctl_step(&ctl, 0, &in, &out), CTL_ERR_STATE);
    assert_int_equal(out.j[0].cmd, 0);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_PD, 0), CTL_ERR_STATE);
    assert_int_equal(ctl_move(&ctl, 0, 0, 100, CTL_PROFILE_CYCLOID, 0), CTL_ERR_STATE);

    velocity_params(&prm);
    prm.n_joints = 3;
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_ERR_PARAM);
    velocity_params(&prm);
    prm.joint[1].out_limit = 0;
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_ERR_PARAM);
    velocity_params(&prm);
    prm.joint[0].vel_filter_hz_q16 = 0;
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_ERR_PARAM);
    velocity_params(&prm);
    prm.joint[0].fb.filter_cutoff_q16 = 300u << 16; /* above fs/4 */
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_ERR_DEPENDENCY);
    velocity_params(&prm);
    prm.joint[1].slew.modes[0].freq_q16 = 0; /* shaper refuses */
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_ERR_DEPENDENCY);
    assert_false(ctl.configured); /* nothing changed */

    torque_params(&prm);
    prm.joint[0].amp = CTL_AMP_VELOCITY; /* inversion needs a torque amplifier */
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_ERR_MODE);
    torque_params(&prm);
    prm.inv.eta = q(0.6096, 24); /* eta = 2 ft with an out-of-phase mode shape value: Gamma < 0 */
    prm.inv.phi_eta[0] = q(1.6, 28);
    prm.inv.phi_eta[1] = q(0.5, 28);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_ERR_GAMMA);
    torque_params(&prm);
    prm.joint[0].obs_enabled = true;
    prm.joint[0].obs.n_modes = 1;
    prm.joint[0].obs.n_outputs = 1;
    prm.joint[0].obs.u_q = 24; /* torque joint needs u in Q20 */
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_ERR_PARAM);
    assert_false(ctl.configured);

    /* a good configuration, then a bad one keeps the good one */
    torque_params(&prm);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    ctl_params_t bad = prm;
    bad.inv.k[0] = 0;
    assert_int_equal(ctl_configure(&ctl, &bad), CTL_ERR_PARAM);
    assert_true(ctl.configured);
    assert_int_equal(ctl.p.inv.k[0], prm.inv.k[0]);
}

static void test_mode_availability(void **state)
{
    (void)state;
    velocity_params(&prm);
    prm.joint[1].fb_enabled = false;
    prm.joint[1].slew_enabled = false;
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_FEEDBACK, 0), CTL_ERR_MODE);
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_SHAPED, 0), CTL_ERR_MODE);
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_COMPOSITE, 0), CTL_ERR_MODE);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_INV_OL, 0), CTL_ERR_MODE);
    assert_int_equal(ctl_set_mode(&ctl, 0, (ctl_mode_t)CTL_MODE_COUNT, 0), CTL_ERR_ARG);
    assert_int_equal(ctl_set_mode(&ctl, 2, CTL_MODE_PD, 0), CTL_ERR_ARG);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_COMPOSITE, 0), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_PD_FF, 0), CTL_OK);
    assert_int_equal(ctl_mode(&ctl, 0), CTL_MODE_COMPOSITE);
    assert_int_equal(ctl_move(&ctl, 0, q(13.0, 27), 100, CTL_PROFILE_CYCLOID, 0), CTL_ERR_MOVE);
    assert_int_equal(ctl_move(&ctl, 0, q(1.0, 27), 0, CTL_PROFILE_CYCLOID, 0), CTL_ERR_MOVE);
    assert_int_equal(ctl_move(&ctl, 0, q(1.0, 27), 10, (ctl_profile_t)9, 0), CTL_ERR_MOVE);
    torque_params(&prm);
    prm.n_joints = 2;
    prm.joint[1] = prm.joint[0];
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_INV_CL, 0), CTL_ERR_MODE); /* joint 0 only */
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_INV_CL, 0), CTL_OK);
}

static void test_idle_outputs_zero_and_follows(void **state)
{
    (void)state;
    velocity_params(&prm);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 0, q(1.0, 27), 100, CTL_PROFILE_CYCLOID, 0), CTL_ERR_MODE);
    ctl_outputs_t out;
    for (uint32_t k = 0; k < 20; k++) {
        ctl_inputs_t in = inputs(0.1 * k, -0.05 * k);
        in.tip_acc[0] = q(3.0, 24);
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
        assert_int_equal(out.j[0].cmd, 0);
        assert_int_equal(out.j[1].cmd, 0);
        assert_int_equal(out.j[0].theta_ref, in.theta[0]);
        assert_int_equal(out.j[1].theta_ref, in.theta[1]);
        assert_int_equal(out.j[0].mode, CTL_MODE_IDLE);
    }
}

/* ideal velocity amplifier plant: theta(k+1) = theta(k) + cmd dt */
static void run_velocity_plant(uint32_t k0, uint32_t n, double *th, ctl_outputs_t *last, double *max_cmd_step)
{
    ctl_outputs_t out;
    double prev[2] = {NAN, NAN};
    for (uint32_t k = k0; k < k0 + n; k++) {
        ctl_inputs_t in = inputs(th[0], th[1]);
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
        for (unsigned j = 0; j < 2; j++) {
            double c = dq(out.j[j].cmd, 24);
            if (max_cmd_step != NULL && !isnan(prev[j])) {
                max_cmd_step[j] = fmax(max_cmd_step[j], fabs(c - prev[j]));
            }
            prev[j] = c;
            th[j] += c * 0.001;
        }
    }
    *last = out;
}

static void test_pd_move_reaches_target(void **state)
{
    (void)state;
    velocity_params(&prm);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    double th[2] = {0.0, 0.0};
    ctl_outputs_t out;
    run_velocity_plant(0, 5, th, &out, NULL);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_PD, 5), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_PD_FF, 5), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 0, q(TEST_PI / 4, 27), 2000, CTL_PROFILE_CYCLOID, 5), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 1, q(TEST_PI / 2, 27), 2000, CTL_PROFILE_QUINTIC, 5), CTL_OK);
    run_velocity_plant(5, 1000, th, &out, NULL);
    assert_true(out.j[0].flags & CTL_OF_MOVING);
    assert_true(fabs(dq(out.j[0].omega_ref, 24) - (TEST_PI / 4) / 2.0 * (1 - cos(2 * TEST_PI * 999 / 2000.0))) < 1e-5);
    run_velocity_plant(1005, 2000, th, &out, NULL);
    assert_false(out.j[0].flags & CTL_OF_MOVING);
    assert_int_equal(out.j[0].theta_ref, q(TEST_PI / 4, 27));
    assert_true(fabs(th[0] - TEST_PI / 4) < 1e-4);
    assert_true(fabs(th[1] - TEST_PI / 2) < 1e-4);
}

static void test_saturation_and_rate_limit(void **state)
{
    (void)state;
    velocity_params(&prm);
    prm.joint[0].out_limit = q(0.5, 24);
    prm.joint[1].rate_limit = q(0.01, 24); /* 10 rad/s^2 */
    prm.joint[1].bumpless_ticks = 0;
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    ctl_outputs_t out;
    ctl_inputs_t in = inputs(0, 0);
    assert_int_equal(ctl_step(&ctl, 0, &in, &out), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_PD, 1), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_PD, 1), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 0, q(1.0, 27), 0, CTL_PROFILE_STEP, 1), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 1, q(1.0, 27), 0, CTL_PROFILE_STEP, 1), CTL_OK);
    int32_t prev1 = 0;
    for (uint32_t k = 1; k < 100; k++) {
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
        assert_int_equal(out.j[0].cmd, q(0.5, 24)); /* kp * 1 rad = 5 rad/s, clipped */
        assert_true(out.j[0].flags & CTL_OF_SAT);
        assert_true(abs(out.j[1].cmd - prev1) <= q(0.01, 24));
        if (k < 50) {
            assert_true(out.j[1].flags & CTL_OF_RATE);
        }
        prev1 = out.j[1].cmd;
    }
    assert_int_equal(out.j[1].cmd, 99 * q(0.01, 24)); /* 99 ticks of 0.01: still ramping */
    assert_int_equal(out.j[1].raw_cmd, q(5.0, 24));
}

static void test_bumpless_mode_change(void **state)
{
    (void)state;
    velocity_params(&prm);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    ctl_outputs_t out;
    ctl_inputs_t in = inputs(0.2, 0);
    in.tip_acc[0] = q(4.0, 24);
    assert_int_equal(ctl_step(&ctl, 0, &in, &out), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_PD, 1), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 0, q(0.5, 27), 0, CTL_PROFILE_STEP, 1), CTL_OK);
    for (uint32_t k = 1; k < 3000; k++) {
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
    }
    int32_t before = out.j[0].cmd; /* PD: 5 * 0.3 = 1.5 rad/s */
    assert_true(fabs(dq(before, 24) - 1.5) < 1e-5);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_FEEDBACK, 3000), CTL_OK);
    assert_int_equal(ctl_step(&ctl, 3000, &in, &out), CTL_OK);
    /* raw feedback: 2.865 * 0.3 + 0.0041 * 4 (filter settled at 4 m/s^2) */
    double fb = dq(prm.joint[0].fb.kp, 16) * 0.3 - dq(prm.joint[0].fb.ka, 20) * 4.0;
    assert_true(fabs(dq(out.j[0].raw_cmd, 24) - fb) < 1e-4);
    assert_true(abs(out.j[0].cmd - before) <= 1); /* no step at the switch */
    for (uint32_t k = 3001; k < 3050; k++) {
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
    }
    /* after one time constant (50 ticks) the offset has decayed to 1/e */
    double frac = (dq(out.j[0].cmd, 24) - fb) / (1.5 - fb);
    assert_true(fabs(frac - exp(-50.0 / 50.0)) < 0.02);
    for (uint32_t k = 3050; k < 4000; k++) {
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
    }
    assert_true(abs(out.j[0].cmd - out.j[0].raw_cmd) <= 1);
}

static void test_new_move_while_moving_and_stop(void **state)
{
    (void)state;
    velocity_params(&prm);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    double th[2] = {0.0, 0.0};
    ctl_outputs_t out;
    run_velocity_plant(0, 2, th, &out, NULL);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_PD, 2), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 0, q(1.0, 27), 1000, CTL_PROFILE_CYCLOID, 2), CTL_OK);
    run_velocity_plant(2, 500, th, &out, NULL);
    int32_t ref_before = out.j[0].theta_ref;
    /* new target while half way: starts from the current reference */
    assert_int_equal(ctl_move(&ctl, 0, q(-0.5, 27), 800, CTL_PROFILE_CYCLOID, 502), CTL_OK);
    run_velocity_plant(502, 1, th, &out, NULL);
    assert_true(abs(out.j[0].theta_ref - ref_before) < q(0.0025, 27)); /* continuous position */
    run_velocity_plant(503, 900, th, &out, NULL);
    assert_int_equal(out.j[0].theta_ref, q(-0.5, 27));
    assert_true(fabs(th[0] + 0.5) < 1e-3);
    /* stop during a move freezes the reference and holds */
    assert_int_equal(ctl_move(&ctl, 0, q(0.5, 27), 1000, CTL_PROFILE_CYCLOID, 1403), CTL_OK);
    run_velocity_plant(1403, 500, th, &out, NULL);
    int32_t frozen = out.j[0].theta_ref;
    assert_int_equal(ctl_stop(&ctl, 0, 1903), CTL_OK);
    assert_int_equal(ctl_mode(&ctl, 0), CTL_MODE_HOLD);
    run_velocity_plant(1903, 3000, th, &out, NULL);
    assert_true(abs(out.j[0].theta_ref - frozen) < q(0.0025, 27));
    assert_false(out.j[0].flags & CTL_OF_MOVING);
    assert_true(fabs(th[0] - dq(out.j[0].theta_ref, 27)) < 1e-4);
    /* a move in HOLD moves the reference (PD without acceleration feed-forward) */
    assert_int_equal(ctl_move(&ctl, 0, q(0.0, 27), 500, CTL_PROFILE_CYCLOID, 4903), CTL_OK);
    run_velocity_plant(4903, 1000, th, &out, NULL);
    assert_int_equal(out.j[0].theta_ref, 0);
}

static void test_composite_switch_at_T(void **state)
{
    (void)state;
    velocity_params(&prm);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    double th[2] = {0.0, 0.0};
    ctl_outputs_t out;
    run_velocity_plant(0, 2, th, &out, NULL);
    for (unsigned j = 0; j < 2; j++) {
        assert_int_equal(ctl_set_mode(&ctl, j, CTL_MODE_COMPOSITE, 2), CTL_OK);
    }
    /* the paper's 45 / 90 deg move with velocity pulses */
    assert_int_equal(ctl_move(&ctl, 0, q(TEST_PI / 4, 27), 600, CTL_PROFILE_VPULSE, 2), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 1, q(TEST_PI / 2, 27), 600, CTL_PROFILE_VPULSE, 2), CTL_OK);
    uint32_t T = 2u + 600u + slew_duration_ticks(&ctl.j[0].slew);
    assert_int_equal(ctl.j[0].comp_switch_tick, T);
    double steps[2] = {0, 0};
    run_velocity_plant(2, T - 2u, th, &out, steps);
    assert_false(out.j[0].flags & CTL_OF_FB_PHASE);
    /* open-loop shaped slew: the command is the shaped velocity pulse */
    assert_int_equal(out.j[0].cmd, out.j[0].omega_sref);
    /* an ideal velocity plant lands on the target */
    assert_true(fabs(th[0] - TEST_PI / 4) < 1e-5);
    assert_true(fabs(th[1] - TEST_PI / 2) < 1e-5);
    run_velocity_plant(T, 1, th, &out, steps);
    assert_true(out.j[0].flags & CTL_OF_FB_PHASE);
    assert_true(out.j[1].flags & CTL_OF_FB_PHASE);
    run_velocity_plant(T + 1u, 2000, th, &out, steps);
    assert_true(fabs(th[0] - TEST_PI / 4) < 1e-5);
    /* the shaped pulse never jumps by more than its largest impulse share of D/T */
    assert_true(steps[0] <= (TEST_PI / 4) / 0.6 + 1e-6);
    /* a new move restarts the slew phase */
    assert_int_equal(ctl_move(&ctl, 0, 0, 600, CTL_PROFILE_VPULSE, T + 2001u), CTL_OK);
    run_velocity_plant(T + 2001u, 10, th, &out, steps);
    assert_false(out.j[0].flags & CTL_OF_FB_PHASE);
}

static void test_shaped_fb_and_shaped_torque(void **state)
{
    (void)state;
    velocity_params(&prm);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    double th[2] = {0.0, 0.0};
    ctl_outputs_t out;
    run_velocity_plant(0, 2, th, &out, NULL);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_SHAPED_FB, 2), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_SHAPED, 2), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 0, q(0.3, 27), 400, CTL_PROFILE_VPULSE, 2), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 1, q(0.3, 27), 400, CTL_PROFILE_VPULSE, 2), CTL_OK);
    run_velocity_plant(2, 300, th, &out, NULL);
    /* the shaped reference lags the unshaped one; feedback adds eq. 24 on it */
    assert_true(out.j[0].theta_sref < out.j[0].theta_ref);
    double fbterm = dq(out.j[0].raw_cmd - out.j[0].omega_sref, 24);
    assert_true(fabs(fbterm) < 0.05); /* ideal plant tracks the shaped reference closely */
    run_velocity_plant(302, 3000, th, &out, NULL);
    assert_true(fabs(th[0] - 0.3) < 1e-5 && fabs(th[1] - 0.3) < 1e-5);
}

static void test_inversion_modes(void **state)
{
    (void)state;
    torque_params(&prm);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    inversion_t ref;
    assert_int_equal(inversion_configure(&ref, &prm.inv), CTL_OK);
    ctl_outputs_t out;
    ctl_inputs_t in = inputs(0, 0);
    in.valid = CTL_IN_THETA(0) | CTL_IN_OMEGA(0);
    assert_int_equal(ctl_step(&ctl, 0, &in, &out), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_INV_OL, 1), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 0, q(TEST_PI / 2, 27), 2000, CTL_PROFILE_CYCLOID, 1), CTL_OK);
    traj_t t;
    assert_int_equal(traj_init(&t, TRAJ_CYCLOID, 1, 2000, 1000, 0, q(TEST_PI / 2, 27)), TRAJ_OK);
    inversion_reset(&ref);
    for (uint32_t k = 1; k < 300; k++) {
        traj_point_t pt;
        traj_eval(&t, k, &pt);
        inversion_ref_t r = {pt.pos_q27, pt.vel_q24, pt.acc_q20};
        in.theta[0] = pt.pos_q27 - q(0.001, 27);
        in.omega[0] = pt.vel_q24;
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
        int32_t want = inversion_ol(&ref, &r, in.theta[0], in.omega[0]);
        inversion_advance(&ref, &r);
        assert_int_equal(out.j[0].cmd, want); /* the controller runs exactly the law */
        assert_int_equal(out.j[0].cmd_kind, CTL_AMP_TORQUE);
    }
    /* closed loop without a modal state: reference deflection used, flagged */
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_INV_CL, 300), CTL_OK);
    assert_int_equal(ctl_step(&ctl, 300, &in, &out), CTL_OK);
    assert_true(out.j[0].flags & CTL_OF_STATE_FALLBACK);
    /* with the modal state in the inputs: u_CL,PD of that state */
    in.valid |= CTL_IN_MODAL;
    in.delta[0] = q(0.004, 27);
    in.delta[1] = q(-0.0001, 27);
    in.delta_dot[0] = q(0.02, 24);
    assert_int_equal(ctl_step(&ctl, 301, &in, &out), CTL_OK);
    assert_false(out.j[0].flags & CTL_OF_STATE_FALLBACK);
    traj_point_t pt;
    traj_eval(&t, 301, &pt);
    inversion_ref_t r = {pt.pos_q27, pt.vel_q24, pt.acc_q20};
    inversion_state_t st = {in.theta[0], in.omega[0], {in.delta[0], in.delta[1], 0, 0}, {in.delta_dot[0], 0, 0, 0}};
    assert_int_equal(out.j[0].raw_cmd, inversion_cl(&ref, &r, &st));
    assert_int_equal(out.j[0].est_delta[0], in.delta[0]);
}

static void test_invalid_angle_gives_zero(void **state)
{
    (void)state;
    velocity_params(&prm);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    ctl_outputs_t out;
    ctl_inputs_t in = inputs(0.0, 0.0);
    assert_int_equal(ctl_step(&ctl, 0, &in, &out), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_PD, 1), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 0, q(1.0, 27), 0, CTL_PROFILE_STEP, 1), CTL_OK);
    assert_int_equal(ctl_step(&ctl, 1, &in, &out), CTL_OK);
    assert_true(out.j[0].cmd > 0);
    in.valid &= ~CTL_IN_THETA(0);
    assert_int_equal(ctl_step(&ctl, 2, &in, &out), CTL_OK);
    assert_int_equal(out.j[0].cmd, 0);
    assert_true(out.j[0].flags & CTL_OF_NO_THETA);
    in.valid &= ~CTL_IN_ACC(1);
    assert_int_equal(ctl_step(&ctl, 3, &in, &out), CTL_OK);
    assert_true(out.j[1].flags & CTL_OF_NO_ACC);
}

static void test_rest_no_limit_cycle(void **state)
{
    (void)state;
    const ctl_mode_t modes[] = {CTL_MODE_HOLD, CTL_MODE_PD, CTL_MODE_PD_FF, CTL_MODE_FEEDBACK,
                                CTL_MODE_SHAPED_FB, CTL_MODE_COMPOSITE};
    for (unsigned mi = 0; mi < sizeof modes / sizeof modes[0]; mi++) {
        velocity_params(&prm);
        assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
        ctl_outputs_t out;
        ctl_inputs_t in = inputs(0.3, -0.2);
        in.tip_acc[0] = 12345;
        in.tip_acc[1] = -777;
        assert_int_equal(ctl_step(&ctl, 0, &in, &out), CTL_OK);
        assert_int_equal(ctl_set_mode(&ctl, 0, modes[mi], 1), CTL_OK);
        assert_int_equal(ctl_set_mode(&ctl, 1, modes[mi], 1), CTL_OK);
        assert_int_equal(ctl_move(&ctl, 0, q(0.3001, 27), 0, CTL_PROFILE_STEP, 1), CTL_OK);
        int32_t lo[2] = {INT32_MAX, INT32_MAX}, hi[2] = {INT32_MIN, INT32_MIN};
        for (uint32_t k = 1; k < 4000; k++) {
            assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
            if (k >= 3000) {
                for (unsigned j = 0; j < 2; j++) {
                    lo[j] = out.j[j].cmd < lo[j] ? out.j[j].cmd : lo[j];
                    hi[j] = out.j[j].cmd > hi[j] ? out.j[j].cmd : hi[j];
                }
            }
        }
        assert_true(hi[0] - lo[0] <= 1);
        assert_true(hi[1] - lo[1] <= 1);
    }
}


/* every ordered pair of modes, switched in the middle of a move on a rigid
 * joint (theta'' = u / J, torque amplifier; theta' = u, velocity amplifier):
 * accepted, in effect at the next step, bumpless (no command step beyond the
 * law's own change per tick), and the joint keeps converging afterwards. */
static void test_every_mode_transition(void **state)
{
    (void)state;
    for (int amp = 0; amp < 2; amp++) {
        /* the one-joint modes (COARSE_FINE is a two-joint law: test_cfine.c) */
        unsigned nmodes = amp == 1 ? CTL_MODE_INV_CL + 1u : CTL_MODE_INV_OL;
        for (unsigned from = 1; from < nmodes; from++) {
            for (unsigned to = 0; to < nmodes; to++) {
                if (to == from) {
                    continue;
                }
                if (amp == 1) {
                    torque_params(&prm);
                    ctl_joint_params_t *jp = &prm.joint[0];
                    jp->bumpless_ticks = 40;
                    jp->fb_enabled = true;
                    jp->fb.kp = q(300.0, 16);
                    jp->fb.ka = q(-0.01, ACCFB_KA_Q);
                    jp->fb.filter_order = 8;
                    jp->fb.filter_cutoff_q16 = 7u << 16;
                    jp->slew_enabled = true;
                    jp->slew.type = SHAPER_NIMPULSE;
                    jp->slew.n_impulses = 2;
                    jp->slew.n_modes = 1;
                    jp->slew.modes[0].freq_q16 = 2u << 16;
                    jp->slew.modes[0].zeta_q30 = q(0.05, 30);
                } else {
                    velocity_params(&prm);
                    prm.n_joints = 1;
                }
                assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
                double th = 0.0, w = 0.0, fs = amp == 1 ? 20.0 : 10.0;
                int cq = amp == 1 ? 20 : 24;
                ctl_outputs_t out;
                double prev = 0.0, jump_at_switch = 0.0, max_step_before = 0.0;
                for (uint32_t k = 0; k < 2500; k++) {
                    if (k == 1) {
                        assert_int_equal(ctl_set_mode(&ctl, 0, (ctl_mode_t)from, k), CTL_OK);
                        assert_int_equal(ctl_move(&ctl, 0, q(0.5, 27), 800, CTL_PROFILE_CYCLOID, k), CTL_OK);
                    }
                    if (k == 400) {
                        assert_int_equal(ctl_set_mode(&ctl, 0, (ctl_mode_t)to, k), CTL_OK);
                    }
                    ctl_inputs_t in = inputs(th, 0);
                    in.omega[0] = q(w, 24);
                    in.valid |= CTL_IN_OMEGA(0);
                    assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
                    double c = dq(out.j[0].cmd, cq);
                    assert_true(fabs(c) <= fs);
                    if (k > 300 && k < 400) {
                        max_step_before = fmax(max_step_before, fabs(c - prev));
                    }
                    if (k == 400) {
                        assert_int_equal(out.j[0].mode, to);
                        jump_at_switch = fabs(c - prev);
                    }
                    prev = c;
                    if (amp == 1) {
                        w += c / 0.34 * 0.001;
                        th += w * 0.001;
                    } else {
                        w = c;
                        th += c * 0.001;
                    }
                }
                if (to != CTL_MODE_IDLE) {
                    /* bumpless: the switch adds no step beyond the law's own change per tick */
                    assert_true(jump_at_switch <= 3.0 * max_step_before + 1e-3 * fs);
                    /* and the joint converges: to the target, or to the reference frozen
                     * by HOLD; the open-loop shaped slew of a velocity amplifier only adds
                     * the remaining shaped increments to where the arm was at the switch,
                     * so it lands on the target only when it came from a mode tracking
                     * the same shaped reference */
                    double goal = to == CTL_MODE_HOLD ? dq(out.j[0].theta_ref, 27) : 0.5;
                    bool open_loop = amp == 0 && to == CTL_MODE_SHAPED && from != CTL_MODE_COMPOSITE &&
                                     from != CTL_MODE_SHAPED_FB;
                    if (!open_loop) {
                        assert_true(fabs(th - goal) < 0.02);
                    }
                    if (to == CTL_MODE_HOLD) {
                        assert_true(fabs(goal - 0.25) < 0.05); /* frozen half way */
                    }
                } else {
                    assert_int_equal(out.j[0].cmd, 0);
                }
            }
        }
    }
}

/* an observer in the loop (rigid joint model, n = 2): INV_CL takes its state from it,
 * the rate comes from it when there is no tachometer, estimates are traced */
static void test_observer_in_the_loop(void **state)
{
    (void)state;
    torque_params(&prm);
    observer_params_t *o = &prm.joint[0].obs;
    prm.joint[0].obs_enabled = true;
    o->n_modes = 0;
    o->n_outputs = 1;
    o->out_kind[0] = OBS_Y_THETA;
    o->u_q = 20;
    o->x_q[0] = 27;
    o->x_q[1] = 24;
    o->phi_q = 28;
    o->gam_q = 30;
    o->c_q = 30;
    o->m_q = 30;
    double J = 0.3357 - 0.02; /* about beta0: the rigid part the law sees */
    o->phi[0][0] = q(1.0, 28);
    o->phi[0][1] = q(0.008, 28);
    o->phi[1][1] = q(1.0, 28);
    o->gam[0] = q(128.0 * 1e-6 / 2.0 / J, 30);
    o->gam[1] = q(16.0 * 1e-3 / J, 30);
    o->c[0][0] = q(1.0, 30);
    o->m[0][0] = q(0.1 - 0.0025, 30);
    o->m[1][0] = q(2.5 / 8.0, 30);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    ctl_outputs_t out;
    double th = 0.0, w = 0.0;
    for (uint32_t k = 0; k < 3000; k++) {
        if (k == 1) {
            assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_INV_CL, k), CTL_OK);
            assert_int_equal(ctl_move(&ctl, 0, q(0.5, 27), 1500, CTL_PROFILE_CYCLOID, k), CTL_OK);
        }
        ctl_inputs_t in = inputs(th, 0);
        in.valid = CTL_IN_THETA(0); /* no tachometer, no accelerometer */
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
        if (k > 1) {
            assert_false(out.j[0].flags & CTL_OF_STATE_FALLBACK);
            assert_int_equal(out.j[0].omega_used, out.j[0].est_omega);
        }
        double u = dq(out.j[0].cmd, 20);
        w += u / 0.3357 * 0.001; /* a rigid joint of inertia b11(0) */
        th += w * 0.001;
    }
    assert_true(fabs(th - 0.5) < 2e-3);
    assert_true(fabs(dq(out.j[0].est_theta, 27) - th) < 1e-3);
}

/* ctl_reconfigure at rest: reference held (the target, not the measured angle), mode
 * kept, gain change bumpless, rate limit continuing, filter state kept; a move in the
 * same tick starts at the held target; refusal changes nothing; added joints start IDLE */
static void test_reconfigure_holds(void **state)
{
    (void)state;
    velocity_params(&prm);
    prm.joint[0].rate_limit = q(0.01, 24);
    assert_int_equal(ctl_configure(&ctl, &prm), CTL_OK);
    ctl_outputs_t out;
    ctl_inputs_t in = inputs(0.2, 0.1);
    in.tip_acc[0] = q(2.0, 24);
    assert_int_equal(ctl_step(&ctl, 0, &in, &out), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 0, CTL_MODE_PD, 1), CTL_OK);
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_FEEDBACK, 1), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 0, q(0.25, 27), 0, CTL_PROFILE_STEP, 1), CTL_OK);
    for (uint32_t k = 1; k < 3000; k++) {
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
    }
    /* the arm sits 0.05 rad off the target: PD 5 * 0.05 = 0.25 rad/s */
    int32_t before = out.j[0].cmd, acc_before = out.j[1].acc_filt;
    int32_t ref1 = out.j[1].theta_ref;
    assert_true(fabs(dq(before, 24) - 0.25) < 1e-5);
    /* refused: nothing changes */
    ctl_params_t bad = prm;
    bad.joint[0].out_limit = 0;
    assert_int_equal(ctl_reconfigure(&ctl, &bad, 3000), CTL_ERR_PARAM);
    assert_int_equal(ctl.p.joint[0].pd.kp, prm.joint[0].pd.kp);
    prm.joint[0].pd.kp = q(10.0, 16); /* twice the gain */
    prm.joint[1].fb.kp = q(4.0, 16);  /* filter unchanged: its state continues */
    assert_int_equal(ctl_reconfigure(&ctl, &prm, 3000), CTL_OK);
    assert_int_equal(ctl_mode(&ctl, 0), CTL_MODE_PD);
    assert_int_equal(ctl_mode(&ctl, 1), CTL_MODE_FEEDBACK);
    assert_int_equal(ctl_step(&ctl, 3000, &in, &out), CTL_OK);
    assert_int_equal(out.j[0].theta_ref, q(0.25, 27)); /* the target, not 0.2 measured */
    assert_int_equal(out.j[1].theta_ref, ref1);
    assert_true(abs(out.j[0].cmd - before) <= 1);       /* bumpless */
    assert_true(fabs(dq(out.j[0].raw_cmd, 24) - 0.5) < 1e-5);
    assert_true(abs(out.j[1].acc_filt - acc_before) <= 2);
    for (uint32_t k = 3001; k < 3050; k++) {
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
    }
    double frac = (dq(out.j[0].cmd, 24) - 0.5) / (0.25 - 0.5);
    assert_true(fabs(frac - exp(-50.0 / 50.0)) < 0.02);
    /* hard switch with bumpless_ticks 0, rate-limited from the last command (not from 0) */
    prm.joint[0].bumpless_ticks = 0;
    prm.joint[0].pd.kp = q(20.0, 16);
    for (uint32_t k = 3050; k < 3400; k++) {
        assert_int_equal(ctl_step(&ctl, k, &in, &out), CTL_OK);
    }
    int32_t c0 = out.j[0].cmd;
    assert_int_equal(ctl_reconfigure(&ctl, &prm, 3400), CTL_OK);
    assert_int_equal(ctl_step(&ctl, 3400, &in, &out), CTL_OK);
    assert_int_equal(out.j[0].cmd, c0 + prm.joint[0].rate_limit);
    assert_true((out.j[0].flags & CTL_OF_RATE) != 0u);
    /* a move in the tick of a reconfiguration starts at the held target */
    prm.joint[0].pd.kp = q(5.0, 16);
    assert_int_equal(ctl_reconfigure(&ctl, &prm, 3401), CTL_OK);
    assert_int_equal(ctl_move(&ctl, 0, q(0.3, 27), 100, CTL_PROFILE_QUINTIC, 3401), CTL_OK);
    assert_int_equal(ctl_step(&ctl, 3401, &in, &out), CTL_OK);
    assert_true(abs(out.j[0].theta_ref - q(0.25, 27)) < q(1e-6, 27));
    /* a mode the new parameters do not offer: HOLD at the reference */
    prm.joint[1].slew_enabled = false;
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_SHAPED_FB, 3402), CTL_OK);
    assert_int_equal(ctl_step(&ctl, 3402, &in, &out), CTL_OK);
    assert_int_equal(ctl_reconfigure(&ctl, &prm, 3403), CTL_OK);
    assert_int_equal(ctl_mode(&ctl, 1), CTL_MODE_HOLD);
    assert_int_equal(ctl_step(&ctl, 3403, &in, &out), CTL_OK);
    assert_int_equal(out.j[1].theta_ref, ref1);
    /* one joint more: it starts IDLE and holds its measured angle once a mode is set */
    ctl_params_t one = prm;
    one.n_joints = 1;
    assert_int_equal(ctl_reconfigure(&ctl, &one, 3404), CTL_OK);
    assert_int_equal(ctl_step(&ctl, 3404, &in, &out), CTL_OK);
    assert_int_equal(ctl_reconfigure(&ctl, &prm, 3405), CTL_OK);
    assert_int_equal(ctl_mode(&ctl, 1), CTL_MODE_IDLE);
    assert_int_equal(ctl_set_mode(&ctl, 1, CTL_MODE_HOLD, 3405), CTL_OK);
    assert_int_equal(ctl_step(&ctl, 3405, &in, &out), CTL_OK);
    assert_int_equal(out.j[1].theta_ref, q(0.1, 27));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_refused_configurations),
        cmocka_unit_test(test_mode_availability),
        cmocka_unit_test(test_idle_outputs_zero_and_follows),
        cmocka_unit_test(test_pd_move_reaches_target),
        cmocka_unit_test(test_saturation_and_rate_limit),
        cmocka_unit_test(test_bumpless_mode_change),
        cmocka_unit_test(test_new_move_while_moving_and_stop),
        cmocka_unit_test(test_composite_switch_at_T),
        cmocka_unit_test(test_shaped_fb_and_shaped_torque),
        cmocka_unit_test(test_inversion_modes),
        cmocka_unit_test(test_invalid_angle_gives_zero),
        cmocka_unit_test(test_rest_no_limit_cycle),
        cmocka_unit_test(test_every_mode_transition),
        cmocka_unit_test(test_observer_in_the_loop),
        cmocka_unit_test(test_reconfigure_holds),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
