/*
 * e2e.h - end-to-end protection of cyclic frames, AUTOSAR E2E profile 1 style.
 *
 * Layout shared by every cyclic frame of protocol/flexarm.dbc (FxE2E = 1):
 *   byte 0         CRC-8 SAE J1850 (crc.h) over: data id low byte, data id high byte,
 *                  then payload bytes 1..len-1. Data id = the 11-bit CAN id.
 *   byte 1 [3:0]   counter 0..14 (15 is never sent), +1 per transmission, wraps 14 -> 0.
 *
 * Receive classification of a frame against the last accepted counter:
 *   E2E_OK         counter advanced by exactly 1 (or first frame after e2e_rx_init)
 *   E2E_LOST_SOME  counter advanced by 2..max_delta: frames were lost, this one is good
 *   E2E_REPEATED   counter unchanged: a duplicate, not to be used again
 *   E2E_WRONG      bad length, bad CRC, counter 15 or a jump above max_delta
 * The state advances on OK, LOST_SOME and on a counter jump (resynchronises on the
 * next good frame), never on length/CRC errors.
 */
#ifndef E2E_H
#define E2E_H

#include <stdbool.h>
#include <stdint.h>

#define E2E_COUNTER_MOD 15u

typedef enum { E2E_OK = 0, E2E_REPEATED = 1, E2E_LOST_SOME = 2, E2E_WRONG = 3 } e2e_class_t;

/* Why a frame was classified E2E_WRONG (E2E_CAUSE_NONE otherwise). */
typedef enum {
    E2E_CAUSE_NONE = 0,
    E2E_CAUSE_LENGTH = 1,
    E2E_CAUSE_CRC = 2,
    E2E_CAUSE_COUNTER = 3,  /* counter 15, jump above max_delta, or not the expected one */
    E2E_CAUSE_VALUE = 4     /* a signal outside its declared or plausible range */
} e2e_cause_t;

/* Receiver state of one data id. */
typedef struct {
    uint8_t last;  /* last accepted counter 0..14 */
    bool seen;     /* false until the first good frame */
} e2e_rx_t;

/* Frames counted per class (and per cause of E2E_WRONG). */
typedef struct {
    uint32_t n[4];        /* indexed by e2e_class_t */
    uint32_t bad_length;
    uint32_t bad_crc;
    uint32_t bad_counter;
    uint32_t bad_value;
} e2e_counts_t;

/* CRC byte of a frame with CAN id `id` and payload data[0..len-1] (len >= 2). */
uint8_t e2e_crc(uint16_t id, const uint8_t *data, uint8_t len);

/* Write counter (taken mod 15) into byte 1 [3:0], then the CRC into byte 0. */
void e2e_protect(uint16_t id, uint8_t *data, uint8_t len, uint32_t counter);

/* Counter carried by a frame (byte 1 [3:0]); len must be >= 2. */
uint8_t e2e_counter(const uint8_t *data);

void e2e_rx_init(e2e_rx_t *rx);

/* Classify one received frame (expected_len from the DBC, max_delta 1..7) and
 * update rx. *cause (may be NULL) receives the E2E_WRONG cause. */
e2e_class_t e2e_check(e2e_rx_t *rx, uint16_t id, const uint8_t *data, uint8_t len,
                      uint8_t expected_len, uint8_t max_delta, e2e_cause_t *cause);

/* Add one classification to counts. */
void e2e_count(e2e_counts_t *counts, e2e_class_t cls, e2e_cause_t cause);

#endif /* E2E_H */
