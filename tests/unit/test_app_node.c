/* The firmware node against the fake HAL: tick sequencing, deadlines, supervisor,
 * parameter service, bad frames, trace. */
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

static node_t node_a, node_b;
static const int32_t enc0[3] = {0, 0, 0};
static const int16_t acc0[3] = {0, 0, 0};

static int setup(void **state)
{
    (void)state;
    fake_hal_reset();
    node_init(&node_a, 1);
    return 0;
}

static int32_t diag(node_t *n, uint16_t id)
{
    int32_t v = -1;
    assert_int_equal(tf_param(n, NODE_OP_GET, id, 0, &v), PAR_OK);
    return v;
}

static void test_init_sets_filters(void **state)
{
    (void)state;
    /* sensors + 7 node requests (MOVE_AT_REQ too) + SYNC, COMMAND, HEARTBEAT (id clash)
     * + the NBS tracker */
    assert_int_equal(fake_hal_filter_count(), 12);
    hal_can_frame_t f = tf_sensor(1, 0, 0, 0, 0);
    assert_true(fake_hal_rx_push(&f));
    f = tf_aux(2, 0, 0, 0);
    assert_true(fake_hal_rx_push(&f));
    f = tf_tracker(0, 0, 0, 0, 0);
    assert_true(fake_hal_rx_push(&f));
    f.id = 0x700; /* heartbeat of another node: filtered out */
    assert_false(fake_hal_rx_push(&f));
    f.id = FLEXARM_PARAM_REQ_FRAME_ID + 1; /* node 2's request: not ours */
    assert_false(fake_hal_rx_push(&f));
    assert_int_equal(node_state(&node_a), NODE_STATE_BOOT);
}

static void test_tick_sequence_lockstep(void **state)
{
    (void)state;
    fake_hal_ticks(0, 20);
    for (uint32_t k = 0; k < 20; k++) {
        /* the plant answers SYNC(k): frames waiting when the node collects */
        hal_can_frame_t s0 = tf_sensor(0, k, (int32_t)k, 0, 0);
        hal_can_frame_t s1 = tf_sensor(1, k, (int32_t)(2 * k), 0, 0);
        fake_hal_rx_push(&s0);
        fake_hal_rx_push(&s1);
        size_t before = fake_hal_tx_count();
        assert_true(node_run_tick(&node_a));
        const hal_can_frame_t *sync = fake_hal_tx(before);
        const hal_can_frame_t *cmd = fake_hal_tx(before + 1);
        assert_non_null(cmd);
        assert_int_equal(sync->id, FLEXARM_SYNC_FRAME_ID);
        assert_int_equal(sync->len, 2);
        assert_int_equal(e2e_counter(sync->data), k % 15);
        assert_int_equal(e2e_crc(sync->id, sync->data, 2), sync->data[0]);
        assert_int_equal(cmd->id, FLEXARM_COMMAND_FRAME_ID);
        assert_int_equal(e2e_counter(cmd->data), k % 15);
        assert_int_equal(e2e_crc(cmd->id, cmd->data, 8), cmd->data[0]);
        size_t extra = fake_hal_tx_count() - before - 2;
        assert_int_equal(extra, k % 100 == 0 ? 1 : 0); /* heartbeat every 100 ticks */
    }
    assert_false(node_run_tick(&node_a)); /* port asked to stop */
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_TICKS), 20);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_DEADLINE_MISS), 0);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_E2E_OK), 40);
    assert_int_equal(node_a.in.encoder[1], 38);
    assert_int_equal(node_state(&node_a), NODE_STATE_OPERATIONAL);
}

static void test_heartbeat_content(void **state)
{
    (void)state;
    tf_tick(&node_a, 0, 3, enc0, acc0);
    const hal_can_frame_t *hb = fake_hal_tx_last(FLEXARM_HEARTBEAT_FRAME_ID);
    assert_non_null(hb);
    struct flexarm_heartbeat_t m;
    assert_int_equal(flexarm_heartbeat_unpack(&m, hb->data, hb->len), 0);
    assert_int_equal(m.state, NODE_STATE_OPERATIONAL);
    assert_int_equal(m.faults, 0);
    assert_int_equal(m.mode_j1, CTL_MODE_HOLD);
    /* node 3 uses id + 2 */
    fake_hal_reset();
    node_init(&node_b, 3);
    tf_tick(&node_b, 0, 3, enc0, acc0);
    assert_non_null(fake_hal_tx_last(FLEXARM_HEARTBEAT_FRAME_ID + 2));
    assert_null(fake_hal_tx_last(FLEXARM_HEARTBEAT_FRAME_ID));
}

/* node_start_safe (flexarm-fw --start-safe): a restarted node comes up with every joint
 * idle and zero commands, refuses moves until a CLEAR, then holds where the arm is. */
static void test_start_safe_idles_until_clear(void **state)
{
    (void)state;
    static const int32_t enc_at[3] = {1000, -500, 0};   /* the arm is not at the start pose */
    node_start_safe(&node_a);
    for (uint32_t k = 0; k < 3; k++) {
        tf_tick(&node_a, k, 3, enc_at, acc0);
    }
    assert_int_equal(node_faults(&node_a), SUP_F_RESTART);
    assert_int_equal(node_state(&node_a), NODE_STATE_FAULT);
    tf_command_t c;
    assert_true(tf_last_command(&c));
    assert_true((c.flags & NODE_CMD_SAFE) != 0u);
    assert_int_equal(c.dac[0], 0);
    assert_int_equal(c.dac[1], 0);
    assert_int_equal(nctl_mode(&node_a.ctl, 0), CTL_MODE_IDLE);
    assert_int_equal(nctl_mode(&node_a.ctl, 1), CTL_MODE_IDLE);
    assert_int_equal(node_move(&node_a, 0, 1 << 24, 10, 0), PAR_EBUSY);
    assert_int_equal(node_clear(&node_a, 0xFFFF), PAR_OK);
    assert_int_equal(node_faults(&node_a), 0);
    tf_tick(&node_a, 3, 3, enc_at, acc0);
    assert_int_equal(nctl_mode(&node_a.ctl, 0), CTL_MODE_HOLD);
    assert_int_equal(node_state(&node_a), NODE_STATE_OPERATIONAL);
    /* the hold reference is the measured angle: no command toward the start pose */
    assert_true(tf_last_command(&c));
    assert_int_equal(c.flags & NODE_CMD_SAFE, 0);
    assert_int_equal(c.dac[0], 0);
    assert_int_equal(c.dac[1], 0);
    assert_int_equal(node_move(&node_a, 0, 1 << 24, 10, 0), PAR_OK);
}

static void test_overrun_counted(void **state)
{
    (void)state;
    /* skipped ticks below sup.miss_limit (3): counted and reported, not a sensor loss */
    tf_tick(&node_a, 10, 3, enc0, acc0);
    tf_tick(&node_a, 11, 3, enc0, acc0);
    tf_tick(&node_a, 13, 3, enc0, acc0);  /* 1 skipped */
    tf_tick(&node_a, 16, 3, enc0, acc0);  /* 2 skipped */
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_OVERRUNS), 3);
    assert_int_equal(node_faults(&node_a), SUP_F_OVERRUN);
    assert_int_equal(node_state(&node_a), NODE_STATE_OPERATIONAL); /* reported, not safe */
    tf_command_t c;
    assert_true(tf_last_command(&c));
    assert_int_equal(c.flags, 0);
    assert_int_equal(node_clear(&node_a, SUP_F_OVERRUN), PAR_OK);
    assert_int_equal(node_faults(&node_a), 0);
}

