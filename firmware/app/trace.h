/*
 * trace.h - the node's trace recorder: TRC_CHANNELS int32 signals sampled every
 * `decimation` ticks into a ring of up to TRC_DEPTH samples, with a pre-trigger.
 *
 * States: TRC_IDLE -> trc_arm -> TRC_ARMED (ring keeps the newest `pre` samples) ->
 * trigger (move start / fault / request, if enabled in the arm mask; a request always
 * triggers) -> TRC_TRIGGERED (records length - pre more samples) -> TRC_DONE.
 * Samples are read back oldest first (index 0 = `pre` samples before the trigger, or
 * fewer if the trigger came early) with trc_get. Memory: TRC_DEPTH * TRC_CHANNELS * 4 B.
 *
 * Streaming (trc_set_stream): a triggered record does not end after `length` samples but
 * keeps recording until trc_abort, the ring holding the newest `length` of them. Sample
 * indices keep counting (index i = the i-th sample of the record), so a host that reads
 * the record while it grows, faster than it is written, gets all of it, of any length;
 * trc_first says which samples the ring still holds.
 */
#ifndef TRACE_H
#define TRACE_H

#include <stdbool.h>
#include <stdint.h>

#include "flexarm_consts.h"

#define TRC_CHANNELS 4u
#define TRC_DEPTH 2048u

/* Trigger bits TRC_TRIG_* and states TRC_STATE_*: protocol/params.toml [const.*]. */
typedef enum { TRC_IDLE = TRC_STATE_IDLE, TRC_ARMED = TRC_STATE_ARMED, TRC_TRIGGERED = TRC_STATE_TRIGGERED,
               TRC_DONE = TRC_STATE_DONE } trc_state_t;

typedef struct {
    int32_t buf[TRC_DEPTH][TRC_CHANNELS];
    trc_state_t state;
    uint32_t trig_mask;   /* TRC_TRIG_* enabled by trc_arm */
    uint32_t length;      /* samples of a complete record, <= TRC_DEPTH */
    uint32_t pre;         /* pre-trigger samples, < length */
    uint32_t decimation;  /* ticks per sample, >= 1 */
    uint32_t head;        /* next write position in buf */
    uint32_t filled;      /* valid samples in the ring (<= length) */
    uint32_t total;       /* samples of the record so far (> filled once a stream wraps) */
    bool stream;          /* keep recording past `length` (trc_set_stream) */
    uint32_t post_left;   /* samples still to record after the trigger */
    uint32_t phase;       /* ticks since the last sample */
    uint32_t trig_source; /* TRC_TRIG_* that fired */
    uint32_t trig_tick;   /* tick of the trigger */
} trc_t;

void trc_init(trc_t *t);

/* Start a new record. Returns false (nothing changed) for length 0 or > TRC_DEPTH,
 * pre >= length, or decimation 0. */
bool trc_arm(trc_t *t, uint32_t trig_mask, uint32_t length, uint32_t pre, uint32_t decimation);

/* Make the armed record a stream (on) or a record of `length` samples (off, as armed).
 * Returns false (nothing changed) unless the record is TRC_ARMED. */
bool trc_set_stream(trc_t *t, bool on);

/* A trigger event of source TRC_TRIG_* at tick; effective only while TRC_ARMED and the
 * source is enabled (requests always are). Returns true if it triggered. */
bool trc_trigger(trc_t *t, uint32_t source, uint32_t tick);

/* Offer this tick's channel values; stored when armed/triggered and the decimation
 * phase matches. */
void trc_sample(trc_t *t, const int32_t v[TRC_CHANNELS]);

/* Stop recording: a triggered record keeps what it has and becomes TRC_DONE; an armed
 * one is discarded (TRC_IDLE). */
void trc_abort(trc_t *t);

trc_state_t trc_state(const trc_t *t);

/* Samples recorded so far (TRC_DONE or TRC_TRIGGERED; else 0): the next sample's index.
 * Without streaming every one of them is held. */
uint32_t trc_count(const trc_t *t);

/* Whether the record is a stream (trc_set_stream). */
bool trc_is_stream(const trc_t *t);

/* Index of the oldest sample still held (0 unless a stream has wrapped). */
uint32_t trc_first(const trc_t *t);

/* Sample i (0 = the record's first) of channel ch; 0 unless trc_first <= i < trc_count. */
int32_t trc_get(const trc_t *t, uint32_t i, uint32_t ch);

#endif /* TRACE_H */
