/*
 * hal_linux.h - configuration of the Linux port's HAL (hal.h over SocketCAN, timerfd and a
 * storage file). Used only by firmware/port/linux/main.c.
 */
#ifndef HAL_LINUX_H
#define HAL_LINUX_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"

typedef struct {
    const char *iface;            /* SocketCAN interface, e.g. "vcan0" */
    bool lockstep;                /* SYNC(k+1) right after command(k); else 1 ms timerfd */
    uint32_t lockstep_timeout_ms; /* lockstep: how long to wait for sensor frames */
    const char *storage_path;     /* NULL = storage in RAM only */
    uint32_t max_ticks;           /* 0 = run until SIGINT/SIGTERM */
} hal_linux_config_t;

/* Open the CAN socket and the storage. Returns 0, or -1 with a one-line reason in
 * why[0..why_len-1] (interface missing or down, kernel without SocketCAN, ...). */
int hal_linux_open(const hal_linux_config_t *cfg, char *why, unsigned long why_len);

/* Storage only, no CAN: load the records file at storage_path (missing file = erased
 * records) so that hal_storage_* work. For tools and tests that exercise the storage
 * path of this port without SocketCAN (tests/reset). 0, or -1 with errno set. */
int hal_linux_storage_open(const char *storage_path);

/* Real-time sensor deadline after the tick start, in microseconds. */
void hal_linux_set_deadline_us(uint32_t us);

/* Ask the tick loop to stop (signal-safe). */
void hal_linux_request_stop(void);

/* Ticks started so far. */
uint32_t hal_linux_ticks(void);

void hal_linux_close(void);

/* CAN error state (hal_can_status) from SocketCAN error frames (linux/can/error.h), which
 * the socket subscribes to: controller state changes (warning, passive, active again),
 * bus off, restart after bus off, protocol error type, missing ACK, RX overflow, and the
 * TEC/REC counters when the driver reports them (CAN_ERR_CNT). vcan has no controller
 * and never sends error frames: the status stays zeros there.
 * Folds one error frame (can_id with CAN_ERR_FLAG, data[0..7]) into *st. Pure. */
void hal_linux_can_error(hal_can_status_t *st, uint32_t can_id, const uint8_t data[8]);

/* Count one tick start late_ns nanoseconds after its deadline (<= 0: on time) into *t:
 * its bin (HAL_LATE_BIN_US; >= 1 ms: the overrun bin) and the maximum. Pure. */
void hal_linux_timing_count(hal_tick_timing_t *t, int64_t late_ns);

#endif /* HAL_LINUX_H */
