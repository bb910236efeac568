/*
 * node_tick.c - the CAN tick: SYNC(k) at its start, the collection of this tick's
 * sensor frames, node_step and COMMAND(k) at its end with the periodic frames, and
 * the loop body of hal.h (node_run_tick).
 */
#include "node.h"

#include "flexarm.h"
#include "node_internal.h"

void node_tick_begin(node_t *n, uint32_t tick)
{
    if (n->started && tick != n->tick + 1u) {
        uint32_t gap = tick - n->tick - 1u;
        n->overruns += gap;
        sup_raise(&n->sup, SUP_F_OVERRUN);
        /* the skipped ticks sampled nothing: bad ticks for the sensor-loss count */
        sup_skip_at(&n->sup, tick, gap, node_joints(n), (uint32_t)par_get(&n->par, PRM_SUP_MISS_LIMIT));
    }
    n->started = true;
    n->tick = tick;
    n->tick_open = true;
    n->aux_tick = par_get(&n->par, PRM_NODE_AUX_ENABLE) != 0;  /* a change applies from a tick start */
    n->got = 0;
    n->got_aux = 0;
    n->got_modal = 0;
    n->modal_need = 0;
    if (par_get(&n->par, PRM_NODE_MODAL_ENABLE) != 0) {
        int32_t modes = par_get(&n->par, PRM_INV_N_MODES);
        modes = modes < 0 ? 0 : (modes > (int32_t)NODE_MODES ? (int32_t)NODE_MODES : modes);
        n->modal_need = (1u << (uint32_t)modes) - 1u;
    }
    n->got_bad = 0;
    n->got_tracker = false;
    n->tracker_bad = false;
    {
        int32_t per = par_get(&n->par, PRM_CTL_PERIOD_TICKS);
        n->tracker_need = par_get(&n->par, PRM_NODE_TRACKER_ENABLE) != 0 && per > 0 && tick % (uint32_t)per == 0u;
    }
    n->rx.valid = 0;
    struct flexarm_sync_t m = {0, 0};
    uint8_t d[FLEXARM_SYNC_LENGTH];
    (void)flexarm_sync_pack(d, &m, sizeof d);
    e2e_protect(FLEXARM_SYNC_FRAME_ID, d, FLEXARM_SYNC_LENGTH, tick);
    node_send(n, FLEXARM_SYNC_FRAME_ID, d, FLEXARM_SYNC_LENGTH);
}

bool node_tick_complete(const node_t *n)
{
    uint32_t need = (1u << node_joints(n)) - 1u;
    /* a joint whose frame of this tick came but was refused (CRC, length, implausible
     * values) sends no other one: do not wait for it */
    if (!n->tick_open || ((n->got | n->got_bad) & need) != need) {
        return false;
    }
    if ((n->got_modal & n->modal_need) != n->modal_need && (n->got_bad & 1u) == 0u) {
        return false;
    }
    if (n->tracker_need && !n->got_tracker && !n->tracker_bad) {
        return false;
    }
    return !n->aux_tick || (n->got_aux & need) == need;
}

void node_tick_end(node_t *n)
{
    if (!n->tick_open) {
        return;
    }
    uint32_t joints = node_joints(n);
    uint32_t need = (1u << joints) - 1u;
    uint32_t good = n->got & need;
    if (n->aux_tick) {
        good &= n->got_aux;
    }
    bool modal_in = n->modal_need != 0u && (n->got_modal & n->modal_need) == n->modal_need;
    if (n->modal_need != 0u && !modal_in) {
        good &= ~1u;  /* joint 0's sample includes its link's modal state */
    }
    for (unsigned j = 0; j < joints; j++) {
        if (((good >> j) & 1u) == 0u) {
            n->deadline_miss++;
        }
    }
    node_inputs_t in = n->rx;
    in.valid = good | (modal_in && (good & 1u) != 0u ? NODE_IN_MODAL : 0u) | (n->got_tracker ? NODE_IN_TRACKER : 0u);
    node_outputs_t out;
    node_step(n, n->tick, &in, &out);
    n->tick_open = false;

    struct flexarm_command_t m;
    m.crc = 0;
    m.counter = 0;
    m.flags = out.flags;
    m.dac1 = out.dac[0];
    m.dac2 = out.dac[1];
    m.dac3 = out.dac[2];
    uint8_t d[FLEXARM_COMMAND_LENGTH];
    (void)flexarm_command_pack(d, &m, sizeof d);
    e2e_protect(FLEXARM_COMMAND_FRAME_ID, d, FLEXARM_COMMAND_LENGTH, n->tick);
    node_send(n, FLEXARM_COMMAND_FRAME_ID, d, FLEXARM_COMMAND_LENGTH);

    uint32_t hb = (uint32_t)par_get(&n->par, PRM_NODE_HB_PERIOD_MS);
    if (n->tick % hb == 0u) {
        node_send_heartbeat(n);
    }
    if (n->tick % NODE_CAN_STATUS_PERIOD == NODE_CAN_STATUS_PHASE) {
        node_send_can_status(n);
    }
    node_upload(n);
}

bool node_run_tick(node_t *n)
{
    uint32_t k;
    hal_can_frame_t f;
    if (!hal_tick_wait(&k)) {
        return false;
    }
    node_tick_begin(n, k);
    while (!node_tick_complete(n)) {
        int r = hal_can_wait(&f);
        if (r <= 0) {
            break;
        }
        node_on_frame(n, &f);
    }
    node_tick_end(n);
    while (hal_can_receive(&f) == 1) {
        node_on_frame(n, &f);
    }
    return true;
}
