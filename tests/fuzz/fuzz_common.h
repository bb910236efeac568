/*
 * fuzz_common.h - shared checks of the libFuzzer targets (tests/fuzz/fuzz_*.c).
 *
 * Each target drives the real app (firmware/app) on the in-memory fake HAL of the unit
 * tests and aborts (a libFuzzer "crash") when an invariant of the node breaks, on top
 * of what ASan/UBSan catch. The invariants are the node's defined answer to any input:
 *   - every stored (non-live) RAM parameter stays inside its [min, max] and the whole
 *     set stays consistent (par_consistent), whatever was sent;
 *   - every COMMAND frame has a good E2E CRC, DAC codes within +-amp.dac_limit, and
 *     zero DAC codes with the SAFE flag while a safe-state fault is latched.
 */
#ifndef FUZZ_COMMON_H
#define FUZZ_COMMON_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fake_hal.h"
#include "flexarm.h"
#include "node.h"

#define FZ_REQUIRE(cond, what)                                                     \
    do {                                                                           \
        if (!(cond)) {                                                             \
            fprintf(stderr, "fuzz invariant broken: %s (%s:%d)\n", what, __FILE__, \
                    __LINE__);                                                     \
            abort();                                                               \
        }                                                                          \
    } while (0)

/* A node as node_init leaves it on an erased device, fast: the first call boots one
 * (node_init designs the controller: slow), later calls copy that state (node_t holds no
 * pointers) and put the fake HAL back to erased storage, empty queues, no injected
 * failures (the acceptance filters stay as node_init set them). */
static inline void fz_boot(node_t *n)
{
    static node_t pristine;
    static bool have;
    if (!have) {
        fake_hal_reset();
        node_init(&pristine, 1);
        have = true;
    }
    memcpy(n, &pristine, sizeof *n);
    fake_hal_tx_clear();
    fake_hal_tx_fail(0);
    fake_hal_storage_fail_write(0);
    fake_hal_storage_fail_erase(0);
    hal_can_frame_t f;
    while (hal_can_receive(&f) == 1) {
    }
    for (uint32_t r = 0; r < HAL_STORAGE_RECORDS; r++) {
        memset(fake_hal_record(r), 0xFF, FAKE_HAL_RECORD_BYTES);
    }
}

static inline void fz_check_params(const node_t *n)
{
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        if ((prm_table[i].flags & PRM_F_LIVE) == 0u) {
            FZ_REQUIRE(par_in_range(i, n->par.value[i]), "RAM parameter outside its range");
        }
    }
    FZ_REQUIRE(par_consistent(n->par.value), "RAM parameter set inconsistent");
}

/* The newest COMMAND frame sent (if any) against the supervisor state. */
static inline void fz_check_command(const node_t *n)
{
    const hal_can_frame_t *f = fake_hal_tx_last(FLEXARM_COMMAND_FRAME_ID);
    if (f == NULL) {
        return;
    }
    FZ_REQUIRE(f->len == FLEXARM_COMMAND_LENGTH, "COMMAND length");
    FZ_REQUIRE(f->data[0] == e2e_crc(f->id, f->data, f->len), "COMMAND CRC");
    struct flexarm_command_t m;
    FZ_REQUIRE(flexarm_command_unpack(&m, f->data, f->len) == 0, "COMMAND unpack");
    int16_t dac[3] = {m.dac1, m.dac2, m.dac3};
    for (unsigned j = 0; j < 3u; j++) {
        int32_t lim = par_get(&n->par, PRM_AMP_DAC_LIMIT_J1 + j);
        FZ_REQUIRE(dac[j] <= lim && dac[j] >= -lim, "DAC code beyond amp.dac_limit");
        if (sup_safe_state(&n->sup)) {
            FZ_REQUIRE(dac[j] == 0, "non-zero DAC code in the safe state");
        }
    }
    if (sup_safe_state(&n->sup)) {
        FZ_REQUIRE((m.flags & NODE_CMD_SAFE) != 0u, "safe state without the SAFE flag");
    }
}

#endif /* FUZZ_COMMON_H */
