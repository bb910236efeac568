#include "replay_hal.h"

static hal_can_frame_t replay_hal_rx[REPLAY_HAL_QUEUE];
static hal_can_frame_t replay_hal_tx[REPLAY_HAL_QUEUE];
static uint32_t replay_hal_rx_head, replay_hal_rx_tail, replay_hal_tx_head, replay_hal_tx_tail;
static hal_can_filter_t replay_hal_filters[HAL_CAN_MAX_FILTERS];
static size_t replay_hal_filter_count;
static uint8_t replay_hal_store[HAL_STORAGE_RECORDS][REPLAY_HAL_RECORD_BYTES];
static uint32_t replay_hal_tick;
static bool replay_hal_started;

void replay_hal_reset(void)
{
    replay_hal_rx_head = replay_hal_rx_tail = replay_hal_tx_head = replay_hal_tx_tail = 0u;
    replay_hal_filter_count = 0u;
    replay_hal_tick = 0u;
    replay_hal_started = false;
    for (uint32_t r = 0; r < HAL_STORAGE_RECORDS; r++) {
        for (uint32_t i = 0; i < REPLAY_HAL_RECORD_BYTES; i++) {
            replay_hal_store[r][i] = 0xFFu;
        }
    }
}

static bool replay_hal_accept(uint16_t id)
{
    for (size_t i = 0; i < replay_hal_filter_count; i++) {
        if ((id & replay_hal_filters[i].mask) == (replay_hal_filters[i].id & replay_hal_filters[i].mask)) {
            return true;
        }
    }
    return false;
}

bool replay_hal_push_rx(const hal_can_frame_t *frame)
{
    if (!replay_hal_accept(frame->id)) {
        return true;                      /* filtered out, as the controller would */
    }
    if (replay_hal_rx_head - replay_hal_rx_tail >= REPLAY_HAL_QUEUE) {
        return false;
    }
    replay_hal_rx[replay_hal_rx_head++ % REPLAY_HAL_QUEUE] = *frame;
    return true;
}

bool replay_hal_pop_tx(hal_can_frame_t *frame)
{
    if (replay_hal_tx_tail == replay_hal_tx_head) {
        return false;
    }
    *frame = replay_hal_tx[replay_hal_tx_tail++ % REPLAY_HAL_QUEUE];
    return true;
}

int hal_can_set_filters(const hal_can_filter_t *filters, size_t count)
{
    if (count > HAL_CAN_MAX_FILTERS || (count > 0u && filters == 0)) {
        return HAL_EINVAL;
    }
    for (size_t i = 0; i < count; i++) {
        replay_hal_filters[i] = filters[i];
    }
    replay_hal_filter_count = count;
    return HAL_OK;
}

int hal_tick_timing(hal_tick_timing_t *t)
{
    /* replayed ticks have no deadlines: nothing measured */
    for (unsigned b = 0; b < HAL_LATE_BINS; b++) {
        t->late[b] = 0u;
    }
    t->late_max_us = 0u;
    t->deadline_miss = 0u;
    return HAL_ENODATA;
}

int hal_can_status(hal_can_status_t *st)
{
    /* the replayed bus has no error states: zeros, as the SIL library reports by default */
    st->tx_errors = 0u;
    st->rx_errors = 0u;
    st->state = 0u;
    st->last_error = 0u;
    st->bus_off_count = 0u;
    st->bus_off_recoveries = 0u;
    st->rx_overruns = 0u;
    return HAL_OK;
}

int hal_can_send(const hal_can_frame_t *frame)
{
    if (replay_hal_tx_head - replay_hal_tx_tail >= REPLAY_HAL_QUEUE) {
        return HAL_EFULL;
    }
    replay_hal_tx[replay_hal_tx_head++ % REPLAY_HAL_QUEUE] = *frame;
    return HAL_OK;
}

int hal_can_receive(hal_can_frame_t *frame)
{
    if (replay_hal_rx_tail == replay_hal_rx_head) {
        return 0;
    }
    *frame = replay_hal_rx[replay_hal_rx_tail++ % REPLAY_HAL_QUEUE];
    return 1;
}

int hal_can_wait(hal_can_frame_t *frame)
{
    return hal_can_receive(frame);        /* recorded frames are all there: no waiting */
}

bool hal_tick_wait(uint32_t *tick)
{
    if (replay_hal_started) {
        replay_hal_tick++;
    }
    replay_hal_started = true;
    *tick = replay_hal_tick;
    return true;
}

size_t hal_storage_size(void)
{
    return REPLAY_HAL_RECORD_BYTES;
}

static bool replay_hal_range(uint32_t record, size_t offset, size_t len)
{
    return record < HAL_STORAGE_RECORDS && offset <= REPLAY_HAL_RECORD_BYTES
        && len <= REPLAY_HAL_RECORD_BYTES - offset;
}

int hal_storage_read(uint32_t record, size_t offset, void *buf, size_t len)
{
    if (!replay_hal_range(record, offset, len)) {
        return HAL_EINVAL;
    }
    uint8_t *dst = buf;
    for (size_t i = 0; i < len; i++) {
        dst[i] = replay_hal_store[record][offset + i];
    }
    return HAL_OK;
}

int hal_storage_write(uint32_t record, size_t offset, const void *buf, size_t len)
{
    if (!replay_hal_range(record, offset, len)) {
        return HAL_EINVAL;
    }
    const uint8_t *src = buf;
    for (size_t i = 0; i < len; i++) {
        replay_hal_store[record][offset + i] &= src[i];   /* flash semantics: clear bits only */
    }
    return HAL_OK;
}

int hal_storage_erase(uint32_t record)
{
    if (record >= HAL_STORAGE_RECORDS) {
        return HAL_EINVAL;
    }
    for (size_t i = 0; i < REPLAY_HAL_RECORD_BYTES; i++) {
        replay_hal_store[record][i] = 0xFFu;
    }
    return HAL_OK;
}
