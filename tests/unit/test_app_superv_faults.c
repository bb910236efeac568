/*
 * test_app_superv_faults.c - the specified fault reactions of the node's supervisor:
 * causes of bad ticks get their own fault bits (encoder jump, accelerometer rail/stuck),
 * a fault latches after exactly sup.miss_limit consecutive bad ticks and that tick's
 * command is already the safe state, single bad ticks hold the last sample and latch
 * nothing, E2E errors are counted and never acted on by themselves, following error and
 * id clash latch, the latch tick is recorded, and clear sticks only once the cause is gone.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <string.h>

#include "e2e.h"
#include "fake_hal.h"
#include "flexarm.h"
#include "node.h"
#include "test_frames.h"

static node_t nd;

static int setup(void **state)
{
    (void)state;
    fake_hal_reset();
    node_init(&nd, 1);
    return 0;
}

/* SIL path tick: both joints valid unless masked */
static void step(uint32_t k, int32_t enc0, int16_t acc0, uint32_t valid, node_outputs_t *out)
{
    node_inputs_t in;
    memset(&in, 0, sizeof in);
    in.encoder[0] = enc0;
    in.accel[0] = acc0;
    in.valid = valid;
    node_step(&nd, k, &in, out);
}

static void test_encoder_jump_latches_own_bit_after_limit(void **state)
{
    (void)state;
    node_outputs_t out;
    uint32_t limit = (uint32_t)par_get(&nd.par, PRM_SUP_MISS_LIMIT);
    assert_int_equal(limit, 3);
    for (uint32_t k = 0; k < 10; k++) {
        step(k, 100, 0, 3, &out);
    }
    /* one glitch: held, no fault */
    step(10, 100 + 1000000, 0, 3, &out);
    assert_int_equal(node_faults(&nd), 0);
    assert_int_equal(nd.in.encoder[0], 100);
    step(11, 101, 0, 3, &out);
    assert_int_equal(node_faults(&nd), 0);
    /* persistent jump from tick 20: latched at 20 + limit - 1, command safe that tick */
    for (uint32_t k = 12; k < 20; k++) {
        step(k, 101, 0, 3, &out);
    }
    for (uint32_t k = 20; k < 20 + limit; k++) {
        assert_int_equal(node_faults(&nd), 0);
        step(k, 101 + 5000000, 0, 3, &out);
    }
    assert_int_equal(node_faults(&nd), SUP_F_ENC_JUMP(0));
    assert_int_equal(nd.sup.latched_at[3], 20 + limit - 1);
    assert_true(out.flags & NODE_CMD_SAFE);
    assert_int_equal(out.dac[0], 0);
    assert_true(sup_safe_state(&nd.sup));
    /* clear acknowledges the new position (re-referenced): it stays clear */
    node_clear(&nd, 0xFFFF);
    for (uint32_t k = 30; k < 40; k++) {
        step(k, 101 + 5000000, 0, 3, &out);
    }
    assert_int_equal(node_faults(&nd), 0);
    assert_false(out.flags & NODE_CMD_SAFE);
}

static void test_accel_rail_latches_and_clear_needs_cause_gone(void **state)
{
    (void)state;
    node_outputs_t out;
    for (uint32_t k = 0; k < 5; k++) {
        step(k, 0, 100, 3, &out);
    }
    step(5, 0, 32767, 3, &out);
    step(6, 0, 100, 3, &out);
    assert_int_equal(node_faults(&nd), 0);
    assert_int_equal(nd.sup.bad_accel, 1);
    for (uint32_t k = 7; k < 10; k++) {
        step(k, 0, -32768, 3, &out);
    }
    assert_int_equal(node_faults(&nd), SUP_F_ACCEL(0));
    node_clear(&nd, 0xFFFF); /* cause still there: latches again within the limit */
    for (uint32_t k = 10; k < 13; k++) {
        step(k, 0, -32768, 3, &out);
    }
    assert_int_equal(node_faults(&nd), SUP_F_ACCEL(0));
    step(13, 0, 50, 3, &out); /* cause gone */
    node_clear(&nd, 0xFFFF);
    for (uint32_t k = 14; k < 30; k++) {
        step(k, 0, 50, 3, &out);
    }
    assert_int_equal(node_faults(&nd), 0);
}

static void test_stuck_accel_in_feedback_mode(void **state)
{
    (void)state;
    node_outputs_t out;
    assert_int_equal(node_set_mode(&nd, 0, CTL_MODE_FEEDBACK), PAR_OK); /* uses the accelerometer */
    step(0, 0, 10, 3, &out);
    assert_int_equal(node_move(&nd, 0, 1 << 24, 1000, 0), PAR_OK);
    uint32_t k = 1;
    while (node_faults(&nd) == 0 && k < 400) {
        step(k, 0, 10, 3, &out); /* the arm reports the same code tick after tick */
        k++;
    }
    assert_int_equal(node_faults(&nd), SUP_F_ACCEL(0));
    /* stuck from tick 1: bad from the sup.acc_stuck_ticks-th equal code on, latched 2 later */
    assert_int_equal(nd.sup.latched_at[11], (uint32_t)par_get(&nd.par, PRM_SUP_ACC_STUCK_TICKS) + 2u);
}

