/*
 * hal.h - the seam between the portable firmware node (firmware/app) and a port
 * (firmware/port/linux, firmware/port/stm32f446, tests/unit/support/fake_hal.c).
 *
 * A port provides exactly the functions declared here, plus its own main(),
 * which runs the node's tick loop (see "Tick loop" below). Nothing else in the
 * app touches hardware or the operating system.
 *
 * Conventions
 *   - Every function returns quickly unless its comment says it blocks.
 *   - Return codes: HAL_OK (0) or a negative HAL_E* code. Receive-style calls
 *     return 1 when they produced a frame, 0 when there was none.
 *   - No function here allocates; buffers are owned by the caller.
 *   - The HAL is single-threaded from the app's point of view: the app never
 *     calls it from an interrupt. A port may use interrupts internally.
 */
#ifndef HAL_H
#define HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define HAL_OK        0
#define HAL_EFULL   (-1)  /* transmit queue/mailboxes full: frame not sent, retry later */
#define HAL_EIO     (-2)  /* bus or device error (bus-off, interface down, I/O error) */
#define HAL_EINVAL  (-3)  /* bad argument (too many filters, record out of range, ...) */
#define HAL_ENODATA (-4)  /* storage record erased / never written; nothing measured (tick timing) */

/* ---- CAN (classical CAN 2.0A, 11-bit identifiers, 0..8 data bytes) ---- */

#define HAL_CAN_MAX_DLC     8u
#define HAL_CAN_MAX_FILTERS 16u

/* One classical CAN frame. id: 11-bit identifier (0..0x7FF); len: data length
 * code 0..8; data: payload, bytes beyond len are don't-care. Remote and extended
 * frames are never passed to the app (ports drop them). */
typedef struct {
    uint16_t id;
    uint8_t len;
    uint8_t data[HAL_CAN_MAX_DLC];
} hal_can_frame_t;

/* Acceptance filter: a received frame is delivered when (frame.id & mask) ==
 * (id & mask) for at least one filter. mask 0x7FF = exact match. */
typedef struct {
    uint16_t id;
    uint16_t mask;
} hal_can_filter_t;

/* Replace the receive acceptance filters with filters[0..count-1]
 * (count <= HAL_CAN_MAX_FILTERS; count 0 = receive nothing). Frames already
 * queued may still be delivered. Returns HAL_OK or HAL_EINVAL. */
int hal_can_set_filters(const hal_can_filter_t *filters, size_t count);

/* Queue one frame for transmission without blocking. Frames are sent in the
 * order queued (a port must not reorder frames of equal or lower priority).
 * Returns HAL_OK, HAL_EFULL (nothing queued) or HAL_EIO. */
int hal_can_send(const hal_can_frame_t *frame);

/* Take the oldest received frame that passed the filters, without blocking.
 * Returns 1 (frame written to *frame), 0 (no frame pending) or HAL_EIO. */
int hal_can_receive(hal_can_frame_t *frame);

/* Block until a frame is received (returns 1, frame written) or until the
 * sensor deadline of the current tick passes (returns 0), or HAL_EIO.
 * The deadline is the port's business: real-time ports use a fixed offset after
 * the tick start (e.g. 800 us into a 1 ms tick); lockstep ports use a wall-clock
 * timeout that only trips when the sensor nodes are absent. After the deadline
 * has passed, it returns 0 immediately until hal_tick_wait() starts a new tick. */
int hal_can_wait(hal_can_frame_t *frame);

/* ---- CAN controller error state (ISO 11898-1 fault confinement) ----
 * What the node exports in its CAN_STATUS frame (protocol/flexarm.dbc). A port with a
 * real controller reports its counters; a port without error states (vcan, SIL) reports
 * zeros. Counts are since the port started and wrap as uint32. */

#define HAL_CAN_ST_WARNING 0x1u  /* error warning: TEC or REC >= 96 */
#define HAL_CAN_ST_PASSIVE 0x2u  /* error passive: TEC or REC >= 128 (sends passive error flags) */
#define HAL_CAN_ST_BUS_OFF 0x4u  /* bus off: TEC > 255, the node does not transmit */

/* Last error code: the type of the most recent bus error (bxCAN ESR.LEC numbering). */
#define HAL_CAN_LEC_NONE 0u
#define HAL_CAN_LEC_STUFF 1u
#define HAL_CAN_LEC_FORM 2u
#define HAL_CAN_LEC_ACK 3u
#define HAL_CAN_LEC_BIT_RECESSIVE 4u  /* sent recessive, read dominant */
#define HAL_CAN_LEC_BIT_DOMINANT 5u   /* sent dominant, read recessive */
#define HAL_CAN_LEC_CRC 6u
#define HAL_CAN_LEC_OTHER 7u          /* an error of unknown type (or none since the last read) */

