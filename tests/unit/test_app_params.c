/* Parameter RAM store checks and the two-record saved store. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <string.h>

#include "crc.h"
#include "fake_hal.h"
#include "node_ctl.h"
#include "params.h"
#include "pstore.h"

static int setup(void **state)
{
    (void)state;
    fake_hal_reset();
    return 0;
}

static void test_defaults_in_range_and_consistent(void **state)
{
    (void)state;
    par_t p;
    par_defaults(&p);
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        assert_true(par_in_range(i, p.value[i]));
        if (i > 0) {
            assert_true(prm_table[i - 1].id < prm_table[i].id); /* sorted for prm_find */
        }
        assert_int_equal(prm_find(prm_table[i].id), (int)i);
    }
    assert_true(par_consistent(p.value));
    assert_int_equal(prm_find(0x7777), -1);
    assert_int_equal(par_get(&p, PRM_SUP_MISS_LIMIT), 3);
}

static void test_write_status_codes(void **state)
{
    (void)state;
    par_t p;
    par_defaults(&p);
    unsigned idx = 99;
    assert_int_equal(par_write(&p, 0x7777, 1, false, &idx), PAR_EUNKNOWN);
    assert_int_equal(par_write(&p, PRM_ID_DIAG_TICKS, 5, false, NULL), PAR_ERO);
    assert_int_equal(par_write(&p, PRM_ID_SUP_MISS_LIMIT, 0, false, NULL), PAR_ERANGE);
    assert_int_equal(par_write(&p, PRM_ID_SUP_MISS_LIMIT, 101, false, NULL), PAR_ERANGE);
    assert_int_equal(par_get(&p, PRM_SUP_MISS_LIMIT), 3);
    assert_int_equal(par_write(&p, PRM_ID_SUP_MISS_LIMIT, 7, false, &idx), PAR_OK);
    assert_int_equal(idx, PRM_SUP_MISS_LIMIT);
    assert_int_equal(par_get(&p, PRM_SUP_MISS_LIMIT), 7);
    /* idle-only parameter while busy */
    assert_int_equal(par_write(&p, PRM_ID_NODE_JOINTS, 3, true, NULL), PAR_EBUSY);
    assert_int_equal(par_get(&p, PRM_NODE_JOINTS), 2);
    assert_int_equal(par_write(&p, PRM_ID_NODE_JOINTS, 3, false, NULL), PAR_OK);
    /* unsigned compare for u32 entries: -1 is 0xFFFFFFFF, above max */
    assert_int_equal(par_write(&p, PRM_ID_NODE_HB_PERIOD_MS, -1, false, NULL), PAR_ERANGE);
    /* consistency: pretrigger must stay below length; refused write changes nothing */
    assert_int_equal(par_write(&p, PRM_ID_TRACE_PRETRIGGER, 2000, false, NULL), PAR_ERANGE);
    assert_int_equal(par_get(&p, PRM_TRACE_PRETRIGGER), 100);
    assert_int_equal(par_write(&p, PRM_ID_FILTER_ORDER, 7, false, NULL), PAR_ERANGE);
    assert_int_equal(par_get(&p, PRM_FILTER_ORDER), 8);
}

static void test_record_roundtrip_and_corruption(void **state)
{
    (void)state;
    par_t p;
    par_defaults(&p);
    p.value[PRM_CTL_KP_J2] = 12345;
    p.value[PRM_DIAG_TICKS] = 999; /* live: not stored */
    static uint8_t buf[PST_RECORD_BYTES];
    pst_encode(buf, 7, p.value);
    int32_t v[PRM_COUNT];
    memset(v, 0, sizeof v);
    uint32_t seq = 0;
    assert_int_equal(pst_decode(buf, &seq, v), PST_OK);
    assert_int_equal(seq, 7);
    assert_int_equal(v[PRM_CTL_KP_J2], 12345);
    assert_int_equal(v[PRM_DIAG_TICKS], 0); /* untouched */
    for (size_t i = 0; i < PST_RECORD_BYTES; i += 37) {
        buf[i] ^= 0x10;
        assert_int_equal(pst_decode(buf, &seq, NULL), PST_ENONE);
        buf[i] ^= 0x10;
    }
    /* another schema: refused even with a correct record CRC */
    buf[4] ^= 1;
    uint32_t c = crc_32(buf, PST_RECORD_BYTES - 4);
    buf[PST_RECORD_BYTES - 4] = (uint8_t)c;
    buf[PST_RECORD_BYTES - 3] = (uint8_t)(c >> 8);
    buf[PST_RECORD_BYTES - 2] = (uint8_t)(c >> 16);
    buf[PST_RECORD_BYTES - 1] = (uint8_t)(c >> 24);
    assert_int_equal(pst_decode(buf, &seq, NULL), PST_ENONE);
    buf[4] ^= 1;
    c = crc_32(buf, PST_RECORD_BYTES - 4);
    buf[PST_RECORD_BYTES - 4] = (uint8_t)c;
    buf[PST_RECORD_BYTES - 3] = (uint8_t)(c >> 8);
    buf[PST_RECORD_BYTES - 2] = (uint8_t)(c >> 16);
    buf[PST_RECORD_BYTES - 1] = (uint8_t)(c >> 24);
    assert_int_equal(pst_decode(buf, &seq, NULL), PST_OK);
}