static void test_single_losses_hold_one_sample(void **state)
{
    (void)state;
    node_outputs_t out;
    for (uint32_t k = 0; k < 200; k++) {
        uint32_t valid = (k % 7 == 3) ? 2u : 3u; /* isolated losses of joint 0 */
        step(k, (int32_t)k * 2, 0, valid, &out); /* 0.35 rad in all: within the following limit */
        if (valid == 2u) {
            assert_int_equal(nd.in.encoder[0], ((int32_t)k - 1) * 2); /* previous sample held */
        } else {
            assert_int_equal(nd.in.encoder[0], (int32_t)k * 2);
        }
    }
    assert_int_equal(node_faults(&nd), 0);
}

static void test_loss_latches_within_limit_ticks(void **state)
{
    (void)state;
    static const int32_t enc[3] = {0, 0, 0};
    static const int16_t acc[3] = {0, 0, 0};
    for (uint32_t k = 0; k < 10; k++) {
        tf_tick(&nd, k, 3, enc, acc);
    }
    /* joint 1's frames get a bad CRC from tick 10: counted as E2E errors, act only as loss */
    for (uint32_t k = 10; k < 13; k++) {
        node_tick_begin(&nd, k);
        hal_can_frame_t a = tf_sensor(0, k, 0, 0, 0);
        hal_can_frame_t b = tf_sensor(1, k, 0, 0, 0);
        b.data[4] ^= 0x10;
        tf_deliver(&nd, &a);
        tf_deliver(&nd, &b);
        node_tick_end(&nd);
        tf_command_t c;
        assert_true(tf_last_command(&c));
        if (k < 12) {
            assert_int_equal(node_faults(&nd), 0);
            assert_false(c.flags & NODE_CMD_SAFE);
        } else {
            assert_int_equal(node_faults(&nd), SUP_F_SENSOR(1));
            assert_true(c.flags & NODE_CMD_SAFE); /* reaction in the latching tick */
        }
    }
    assert_int_equal(nd.e2e.bad_crc, 3);
    assert_int_equal(nd.sup.latched_at[1], 12);
}

static void test_impostor_ids_latch_id_clash(void **state)
{
    (void)state;
    static const int32_t enc[3] = {0, 0, 0};
    static const int16_t acc[3] = {0, 0, 0};
    tf_tick(&nd, 0, 3, enc, acc);
    hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = FLEXARM_COMMAND_FRAME_ID;
    f.len = FLEXARM_COMMAND_LENGTH;
    assert_true(fake_hal_rx_push(&f)); /* the filters let our own ids in */
    hal_can_frame_t g;
    while (hal_can_receive(&g) == 1) {
        node_on_frame(&nd, &g);
    }
    assert_int_equal(node_faults(&nd), SUP_F_ID_CLASH);
    assert_int_equal(nd.id_clash, 1);
    tf_tick(&nd, 1, 3, enc, acc);
    tf_command_t c;
    assert_true(tf_last_command(&c));
    assert_true(c.flags & NODE_CMD_SAFE);
}

static void test_following_error_latches(void **state)
{
    (void)state;
    node_outputs_t out;
    step(0, 0, 0, 3, &out);
    assert_int_equal(par_get(&nd.par, PRM_CTL_POS_MAX_J1) >= (1 << 27), 1);
    assert_int_equal(node_move(&nd, 0, 1 << 27, 50, 0), PAR_OK); /* 1 rad in 50 ms */
    uint32_t k = 1;
    while (node_faults(&nd) == 0 && k < 1000) {
        step(k, 0, (int16_t)(k & 0xFF), 3, &out); /* the joint never moves */
        k++;
    }
    assert_int_equal(node_faults(&nd), SUP_F_FOLLOW);
    assert_true(out.flags & NODE_CMD_SAFE);
    /* reference rate-limited by the controller */
    assert_true(k > (uint32_t)par_get(&nd.par, PRM_SUP_FOLLOW_TICKS) && k < 600u);
}

static void test_encoder_wrap_is_not_a_jump(void **state)
{
    (void)state;
    node_outputs_t out;
    int32_t enc = INT32_MAX - 200;
    par_put(&nd.par, PRM_CONV_ENC_OFFSET_J1, INT32_MAX); /* angle 0 at the wrap */
    for (uint32_t k = 0; k < 100; k++) {
        step(k, enc, 0, 3, &out);
        enc = (int32_t)((uint32_t)enc + 5u); /* the counter wraps int32 on the way */
    }
    assert_true(enc < 0);
    assert_int_equal(node_faults(&nd), 0);
    assert_int_equal(nd.sup.bad_enc_jump, 0);
}

