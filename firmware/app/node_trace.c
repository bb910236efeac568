/*
 * node_trace.c - the trace service (node_trace: arm, trigger, upload, abort, status),
 * the recorded values, and the TRACE_DATA upload sent at each tick's end.
 */
#include "node.h"

#include "flexarm.h"
#include "node_internal.h"

void node_upload(node_t *n)
{
    uint32_t count = n->up_end;
    uint32_t budget = (uint32_t)par_get(&n->par, PRM_TRACE_UPLOAD_PER_TICK);
    static const unsigned sig_idx[TRC_CHANNELS] = {PRM_TRACE_SIG0, PRM_TRACE_SIG1,
                                                   PRM_TRACE_SIG2, PRM_TRACE_SIG3};
    while (n->uploading && budget > 0u) {
        if (n->up_sample >= count) {
            n->uploading = false;
            break;
        }
        if (n->up_sample < trc_first(&n->trc)) {
            /* a stream overwrote what was not sent yet: stop rather than send other samples;
             * the host misses the Last frame and the values */
            n->uploading = false;
            break;
        }
        if (par_get(&n->par, sig_idx[n->up_channel]) == 0) {
            n->up_channel++;
        } else {
            struct flexarm_trace_data_t m;
            m.sample = (uint16_t)n->up_sample;   /* record index mod 2^16 */
            m.channel = (uint8_t)n->up_channel;
            m.value = trc_get(&n->trc, n->up_sample, n->up_channel);
            n->up_channel++;
            /* the last frame of the upload is the last enabled channel of the last sample */
            unsigned c = n->up_channel;
            while (c < TRC_CHANNELS && par_get(&n->par, sig_idx[c]) == 0) {
                c++;
            }
            m.last = (c >= TRC_CHANNELS && n->up_sample + 1u >= count) ? 1u : 0u;
            uint8_t d[FLEXARM_TRACE_DATA_LENGTH];
            (void)flexarm_trace_data_pack(d, &m, sizeof d);
            node_send(n, FLEXARM_TRACE_DATA_FRAME_ID, d, FLEXARM_TRACE_DATA_LENGTH);
            budget--;
        }
        if (n->up_channel >= TRC_CHANNELS) {
            n->up_channel = 0;
            n->up_sample++;
        }
    }
}

int node_trace(node_t *n, uint8_t op, uint16_t arg, int32_t *result)
{
    int st = PAR_OK;
    switch (op) {
    case NODE_TRACE_ARM:
        n->uploading = false;
        if (!trc_arm(&n->trc, arg, (uint32_t)par_get(&n->par, PRM_TRACE_LENGTH),
                     (uint32_t)par_get(&n->par, PRM_TRACE_PRETRIGGER),
                     (uint32_t)par_get(&n->par, PRM_TRACE_DECIMATION))) {
            st = PAR_ERANGE;
        } else {
            (void)trc_set_stream(&n->trc, par_get(&n->par, PRM_TRACE_STREAM) != 0);
        }
        break;
    case NODE_TRACE_TRIGGER:
        if (!trc_trigger(&n->trc, TRC_TRIG_REQUEST, n->tick)) {
            st = PAR_EBUSY;
        }
        break;
    case NODE_TRACE_UPLOAD: {
        trc_state_t ts = trc_state(&n->trc);
        uint32_t count = trc_count(&n->trc);
        uint32_t back = (uint16_t)(count - arg);   /* samples from the start to the count */
        if (ts != TRC_DONE && !(ts == TRC_TRIGGERED && trc_is_stream(&n->trc))) {
            st = PAR_EBUSY;
        } else if (back == 0u || back > count - trc_first(&n->trc)) {
            st = PAR_ERANGE;   /* nothing new from there, or no longer held */
        } else {
            n->uploading = true;
            n->up_sample = count - back;
            n->up_end = count;
            n->up_channel = 0;
        }
        break;
    }
    case NODE_TRACE_ABORT:
        trc_abort(&n->trc);
        n->uploading = false;
        break;
    case NODE_TRACE_STATUS:
        break;
    default:
        st = PAR_EBADREQ;
        break;
    }
    *result = (int32_t)((uint32_t)trc_state(&n->trc) | (trc_count(&n->trc) << 8));
    return st;
}

uint32_t node_trace_count(const node_t *n)
{
    return trc_count(&n->trc);
}

int32_t node_trace_value(const node_t *n, uint32_t sample, uint32_t ch)
{
    return trc_get(&n->trc, sample, ch);
}