static void put32(uint8_t *b, uint32_t v)
{
    b[0] = (uint8_t)v;
    b[1] = (uint8_t)(v >> 8);
    b[2] = (uint8_t)(v >> 16);
    b[3] = (uint8_t)(v >> 24);
}

static uint32_t get32(const uint8_t *b)
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
}

/* Format 2: only the stored (not live) entries, in table order, and it fits the 1024 bytes
 * every port offers with room to spare. */
static void test_record_holds_the_stored_entries_only(void **state)
{
    (void)state;
    size_t live = 0;
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        live += (prm_table[i].flags & PRM_F_LIVE) ? 1u : 0u;
    }
    assert_int_equal(PRM_STORED_COUNT, PRM_COUNT - live);
    assert_int_equal(PST_RECORD_BYTES, 20u + 4u * PRM_STORED_COUNT);
    assert_true(PST_RECORD_BYTES <= 1024u);
    assert_true(20u + 4u * PRM_COUNT > 1024u);  /* the whole table would no longer fit */
    for (unsigned k = 1; k < PRM_STORED_COUNT; k++) {
        assert_true(prm_stored[k - 1] < prm_stored[k]);
    }
    par_t p;
    par_defaults(&p);
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        p.value[i] = (int32_t)(0x1000 + i);  /* not valid values: the layout only */
    }
    static uint8_t buf[PST_RECORD_BYTES];
    pst_encode(buf, 5, p.value);
    assert_int_equal(get32(buf), PST_MAGIC);
    assert_int_equal(get32(buf + 4), PRM_SCHEMA_CRC);
    assert_int_equal(get32(buf + 8), 5);
    assert_int_equal(get32(buf + 12), PRM_STORED_COUNT);
    for (unsigned k = 0; k < PRM_STORED_COUNT; k++) {
        assert_int_equal(get32(buf + 16 + 4 * k), 0x1000 + prm_stored[k]);
    }
    assert_int_equal(get32(buf + PST_RECORD_BYTES - 4), crc_32(buf, PST_RECORD_BYTES - 4));
}

/* A format-1 record (magic 'FXP1', every table entry) with a correct CRC, and bytes of no
 * format: refused, so the node starts from defaults (PST_EREFUSED: it says so); erased
 * storage is PST_ENONE; a refused record beside a valid one does not hide the valid one. */
