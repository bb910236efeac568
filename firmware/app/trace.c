#include "trace.h"

void trc_init(trc_t *t)
{
    t->state = TRC_IDLE;
    t->trig_mask = 0;
    t->length = 0;
    t->pre = 0;
    t->decimation = 1;
    t->head = 0;
    t->filled = 0;
    t->total = 0;
    t->stream = false;
    t->post_left = 0;
    t->phase = 0;
    t->trig_source = 0;
    t->trig_tick = 0;
}

bool trc_arm(trc_t *t, uint32_t trig_mask, uint32_t length, uint32_t pre, uint32_t decimation)
{
    if (length == 0u || length > TRC_DEPTH || pre >= length || decimation == 0u) {
        return false;
    }
    trc_init(t);
    t->trig_mask = trig_mask;
    t->length = length;
    t->pre = pre;
    t->decimation = decimation;
    t->state = TRC_ARMED;
    return true;
}

bool trc_set_stream(trc_t *t, bool on)
{
    if (t->state != TRC_ARMED) {
        return false;
    }
    t->stream = on;
    return true;
}

bool trc_trigger(trc_t *t, uint32_t source, uint32_t tick)
{
    if (t->state != TRC_ARMED) {
        return false;
    }
    if (source != TRC_TRIG_REQUEST && (t->trig_mask & source) == 0u) {
        return false;
    }
    t->state = TRC_TRIGGERED;
    t->trig_source = source;
    t->trig_tick = tick;
    t->post_left = t->length - (t->filled < t->pre ? t->filled : t->pre);
    if (t->filled > t->pre) {
        t->filled = t->pre;  /* older pre-trigger samples drop out of the record */
    }
    t->total = t->filled;
    t->phase = 0;
    return true;
}

void trc_sample(trc_t *t, const int32_t v[TRC_CHANNELS])
{
    if (t->state != TRC_ARMED && t->state != TRC_TRIGGERED) {
        return;
    }
    if (t->phase != 0u) {
        t->phase = (t->phase + 1u) % t->decimation;
        return;
    }
    t->phase = (t->phase + 1u) % t->decimation;
    for (unsigned c = 0; c < TRC_CHANNELS; c++) {
        t->buf[t->head][c] = v[c];
    }
    t->head = (t->head + 1u) % t->length;
    if (t->state == TRC_ARMED) {
        /* keep at most `pre` samples: the ring is `length` long, trimmed at trigger */
        if (t->filled < t->length) {
            t->filled++;
        }
        if (t->filled > t->pre) {
            t->filled = t->pre;
        }
    } else if (t->stream) {
        if (t->filled < t->length) {
            t->filled++;
        }
        t->total++;
        if (t->total == UINT32_MAX) {
            t->state = TRC_DONE;  /* the next index would wrap */
        }
    } else {
        t->filled++;
        t->total++;
        t->post_left--;
        if (t->post_left == 0u) {
            t->state = TRC_DONE;
        }
    }
}

void trc_abort(trc_t *t)
{
    if (t->state == TRC_TRIGGERED) {
        t->state = TRC_DONE;
    } else if (t->state == TRC_ARMED) {
        t->state = TRC_IDLE;
        t->filled = 0;
    }
}

trc_state_t trc_state(const trc_t *t)
{
    return t->state;
}

/* what a record holds: TRC_TRIGGERED or TRC_DONE (an armed ring is not a record yet) */
static bool trc_recorded(const trc_t *t)
{
    return t->state == TRC_DONE || t->state == TRC_TRIGGERED;
}

uint32_t trc_count(const trc_t *t)
{
    return trc_recorded(t) ? t->total : 0u;
}

bool trc_is_stream(const trc_t *t)
{
    return t->stream;
}

uint32_t trc_first(const trc_t *t)
{
    return trc_recorded(t) ? t->total - t->filled : 0u;
}

int32_t trc_get(const trc_t *t, uint32_t i, uint32_t ch)
{
    if (!trc_recorded(t) || i >= t->total || t->total - i > t->filled || ch >= TRC_CHANNELS) {
        return 0;
    }
    /* the newest sample sits just before head; sample i is total - i places back */
    uint32_t pos = (t->head + t->length - (t->total - i)) % t->length;
    return t->buf[pos][ch];
}