static void test_lasting_overrun_is_sensor_loss(void **state)
{
    (void)state;
    tf_command_t c;
    /* 3 skipped ticks = sup.miss_limit ticks without a sample of any served joint: the
     * sensor-loss latch of both joints (node.joints = 2), safe from that tick's COMMAND on,
     * although the tick that follows the gap has its frames */
    tf_tick(&node_a, 20, 3, enc0, acc0);
    tf_tick(&node_a, 24, 3, enc0, acc0);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_OVERRUNS), 3);
    assert_int_equal(node_faults(&node_a), SUP_F_OVERRUN | SUP_F_SENSOR(0) | SUP_F_SENSOR(1));
    assert_true(tf_last_command(&c));
    assert_true((c.flags & NODE_CMD_SAFE) != 0u);
    /* a shorter gap that adds up with bad ticks before it latches as well: 2 bad, 1 skipped */
    fake_hal_reset();
    node_init(&node_a, 1);
    tf_tick(&node_a, 0, 3, enc0, acc0);
    tf_tick(&node_a, 1, 1, enc0, acc0);  /* joint 2 missing */
    tf_tick(&node_a, 2, 1, enc0, acc0);  /* joint 2 missing */
    assert_int_equal(node_faults(&node_a), 0);
    tf_tick(&node_a, 4, 3, enc0, acc0);  /* tick 3 skipped: joint 2's third bad tick */
    assert_int_equal(node_faults(&node_a), SUP_F_OVERRUN | SUP_F_SENSOR(1));
}

static void test_tick_timing_exported(void **state)
{
    (void)state;
    /* a port without deadlines (fake HAL default, as lockstep and SIL): zeros */
    for (uint16_t id = PRM_ID_DIAG_LATE_LT50US; id <= PRM_ID_DIAG_LATE_DEADLINE_MISS; id++) {
        assert_int_equal(diag(&node_a, id), 0);
    }
    hal_tick_timing_t t = {{900u, 50u, 7u, 3u, 1u, 2u}, 0xF0000000u, 4u};
    fake_hal_tick_timing_set(&t, HAL_OK);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_LATE_LT50US), 900);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_LATE_LT100US), 50);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_LATE_LT200US), 7);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_LATE_LT500US), 3);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_LATE_LT1000US), 1);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_LATE_OVERRUN), 2);
    assert_int_equal((uint32_t)diag(&node_a, PRM_ID_DIAG_LATE_MAX_US), 0xF0000000u);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_LATE_DEADLINE_MISS), 4);
    /* read-only, live, never in a saved record */
    int32_t v = 0;
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_DIAG_LATE_MAX_US, 1, &v), PAR_ERO);
    for (unsigned k = 0; k < PRM_STORED_COUNT; k++) {
        assert_int_equal(prm_table[prm_stored[k]].flags & PRM_F_LIVE, 0);
        assert_true(prm_stored[k] < PRM_DIAG_LATE_LT50US || prm_stored[k] > PRM_DIAG_LATE_DEADLINE_MISS);
    }
}

static void test_deadline_miss_and_fault_latch(void **state)
{
    (void)state;
    tf_command_t c;
    for (uint32_t k = 0; k < 5; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    /* joint 1 stops answering: misses counted, fault after sup.miss_limit = 3 ticks */
    tf_tick(&node_a, 5, 1, enc0, acc0);
    tf_tick(&node_a, 6, 1, enc0, acc0);
    assert_int_equal(node_faults(&node_a), 0);
    assert_true(tf_last_command(&c));
    assert_int_equal(c.flags & NODE_CMD_SAFE, 0);
    tf_tick(&node_a, 7, 1, enc0, acc0);
    assert_int_equal(node_faults(&node_a), SUP_F_SENSOR(1));
    assert_int_equal(node_state(&node_a), NODE_STATE_FAULT);
    assert_true(tf_last_command(&c));
    assert_int_equal(c.counter, 7);
    assert_true(c.crc_ok);
    assert_int_equal(c.flags & NODE_CMD_SAFE, NODE_CMD_SAFE);
    assert_int_equal(c.dac[0], 0);
    assert_int_equal(c.dac[1], 0);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_DEADLINE_MISS), 3);
    /* frames come back: the fault stays latched */
    for (uint32_t k = 8; k < 12; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    assert_int_equal(node_faults(&node_a), SUP_F_SENSOR(1));
    assert_true(tf_last_command(&c));
    assert_int_equal(c.flags & NODE_CMD_SAFE, NODE_CMD_SAFE);
    /* a move is refused while in the safe state */
    hal_can_frame_t mv = tf_move_req(&node_a, 0, 9, 1 << 26, 100);
    tf_deliver(&node_a, &mv);
    tf_cmd_rsp_t r;
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_EBUSY);
    assert_false(node_moving(&node_a));
    /* explicit clear */
    hal_can_frame_t cl = tf_clear_req(&node_a, 0xFFFF, 10);
    tf_deliver(&node_a, &cl);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.req, NODE_REQ_CLEAR);
    assert_int_equal(r.status, PAR_OK);
    assert_int_equal(r.seq, 10);
    assert_int_equal(r.value, 0);
    tf_tick(&node_a, 12, 3, enc0, acc0);
    assert_true(tf_last_command(&c));
    assert_int_equal(c.flags, 0);
    assert_int_equal(node_state(&node_a), NODE_STATE_OPERATIONAL);
}

static void test_safe_state_kind_per_joint(void **state)
{
    (void)state;
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SUP_SAFE_J2, 1, NULL), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SUP_MISS_LIMIT, 1, NULL), PAR_OK);
    tf_tick(&node_a, 0, 1, enc0, acc0); /* joint 1 missing once = fault at limit 1 */
    tf_command_t c;
    assert_true(tf_last_command(&c));
    /* joint 0 zero velocity (amplifier on, DAC 0), joint 1 zero torque (amplifier off) */
    assert_int_equal(c.flags, NODE_CMD_SAFE | NODE_CMD_DISABLE(1));
    assert_int_equal(c.dac[0], 0);
}

static void test_param_status_codes(void **state)
{
    (void)state;
    int32_t v = 0;
    assert_int_equal(tf_param(&node_a, NODE_OP_GET, 0x7777, 0, &v), PAR_EUNKNOWN);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, 0x7777, 1, &v), PAR_EUNKNOWN);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SUP_MISS_LIMIT, 1000, &v), PAR_ERANGE);
    assert_int_equal(v, 3); /* answered with the value kept */
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_DIAG_E2E_OK, 1, &v), PAR_ERO);
    assert_int_equal(tf_param(&node_a, 12, PRM_ID_SUP_MISS_LIMIT, 1, &v), PAR_EBADREQ);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET_SAVED, PRM_ID_SUP_MISS_LIMIT, 0, &v), PAR_ENOSAVED);
    assert_int_equal(tf_param(&node_a, NODE_OP_LOAD, 0, 0, &v), PAR_ENOSAVED);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET_MIN, PRM_ID_SUP_MISS_LIMIT, 0, &v), PAR_OK);
    assert_int_equal(v, 1);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET_MAX, PRM_ID_SUP_MISS_LIMIT, 0, &v), PAR_OK);
    assert_int_equal(v, 100);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET_DEFAULT, PRM_ID_SUP_MISS_LIMIT, 0, &v), PAR_OK);
    assert_int_equal(v, 3);
    assert_int_equal(tf_param(&node_a, NODE_OP_IDENTIFY, 0, 0, &v), PAR_OK);
    assert_int_equal((uint32_t)v, PRM_SCHEMA_CRC);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET, PRM_ID_NODE_SCHEMA_CRC, 0, &v), PAR_OK);
    assert_int_equal((uint32_t)v, PRM_SCHEMA_CRC);
    /* busy: an idle-only parameter, save, load and defaults while a joint moves */
    tf_tick(&node_a, 0, 3, enc0, acc0);
    hal_can_frame_t mv = tf_move_req(&node_a, 0, 1, 1 << 26, 500);
    tf_deliver(&node_a, &mv);
    assert_true(node_moving(&node_a));
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_AMP_TYPE_J1, 1, &v), PAR_EBUSY);
    assert_int_equal(tf_param(&node_a, NODE_OP_SAVE, 0, 0, &v), PAR_EBUSY);
    assert_int_equal(tf_param(&node_a, NODE_OP_DEFAULTS, 0, 0, &v), PAR_EBUSY);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_CTL_KP_J1, 655360, &v), PAR_EBUSY);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_NODE_HB_PERIOD_MS, 200, &v), PAR_OK);
    hal_can_frame_t md = tf_mode_req(&node_a, 0, 2, 0);
    tf_deliver(&node_a, &md);
    tf_cmd_rsp_t r;
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_EBUSY);
    /* storage error */
    hal_can_frame_t st = tf_stop_req(&node_a, 0x7, 3);
    tf_deliver(&node_a, &st);
    assert_false(node_moving(&node_a));
    fake_hal_storage_fail_erase(1);
    assert_int_equal(tf_param(&node_a, NODE_OP_SAVE, 0, 0, &v), PAR_ESTORAGE);
    assert_int_equal(node_faults(&node_a) & SUP_F_STORAGE, SUP_F_STORAGE);
    assert_int_equal(node_state(&node_a), NODE_STATE_OPERATIONAL); /* reported, not safe state */
    assert_true(diag(&node_a, PRM_ID_DIAG_BAD_REQUEST) >= 10);
}

