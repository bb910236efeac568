/*
 * fake_hal.h - an in-memory HAL (hal.h) for the app's unit tests: transmitted frames are
 * recorded, received frames are queued by the test (through the acceptance filters),
 * storage is RAM with fault injection, ticks are counted.
 */
#ifndef FAKE_HAL_H
#define FAKE_HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "hal.h"

#define FAKE_HAL_TX_MAX 8192u
#define FAKE_HAL_RX_MAX 256u
#define FAKE_HAL_RECORD_BYTES 1024u

/* Everything back to power-on: queues empty, storage erased (0xFF), no faults. */
void fake_hal_reset(void);

/* Transmitted frames, oldest first. */
size_t fake_hal_tx_count(void);
const hal_can_frame_t *fake_hal_tx(size_t i);
void fake_hal_tx_clear(void);
/* Number of transmitted frames with this id; the newest one (NULL if none). */
size_t fake_hal_tx_count_id(uint16_t id);
const hal_can_frame_t *fake_hal_tx_last(uint16_t id);
/* Make the next n hal_can_send calls fail with HAL_EFULL. */
void fake_hal_tx_fail(unsigned n);

/* Queue a received frame; returns false when the filters reject it (not queued). */
bool fake_hal_rx_push(const hal_can_frame_t *f);
/* Queue a frame bypassing the filters. */
void fake_hal_rx_push_raw(const hal_can_frame_t *f);
size_t fake_hal_rx_pending(void);

/* What hal_can_status reports (zeros after fake_hal_reset), and its return code. */
void fake_hal_can_status_set(const hal_can_status_t *st, int rc);
unsigned fake_hal_can_status_calls(void);

/* What hal_tick_timing reports (zeros and HAL_ENODATA after fake_hal_reset: no deadlines). */
void fake_hal_tick_timing_set(const hal_tick_timing_t *t, int rc);

/* Filters as last set by the app. */
size_t fake_hal_filter_count(void);
const hal_can_filter_t *fake_hal_filter(size_t i);

/* hal_tick_wait returns ticks first_tick, first_tick+1, ... and false after `count`. */
void fake_hal_ticks(uint32_t first_tick, uint32_t count);

/* Storage: direct access and fault injection. */
uint8_t *fake_hal_record(uint32_t record);
void fake_hal_storage_fail_write(unsigned n);  /* next n writes fail (after the erase) */
void fake_hal_storage_fail_erase(unsigned n);
unsigned fake_hal_storage_writes(void);

#endif /* FAKE_HAL_H */
