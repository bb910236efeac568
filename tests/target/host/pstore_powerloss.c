/*
 * Power loss during a parameter save, at every point: the node's two alternating
 * records (firmware/app/pstore.c) on storage that behaves like the STM32F446 port's
 * flash records (hal_stm32.c): an erase sets a whole record to 0xFF, a write programs
 * bytes in ascending order and can only clear bits. A reset is injected after each
 * possible number of storage steps (an erase step erases 1/8 of the record; a write
 * step programs one byte), leaving a half-erased record or a half-written byte
 * (a random subset of its bits cleared). After every reset the load must find the
 * record of the previous save or of the interrupted one: never none.
 * Prints "pstore-powerloss: N cuts ok" and exits 0, or the first failure and exits 1.
 * Built with -DPL_ONE_SLOT the storage maps both records onto one (a store without
 * alternation): the test must then fail, which shows it can.
 */
#include <setjmp.h>
#include <stdio.h>
#include <string.h>

#include "hal.h"
#include "pstore.h"

#define PL_RECORD 4096u
#define PL_ERASE_STEPS 8u

static uint8_t pl_store[HAL_STORAGE_RECORDS][PL_RECORD];
#ifdef PL_ONE_SLOT
#define PL_SLOT(r) 0u
#else
#define PL_SLOT(r) (r)
#endif
static long pl_budget = -1;          /* steps left before the power fails; < 0 = never */
static jmp_buf pl_reset;
static uint32_t pl_rng = 12345u;

static uint32_t pl_rand(void)
{
    pl_rng = pl_rng * 1664525u + 1013904223u;
    return pl_rng >> 8;
}

static void pl_step(void)
{
    if (pl_budget == 0) {
        longjmp(pl_reset, 1);
    }
    if (pl_budget > 0) {
        pl_budget--;
    }
}

size_t hal_storage_size(void) { return PL_RECORD; }

int hal_storage_read(uint32_t record, size_t offset, void *buf, size_t len)
{
    if (record >= HAL_STORAGE_RECORDS || offset + len > PL_RECORD) {
        return HAL_EINVAL;
    }
    memcpy(buf, &pl_store[PL_SLOT(record)][offset], len);
    return HAL_OK;
}

int hal_storage_erase(uint32_t record)
{
    if (record >= HAL_STORAGE_RECORDS) {
        return HAL_EINVAL;
    }
    record = PL_SLOT(record);
    for (uint32_t s = 0; s < PL_ERASE_STEPS; s++) {
        if (pl_budget == 0) {
            /* interrupted erase: the rest of the record keeps garbage */
            for (uint32_t i = s * (PL_RECORD / PL_ERASE_STEPS); i < PL_RECORD; i += 97u) {
                pl_store[record][i] = (uint8_t)pl_rand();
            }
        }
        pl_step();
        memset(&pl_store[record][s * (PL_RECORD / PL_ERASE_STEPS)], 0xFF, PL_RECORD / PL_ERASE_STEPS);
    }
    return HAL_OK;
}

int hal_storage_write(uint32_t record, size_t offset, const void *buf, size_t len)
{
    const uint8_t *src = buf;
    if (record >= HAL_STORAGE_RECORDS || offset + len > PL_RECORD) {
        return HAL_EINVAL;
    }
    record = PL_SLOT(record);
    for (size_t i = 0; i < len; i++) {
        if (pl_budget == 0) {
            pl_store[record][offset + i] &= (uint8_t)(src[i] | pl_rand());   /* half-programmed */
        }
        pl_step();
        pl_store[record][offset + i] &= src[i];
    }
    return HAL_OK;
}

/* unused by pstore; the app's other modules are not linked here */
int hal_can_set_filters(const hal_can_filter_t *f, size_t n) { (void)f; (void)n; return HAL_OK; }
int hal_can_send(const hal_can_frame_t *f) { (void)f; return HAL_OK; }
int hal_can_receive(hal_can_frame_t *f) { (void)f; return 0; }
int hal_can_wait(hal_can_frame_t *f) { (void)f; return 0; }
bool hal_tick_wait(uint32_t *t) { *t = 0; return false; }

static void pl_values(int32_t v[PRM_COUNT], int32_t tag)
{
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        v[i] = (prm_table[i].flags & PRM_F_LIVE) ? prm_table[i].def : tag * 1000 + (int32_t)i;
    }
}

static int pl_same(const int32_t a[PRM_COUNT], const int32_t b[PRM_COUNT])
{
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        if ((prm_table[i].flags & PRM_F_LIVE) == 0u && a[i] != b[i]) {
            return 0;
        }
    }
    return 1;
}

/* pst_save with the power failing after `cut` storage steps; 1 when it completed */
static int pl_try_save(pst_t *ps, const int32_t v[PRM_COUNT], long cut)
{
    if (setjmp(pl_reset) != 0) {
        pl_budget = -1;
        return 0;
    }
    pl_budget = cut;
    (void)pst_save(ps, v);
    pl_budget = -1;
    return 1;
}

int main(void)
{
    static int32_t v_old[PRM_COUNT], v_new[PRM_COUNT], got[PRM_COUNT];
    long cuts = 0;
    /* history before the cut: 0, 1 or 2 completed saves, so both alternation phases
     * (and the empty start) are covered */
    for (int history = 0; history <= 3; history++) {
        for (long cut = 0;; cut++) {
            pst_t ps = { 0, -1 };
            memset(pl_store, 0xFF, sizeof pl_store);
            pl_budget = -1;
            for (int h = 1; h <= history; h++) {
                pl_values(v_old, h);
                if (pst_save(&ps, v_old) != PST_OK) {
                    printf("pstore-powerloss: setup save failed\n");
                    return 1;
                }
            }
            pl_values(v_new, 100 + history);
            int finished = pl_try_save(&ps, v_new, cut);
            /* reboot: a fresh load */
            pst_t boot = { 0, -1 };
            int r = pst_load(&boot, got);
            if (history == 0) {
                if (r == PST_OK && !pl_same(got, v_new)) {
                    printf("pstore-powerloss: history 0 cut %ld: wrong record loaded\n", cut);
                    return 1;
                }
            } else if (r != PST_OK || (!pl_same(got, v_old) && !pl_same(got, v_new))) {
                printf("pstore-powerloss: history %d cut %ld: %s\n", history, cut,
                       r != PST_OK ? "no valid record after the reset" : "a record that was never saved");
                return 1;
            }
            if (finished && (r != PST_OK || !pl_same(got, v_new))) {
                printf("pstore-powerloss: history %d: completed save not loaded\n", history);
                return 1;
            }
            cuts++;
            if (finished) {
                break;
            }
        }
    }
    printf("pstore-powerloss: %ld cuts ok\n", cuts);
    return 0;
}