static void test_ram_vs_saved_and_refused_write(void **state)
{
    (void)state;
    int32_t v = 0;
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_CTL_KP_J2, 5 << 16, &v), PAR_OK);
    assert_int_equal(v, 5 << 16);
    assert_int_equal(tf_param(&node_a, NODE_OP_SAVE, 0, 0, &v), PAR_OK);
    assert_int_equal(v, 1); /* record sequence */
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_CTL_KP_J2, 9 << 16, &v), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET, PRM_ID_CTL_KP_J2, 0, &v), PAR_OK);
    assert_int_equal(v, 9 << 16);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET_SAVED, PRM_ID_CTL_KP_J2, 0, &v), PAR_OK);
    assert_int_equal(v, 5 << 16);
    /* a refused write changes neither RAM nor storage */
    static uint8_t rec0[FAKE_HAL_RECORD_BYTES], rec1[FAKE_HAL_RECORD_BYTES];
    memcpy(rec0, fake_hal_record(0), sizeof rec0);
    memcpy(rec1, fake_hal_record(1), sizeof rec1);
    unsigned writes = fake_hal_storage_writes();
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_CTL_KP_J2, -1, &v), PAR_ERANGE);
    assert_int_equal(v, 9 << 16);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET, PRM_ID_CTL_KP_J2, 0, &v), PAR_OK);
    assert_int_equal(v, 9 << 16);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET_SAVED, PRM_ID_CTL_KP_J2, 0, &v), PAR_OK);
    assert_int_equal(v, 5 << 16);
    assert_memory_equal(rec0, fake_hal_record(0), sizeof rec0);
    assert_memory_equal(rec1, fake_hal_record(1), sizeof rec1);
    assert_int_equal(writes, fake_hal_storage_writes());
    /* load brings RAM back to the saved value; defaults to the table's */
    assert_int_equal(tf_param(&node_a, NODE_OP_LOAD, 0, 0, &v), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET, PRM_ID_CTL_KP_J2, 0, &v), PAR_OK);
    assert_int_equal(v, 5 << 16);
    assert_int_equal(tf_param(&node_a, NODE_OP_DEFAULTS, 0, 0, &v), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_GET, PRM_ID_CTL_KP_J2, 0, &v), PAR_OK);
    assert_int_equal(v, prm_table[PRM_CTL_KP_J2].def);
    /* a reboot starts from the saved record */
    node_init(&node_b, 1);
    assert_int_equal(par_get(&node_b.par, PRM_CTL_KP_J2), 5 << 16);
    assert_int_equal(node_faults(&node_b), 0);
}

static void test_saved_record_out_of_range_refused_at_boot(void **state)
{
    (void)state;
    par_t p;
    par_defaults(&p);
    p.value[PRM_SUP_MISS_LIMIT] = 5000; /* outside [1, 100] but a valid record */
    static uint8_t buf[PST_RECORD_BYTES];
    pst_encode(buf, 1, p.value);
    memcpy(fake_hal_record(0), buf, PST_RECORD_BYTES);
    node_init(&node_b, 1);
    assert_int_equal(par_get(&node_b.par, PRM_SUP_MISS_LIMIT), 3);
    assert_int_equal(node_faults(&node_b), SUP_F_PARAM_LOAD);
}

/* A record of the previous format (or of no format) is refused at boot: defaults, and the
 * param_load fault says so; an erased device boots from defaults without a fault. */
static void test_foreign_record_refused_at_boot(void **state)
{
    (void)state;
    node_init(&node_b, 1);
    assert_int_equal(node_faults(&node_b), 0);
    assert_false(node_b.saved_valid);
    par_t p;
    par_defaults(&p);
    p.value[PRM_SUP_MISS_LIMIT] = 7;
    static uint8_t buf[PST_RECORD_BYTES];
    pst_encode(buf, 1, p.value);
    buf[3] = (uint8_t)(PST_MAGIC_V1 >> 24);  /* 'FXP1' */
    memcpy(fake_hal_record(0), buf, PST_RECORD_BYTES);
    node_init(&node_b, 1);
    assert_int_equal(par_get(&node_b.par, PRM_SUP_MISS_LIMIT), 3);
    assert_int_equal(node_faults(&node_b), SUP_F_PARAM_LOAD);
    assert_false(node_b.saved_valid);
    int32_t v = 0;
    assert_int_equal(tf_param(&node_b, NODE_OP_LOAD, 0, 0, &v), PAR_ENOSAVED);
    assert_false(sup_safe_state(&node_b.sup));  /* reported only */
}

static void test_bad_frames_counted_and_harmless(void **state)
{
    (void)state;
    /* node_b gets only good frames, node_a the same good frames plus bad ones */
    node_init(&node_b, 1);
    for (uint32_t k = 0; k < 30; k++) {
        int32_t enc[3] = {(int32_t)(k * 10), (int32_t)(k * 5), 0};
        int16_t acc[3] = {(int16_t)k, (int16_t)-k, 0};
        tf_tick(&node_b, k, 3, enc, acc);
        tf_command_t cb;
        assert_true(tf_last_command(&cb));

        node_tick_begin(&node_a, k);
        hal_can_frame_t bad;
        if (k == 3) {
            bad = tf_sensor(0, k, 99999, 0, 0);
            bad.len = 7; /* wrong length */
            tf_deliver(&node_a, &bad);
        }
        if (k == 4) {
            bad = tf_sensor(0, k, 99999, 0, 0);
            bad.data[3] ^= 0x40; /* bad CRC */
            tf_deliver(&node_a, &bad);
        }
        if (k == 5) {
            bad = tf_sensor(1, k - 1, 99999, 0, 0); /* stale counter (answer to SYNC(k-1)) */
            tf_deliver(&node_a, &bad);
        }
        if (k == 6) {
            bad.id = 0x555;
            bad.len = 8;
            fake_hal_rx_push_raw(&bad); /* unknown id past the filters */
            hal_can_frame_t g;
            while (hal_can_receive(&g) == 1) {
                node_on_frame(&node_a, &g);
            }
        }
        if (k == 7) {
            bad = tf_sensor(0, k, 5000000, 0, 0); /* implausible encoder jump */
            tf_deliver(&node_a, &bad);
        }
        if (k == 8) {
            bad = tf_sensor(0, k, 0, 0, 0x2); /* sensor node reports encoder error */
            tf_deliver(&node_a, &bad);
        }
        if (k == 9) {
            bad = tf_param_req(&node_a, NODE_OP_SET, 4, PRM_ID_CTL_KP_J1, 1);
            bad.len = 5; /* malformed request: answered bad request */
            tf_deliver(&node_a, &bad);
            tf_param_rsp_t pr;
            assert_true(tf_last_param_rsp(&node_a, &pr));
            assert_int_equal(pr.status, PAR_EBADREQ);
            assert_int_equal(pr.seq, 4);
        }
        hal_can_frame_t s0 = tf_sensor(0, k, enc[0], acc[0], 0);
        hal_can_frame_t s1 = tf_sensor(1, k, enc[1], acc[1], 0);
        tf_deliver(&node_a, &s0);
        tf_deliver(&node_a, &s1);
        if (k == 10) {
            tf_deliver(&node_a, &s0); /* duplicate: repeated */
        }
        node_tick_end(&node_a);
        tf_command_t ca;
        assert_true(tf_last_command(&ca));
        assert_int_equal(ca.dac[0], cb.dac[0]);
        assert_int_equal(ca.dac[1], cb.dac[1]);
        assert_int_equal(ca.flags, cb.flags);
    }
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_BAD_LENGTH), 2); /* sensor + request */
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_BAD_CRC), 1);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_UNKNOWN_ID), 1);
    /* wrong: length, crc, implausible jump, encoder error; repeated: the stale answer to
     * SYNC(4) and the duplicate at tick 10 */
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_E2E_WRONG), 4);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_E2E_REPEATED), 2);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_E2E_OK), 60);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_DEADLINE_MISS), 0);
    assert_int_equal(node_faults(&node_a), 0);
    assert_int_equal(par_get(&node_a.par, PRM_CTL_KP_J1), prm_table[PRM_CTL_KP_J1].def);
}

