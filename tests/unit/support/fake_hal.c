#include "fake_hal.h"

#include <string.h>

static hal_can_frame_t fh_tx[FAKE_HAL_TX_MAX];
static size_t fh_tx_n;
static unsigned fh_tx_fail;
static hal_can_frame_t fh_rx[FAKE_HAL_RX_MAX];
static size_t fh_rx_head, fh_rx_n;
static hal_can_filter_t fh_flt[HAL_CAN_MAX_FILTERS];
static size_t fh_flt_n;
static uint32_t fh_tick_next, fh_tick_left;
static uint8_t fh_store[HAL_STORAGE_RECORDS][FAKE_HAL_RECORD_BYTES];
static unsigned fh_fail_write, fh_fail_erase, fh_writes;

static hal_can_status_t fh_can_st;
static int fh_can_st_rc;
static unsigned fh_can_st_calls;

void fake_hal_can_status_set(const hal_can_status_t *st, int rc)
{
    fh_can_st = *st;
    fh_can_st_rc = rc;
}

unsigned fake_hal_can_status_calls(void) { return fh_can_st_calls; }

int hal_can_status(hal_can_status_t *st)
{
    fh_can_st_calls++;
    *st = fh_can_st;
    return fh_can_st_rc;
}

static hal_tick_timing_t fh_timing;
static int fh_timing_rc = HAL_ENODATA;

void fake_hal_tick_timing_set(const hal_tick_timing_t *t, int rc)
{
    fh_timing = *t;
    fh_timing_rc = rc;
}

int hal_tick_timing(hal_tick_timing_t *t)
{
    *t = fh_timing;
    return fh_timing_rc;
}

void fake_hal_reset(void)
{
    memset(&fh_timing, 0, sizeof fh_timing);
    fh_timing_rc = HAL_ENODATA;
    memset(&fh_can_st, 0, sizeof fh_can_st);
    fh_can_st_rc = HAL_OK;
    fh_can_st_calls = 0;
    fh_tx_n = 0;
    fh_tx_fail = 0;
    fh_rx_head = 0;
    fh_rx_n = 0;
    fh_flt_n = 0;
    fh_tick_next = 0;
    fh_tick_left = 0;
    memset(fh_store, 0xFF, sizeof fh_store);
    fh_fail_write = 0;
    fh_fail_erase = 0;
    fh_writes = 0;
}

size_t fake_hal_tx_count(void) { return fh_tx_n; }
const hal_can_frame_t *fake_hal_tx(size_t i) { return i < fh_tx_n ? &fh_tx[i] : NULL; }
void fake_hal_tx_clear(void) { fh_tx_n = 0; }
void fake_hal_tx_fail(unsigned n) { fh_tx_fail = n; }

size_t fake_hal_tx_count_id(uint16_t id)
{
    size_t c = 0;
    for (size_t i = 0; i < fh_tx_n; i++) {
        c += fh_tx[i].id == id;
    }
    return c;
}

const hal_can_frame_t *fake_hal_tx_last(uint16_t id)
{
    for (size_t i = fh_tx_n; i > 0; i--) {
        if (fh_tx[i - 1].id == id) {
            return &fh_tx[i - 1];
        }
    }
    return NULL;
}

void fake_hal_rx_push_raw(const hal_can_frame_t *f)
{
    if (fh_rx_n < FAKE_HAL_RX_MAX) {
        fh_rx[(fh_rx_head + fh_rx_n) % FAKE_HAL_RX_MAX] = *f;
        fh_rx_n++;
    }
}

bool fake_hal_rx_push(const hal_can_frame_t *f)
{
    for (size_t i = 0; i < fh_flt_n; i++) {
        if ((f->id & fh_flt[i].mask) == (fh_flt[i].id & fh_flt[i].mask)) {
            fake_hal_rx_push_raw(f);
            return true;
        }
    }
    return false;
}

size_t fake_hal_rx_pending(void) { return fh_rx_n; }
size_t fake_hal_filter_count(void) { return fh_flt_n; }
const hal_can_filter_t *fake_hal_filter(size_t i) { return i < fh_flt_n ? &fh_flt[i] : NULL; }

void fake_hal_ticks(uint32_t first_tick, uint32_t count)
{
    fh_tick_next = first_tick;
    fh_tick_left = count;
}

uint8_t *fake_hal_record(uint32_t record) { return fh_store[record]; }
void fake_hal_storage_fail_write(unsigned n) { fh_fail_write = n; }
void fake_hal_storage_fail_erase(unsigned n) { fh_fail_erase = n; }
unsigned fake_hal_storage_writes(void) { return fh_writes; }

/* ---- hal.h ---- */

int hal_can_set_filters(const hal_can_filter_t *filters, size_t count)
{
    if (count > HAL_CAN_MAX_FILTERS) {
        return HAL_EINVAL;
    }
    for (size_t i = 0; i < count; i++) {
        fh_flt[i] = filters[i];
    }
    fh_flt_n = count;
    return HAL_OK;
}

int hal_can_send(const hal_can_frame_t *frame)
{
    if (fh_tx_fail > 0u) {
        fh_tx_fail--;
        return HAL_EFULL;
    }
    if (fh_tx_n >= FAKE_HAL_TX_MAX) {
        return HAL_EFULL;
    }
    fh_tx[fh_tx_n++] = *frame;
    return HAL_OK;
}

int hal_can_receive(hal_can_frame_t *frame)
{
    if (fh_rx_n == 0u) {
        return 0;
    }
    *frame = fh_rx[fh_rx_head];
    fh_rx_head = (fh_rx_head + 1u) % FAKE_HAL_RX_MAX;
    fh_rx_n--;
    return 1;
}

int hal_can_wait(hal_can_frame_t *frame)
{
    return hal_can_receive(frame);  /* empty queue = the deadline passed */
}

bool hal_tick_wait(uint32_t *tick)
{
    if (fh_tick_left == 0u) {
        return false;
    }
    fh_tick_left--;
    *tick = fh_tick_next++;
    return true;
}

size_t hal_storage_size(void) { return FAKE_HAL_RECORD_BYTES; }

int hal_storage_read(uint32_t record, size_t offset, void *buf, size_t len)
{
    if (record >= HAL_STORAGE_RECORDS || offset + len > FAKE_HAL_RECORD_BYTES) {
        return HAL_EINVAL;
    }
    memcpy(buf, &fh_store[record][offset], len);
    return HAL_OK;
}

int hal_storage_write(uint32_t record, size_t offset, const void *buf, size_t len)
{
    if (record >= HAL_STORAGE_RECORDS || offset + len > FAKE_HAL_RECORD_BYTES) {
        return HAL_EINVAL;
    }
    if (fh_fail_write > 0u) {
        fh_fail_write--;
        /* a reset in the middle of programming: half the bytes made it */
        memcpy(&fh_store[record][offset], buf, len / 2u);
        return HAL_EIO;
    }
    memcpy(&fh_store[record][offset], buf, len);
    fh_writes++;
    return HAL_OK;
}

int hal_storage_erase(uint32_t record)
{
    if (record >= HAL_STORAGE_RECORDS) {
        return HAL_EINVAL;
    }
    if (fh_fail_erase > 0u) {
        fh_fail_erase--;
        return HAL_EIO;
    }
    memset(fh_store[record], 0xFF, FAKE_HAL_RECORD_BYTES);
    return HAL_OK;
}
