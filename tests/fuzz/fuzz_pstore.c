/*
 * fuzz_pstore.c - libFuzzer target: the storage loader (pst_load through node_init, and
 * pst_decode) on arbitrary contents of the two records.
 *
 * Input: [ctl][record 0 bytes][record 1 bytes] (each PST_RECORD_BYTES, missing bytes
 * erased 0xFF). ctl bit 0 / bit 1: rewrite magic, schema CRC, count and the CRC-32 of
 * record 0 / 1 so that it passes the integrity checks and the fuzzer reaches the value
 * checks (record format 2 of pstore.h: PRM_STORED_COUNT values). Checked: the node boots;
 * its RAM values are in range and consistent; when the record was refused
 * (SUP_F_PARAM_LOAD) or none was valid, the values are the defaults, and with no valid
 * record the fault is raised exactly when a record was not erased (another format, torn);
 * when one was taken, it is the valid record with the newer sequence, value for value;
 * a save after boot goes to the other slot and a reboot loads it.
 */
#include <string.h>

#include "crc.h"
#include "fuzz_common.h"

static node_t fz_node;

static void fz_put32(uint8_t *b, uint32_t v)
{
    b[0] = (uint8_t)v;
    b[1] = (uint8_t)(v >> 8);
    b[2] = (uint8_t)(v >> 16);
    b[3] = (uint8_t)(v >> 24);
}

static void fz_fix(uint8_t *rec)
{
    fz_put32(rec, PST_MAGIC);
    fz_put32(rec + 4, PRM_SCHEMA_CRC);
    fz_put32(rec + 12, PRM_STORED_COUNT);
    fz_put32(rec + PST_RECORD_BYTES - 4, crc_32(rec, PST_RECORD_BYTES - 4));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static uint8_t rec[2][PST_RECORD_BYTES];
    static int32_t val[2][PRM_COUNT];
    if (size < 1u) {
        return 0;
    }
    uint8_t ctl = data[0];
    memset(rec, 0xFF, sizeof rec);
    size_t n = size - 1u;
    if (n > sizeof rec) {
        n = sizeof rec;
    }
    memcpy(&rec[0][0], data + 1, n);
    for (unsigned r = 0; r < 2u; r++) {
        if ((ctl >> r) & 1u) {
            fz_fix(rec[r]);
        }
    }
    fake_hal_reset();
    uint32_t seq[2] = {0, 0};
    bool ok[2];
    bool written = false;  /* some record holds other bytes than erased ones */
    for (unsigned r = 0; r < 2u; r++) {
        for (unsigned i = 0; i < PST_RECORD_BYTES; i++) {
            written = written || rec[r][i] != 0xFFu;
        }
    }
    for (unsigned r = 0; r < 2u; r++) {
        memcpy(fake_hal_record(r), rec[r], PST_RECORD_BYTES);
        for (unsigned i = 0; i < PRM_COUNT; i++) {
            val[r][i] = prm_table[i].def;
        }
        ok[r] = pst_decode(rec[r], &seq[r], val[r]) == PST_OK;
    }
    node_init(&fz_node, 1);
    fz_check_params(&fz_node);
    int want = -1;
    if (ok[0] && ok[1]) {
        want = (int32_t)(seq[1] - seq[0]) > 0 ? 1 : 0;
    } else if (ok[0] || ok[1]) {
        want = ok[0] ? 0 : 1;
    }
    bool refused = (node_faults(&fz_node) & SUP_F_PARAM_LOAD) != 0u;
    if (want < 0 || refused) {
        FZ_REQUIRE(!fz_node.saved_valid, "saved_valid without an accepted record");
        for (unsigned i = 0; i < PRM_COUNT; i++) {
            if ((prm_table[i].flags & PRM_F_LIVE) == 0u) {
                FZ_REQUIRE(fz_node.par.value[i] == prm_table[i].def, "not the defaults");
            }
        }
        FZ_REQUIRE(want >= 0 || refused == written, "PARAM_LOAD not raised exactly for a non-erased record");
    } else {
        FZ_REQUIRE(fz_node.pst.newest == want, "not the newest valid record");
        for (unsigned i = 0; i < PRM_COUNT; i++) {
            if ((prm_table[i].flags & PRM_F_LIVE) == 0u) {
                FZ_REQUIRE(fz_node.par.value[i] == val[want][i], "loaded value differs from the record");
            }
        }
    }
    /* save goes to the other slot and survives a reboot */
    int32_t result = 0;
    if (node_param(&fz_node, NODE_OP_SAVE, 0, 0, &result) == PAR_OK) {
        FZ_REQUIRE(want < 0 || fz_node.pst.newest != want, "save overwrote the newest record");
        int32_t expect = fz_node.par.value[PRM_CTL_MOVE_MS_J1];
        node_init(&fz_node, 1);
        FZ_REQUIRE(fz_node.saved_valid, "saved record not loaded");
        FZ_REQUIRE(fz_node.par.value[PRM_CTL_MOVE_MS_J1] == expect, "reboot after save");
    }
    return 0;
}