static void test_repeated_and_lost_some(void **state)
{
    (void)state;
    /* joint 0 missed SYNC 1: its next answer (counter 2) is lost-some, still used */
    tf_tick(&node_a, 0, 3, enc0, acc0);
    tf_tick(&node_a, 1, 2, enc0, acc0);
    tf_tick(&node_a, 2, 3, enc0, acc0);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_E2E_LOST_SOME), 1);
    assert_true((node_a.in.valid & 1u) != 0u);
    /* missed SYNC 3, 4 and 5: counter 6 jumps by 4 > sup.max_delta_counter = 2: wrong */
    tf_tick(&node_a, 3, 2, enc0, acc0);
    tf_tick(&node_a, 4, 2, enc0, acc0);
    tf_tick(&node_a, 5, 2, enc0, acc0);
    node_clear(&node_a, 0xFFFF);
    tf_tick(&node_a, 6, 3, enc0, acc0);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_E2E_WRONG), 1);
    assert_true((node_a.in.valid & 1u) == 0u);
    tf_tick(&node_a, 7, 3, enc0, acc0); /* resynchronised */
    assert_true((node_a.in.valid & 1u) != 0u);
    /* a repeat of the same counter after the tick closed: repeated, not used */
    hal_can_frame_t again = tf_sensor(1, 7, 0, 0, 0);
    node_tick_begin(&node_a, 8);
    tf_deliver(&node_a, &again);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_E2E_REPEATED), 1);
    assert_false(node_tick_complete(&node_a));
}

static void test_move_refusals(void **state)
{
    (void)state;
    tf_tick(&node_a, 0, 3, enc0, acc0);
    tf_cmd_rsp_t r;
    hal_can_frame_t f = tf_move_req(&node_a, 0, 1, 10 << 27, 100); /* 10 rad > pos_max */
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_ERANGE);
    f = tf_move_req(&node_a, 2, 2, 0, 100); /* joint 2 not served (node.joints = 2) */
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_EUNKNOWN);
    f = tf_mode_req(&node_a, 1, 3, 0);
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_OK);
    f = tf_move_req(&node_a, 1, 4, 1 << 26, 100); /* mode off */
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_EBUSY);
    assert_false(node_moving(&node_a));
    f = tf_mode_req(&node_a, 1, 6, CTL_MODE_INV_CL); /* needs the inversion model */
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_ERANGE);
    f = tf_mode_req(&node_a, 1, 5, 10); /* no such mode */
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_ERANGE);
}

static void test_move_drives_and_finishes(void **state)
{
    (void)state;
    tf_tick(&node_a, 0, 3, enc0, acc0);
    hal_can_frame_t f = tf_move_req(&node_a, 0, 1, 1 << 26, 100); /* 0.5 rad in 100 ms */
    tf_deliver(&node_a, &f);
    tf_cmd_rsp_t r;
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_OK);
    int min_dac = 32767;
    for (uint32_t k = 1; k <= 120; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0); /* arm does not move */
        tf_command_t c;
        assert_true(tf_last_command(&c));
        if (k > 5 && k < 100 && c.dac[0] < min_dac) {
            min_dac = c.dac[0];
        }
        assert_int_equal(c.dac[1], 0);
    }
    assert_true(min_dac > 0); /* pushing toward the target the whole move */
    assert_false(node_moving(&node_a));
    /* held at 0.5 rad: kp 20 * 0.5 rad = 10 rad/s = ctl.out_limit -> 32767 at 1 rad/s/V */
    assert_int_equal(node_a.out.dac[0], 32767);
    assert_int_equal(node_signal(&node_a, NODE_SIG_REFERENCE), 1 << 26);
}

static hal_can_frame_t move_at_req(const node_t *n, uint8_t mask, uint8_t seq, uint32_t start)
{
    struct flexarm_move_at_req_t m = {mask, seq, start};
    hal_can_frame_t f;
    f.id = node_can_id(n, FLEXARM_MOVE_AT_REQ_FRAME_ID);
    f.len = FLEXARM_MOVE_AT_REQ_LENGTH;
    for (unsigned i = 0; i < HAL_CAN_MAX_DLC; i++) {
        f.data[i] = 0;
    }
    (void)flexarm_move_at_req_pack(f.data, &m, sizeof f.data);
    return f;
}

static void test_move_at_tick_starts_staged_moves_together(void **state)
{
    (void)state;
    tf_tick(&node_a, 0, 3, enc0, acc0);
    tf_cmd_rsp_t r;
    hal_can_frame_t f = move_at_req(&node_a, 3, 9, 10);
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.req, NODE_REQ_MOVE_AT);
    assert_int_equal(r.status, PAR_OK);
    assert_int_equal(r.value, 10);
    f = tf_move_req(&node_a, 0, 1, 1 << 26, 100);
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_OK);
    f = tf_move_req(&node_a, 1, 2, -(1 << 25), 50);
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_OK);
    for (uint32_t k = 1; k < 10; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
        assert_false(node_moving(&node_a)); /* staged, not started */
    }
    tf_tick(&node_a, 10, 3, enc0, acc0);
    assert_true(nctl_moving(&node_a.ctl, 0) && nctl_moving(&node_a.ctl, 1)); /* both, at tick 10 */
    /* a start tick already stepped is refused with the earliest acceptable tick */
    f = move_at_req(&node_a, 1, 10, 10);
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_ELATE);
    assert_int_equal(r.value, 11);
    /* joint 2 is not served */
    f = move_at_req(&node_a, 4, 11, 100);
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_EUNKNOWN);
}