/* soak finding: two lost frames (N = 3) made the third frame an E2E counter error
 * (delta 3 > sup.max_delta_counter 2): a third bad tick, a latch below the limit */
static void test_loss_below_limit_never_latches(void **state)
{
    (void)state;
    static const int32_t enc[3] = {0, 0, 0};
    static const int16_t acc[3] = {0, 0, 0};
    for (uint32_t k = 0; k < 10; k++) {
        tf_tick(&nd, k, 3, enc, acc);
    }
    tf_tick(&nd, 10, 2, enc, acc); /* joint 0 lost twice */
    tf_tick(&nd, 11, 2, enc, acc);
    tf_tick(&nd, 12, 3, enc, acc);
    assert_int_equal(node_faults(&nd), 0);
    assert_int_equal(nd.e2e.n[E2E_LOST_SOME], 1);
    /* and N lost frames still latch */
    tf_tick(&nd, 13, 2, enc, acc);
    tf_tick(&nd, 14, 2, enc, acc);
    tf_tick(&nd, 15, 2, enc, acc);
    assert_int_equal(node_faults(&nd), SUP_F_SENSOR(0));
}

/* a write through the parameter service (range-checked as over CAN) */
static int set_param(unsigned idx, int32_t raw)
{
    int32_t res = 0;
    return node_param(&nd, NODE_OP_SET, prm_table[idx].id, raw, &res);
}

/* the limits are parameters (params.toml): each one moves its check's threshold */
static void test_limits_are_parameters(void **state)
{
    (void)state;
    node_outputs_t out;
    /* encoder: a step of exactly sup.enc_step_max is plausible, one count more is not */
    int32_t lim = par_get(&nd.par, PRM_SUP_ENC_STEP_MAX);
    assert_int_equal(lim, 56); /* params.toml derivation: ceil(4 x 13.751 counts/tick) */
    step(0, 0, 0, 3, &out);
    step(1, lim, 0, 3, &out);
    assert_int_equal(nd.in.encoder[0], lim);
    step(2, 2 * lim + 1, 0, 3, &out);
    assert_int_equal(nd.in.encoder[0], lim); /* refused, held */
    assert_int_equal(nd.sup.bad_enc_jump, 1);
    assert_int_equal(set_param(PRM_SUP_ENC_STEP_MAX, lim + 1), PAR_OK);
    step(3, 2 * lim + 1, 0, 3, &out);
    assert_int_equal(nd.in.encoder[0], 2 * lim + 1);
    /* accelerometer rail lowered to 30000: 29999 passes, -30000 is at the rail */
    assert_int_equal(set_param(PRM_SUP_ACC_RAIL, 30000), PAR_OK);
    step(4, 2 * lim + 1, 29999, 3, &out);
    assert_int_equal(nd.in.accel[0], 29999);
    step(5, 2 * lim + 1, -30000, 3, &out);
    assert_int_equal(nd.in.accel[0], 29999);
    assert_int_equal(nd.sup.bad_accel, 1);
    assert_int_equal(node_faults(&nd), 0);
    /* following error: 0.25 rad for 20 ticks latches 20 ticks after the error exceeds it */
    assert_int_equal(set_param(PRM_SUP_FOLLOW_MAX, 1 << 25), PAR_OK);
    assert_int_equal(set_param(PRM_SUP_FOLLOW_TICKS, 20), PAR_OK);
    assert_int_equal(node_move(&nd, 0, 1 << 27, 50, 0), PAR_OK);
    uint32_t k = 6;
    uint32_t over_at = 0;
    while (node_faults(&nd) == 0 && k < 1000) {
        step(k, 2 * lim + 1, (int16_t)(k & 0xFF), 3, &out); /* the joint never moves */
        const ctl_joint_out_t *o = nctl_out(&nd.ctl, 0);
        int64_t e = (int64_t)o->theta_ref - nd.angle_q27[0];
        if (over_at == 0 && e > (1 << 25)) {
            over_at = k;
        }
        k++;
    }
    assert_int_equal(node_faults(&nd), SUP_F_FOLLOW);
    assert_true(over_at > 0);
    assert_int_equal(k - 1u, over_at + 19u); /* the 20th tick beyond the limit latches */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_encoder_jump_latches_own_bit_after_limit, setup),
        cmocka_unit_test_setup(test_accel_rail_latches_and_clear_needs_cause_gone, setup),
        cmocka_unit_test_setup(test_stuck_accel_in_feedback_mode, setup),
        cmocka_unit_test_setup(test_single_losses_hold_one_sample, setup),
        cmocka_unit_test_setup(test_loss_latches_within_limit_ticks, setup),
        cmocka_unit_test_setup(test_impostor_ids_latch_id_clash, setup),
        cmocka_unit_test_setup(test_following_error_latches, setup),
        cmocka_unit_test_setup(test_encoder_wrap_is_not_a_jump, setup),
        cmocka_unit_test_setup(test_loss_below_limit_never_latches, setup),
        cmocka_unit_test_setup(test_limits_are_parameters, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
