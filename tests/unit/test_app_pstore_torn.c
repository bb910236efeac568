/*
 * test_app_pstore_torn.c - the two-record scheme (pstore.c) under the resets a flash
 * target sees: a write torn after any byte, an erase torn after any byte, a bit flipped
 * in the newest record. The node must boot with the complete previous or the complete
 * new parameter set, never a mix and never the defaults once a save has completed.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "fake_hal.h"
#include "node.h"

static node_t node_t1;
static int32_t vals[3][PRM_COUNT];

/* generation g: ctl.move_ms.j1..j3 and sup.miss_limit changed from the defaults */
static void make_set(int32_t *v, int32_t g)
{
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        v[i] = prm_table[i].def;
    }
    v[PRM_CTL_MOVE_MS_J1] = 100 + g;
    v[PRM_CTL_MOVE_MS_J2] = 200 + g;
    v[PRM_CTL_MOVE_MS_J3] = 300 + g;
    v[PRM_SUP_MISS_LIMIT] = 4 + g;
}

static int boot_generation(void)
{
    node_init(&node_t1, 1);
    assert_int_equal(node_faults(&node_t1) & (SUP_F_STORAGE | SUP_F_PARAM_LOAD), 0);
    for (int g = 0; g < 3; g++) {
        bool same = true;
        for (unsigned i = 0; i < PRM_COUNT; i++) {
            if ((prm_table[i].flags & PRM_F_LIVE) == 0u && node_t1.par.value[i] != vals[g][i]) {
                same = false;
            }
        }
        if (same) {
            return g;
        }
    }
    return -1;  /* a mix or the defaults */
}

/* slot 0 and 1 hold generation 0 (seq 1) and 1 (seq 2); the next save targets slot 0 */
static void two_saves(void)
{
    fake_hal_reset();
    static uint8_t rec[PST_RECORD_BYTES];
    for (int g = 0; g < 3; g++) {
        make_set(vals[g], g + 1);
    }
    pst_encode(rec, 1, vals[0]);
    memcpy(fake_hal_record(0), rec, PST_RECORD_BYTES);
    pst_encode(rec, 2, vals[1]);
    memcpy(fake_hal_record(1), rec, PST_RECORD_BYTES);
}

static void test_torn_write_every_byte(void **state)
{
    (void)state;
    static uint8_t rec[PST_RECORD_BYTES];
    for (size_t cut = 0; cut <= PST_RECORD_BYTES; cut++) {
        two_saves();
        assert_int_equal(boot_generation(), 1);
        pst_encode(rec, 3, vals[2]);
        uint8_t *slot = fake_hal_record(0);
        memset(slot, 0xFF, FAKE_HAL_RECORD_BYTES);  /* the erase completed */
        memcpy(slot, rec, cut);                     /* the write stopped after `cut` bytes */
        int g = boot_generation();
        assert_int_equal(g, cut == PST_RECORD_BYTES ? 2 : 1);
        /* and the next save after that boot goes to the other slot than the one loaded */
        int32_t seq = 0;
        assert_int_equal(node_param(&node_t1, NODE_OP_SAVE, 0, 0, &seq), PAR_OK);
        assert_int_equal(boot_generation(), g);
    }
}

static void test_torn_erase_every_byte(void **state)
{
    (void)state;
    for (size_t cut = 0; cut <= PST_RECORD_BYTES; cut++) {
        two_saves();
        memset(fake_hal_record(0), 0xFF, cut);  /* erase of the older record stopped */
        assert_int_equal(boot_generation(), 1);
    }
}

static void test_bit_flip_in_newest_falls_back(void **state)
{
    (void)state;
    for (size_t bit = 0; bit < 8u * PST_RECORD_BYTES; bit += 7u) {
        two_saves();
        fake_hal_record(1)[bit / 8u] ^= (uint8_t)(1u << (bit % 8u));
        assert_int_equal(boot_generation(), 0);  /* previous complete set, not defaults */
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_torn_write_every_byte),
        cmocka_unit_test(test_torn_erase_every_byte),
        cmocka_unit_test(test_bit_flip_in_newest_falls_back),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