static void test_move_at_all_or_nothing(void **state)
{
    (void)state;
    tf_tick(&node_a, 0, 3, enc0, acc0);
    hal_can_frame_t f = move_at_req(&node_a, 3, 1, 5);
    tf_deliver(&node_a, &f);
    f = tf_move_req(&node_a, 0, 2, 1 << 26, 100); /* joint 1 never staged */
    tf_deliver(&node_a, &f);
    for (uint32_t k = 1; k <= 8; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    assert_false(node_moving(&node_a));
    assert_int_equal(node_a.at_dropped, 1);
    /* armed again, but no move staged before its tick */
    f = move_at_req(&node_a, 1, 3, 10);
    tf_deliver(&node_a, &f);
    for (uint32_t k = 9; k <= 11; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    assert_false(node_moving(&node_a)); /* armed joint without a move at tick 10: dropped */
}

static void test_conversions(void **state)
{
    (void)state;
    node_inputs_t in = {{7200, -2000, 0}, {1000, -32766, 0}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0}, 3};
    node_outputs_t out;
    node_step(&node_a, 0, &in, &out);
    /* 7200 counts of the 1800-line encoder = 2 pi rad; 2000 counts at 500 lines = 2 pi */
    /* bound: the Q32 scale is within 0.5 LSB, times |counts| / 2^5, plus 1 for the rounding */
    int32_t two_pi_q27 = 843314857; /* round(2 pi 2^27) */
    int32_t tol0 = 7200 / 64 + 1, tol1 = 2000 / 64 + 1;
    assert_true(node_a.angle_q27[0] - two_pi_q27 <= tol0 && two_pi_q27 - node_a.angle_q27[0] <= tol0);
    assert_true(node_a.angle_q27[1] + two_pi_q27 <= tol1 && -two_pi_q27 - node_a.angle_q27[1] <= tol1);
    /* 1000 ADC counts = 1000 * 5 g / 32767 = 1.4964 m/s^2 (Q24, parameter LSB 6e-8) */
    int32_t a = node_a.tip_acc_q24[0];
    assert_true(a > 25104800 && a < 25106800); /* exact: 25105791 */
    /* encoder wrap: crossing INT32_MAX -> INT32_MIN is a small step, for the conversion
     * and for the jump check (wrapping difference). The counter is re-based near
     * the wrap as a homing would do: CLEAR of the jump bit takes the next count as the
     * new reference. */
    par_put(&node_a.par, PRM_CONV_ENC_OFFSET_J1, INT32_MAX);
    assert_int_equal(node_clear(&node_a, SUP_F_ENC_JUMP(0)), PAR_OK);
    in.encoder[0] = INT32_MAX - 3;
    node_step(&node_a, 1, &in, &out);
    in.encoder[0] = INT32_MIN; /* 4 counts on, across the wrap */
    node_step(&node_a, 2, &in, &out);
    assert_int_equal(node_a.in.encoder[0], INT32_MIN); /* used, not refused as a jump */
    assert_int_equal(node_a.sup.bad_enc_jump, 0);
    assert_true(node_a.angle_q27[0] > 0 && node_a.angle_q27[0] < 200000);
}

static void test_trace_move_trigger_and_upload(void **state)
{
    (void)state;
    int32_t v;
    /* pretrigger must stay below length: shorten the pre-trigger first */
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_LENGTH, 40, NULL), PAR_ERANGE);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_PRETRIGGER, 10, NULL), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_LENGTH, 40, NULL), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_SIG0, NODE_SIG_TICK, NULL), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_SIG2, 0, NULL), PAR_OK);
    hal_can_frame_t f = tf_trace_req(&node_a, NODE_TRACE_ARM, 1, TRC_TRIG_MOVE);
    tf_deliver(&node_a, &f);
    tf_cmd_rsp_t r;
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_OK);
    assert_int_equal(r.value & 0xFF, TRC_ARMED);
    for (uint32_t k = 0; k < 20; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    assert_int_equal(trc_state(&node_a.trc), TRC_ARMED);
    f = tf_move_req(&node_a, 0, 2, 1 << 24, 50);
    tf_deliver(&node_a, &f);
    assert_int_equal(trc_state(&node_a.trc), TRC_TRIGGERED);
    for (uint32_t k = 20; k < 60; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    assert_int_equal(trc_state(&node_a.trc), TRC_DONE);
    assert_int_equal(trc_count(&node_a.trc), 40);
    /* 10 samples before the move (ticks 10..19), then from tick 20 */
    assert_int_equal(trc_get(&node_a.trc, 0, 0), 10);
    assert_int_equal(trc_get(&node_a.trc, 39, 0), 49);
    /* upload: 40 samples x 3 enabled channels, 4 frames per tick */
    fake_hal_tx_clear();
    f = tf_trace_req(&node_a, NODE_TRACE_UPLOAD, 3, 0);
    tf_deliver(&node_a, &f);
    assert_true(tf_last_cmd_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_OK);
    for (uint32_t k = 60; k < 100; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    uint16_t tid = node_can_id(&node_a, FLEXARM_TRACE_DATA_FRAME_ID);
    assert_int_equal(fake_hal_tx_count_id(tid), 120);
    size_t lasts = 0;
    int32_t expect_tick = 10;
    for (size_t i = 0; i < fake_hal_tx_count(); i++) {
        const hal_can_frame_t *t = fake_hal_tx(i);
        if (t->id != tid) {
            continue;
        }
        struct flexarm_trace_data_t m;
        assert_int_equal(flexarm_trace_data_unpack(&m, t->data, t->len), 0);
        assert_int_not_equal(m.channel, 2);
        if (m.channel == 0) {
            assert_int_equal(m.value, expect_tick);
            expect_tick++;
        }
        lasts += m.last;
        if (m.last) {
            assert_int_equal(m.sample, 39);
            assert_int_equal(m.channel, 3);
        }
    }
    assert_int_equal(lasts, 1);
    v = 0;
    (void)v;
}

/* TRACE_DATA frames sent since the last clear: count, and whether one had Last set;
 * checks each against the record index it carries (value of channel 0 = tick = index + base). */
static size_t tf_trace_frames(node_t *n, uint32_t first_index, int32_t base, size_t *lasts)
{
    uint16_t tid = node_can_id(n, FLEXARM_TRACE_DATA_FRAME_ID);
    size_t count = 0;
    uint32_t index = first_index;
    *lasts = 0;
    for (size_t i = 0; i < fake_hal_tx_count(); i++) {
        const hal_can_frame_t *t = fake_hal_tx(i);
        if (t->id != tid) {
            continue;
        }
        struct flexarm_trace_data_t m;
        assert_int_equal(flexarm_trace_data_unpack(&m, t->data, t->len), 0);
        assert_int_equal(m.channel, 0);
        assert_int_equal(m.sample, index & 0xFFFFu);     /* record index mod 2^16 on the wire */
        assert_int_equal(m.value, (int32_t)index + base);
        index++;
        count++;
        *lasts += m.last;
    }
    return count;
}

static void test_trace_stream_records_past_its_length_and_uploads_while_recording(void **state)
{
    (void)state;
    int32_t res;
    size_t lasts;
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_PRETRIGGER, 5, NULL), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_LENGTH, 16, NULL), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_SIG0, NODE_SIG_TICK, NULL), PAR_OK);
    for (uint16_t c = 1; c < 4u; c++) {
        assert_int_equal(tf_param(&node_a, NODE_OP_SET, (uint16_t)(PRM_ID_TRACE_SIG0 + c), 0, NULL), PAR_OK);
    }
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_STREAM, 1, NULL), PAR_OK);
    assert_int_equal(node_trace(&node_a, NODE_TRACE_ARM, 0, &res), PAR_OK);
    assert_true(trc_is_stream(&node_a.trc));
    for (uint32_t k = 0; k < 10; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    assert_int_equal(node_trace(&node_a, NODE_TRACE_TRIGGER, 0, &res), PAR_OK);  /* keeps ticks 5..9 */
    for (uint32_t k = 10; k < 50; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    /* 45 samples, 16 held: index i is tick i + 5; still recording */
    assert_int_equal(trc_state(&node_a.trc), TRC_TRIGGERED);
    assert_int_equal(trc_count(&node_a.trc), 45);
    assert_int_equal(trc_first(&node_a.trc), 29);
    assert_int_equal(trc_get(&node_a.trc, 44, 0), 49);
    assert_int_equal(trc_get(&node_a.trc, 29, 0), 34);
    assert_int_equal(trc_get(&node_a.trc, 28, 0), 0);
    /* an upload while it records: from a held sample to the count at the request */
    assert_int_equal(node_trace(&node_a, NODE_TRACE_UPLOAD, 28, &res), PAR_ERANGE);  /* overwritten */
    assert_int_equal(node_trace(&node_a, NODE_TRACE_UPLOAD, 45, &res), PAR_ERANGE);  /* nothing new */
    fake_hal_tx_clear();
    assert_int_equal(node_trace(&node_a, NODE_TRACE_UPLOAD, 40, &res), PAR_OK);
    assert_int_equal((uint32_t)res >> 8, 45);
    for (uint32_t k = 50; k < 53; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    assert_int_equal(tf_trace_frames(&node_a, 40, 5, &lasts), 5);   /* 40..44, Last on 44 */
    assert_int_equal(lasts, 1);
    /* a sample overwritten before it was sent ends the upload: no other value, no Last */
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_UPLOAD_PER_TICK, 1, NULL), PAR_OK);
    fake_hal_tx_clear();
    uint32_t oldest = trc_first(&node_a.trc);
    assert_int_equal(node_trace(&node_a, NODE_TRACE_UPLOAD, (uint16_t)oldest, &res), PAR_OK);
    tf_tick(&node_a, 53, 3, enc0, acc0);
    assert_int_equal(tf_trace_frames(&node_a, oldest, 5, &lasts), 0);
    assert_int_equal(lasts, 0);
    assert_false(node_a.uploading);
    /* past 2^16 samples the wire index wraps and the request's start is taken mod 2^16 */
    for (uint32_t k = 54; k < 70010; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
        if ((k & 1023u) == 0u) {
            fake_hal_tx_clear();
        }
    }
    assert_int_equal(trc_count(&node_a.trc), 70005);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_UPLOAD_PER_TICK, 4, NULL), PAR_OK);
    /* stopped (abort): complete, and what it holds can still be uploaded */
    assert_int_equal(node_trace(&node_a, NODE_TRACE_ABORT, 0, &res), PAR_OK);
    assert_int_equal(trc_state(&node_a.trc), TRC_DONE);
    fake_hal_tx_clear();
    assert_int_equal(node_trace(&node_a, NODE_TRACE_UPLOAD, (uint16_t)69995u, &res), PAR_OK);
    for (uint32_t k = 70010; k < 70014; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    assert_int_equal(tf_trace_frames(&node_a, 69995, 5, &lasts), 10);
    assert_int_equal(lasts, 1);
    assert_int_equal(trc_count(&node_a.trc), 70005);
}

