/*
 * hal_linux.h - configuration of the Linux port's HAL (hal.h over SocketCAN, timerfd and a
 * storage file). Used only by firmware/port/linux/main.c.
 */
#ifndef HAL_LINUX_H
#define HAL_LINUX_H

#include <stdbool.h>
#include <stdint.h>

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

#endif /* HAL_LINUX_H */