static void test_old_format_and_foreign_records_refused(void **state)
{
    (void)state;
    par_t p;
    par_defaults(&p);
    static uint8_t buf[PST_RECORD_BYTES];
    pst_t ps;
    int32_t v[PRM_COUNT];
    uint32_t seq = 0;
    assert_int_equal(pst_load(&ps, v), PST_ENONE);
    /* format 1 as the previous firmware wrote it, cut to what fits this record */
    static uint8_t v1[20u + 4u * 246u];
    memset(v1, 0, sizeof v1);
    put32(v1, PST_MAGIC_V1);
    put32(v1 + 4, PRM_SCHEMA_CRC);
    put32(v1 + 8, 3);
    put32(v1 + 12, 246u);
    put32(v1 + sizeof v1 - 4, crc_32(v1, sizeof v1 - 4));
    assert_int_equal(pst_decode(v1, &seq, NULL), PST_ENONE);
    memcpy(fake_hal_record(0), v1, sizeof v1);
    assert_int_equal(pst_load(&ps, v), PST_EREFUSED);
    assert_int_equal(ps.newest, -1);
    /* the format-2 layout with the format-1 count, CRC fixed: refused too */
    pst_encode(buf, 4, p.value);
    put32(buf + 12, PRM_COUNT);
    put32(buf + PST_RECORD_BYTES - 4, crc_32(buf, PST_RECORD_BYTES - 4));
    assert_int_equal(pst_decode(buf, &seq, NULL), PST_ENONE);
    /* noise */
    fake_hal_reset();
    for (size_t i = 0; i < PST_RECORD_BYTES; i++) {
        fake_hal_record(1)[i] = (uint8_t)(i * 151u + 7u);
    }
    assert_int_equal(pst_load(&ps, v), PST_EREFUSED);
    /* one byte written into an erased record (a torn first write) */
    fake_hal_reset();
    fake_hal_record(0)[0] = 0x46;
    assert_int_equal(pst_load(&ps, v), PST_EREFUSED);
    /* a valid record in the other slot wins */
    pst_encode(buf, 9, p.value);
    memcpy(fake_hal_record(1), buf, PST_RECORD_BYTES);
    assert_int_equal(pst_load(&ps, v), PST_OK);
    assert_int_equal(ps.newest, 1);
    assert_int_equal(ps.seq, 9);
}

static void test_save_alternates_and_load_newest(void **state)
{
    (void)state;
    pst_t ps;
    int32_t v[PRM_COUNT];
    par_t p;
    par_defaults(&p);
    assert_int_equal(pst_load(&ps, v), PST_ENONE); /* erased storage */
    assert_int_equal(ps.seq, 0);
    p.value[PRM_CTL_KP_J1] = 111;
    assert_int_equal(pst_save(&ps, p.value), PST_OK);
    assert_int_equal(ps.seq, 1);
    assert_int_equal(ps.newest, 0);
    p.value[PRM_CTL_KP_J1] = 222;
    assert_int_equal(pst_save(&ps, p.value), PST_OK);
    assert_int_equal(ps.newest, 1);
    p.value[PRM_CTL_KP_J1] = 333;
    assert_int_equal(pst_save(&ps, p.value), PST_OK);
    assert_int_equal(ps.newest, 0);
    assert_int_equal(ps.seq, 3);
    pst_t ps2;
    assert_int_equal(pst_load(&ps2, v), PST_OK);
    assert_int_equal(ps2.seq, 3);
    assert_int_equal(v[PRM_CTL_KP_J1], 333);
}

static void test_reset_during_save_keeps_previous(void **state)
{
    (void)state;
    pst_t ps;
    int32_t v[PRM_COUNT];
    par_t p;
    par_defaults(&p);
    (void)pst_load(&ps, v);
    p.value[PRM_CTL_KP_J1] = 111;
    assert_int_equal(pst_save(&ps, p.value), PST_OK);
    p.value[PRM_CTL_KP_J1] = 222;
    assert_int_equal(pst_save(&ps, p.value), PST_OK);
    /* third save dies halfway through programming record 0 */
    p.value[PRM_CTL_KP_J1] = 333;
    fake_hal_storage_fail_write(1);
    assert_int_equal(pst_save(&ps, p.value), PST_EIO);
    assert_int_equal(ps.seq, 2);
    pst_t after_reset;
    assert_int_equal(pst_load(&after_reset, v), PST_OK);
    assert_int_equal(after_reset.seq, 2);
    assert_int_equal(v[PRM_CTL_KP_J1], 222);
    /* the next save goes to the damaged record again and wins */
    assert_int_equal(pst_save(&after_reset, p.value), PST_OK);
    assert_int_equal(pst_load(&ps, v), PST_OK);
    assert_int_equal(v[PRM_CTL_KP_J1], 333);
    assert_int_equal(ps.seq, 3);
}

static void test_sequence_wrap_compare(void **state)
{
    (void)state;
    par_t p;
    par_defaults(&p);
    static uint8_t buf[PST_RECORD_BYTES];
    p.value[PRM_CTL_KP_J1] = 1;
    pst_encode(buf, 0xFFFFFFFFu, p.value);
    memcpy(fake_hal_record(0), buf, PST_RECORD_BYTES);
    p.value[PRM_CTL_KP_J1] = 2;
    pst_encode(buf, 1u, p.value); /* newer: 1 follows 0xFFFFFFFF (0 is skipped) */
    memcpy(fake_hal_record(1), buf, PST_RECORD_BYTES);
    pst_t ps;
    int32_t v[PRM_COUNT];
    assert_int_equal(pst_load(&ps, v), PST_OK);
    assert_int_equal(v[PRM_CTL_KP_J1], 2);
    assert_int_equal(ps.newest, 1);
}