/* One CAN-path tick with both joints' sensor frames and the given modal frames. */
static void tf_tick_modal(node_t *n, uint32_t k, unsigned modes, uint8_t status, bool *complete)
{
    node_tick_begin(n, k);
    for (unsigned j = 0; j < 2u; j++) {
        hal_can_frame_t f = tf_sensor(j, k, enc0[j], acc0[j], 0);
        tf_deliver(n, &f);
    }
    for (unsigned i = 0; i < modes; i++) {
        hal_can_frame_t f = tf_modal(i, k, (int32_t)(1000 * (i + 1) + k), -(int32_t)(10 * (i + 1) + k), status);
        tf_deliver(n, &f);
    }
    *complete = node_tick_complete(n);
    node_tick_end(n);
}

static void test_modal_frames_feed_joint_0_and_count_as_its_sample(void **state)
{
    (void)state;
    bool complete;
    /* not enabled: modal frames are ignored and not waited for */
    tf_tick_modal(&node_a, 0, 2, 0, &complete);
    assert_true(complete);
    assert_false(node_a.modal_sampled);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_INV_N_MODES, 2, NULL), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_NODE_MODAL_ENABLE, 1, NULL), PAR_OK);
    /* modes 0 and 1 read (inv.n_modes = 2); a mode-2 frame is ignored */
    tf_tick_modal(&node_a, 1, 3, 0, &complete);
    assert_true(complete);
    assert_true(node_a.modal_sampled);
    assert_true((node_a.in.valid & NODE_IN_MODAL) != 0u);
    assert_int_equal(node_a.in.modal_delta[0], 1001);
    assert_int_equal(node_a.in.modal_rate[1], -21);
    assert_int_equal(node_a.in.modal_delta[2], 0);
    uint32_t miss = node_a.deadline_miss;
    /* one mode missing: the tick waits for it; at the end joint 0's sample is bad and the
     * last modal state is held */
    tf_tick_modal(&node_a, 2, 1, 0, &complete);
    assert_false(complete);
    assert_int_equal(node_a.deadline_miss, miss + 1u);
    assert_true((node_a.in.valid & 1u) == 0u && (node_a.in.valid & 2u) != 0u);
    assert_int_equal(node_a.in.modal_delta[0], 1001);
    assert_int_equal(node_a.sup.miss[0], 1);
    /* a saturated value is refused as implausible: no wait, joint 0 bad, counted */
    uint32_t wrong = node_a.e2e.bad_value;
    tf_tick_modal(&node_a, 3, 2, 1, &complete);
    assert_true(complete);
    assert_true((node_a.in.valid & 1u) == 0u);
    assert_int_equal(node_a.e2e.bad_value, wrong + 2u);
    assert_int_equal(node_a.in.modal_delta[0], 1001);
    /* back to good frames */
    tf_tick_modal(&node_a, 4, 2, 0, &complete);
    assert_true(complete && (node_a.in.valid & 1u) != 0u);
    assert_int_equal(node_a.in.modal_delta[1], 2004);
    assert_int_equal(node_a.sup.miss[0], 0);
}

/* One CAN-path tick with both joints' sensor frames and, when `with`, a tracker frame. */
static void tf_tick_tracker(node_t *n, uint32_t k, bool with, uint8_t status, bool *complete)
{
    node_tick_begin(n, k);
    for (unsigned j = 0; j < 2u; j++) {
        hal_can_frame_t f = tf_sensor(j, k, enc0[j], acc0[j], 0);
        tf_deliver(n, &f);
    }
    *complete = node_tick_complete(n);
    if (with) {
        hal_can_frame_t f = tf_tracker(k, (int16_t)(100 + k), -200, 3000, status);
        tf_deliver(n, &f);
        *complete = node_tick_complete(n);
    }
    node_tick_end(n);
}

static void test_tracker_frame_to_the_controller_input(void **state)
{
    (void)state;
    bool complete;
    uint32_t unknown = node_a.unknown_id;
    /* not enabled: not read (counted unknown) and not waited for */
    tf_tick_tracker(&node_a, 0, true, 0, &complete);
    assert_true(complete);
    assert_int_equal(node_a.unknown_id, unknown + 1u);
    assert_true((node_a.in.valid & NODE_IN_TRACKER) == 0u);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_NODE_TRACKER_ENABLE, 1, NULL), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_CTL_PERIOD_TICKS, 2, NULL), PAR_OK);
    /* tick 2 (a multiple of ctl.period_ticks): the tick waits for the tracker, then has it */
    tf_tick_tracker(&node_a, 2, true, 0, &complete);
    assert_true(complete);
    assert_true((node_a.in.valid & NODE_IN_TRACKER) != 0u);
    assert_int_equal(node_a.in.tracker[0], 102);
    assert_int_equal(node_a.in.tracker[1], -200);
    assert_int_equal(node_a.in.tracker[2], 3000);
    /* tick 3: not expected, none sent: complete without it */
    tf_tick_tracker(&node_a, 3, false, 0, &complete);
    assert_true(complete);
    assert_true((node_a.in.valid & NODE_IN_TRACKER) == 0u);
    /* tick 4: a clipped reading is refused (value error), not waited for */
    uint32_t bad = node_a.e2e.bad_value;
    tf_tick_tracker(&node_a, 4, true, 1, &complete);
    assert_true(complete);
    assert_true((node_a.in.valid & NODE_IN_TRACKER) == 0u);
    assert_int_equal(node_a.e2e.bad_value, bad + 1u);
    /* tick 6 without the frame: the tick is not complete (it waits for it) */
    tf_tick_tracker(&node_a, 6, false, 0, &complete);
    assert_false(complete);
}

static void test_trace_fault_and_request_triggers(void **state)
{
    (void)state;
    int32_t res;
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_PRETRIGGER, 5, NULL), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_LENGTH, 20, NULL), PAR_OK);
    /* armed for faults only: a move does not trigger, a fault does */
    assert_int_equal(node_trace(&node_a, NODE_TRACE_ARM, TRC_TRIG_FAULT, &res), PAR_OK);
    tf_tick(&node_a, 0, 3, enc0, acc0);
    assert_int_equal(node_move(&node_a, 0, 1 << 24, 10, 0), PAR_OK);
    assert_int_equal(trc_state(&node_a.trc), TRC_ARMED);
    for (uint32_t k = 1; k < 4; k++) {
        tf_tick(&node_a, k, 3, enc0, acc0);
    }
    for (uint32_t k = 4; k < 7; k++) {
        tf_tick(&node_a, k, 1, enc0, acc0);
    }
    assert_int_equal(trc_state(&node_a.trc), TRC_TRIGGERED);
    assert_int_equal(node_a.trc.trig_source, TRC_TRIG_FAULT);
    assert_int_equal(node_a.trc.trig_tick, 6);
    /* upload before the record is complete: busy */
    assert_int_equal(node_trace(&node_a, NODE_TRACE_UPLOAD, 0, &res), PAR_EBUSY);
    /* request trigger */
    assert_int_equal(node_trace(&node_a, NODE_TRACE_ARM, 0, &res), PAR_OK);
    assert_int_equal(node_trace(&node_a, NODE_TRACE_TRIGGER, 0, &res), PAR_OK);
    assert_int_equal(trc_state(&node_a.trc), TRC_TRIGGERED);
    assert_int_equal(node_trace(&node_a, NODE_TRACE_TRIGGER, 0, &res), PAR_EBUSY);
    assert_int_equal(node_trace(&node_a, 77, 0, &res), PAR_EBADREQ);
    assert_int_equal(node_trace(&node_a, NODE_TRACE_ABORT, 0, &res), PAR_OK);
    assert_int_equal(trc_state(&node_a.trc), TRC_DONE);
}