typedef struct {
    uint8_t tx_errors;            /* transmit error counter TEC, 0..255 (count, ISO 11898-1 rules) */
    uint8_t rx_errors;            /* receive error counter REC, 0..255 (count) */
    uint8_t state;                /* HAL_CAN_ST_* bits; 0 = error active */
    uint8_t last_error;           /* HAL_CAN_LEC_*, 0..7 */
    uint32_t bus_off_count;       /* bus-off entries (count) */
    uint32_t bus_off_recoveries;  /* returns from bus off to error active (count) */
    uint32_t rx_overruns;         /* received frames lost in the controller or driver (count) */
} hal_can_status_t;

/* Write the CAN controller's current error state to *st. Returns HAL_OK, or HAL_EIO when
 * the controller is not running (then *st holds zeros, except counts kept so far). */
int hal_can_status(hal_can_status_t *st);

/* ---- Tick (1 tick = 1 ms; see fx_signals.h, time as uint32 tick index) ---- */

/* Block until the next tick starts and write its index to *tick. Tick indices
 * start at 0 and increase by one per tick; a real-time port that overran one or
 * more ticks returns the index of the tick that is now current (the app counts
 * the gap as overruns). A lockstep port returns at once with the next index
 * (SYNC(k+1) goes out as soon as command(k) is out).
 * Returns false when the port wants the node to stop (signal, end of test). */
bool hal_tick_wait(uint32_t *tick);

/* ---- Tick timing (what a real-time port measures of its own ticks) ----
 * The port reads its clock; the app never does. Lateness of a tick = the time its start
 * (hal_tick_wait returning) comes after its deadline (the absolute expiry of the tick's
 * timer: t0 + k ms on Linux, the SysTick expiry on the MCU). Every started tick is
 * counted in exactly one bin, so the bins add up to the ticks run; a start 1 tick or
 * more late went past one or more tick indices (an overrun, hal_tick_wait) and lands in
 * the last bin. A tick whose work ended (the next hal_tick_wait called) after the next
 * tick's deadline is a deadline miss. The app exports these as the diag.late_*
 * parameters (protocol/params.toml). Counts are since the port started and wrap as
 * uint32. */

#define HAL_LATE_BINS 6u
/* Exclusive upper bounds of bins 0..4 in microseconds; bin 5: >= 1 tick (overrun). */
#define HAL_LATE_BIN_US {50u, 100u, 200u, 500u, 1000u}

typedef struct {
    uint32_t late[HAL_LATE_BINS];  /* ticks started per lateness bin (count) */
    uint32_t late_max_us;          /* largest lateness since start (us, saturates) */
    uint32_t deadline_miss;        /* ticks whose work ended after the next tick's deadline (count) */
} hal_tick_timing_t;

/* Write the tick timing measured so far to *t. Returns HAL_OK, or HAL_ENODATA when the
 * port has no deadlines to measure against (lockstep, SIL): then *t holds zeros. */
int hal_tick_timing(hal_tick_timing_t *t);

/* ---- Persistent storage: HAL_STORAGE_RECORDS records of hal_storage_size() bytes ----
 * A record is erased as a whole (reads back 0xFF), then written once. The app
 * keeps two records and alternates between them (sequence number + CRC), so a
 * reset during a write never loses the last good record. A port must make
 * hal_storage_write of one record durable before it returns (flash program;
 * file written to a temporary, fsync'ed and renamed). */

#define HAL_STORAGE_RECORDS 2u

/* Size of one record in bytes (>= 1024 on every port). */
size_t hal_storage_size(void);

/* Copy len bytes at offset of record into buf. Returns HAL_OK, HAL_EINVAL
 * (record/offset/len out of range) or HAL_EIO. Reading an erased record gives
 * 0xFF bytes and HAL_OK. */
int hal_storage_read(uint32_t record, size_t offset, void *buf, size_t len);

/* Write len bytes of buf at offset of an erased record, durably. Returns HAL_OK,
 * HAL_EINVAL or HAL_EIO. */
int hal_storage_write(uint32_t record, size_t offset, const void *buf, size_t len);

/* Erase one record (all bytes 0xFF), durably. Returns HAL_OK, HAL_EINVAL or HAL_EIO. */
int hal_storage_erase(uint32_t record);

/*
 * Tick loop (what each port's main() does; node_* are in firmware/app/node.h):
 *
 *     node_init(&node, node_id);                 // loads saved parameters, sets filters
 *     while (hal_tick_wait(&k)) {
 *         node_tick_begin(&node, k);             // sends SYNC(k)
 *         while (!node_tick_complete(&node)) {   // all sensor frames of tick k in?
 *             int r = hal_can_wait(&frame);
 *             if (r <= 0) break;                 // deadline passed (or bus error)
 *             node_on_frame(&node, &frame);      // any frame: sensors, params, commands
 *         }
 *         node_tick_end(&node);                  // supervisor, core step, command(k), heartbeat
 *         while (hal_can_receive(&frame) == 1) node_on_frame(&node, &frame);
 *     }
 *
 * node_run_tick() in node.h packages exactly this loop body.
 */

#endif /* HAL_H */
