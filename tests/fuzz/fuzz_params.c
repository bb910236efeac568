/*
 * fuzz_params.c - libFuzzer target: the parameter service (node_param: get, set, save,
 * load, defaults, get_saved/min/max/default, identify, unknown ops).
 *
 * Input: 8-byte records [op][id lo][id hi][value 0..3 (LE)][ctl]. op is used as sent
 * (unknown ops included); when ctl bit 0 is set the id is replaced by the id of table
 * entry (id lo % PRM_COUNT), so the fuzzer reaches real parameters often; ctl bit 1 runs
 * one tick with good sensor frames after the request (values in use); ctl bit 2 starts a
 * move first (IDLE-only parameters must answer BUSY); ctl bit 3 makes the next storage
 * write fail. Checked after every request: stored RAM values in range and consistent; a
 * refused SET changed nothing; GET answers the RAM value (of the table, or of a block word). At the end: a second node
 * booted from the same storage has exactly the values of the last successful save.
 */
#include <string.h>

#include "fuzz_common.h"
#include "test_frames.h"

static node_t fz_node;
static node_t fz_reboot;
static int32_t fz_before[PRM_COUNT];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_boot(&fz_node);
    uint32_t tick = 0;
    static const int32_t enc[3] = {0, 0, 0};
    static const int16_t acc[3] = {0, 0, 0};
    bool saved_ok = false;
    for (size_t off = 0; off + 8u <= size; off += 8u) {
        const uint8_t *r = data + off;
        uint8_t op = r[0];
        uint16_t id = (uint16_t)(r[1] | (r[2] << 8));
        int32_t value = (int32_t)((uint32_t)r[3] | ((uint32_t)r[4] << 8) | ((uint32_t)r[5] << 16) |
                                  ((uint32_t)r[6] << 24));
        uint8_t ctl = r[7];
        if (ctl & 1u) {
            id = prm_table[r[1] % PRM_COUNT].id;
        }
        if (ctl & 4u) {
            (void)node_move(&fz_node, 0, 0, 50, 0);
        }
        if (ctl & 8u) {
            fake_hal_storage_fail_write(1);
        }
        memcpy(fz_before, fz_node.par.value, sizeof fz_before);
        int32_t result = 0;
        int st = node_param(&fz_node, op, id, value, &result);
        FZ_REQUIRE(st >= PAR_OK && st <= PAR_ENOSAVED, "status code");
        fz_check_params(&fz_node);
        int idx = prm_find(id);
        if (op == NODE_OP_SET && st != PAR_OK) {
            for (unsigned i = 0; i < PRM_COUNT; i++) {
                if ((prm_table[i].flags & PRM_F_LIVE) == 0u) {
                    FZ_REQUIRE(fz_node.par.value[i] == fz_before[i], "refused SET changed a value");
                }
            }
        }
        if (op == NODE_OP_GET && st == PAR_OK && idx < 0) {
            /* a word of a RAM-only block outside the table (params.toml [block.*]) */
            FZ_REQUIRE(id >= PRM_BLOCK_CF_DESIGN_BASE && id < PRM_BLOCK_CF_DESIGN_BASE + PRM_BLOCK_CF_DESIGN_WORDS &&
                           result == fz_node.ctl.cf_words[id - PRM_BLOCK_CF_DESIGN_BASE],
                       "GET answer (block word)");
        } else if (op == NODE_OP_GET && st == PAR_OK) {
            FZ_REQUIRE(result == fz_node.par.value[idx], "GET answer");
        }
        if (op == NODE_OP_SAVE && st == PAR_OK) {
            saved_ok = true;
        }
        fake_hal_storage_fail_write(0);
        if (ctl & 2u) {
            tf_tick(&fz_node, tick++, 0x3u, enc, acc);
            fz_check_command(&fz_node);
            fake_hal_tx_clear();
        }
    }
    /* what a reboot finds: the last good save, exactly, or defaults if none */
    if (saved_ok) { /* (without a save the storage is erased: boot = fz_boot's node) */
        node_init(&fz_reboot, 1);
        fz_check_params(&fz_reboot);
        FZ_REQUIRE(fz_reboot.saved_valid, "saved record not found after reboot");
        for (unsigned i = 0; i < PRM_COUNT; i++) {
            if ((prm_table[i].flags & PRM_F_LIVE) == 0u) {
                FZ_REQUIRE(fz_reboot.par.value[i] == fz_node.saved[i], "reboot value != saved value");
            }
        }
    }
    return 0;
}