static void test_controller_refusals_change_nothing(void **state)
{
    (void)state;
    int32_t v;
    tf_tick(&node_a, 0, 3, enc0, acc0);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_CTL_MODE_J1, CTL_MODE_COMPOSITE, &v), PAR_OK);
    assert_int_equal(nctl_mode(&node_a.ctl, 0), CTL_MODE_COMPOSITE);
    int32_t f1 = par_get(&node_a.par, PRM_SHAPER_F1_HZ);
    /* composite needs the shaper: switching it off is refused */
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SHAPER_F1_HZ, 0, &v), PAR_ERANGE);
    assert_int_equal(v, f1);
    assert_int_equal(nctl_mode(&node_a.ctl, 0), CTL_MODE_COMPOSITE);
    /* a shaper the core cannot build (16 impulses of 1.07 Hz and 2.33 Hz: > 4095 ticks) */
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SHAPER_IMPULSES, 16, &v), PAR_ERANGE);
    assert_int_equal(v, 2);
    assert_int_equal(node_a.ctl.cp.joint[0].slew.n_impulses, 2);
    /* mzv has its own impulse count: accepted with shaper.impulses = 2 (ignored) */
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SHAPER_TYPE, PRM_CHOICE_SHAPER_TYPE_MZV, &v), PAR_OK);
    assert_int_equal(node_a.ctl.cp.joint[0].slew.type, SHAPER_MZV);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SHAPER_TYPE, PRM_CHOICE_SHAPER_TYPE_NIMPULSE, &v), PAR_OK);
    /* 3-hump EI's published fit holds for zeta <= 0.2: refused at z1 = 0.25 */
    int32_t z1 = par_get(&node_a.par, PRM_SHAPER_Z1);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SHAPER_Z1, 268435456, &v), PAR_OK); /* 0.25 */
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SHAPER_TYPE, PRM_CHOICE_SHAPER_TYPE_3HUMP_EI, &v),
                     PAR_ERANGE);
    assert_int_equal(par_get(&node_a.par, PRM_SHAPER_TYPE), PRM_CHOICE_SHAPER_TYPE_NIMPULSE);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SHAPER_Z1, z1, &v), PAR_OK);
    /* three joints: the core controller serves two */
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_NODE_JOINTS, 3, &v), PAR_ERANGE);
    assert_int_equal(v, 2);
    /* move profile out of range */
    assert_int_equal(node_move(&node_a, 0, 0, 100, 9), PAR_ERANGE);
    assert_false(node_moving(&node_a));
}

static void test_tx_full_counted(void **state)
{
    (void)state;
    fake_hal_tx_fail(2);
    tf_tick(&node_a, 1, 3, enc0, acc0);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_TX_DROPPED), 2);
}

/* CAN_STATUS: the port's error state (fake HAL) encoded once per second at phase 500,
 * node-relative, flags derived from the state bits, counts saturated to the signals. */
static void test_can_status_frame(void **state)
{
    (void)state;
    hal_can_status_t st = {0};
    st.tx_errors = 130u;
    st.rx_errors = 7u;
    st.state = HAL_CAN_ST_WARNING | HAL_CAN_ST_PASSIVE;
    st.last_error = HAL_CAN_LEC_ACK;
    st.bus_off_count = 70000u;      /* > 16 bits: saturates */
    st.bus_off_recoveries = 3u;
    st.rx_overruns = 300u;          /* > 8 bits: saturates */
    fake_hal_can_status_set(&st, HAL_OK);
    tf_tick(&node_a, NODE_CAN_STATUS_PHASE - 1u, 3, enc0, acc0);
    assert_null(fake_hal_tx_last(FLEXARM_CAN_STATUS_FRAME_ID));
    assert_int_equal(fake_hal_can_status_calls(), 0);
    size_t hb_before = fake_hal_tx_count_id(FLEXARM_HEARTBEAT_FRAME_ID);
    tf_tick(&node_a, NODE_CAN_STATUS_PHASE, 3, enc0, acc0);
    assert_int_equal(fake_hal_tx_count_id(FLEXARM_HEARTBEAT_FRAME_ID), hb_before); /* not a heartbeat tick */
    const hal_can_frame_t *f = fake_hal_tx_last(FLEXARM_CAN_STATUS_FRAME_ID);
    assert_non_null(f);
    assert_int_equal(fake_hal_tx_count_id(FLEXARM_CAN_STATUS_FRAME_ID), 1);
    assert_int_equal(f->len, FLEXARM_CAN_STATUS_LENGTH);
    const uint8_t want[8] = {130u, 7u, 0x01u | 0x02u | (HAL_CAN_LEC_ACK << 4), 0xFFu, 0xFFu, 3u, 0u, 0xFFu};
    assert_memory_equal(f->data, want, 8);
    struct flexarm_can_status_t m;
    assert_int_equal(flexarm_can_status_unpack(&m, f->data, f->len), 0);
    assert_int_equal(m.tec, 130);
    assert_int_equal(m.rec, 7);
    assert_int_equal(m.error_warning, 1);
    assert_int_equal(m.error_passive, 1);
    assert_int_equal(m.bus_off, 0);
    assert_int_equal(m.last_error, HAL_CAN_LEC_ACK);
    assert_int_equal(m.bus_off_count, 65535);
    assert_int_equal(m.bus_off_recoveries, 3);
    assert_int_equal(m.rx_overruns, 255);
    /* not again until a period later; a port reporting bus off alone is also passive */
    st.state = HAL_CAN_ST_BUS_OFF;
    st.tx_errors = 255u;
    st.bus_off_count = 4u;
    st.rx_overruns = 0u;
    fake_hal_can_status_set(&st, HAL_OK);
    tf_tick(&node_a, NODE_CAN_STATUS_PHASE + 1u, 3, enc0, acc0);
    tf_tick(&node_a, NODE_CAN_STATUS_PHASE + NODE_CAN_STATUS_PERIOD - 1u, 3, enc0, acc0);
    assert_int_equal(fake_hal_tx_count_id(FLEXARM_CAN_STATUS_FRAME_ID), 1);
    tf_tick(&node_a, NODE_CAN_STATUS_PHASE + NODE_CAN_STATUS_PERIOD, 3, enc0, acc0);
    assert_int_equal(fake_hal_tx_count_id(FLEXARM_CAN_STATUS_FRAME_ID), 2);
    assert_int_equal(fake_hal_can_status_calls(), 2);
    f = fake_hal_tx_last(FLEXARM_CAN_STATUS_FRAME_ID);
    assert_int_equal(flexarm_can_status_unpack(&m, f->data, f->len), 0);
    assert_int_equal(m.tec, 255);
    assert_int_equal(m.bus_off, 1);
    assert_int_equal(m.error_passive, 1);
    assert_int_equal(m.bus_off_count, 4);
    assert_int_equal(m.rx_overruns, 0);
    /* a port that cannot read its controller (HAL_EIO, zeros) still sends the frame */
    fake_hal_reset();
    node_init(&node_b, 3);
    memset(&st, 0, sizeof st);
    fake_hal_can_status_set(&st, HAL_EIO);
    tf_tick(&node_b, NODE_CAN_STATUS_PHASE, 3, enc0, acc0);
    assert_null(fake_hal_tx_last(FLEXARM_CAN_STATUS_FRAME_ID));
    f = fake_hal_tx_last(FLEXARM_CAN_STATUS_FRAME_ID + 2);
    assert_non_null(f);
    const uint8_t zeros[8] = {0};
    assert_memory_equal(f->data, zeros, 8);
}

