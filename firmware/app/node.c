/*
 * node.c - the node's start (node_init), its CAN ids and sending, state queries.
 * The other parts of the node are in node_*.c (see node_internal.h).
 */
#include "node.h"

#include "flexarm.h"
#include "node_internal.h"

size_t node_sizeof(void)
{
    return sizeof(node_t);
}

uint16_t node_can_id(const node_t *n, uint16_t dbc_id)
{
    switch (dbc_id) {
    case FLEXARM_STOP_REQ_FRAME_ID:
    case FLEXARM_PARAM_RSP_FRAME_ID:
    case FLEXARM_CMD_RSP_FRAME_ID:
    case FLEXARM_TRACE_DATA_FRAME_ID:
    case FLEXARM_PARAM_REQ_FRAME_ID:
    case FLEXARM_MOVE_REQ_FRAME_ID:
    case FLEXARM_MODE_REQ_FRAME_ID:
    case FLEXARM_CLEAR_REQ_FRAME_ID:
    case FLEXARM_TRACE_REQ_FRAME_ID:
    case FLEXARM_HEARTBEAT_FRAME_ID:
    case FLEXARM_CAN_STATUS_FRAME_ID:
    case FLEXARM_MOVE_AT_REQ_FRAME_ID:
        return (uint16_t)(dbc_id + n->node_id - 1u);
    default:
        return dbc_id;
    }
}

void node_send(node_t *n, uint16_t dbc_id, const uint8_t *data, uint8_t len)
{
    hal_can_frame_t f;
    f.id = node_can_id(n, dbc_id);
    f.len = len;
    for (uint8_t i = 0; i < HAL_CAN_MAX_DLC; i++) {
        f.data[i] = i < len ? data[i] : 0u;
    }
    if (hal_can_send(&f) != HAL_OK) {
        n->tx_dropped++;
    }
}

static void node_apply_filters(node_t *n)
{
    static const uint16_t req[] = {FLEXARM_STOP_REQ_FRAME_ID, FLEXARM_PARAM_REQ_FRAME_ID,
                                   FLEXARM_MOVE_REQ_FRAME_ID, FLEXARM_MODE_REQ_FRAME_ID,
                                   FLEXARM_CLEAR_REQ_FRAME_ID, FLEXARM_TRACE_REQ_FRAME_ID,
                                   FLEXARM_MOVE_AT_REQ_FRAME_ID};
    hal_can_filter_t flt[1u + sizeof req / sizeof req[0] + 3u + 1u];
    flt[0].id = 0x180u; /* SENSOR_J* 0x181..0x183 and SENSOR_AUX_J* 0x191..0x193 */
    flt[0].mask = 0x7E0u;
    flt[1u + sizeof req / sizeof req[0] + 3u].id = FLEXARM_SENSOR_TRACKER_FRAME_ID; /* the NBS tracker, 0x1A0 */
    flt[1u + sizeof req / sizeof req[0] + 3u].mask = 0x7FFu;
    for (size_t i = 0; i < sizeof req / sizeof req[0]; i++) {
        flt[i + 1u].id = node_can_id(n, req[i]);
        flt[i + 1u].mask = 0x7FFu;
    }
    /* our own transmit ids, to notice a second node using them (SUP_F_ID_CLASH) */
    static const uint16_t own[] = {FLEXARM_SYNC_FRAME_ID, FLEXARM_COMMAND_FRAME_ID,
                                   FLEXARM_HEARTBEAT_FRAME_ID};
    for (size_t i = 0; i < 3u; i++) {
        flt[1u + sizeof req / sizeof req[0] + i].id = node_can_id(n, own[i]);
        flt[1u + sizeof req / sizeof req[0] + i].mask = 0x7FFu;
    }
    (void)hal_can_set_filters(flt, sizeof flt / sizeof flt[0]);
}

void node_init(node_t *n, uint8_t node_id)
{
    n->node_id = (node_id >= 1u && node_id <= 15u) ? node_id : 1u;
    par_defaults(&n->par);
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        n->saved[i] = prm_table[i].def;
    }
    n->saved_valid = false;
    sup_init(&n->sup);
    trc_init(&n->trc);
    nctl_init(&n->ctl);
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        e2e_rx_init(&n->rx_sensor[j]);
        e2e_rx_init(&n->rx_aux[j]);
        n->last_enc[j] = 0;
        n->enc_seen[j] = false;
        n->accel_same[j] = 0;
        n->follow_ticks[j] = 0;
        n->follow_active[j] = false;
        n->angle_q27[j] = 0;
        n->tip_acc_q24[j] = 0;
        n->rate_q24[j] = 0;
        n->command[j] = 0;
        n->rx.encoder[j] = 0;
        n->rx.accel[j] = 0;
        n->rx.tach[j] = 0;
        n->rx.strain[j] = 0;
        n->out.dac[j] = 0;
    }
    for (unsigned i = 0; i < NODE_MODES; i++) {
        e2e_rx_init(&n->rx_modal[i]);
        n->rx.modal_delta[i] = 0;
        n->rx.modal_rate[i] = 0;
    }
    e2e_rx_init(&n->rx_tracker);
    for (unsigned i = 0; i < 3u; i++) {
        n->rx.tracker[i] = 0;
    }
    n->got_tracker = false;
    n->tracker_need = false;
    n->tracker_bad = false;
    n->rx.valid = 0;
    n->in = n->rx;
    n->out.flags = 0;
    n->e2e = (e2e_counts_t){{0, 0, 0, 0}, 0, 0, 0, 0};
    n->tick = 0;
    n->started = false;
    n->tick_open = false;
    n->aux_tick = false;
    n->got = 0;
    n->got_aux = 0;
    n->got_modal = 0;
    n->modal_need = 0;
    n->modal_sampled = false;
    n->got_bad = 0;
    n->sampled = 0;
    n->was_safe = false;
    n->prev_faults = 0;
    n->ticks = 0;
    n->unknown_id = 0;
    n->bad_length = 0;
    n->deadline_miss = 0;
    n->overruns = 0;
    n->bad_request = 0;
    n->param_busy = 0;
    n->tx_dropped = 0;
    n->id_clash = 0;
    n->uploading = false;
    n->up_sample = 0;
    n->up_channel = 0;
    n->up_end = 0;
    n->at_mask = 0;
    n->at_staged = 0;
    n->at_tick = 0;
    n->at_dropped = 0;
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        n->at_target[j] = 0;
        n->at_duration[j] = 0;
        n->at_profile[j] = 0;
    }

    node_load_boot_record(n);
    if (!n->ctl.configured) {
        (void)nctl_configure(&n->ctl, &n->par, 0);
    }
    node_apply_filters(n);
}

bool node_moving(const node_t *n)
{
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        if (nctl_moving(&n->ctl, j)) {
            return true;
        }
    }
    return false;
}

uint16_t node_faults(const node_t *n)
{
    return n->sup.faults;
}

uint8_t node_state(const node_t *n)
{
    if (!n->started) {
        return NODE_STATE_BOOT;
    }
    return sup_safe_state(&n->sup) ? NODE_STATE_FAULT : NODE_STATE_OPERATIONAL;
}