/* A write of a parameter without PRM_F_RECONFIGURE does not reconfigure the controller
 * (node_param), so nothing the controller is configured from may lack the flag: a value
 * change of every writable, unflagged entry leaves the configuration built from the
 * table (ctl_params_t, joints, modes) exactly as it is with the defaults. */
static void test_reconfigure_flag_covers_controller_inputs(void **state)
{
    (void)state;
    static nctl_t base;
    static nctl_t changed;
    static par_t p;
    par_defaults(&p);
    nctl_init(&base);
    assert_int_equal(nctl_configure(&base, &p, 0), PAR_OK);
    unsigned unflagged = 0;
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        const prm_desc_t *d = &prm_table[i];
        if ((d->flags & (PRM_F_RECONFIGURE | PRM_F_RO | PRM_F_LIVE)) != 0u) {
            continue;
        }
        par_defaults(&p);
        p.value[i] = d->def != d->max ? d->max : d->min;
        if (!par_consistent(p.value)) {
            p.value[i] = d->def != d->min ? d->min : d->max;
        }
        assert_int_not_equal(p.value[i], d->def);
        assert_true(par_consistent(p.value));
        nctl_init(&changed);
        if (nctl_configure(&changed, &p, 0) != PAR_OK ||
            memcmp(&changed.cp, &base.cp, sizeof base.cp) != 0 || changed.joints != base.joints) {
            fail_msg("parameter 0x%04x changes the controller configuration but has no "
                     "PRM_F_RECONFIGURE", (unsigned)d->id);
        }
        for (unsigned j = 0; j < NCTL_JOINTS; j++) {
            assert_int_equal(nctl_mode(&changed, j), nctl_mode(&base, j));
        }
        unflagged++;
    }
    assert_true(unflagged > 0u);
    /* the controller's own settings carry the flag (a sample of each group) */
    static const unsigned flagged[] = {PRM_NODE_JOINTS, PRM_AMP_TYPE_J3, PRM_CTL_MODE_J1, PRM_CTL_KP_J2,
                                       PRM_CTL_VEL_FILTER_HZ_J3, PRM_SHAPER_F1_HZ, PRM_SHAPER_MODES_J3,
                                       PRM_FILTER_CUTOFF_HZ, PRM_INV_ENABLE, PRM_INV_PHI_ETA_M4};
    for (unsigned k = 0; k < sizeof flagged / sizeof flagged[0]; k++) {
        assert_true((prm_table[flagged[k]].flags & PRM_F_RECONFIGURE) != 0u);
    }
    /* and values the node applies itself do not (a write must not restart the laws) */
    static const unsigned node_side[] = {PRM_NODE_HB_PERIOD_MS, PRM_AMP_DAC_PER_UNIT_J1,
                                         PRM_CONV_ENC_OFFSET_J2, PRM_CTL_PROFILE_J1, PRM_CTL_MOVE_MS_J2,
                                         PRM_CTL_POS_MAX_J3, PRM_TRACE_LENGTH, PRM_SUP_MISS_LIMIT};
    for (unsigned k = 0; k < sizeof node_side / sizeof node_side[0]; k++) {
        assert_true((prm_table[node_side[k]].flags & PRM_F_RECONFIGURE) == 0u);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_defaults_in_range_and_consistent, setup),
        cmocka_unit_test_setup(test_write_status_codes, setup),
        cmocka_unit_test_setup(test_record_roundtrip_and_corruption, setup),
        cmocka_unit_test_setup(test_record_holds_the_stored_entries_only, setup),
        cmocka_unit_test_setup(test_old_format_and_foreign_records_refused, setup),
        cmocka_unit_test_setup(test_save_alternates_and_load_newest, setup),
        cmocka_unit_test_setup(test_reset_during_save_keeps_previous, setup),
        cmocka_unit_test_setup(test_sequence_wrap_compare, setup),
        cmocka_unit_test_setup(test_reconfigure_flag_covers_controller_inputs, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
