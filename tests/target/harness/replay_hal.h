/*
 * hal.h for the replay harness (host and QEMU alike): CAN frames come from the
 * scenario (replay_hal_push_rx) and go to a capture buffer (replay_hal_pop_tx);
 * storage is two records in RAM; ticks are driven by the replay loop. Nothing here
 * depends on the machine, so the host and target builds see identical behaviour.
 */
#ifndef FLEXARM_REPLAY_HAL_H
#define FLEXARM_REPLAY_HAL_H

#include <stdbool.h>

#include "hal.h"

#define REPLAY_HAL_QUEUE 64u
#define REPLAY_HAL_RECORD_BYTES 4096u

/* Empties the queues, erases storage, resets the tick index to 0. */
void replay_hal_reset(void);

/* Queues a frame the app will receive (filters applied as hal.h specifies). */
bool replay_hal_push_rx(const hal_can_frame_t *frame);

/* Takes the oldest frame the app sent; false when none. */
bool replay_hal_pop_tx(hal_can_frame_t *frame);

#endif
