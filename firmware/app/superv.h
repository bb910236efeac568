/*
 * superv.h - the safety supervisor: sensor-loss detection and the fault latch.
 *
 * Each tick the node reports which joints delivered a good sensor frame (arrived
 * before the deadline, E2E ok or lost-some, fresh, plausible). A joint without a good
 * frame for miss_limit consecutive ticks latches SUP_F_SENSOR(j). Other causes are
 * raised directly (sup_raise). Any latched bit puts the node in the safe state (the
 * node commands each joint's safe state, sup.safe.jN) until sup_clear() removes it.
 * Fault bits (HEARTBEAT.Faults): bit j sensor loss of joint j, SUP_F_STORAGE,
 * SUP_F_OVERRUN, SUP_F_PARAM_LOAD.
 */
#ifndef SUPERV_H
#define SUPERV_H

#include <stdbool.h>
#include <stdint.h>

#define SUP_JOINTS 3u
#define SUP_F_SENSOR(j) ((uint16_t)(1u << (j)))
#define SUP_F_SENSOR_ALL 0x0007u
#define SUP_F_STORAGE    0x0100u  /* storage failed at boot or during a save */
#define SUP_F_OVERRUN    0x0200u  /* real-time tick overrun (ticks skipped; reported only) */
#define SUP_F_PARAM_LOAD 0x0400u  /* saved record refused at load (defaults used) */
/* Faults that force the safe state (the others are reported only: a skipped tick is
 * already caught by the sensor-loss check when it lasts). */
#define SUP_F_SAFE_MASK  SUP_F_SENSOR_ALL

typedef struct {
    uint32_t miss[SUP_JOINTS];  /* consecutive ticks without a good frame */
    uint16_t faults;            /* latched fault bits */
} sup_t;

void sup_init(sup_t *s);

/* One tick: good_mask bit j = joint j had a good frame; joints = joints served;
 * miss_limit >= 1. Returns the latched faults after this tick. */
uint16_t sup_step(sup_t *s, uint32_t good_mask, uint32_t joints, uint32_t miss_limit);

/* Latch extra fault bits. */
void sup_raise(sup_t *s, uint16_t bits);

/* Clear the latched bits in mask and restart the miss counters of cleared joints. */
void sup_clear(sup_t *s, uint16_t mask);

/* True while a fault of SUP_F_SAFE_MASK is latched. */
bool sup_safe_state(const sup_t *s);

#endif /* SUPERV_H */