/* Who may change what: while a joint moves, every parameter that changes a limit, a
 * supervisor threshold or safe state, the amplifier or the sensor edge is refused with
 * PAR_EBUSY and left as it was, as save, load and defaults are; each refusal counts once in
 * diag.param_busy. Others (heartbeat period, trace) stay writable. At rest all are. */
static void test_idle_parameters_refused_while_moving_and_counted(void **state)
{
    (void)state;
    static const unsigned guarded[] = {
        PRM_NODE_JOINTS, PRM_NODE_DEADLINE_US, PRM_SUP_MISS_LIMIT, PRM_SUP_MAX_DELTA_COUNTER,
        PRM_SUP_ENC_STEP_MAX, PRM_SUP_SAFE_J1, PRM_SUP_SAFE_J2, PRM_SUP_SAFE_J3, PRM_SUP_ACC_RAIL,
        PRM_SUP_ACC_STUCK_TICKS, PRM_SUP_FOLLOW_MAX, PRM_SUP_FOLLOW_TICKS, PRM_AMP_TYPE_J1,
        PRM_AMP_TYPE_J2, PRM_AMP_TYPE_J3, PRM_AMP_DAC_PER_UNIT_J1, PRM_AMP_DAC_LIMIT_J1,
        PRM_AMP_DAC_LIMIT_J2, PRM_AMP_DAC_LIMIT_J3, PRM_CONV_ENC_RAD_PER_COUNT_J1,
        PRM_CONV_ENC_OFFSET_J1, PRM_CTL_OUT_LIMIT_J1, PRM_CTL_RATE_LIMIT_J1, PRM_CTL_POS_MIN_J1,
        PRM_CTL_POS_MIN_J2, PRM_CTL_POS_MIN_J3, PRM_CTL_POS_MAX_J1, PRM_CTL_POS_MAX_J2,
        PRM_CTL_POS_MAX_J3};
    const unsigned n_guarded = sizeof guarded / sizeof guarded[0];
    /* the table says so (params.toml idle = true), not an id range in the node */
    for (unsigned k = 0; k < n_guarded; k++) {
        assert_int_equal(prm_table[guarded[k]].flags & PRM_F_IDLE, PRM_F_IDLE);
    }
    for (unsigned i = PRM_SUP_MISS_LIMIT; i <= PRM_SUP_FOLLOW_TICKS; i++) {
        assert_int_equal(prm_table[i].flags & PRM_F_IDLE, PRM_F_IDLE); /* every sup.* entry */
    }
    int32_t v = 0;
    tf_tick(&node_a, 0, 3, enc0, acc0);
    hal_can_frame_t mv = tf_move_req(&node_a, 0, 1, 1 << 26, 500);
    tf_deliver(&node_a, &mv);
    assert_true(node_moving(&node_a));
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_PARAM_BUSY), 0);
    for (unsigned k = 0; k < n_guarded; k++) {
        const prm_desc_t *d = &prm_table[guarded[k]];
        int32_t before = par_get(&node_a.par, guarded[k]);
        int32_t other = before == d->max ? d->min : d->max;
        assert_int_equal(tf_param(&node_a, NODE_OP_SET, d->id, other, &v), PAR_EBUSY);
        assert_int_equal(v, before); /* answered with the value kept */
        assert_int_equal(par_get(&node_a.par, guarded[k]), before);
        assert_int_equal(diag(&node_a, PRM_ID_DIAG_PARAM_BUSY), (int32_t)(k + 1u));
    }
    assert_int_equal(tf_param(&node_a, NODE_OP_SAVE, 0, 0, &v), PAR_EBUSY);
    assert_int_equal(tf_param(&node_a, NODE_OP_LOAD, 0, 0, &v), PAR_EBUSY);
    assert_int_equal(tf_param(&node_a, NODE_OP_DEFAULTS, 0, 0, &v), PAR_EBUSY);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_PARAM_BUSY), (int32_t)(n_guarded + 3u));
    /* not guarded: the heartbeat period and the recorder; other refusals are not busy ones */
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_NODE_HB_PERIOD_MS, 250, &v), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_TRACE_DECIMATION, 2, &v), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_DIAG_TICKS, 1, &v), PAR_ERO);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_PARAM_BUSY), (int32_t)(n_guarded + 3u));
    /* over CAN: the PARAM_RSP carries status busy, the counter goes on */
    hal_can_frame_t f = tf_param_req(&node_a, NODE_OP_SET, 9, PRM_ID_SUP_MISS_LIMIT, 5);
    tf_deliver(&node_a, &f);
    tf_param_rsp_t r;
    assert_true(tf_last_param_rsp(&node_a, &r));
    assert_int_equal(r.status, PAR_EBUSY);
    assert_int_equal(r.seq, 9);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_PARAM_BUSY), (int32_t)(n_guarded + 4u));
    /* at rest: written */
    hal_can_frame_t st = tf_stop_req(&node_a, 0x7, 3);
    tf_deliver(&node_a, &st);
    assert_false(node_moving(&node_a));
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_SUP_MISS_LIMIT, 5, &v), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_CTL_POS_MAX_J1, 1 << 27, &v), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SET, PRM_ID_AMP_DAC_LIMIT_J2, 1000, &v), PAR_OK);
    assert_int_equal(tf_param(&node_a, NODE_OP_SAVE, 0, 0, &v), PAR_OK);
    assert_int_equal(diag(&node_a, PRM_ID_DIAG_PARAM_BUSY), (int32_t)(n_guarded + 4u));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_init_sets_filters, setup),
        cmocka_unit_test_setup(test_tick_sequence_lockstep, setup),
        cmocka_unit_test_setup(test_heartbeat_content, setup),
        cmocka_unit_test_setup(test_overrun_counted, setup),
        cmocka_unit_test_setup(test_lasting_overrun_is_sensor_loss, setup),
        cmocka_unit_test_setup(test_tick_timing_exported, setup),
        cmocka_unit_test_setup(test_deadline_miss_and_fault_latch, setup),
        cmocka_unit_test_setup(test_safe_state_kind_per_joint, setup),
        cmocka_unit_test_setup(test_param_status_codes, setup),
        cmocka_unit_test_setup(test_idle_parameters_refused_while_moving_and_counted, setup),
        cmocka_unit_test_setup(test_ram_vs_saved_and_refused_write, setup),
        cmocka_unit_test_setup(test_saved_record_out_of_range_refused_at_boot, setup),
        cmocka_unit_test_setup(test_foreign_record_refused_at_boot, setup),
        cmocka_unit_test_setup(test_bad_frames_counted_and_harmless, setup),
        cmocka_unit_test_setup(test_repeated_and_lost_some, setup),
        cmocka_unit_test_setup(test_move_refusals, setup),
        cmocka_unit_test_setup(test_move_drives_and_finishes, setup),
        cmocka_unit_test_setup(test_move_at_tick_starts_staged_moves_together, setup),
        cmocka_unit_test_setup(test_move_at_all_or_nothing, setup),
        cmocka_unit_test_setup(test_conversions, setup),
        cmocka_unit_test_setup(test_trace_move_trigger_and_upload, setup),
        cmocka_unit_test_setup(test_trace_fault_and_request_triggers, setup),
        cmocka_unit_test_setup(test_tracker_frame_to_the_controller_input, setup),
        cmocka_unit_test_setup(test_modal_frames_feed_joint_0_and_count_as_its_sample, setup),
        cmocka_unit_test_setup(test_trace_stream_records_past_its_length_and_uploads_while_recording, setup),
        cmocka_unit_test_setup(test_controller_refusals_change_nothing, setup),
        cmocka_unit_test_setup(test_tx_full_counted, setup),
        cmocka_unit_test_setup(test_can_status_frame, setup),
        cmocka_unit_test_setup(test_start_safe_idles_until_clear, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
