/*
 * hal_sil.c - the HAL of the in-process node (build/host/libflexarm_node.so): frames the
 * node sends are kept in a ring the host reads (sil_tx_*), frames the host passes in go
 * straight to node_on_frame (no filters needed), storage is RAM, there is no tick
 * source (the host calls node_step or node_tick_begin/end itself).
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "hal.h"
#include "node.h"

#define SIL_TX_MAX 4096u
#define SIL_RECORD_BYTES 1024u

static hal_can_frame_t sil_tx[SIL_TX_MAX];
static size_t sil_tx_head, sil_tx_n;
static uint8_t sil_store[HAL_STORAGE_RECORDS][SIL_RECORD_BYTES];
static bool sil_store_init;
static hal_can_status_t sil_can_st;       /* zeros: the in-process bus has no error states */
static hal_tick_timing_t sil_timing;      /* zeros: the host steps the ticks, no deadlines */
static int sil_timing_rc = HAL_ENODATA;

static void sil_store_check(void)
{
    if (!sil_store_init) {
        memset(sil_store, 0xFF, sizeof sil_store);
        sil_store_init = true;
    }
}

/* Frames sent by the node since the last sil_tx_pop, oldest first. */
size_t sil_tx_count(void) { return sil_tx_n; }

/* Take the oldest sent frame; returns 0 when there is none. */
int sil_tx_pop(hal_can_frame_t *f)
{
    if (sil_tx_n == 0u) {
        return 0;
    }
    *f = sil_tx[sil_tx_head];
    sil_tx_head = (sil_tx_head + 1u) % SIL_TX_MAX;
    sil_tx_n--;
    return 1;
}

void sil_tx_clear(void)
{
    sil_tx_head = 0;
    sil_tx_n = 0;
}

/* Erase both storage records (a fresh device). */
void sil_storage_erase_all(void)
{
    memset(sil_store, 0xFF, sizeof sil_store);
    sil_store_init = true;
}

/* Set what hal_can_status reports (tests drive the CAN_STATUS frame with it). */
void sil_can_status_set(const hal_can_status_t *st)
{
    sil_can_st = *st;
}

int hal_can_status(hal_can_status_t *st)
{
    *st = sil_can_st;
    return HAL_OK;
}

/* Set what hal_tick_timing reports (tests drive the diag.late_* parameters with it); rc
 * HAL_OK as a real-time port, HAL_ENODATA (the default, zeros) as a lockstep one. */
void sil_tick_timing_set(const hal_tick_timing_t *t, int rc)
{
    sil_timing = *t;
    sil_timing_rc = rc;
}

int hal_tick_timing(hal_tick_timing_t *t)
{
    *t = sil_timing;
    return sil_timing_rc;
}

int hal_can_set_filters(const hal_can_filter_t *filters, size_t count)
{
    (void)filters;
    return count <= HAL_CAN_MAX_FILTERS ? HAL_OK : HAL_EINVAL;
}

int hal_can_send(const hal_can_frame_t *frame)
{
    if (sil_tx_n >= SIL_TX_MAX) {
        return HAL_EFULL;
    }
    sil_tx[(sil_tx_head + sil_tx_n) % SIL_TX_MAX] = *frame;
    sil_tx_n++;
    return HAL_OK;
}

int hal_can_receive(hal_can_frame_t *frame)
{
    (void)frame;
    return 0;
}

int hal_can_wait(hal_can_frame_t *frame)
{
    (void)frame;
    return 0;
}

bool hal_tick_wait(uint32_t *tick)
{
    (void)tick;
    return false;
}

size_t hal_storage_size(void) { return SIL_RECORD_BYTES; }

int hal_storage_read(uint32_t record, size_t offset, void *buf, size_t len)
{
    sil_store_check();
    if (record >= HAL_STORAGE_RECORDS || offset + len > SIL_RECORD_BYTES) {
        return HAL_EINVAL;
    }
    memcpy(buf, &sil_store[record][offset], len);
    return HAL_OK;
}

int hal_storage_write(uint32_t record, size_t offset, const void *buf, size_t len)
{
    sil_store_check();
    if (record >= HAL_STORAGE_RECORDS || offset + len > SIL_RECORD_BYTES) {
        return HAL_EINVAL;
    }
    memcpy(&sil_store[record][offset], buf, len);
    return HAL_OK;
}

int hal_storage_erase(uint32_t record)
{
    sil_store_check();
    if (record >= HAL_STORAGE_RECORDS) {
        return HAL_EINVAL;
    }
    memset(sil_store[record], 0xFF, SIL_RECORD_BYTES);
    return HAL_OK;
}

/* Sizes of the structs the host mirrors in ctypes (flexarm.binding.node.check_abi), in
 * this order: node_inputs_t, node_outputs_t, hal_can_frame_t, hal_can_status_t,
 * hal_tick_timing_t. Writes at
 * most n of them to out; returns how many it knows. */
unsigned sil_abi_sizes(uint32_t *out, unsigned n)
{
    const uint32_t sizes[] = {(uint32_t)sizeof(node_inputs_t), (uint32_t)sizeof(node_outputs_t),
                              (uint32_t)sizeof(hal_can_frame_t), (uint32_t)sizeof(hal_can_status_t),
                              (uint32_t)sizeof(hal_tick_timing_t)};
    unsigned count = (unsigned)(sizeof sizes / sizeof sizes[0]);
    for (unsigned i = 0; i < count && i < n; i++) {
        out[i] = sizes[i];
    }
    return count;
}
