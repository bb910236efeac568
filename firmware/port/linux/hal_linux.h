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

/* Real-time means of the process: SCHED_FIFO at priority prio for the calling thread
 * (the tick loop) and memory locked (mlockall of current and future pages, a stack
 * reserve prefaulted), each where the system grants it. Returns the NODE_RT_FIFO and
 * NODE_RT_LOCKED bits obtained (node.h); when something was not obtained, why[] holds one
 * line saying what and what it means for the ticks, else it is empty. */
uint32_t hal_linux_realtime(int prio, char *why, unsigned long why_len);

/* Timing of the tick hal_tick_wait last started, real-time mode (zeros in lockstep):
 * *late_us = how long after its absolute start time it started (measured against the
 * tick that was due, so 1000 us or more means ticks were skipped), *busy_us = from that
 * start time to now. Saturates at UINT32_MAX. */
void hal_linux_tick_timing(uint32_t *late_us, uint32_t *busy_us);

/* Index of the tick hal_tick_wait last started. */
uint32_t hal_linux_last_tick(void);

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


#endif /* HAL_LINUX_H */
