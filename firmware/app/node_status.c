/*
 * node_status.c - the node's status frames: HEARTBEAT and CAN_STATUS.
 */
#include "node.h"

#include "flexarm.h"
#include "node_internal.h"

void node_send_heartbeat(node_t *n)
{
    struct flexarm_heartbeat_t m;
    m.state = node_state(n);
    m.faults = node_faults(n);
    m.mode_j1 = (uint8_t)nctl_mode(&n->ctl, 0);
    m.mode_j2 = (uint8_t)nctl_mode(&n->ctl, 1);
    m.mode_j3 = (uint8_t)nctl_mode(&n->ctl, 2);
    m.moving = 0;
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        if (nctl_moving(&n->ctl, j)) {
            m.moving = (uint8_t)(m.moving | (1u << j));
        }
    }
    m.trace_state = trc_state(&n->trc) == TRC_DONE ? 1u : 0u;
    m.tick = n->tick & 0xFFFFFFu;
    uint8_t d[FLEXARM_HEARTBEAT_LENGTH];
    (void)flexarm_heartbeat_pack(d, &m, sizeof d);
    node_send(n, FLEXARM_HEARTBEAT_FRAME_ID, d, FLEXARM_HEARTBEAT_LENGTH);
}

static uint16_t node_sat16(uint32_t v)
{
    return v > 0xFFFFu ? (uint16_t)0xFFFFu : (uint16_t)v;
}

void node_send_can_status(node_t *n)
{
    hal_can_status_t st = {0};
    (void)hal_can_status(&st);   /* a port that cannot tell reports zeros */
    struct flexarm_can_status_t m;
    m.tec = st.tx_errors;
    m.rec = st.rx_errors;
    m.error_warning = (st.state & HAL_CAN_ST_WARNING) != 0u ? 1u : 0u;
    m.error_passive = (st.state & (HAL_CAN_ST_PASSIVE | HAL_CAN_ST_BUS_OFF)) != 0u ? 1u : 0u;
    m.bus_off = (st.state & HAL_CAN_ST_BUS_OFF) != 0u ? 1u : 0u;
    m.last_error = (uint8_t)(st.last_error & 7u);
    m.bus_off_count = node_sat16(st.bus_off_count);
    m.bus_off_recoveries = node_sat16(st.bus_off_recoveries);
    m.rx_overruns = st.rx_overruns > 0xFFu ? (uint8_t)0xFFu : (uint8_t)st.rx_overruns;
    uint8_t d[FLEXARM_CAN_STATUS_LENGTH];
    (void)flexarm_can_status_pack(d, &m, sizeof d);
    node_send(n, FLEXARM_CAN_STATUS_FRAME_ID, d, FLEXARM_CAN_STATUS_LENGTH);
}
