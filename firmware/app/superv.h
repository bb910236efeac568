/*
 * superv.h - the safety supervisor: sensor-loss detection and the fault latch.
 *
 * Each tick the node reports which joints delivered a good sensor frame (arrived
 * before the deadline, E2E ok or lost-some, fresh, plausible). A joint without a good
 * frame for miss_limit consecutive ticks latches SUP_F_SENSOR(j). Other causes are
 * raised directly (sup_raise). Any latched bit puts the node in the safe state (the
 * node commands each joint's safe state, sup.safe.jN) until sup_clear() removes it.
 * Fault bits (HEARTBEAT.Faults): bit j sensor loss of joint j, SUP_F_STORAGE,
 * SUP_F_OVERRUN, SUP_F_PARAM_LOAD, and the plausibility and bus faults below.
 *
 * Why a tick was not good: the node may name the cause with sup_note() before
 * sup_step(); when a joint's count of consecutive bad ticks reaches miss_limit the bit
 * latched is the one of the cause last named during that run of bad ticks (a refused
 * frame does not advance the E2E counter, so later frames of the run may only show as
 * counter errors), reset by a good tick: SUP_F_ENC_JUMP(j) (encoder step, as the
 * wrapping int32 difference, larger than sup.enc_step_max counts in one tick),
 * SUP_F_ACCEL(j) (accelerometer at its rails, |code| >= sup.acc_rail, or the same ADC
 * code for sup.acc_stuck_ticks ticks while the joint moves), else
 * SUP_F_SENSOR(j) (no frame, E2E error, late or stale frame). E2E errors themselves are
 * only counted (e2e.h); they act only through the missing good frame. A single bad tick
 * below the limit holds the last good sample and latches nothing.
 * Raised directly (sup_raise): SUP_F_FOLLOW (following error larger than
 * sup.follow_max for sup.follow_ticks consecutive ticks while the joint executes a
 * move), SUP_F_ID_CLASH (a frame
 * with one of this node's transmit ids was received: a second node uses its ids),
 * SUP_F_RESTART (node_start_safe: the node came up in the safe state, as a restarted
 * node must not take over an arm that may still move).
 */
#ifndef SUPERV_H
#define SUPERV_H

#include <stdbool.h>
#include <stdint.h>

#include "flexarm_consts.h"

#define SUP_JOINTS 3u
/* The fault bits SUP_F_* are declared in protocol/params.toml [const.fault] (flexarm_consts.h). */
/* Faults that force the safe state (the others are reported only: a skipped tick is
 * already caught by the sensor-loss check when it lasts). */
#define SUP_F_SAFE_MASK  (SUP_F_SENSOR_ALL | SUP_F_ENC_JUMP_ALL | SUP_F_FOLLOW | SUP_F_ACCEL_ALL | \
                          SUP_F_ID_CLASH | SUP_F_RESTART)

/* Plausibility limits are parameters (protocol/params.toml, defaults derived there):
 * sup.enc_step_max, sup.acc_rail, sup.acc_stuck_ticks, sup.follow_max, sup.follow_ticks;
 * the node (node_step.c, node_rx.c) applies them and names the cause with sup_note / sup_raise. */

/* Cause of a bad tick of one joint (sup_note). */
typedef enum { SUP_BAD_MISSING = 0, SUP_BAD_ENC_JUMP = 1, SUP_BAD_ACCEL = 2 } sup_bad_t;

typedef struct {
    uint32_t miss[SUP_JOINTS];  /* consecutive ticks without a good frame */
    uint16_t faults;            /* latched fault bits */
    uint8_t cause[SUP_JOINTS];  /* sup_bad_t of the current run of bad ticks */
    uint8_t noted[SUP_JOINTS];  /* sup_bad_t noted during the current tick */
    uint32_t bad_enc_jump;      /* ticks refused as encoder jumps (all joints) */
    uint32_t bad_accel;         /* ticks refused as accelerometer at rail / stuck */
    uint32_t latched_at[16];    /* tick index at which each fault bit last latched */
    uint32_t tick;              /* tick of the last sup_step */
} sup_t;

void sup_init(sup_t *s);

/* One tick: good_mask bit j = joint j had a good frame; joints = joints served;
 * miss_limit >= 1. Returns the latched faults after this tick. */
uint16_t sup_step(sup_t *s, uint32_t good_mask, uint32_t joints, uint32_t miss_limit);

/* Name the cause of joint j's bad tick (called before sup_step of that tick). */
void sup_note(sup_t *s, unsigned j, sup_bad_t cause);

/* As sup_step, recording `tick` as the latch tick of bits that latch now. */
uint16_t sup_step_at(sup_t *s, uint32_t tick, uint32_t good_mask, uint32_t joints,
                     uint32_t miss_limit);

/* `skipped` tick indices before `tick` were not run (an overrun: hal_tick_wait went past
 * them). Nothing was sampled in them, so each counts as a bad tick of every served joint
 * (cause: missing) and a run that reaches miss_limit latches SUP_F_SENSOR(j) now, at
 * `tick`: an overrun of miss_limit ticks or more, or one that with the bad ticks before
 * it adds up to miss_limit in a row, shows as sensor loss (docs/faults.md). */
void sup_skip_at(sup_t *s, uint32_t tick, uint32_t skipped, uint32_t joints, uint32_t miss_limit);

/* Latch extra fault bits. */
void sup_raise(sup_t *s, uint16_t bits);

/* Clear the latched bits in mask and restart the miss counters of cleared joints. */
void sup_clear(sup_t *s, uint16_t mask);

/* True while a fault of SUP_F_SAFE_MASK is latched. */
bool sup_safe_state(const sup_t *s);

#endif /* SUPERV_H */
