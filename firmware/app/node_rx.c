/*
 * node_rx.c - received frames (node_on_frame): the cyclic sensor frames (E2E check,
 * freshness for this tick, plausibility) into the tick's inputs, the requests decoded,
 * served and answered (PARAM_RSP, CMD_RSP), the own-id clash check.
 */
#include "node.h"

#include "flexarm.h"
#include "node_internal.h"

/* E2E counter window of sensor frames: sup.max_delta_counter, but at least
 * sup.miss_limit (at most 7, e2e.h): a loss of fewer ticks than the latch limit must not
 * turn the next good frame into a counter error, which would make it one bad tick more
 * and latch a loss below the limit (found by the soak run). Freshness is checked
 * anyway: the counter must be the one of this tick's SYNC. */
static uint8_t node_max_delta(const node_t *n)
{
    int32_t d = par_get(&n->par, PRM_SUP_MAX_DELTA_COUNTER);
    int32_t m = par_get(&n->par, PRM_SUP_MISS_LIMIT);
    if (m > d) {
        d = m;
    }
    return (uint8_t)(d > 7 ? 7 : d);
}

/* The checks every cyclic sensor frame passes: e2e_check (length, CRC, counter window),
 * then the counter of this tick's SYNC and the first good frame of its kind this tick
 * (`already`). Usable frames come back E2E_OK or E2E_LOST_SOME with *before holding the
 * receiver state, which the caller restores when it refuses the values: a refused frame
 * does not advance the E2E state. */
static e2e_class_t node_rx_fresh(node_t *n, e2e_rx_t *rx, const hal_can_frame_t *f, uint8_t len,
                                 bool already, e2e_rx_t *before, e2e_cause_t *cause)
{
    *before = *rx;
    e2e_class_t cls = e2e_check(rx, f->id, f->data, f->len, len, node_max_delta(n), cause);
    if ((cls == E2E_OK || cls == E2E_LOST_SOME) &&
        (!n->tick_open || e2e_counter(f->data) != n->tick % E2E_COUNTER_MOD || already)) {
        *rx = *before;
        *cause = E2E_CAUSE_COUNTER;
        return E2E_WRONG;  /* late, stale or not for this tick */
    }
    return cls;
}

static void node_sensor_frame(node_t *n, unsigned j, const hal_can_frame_t *f)
{
    e2e_cause_t cause;
    e2e_rx_t before;
    e2e_class_t cls = node_rx_fresh(n, &n->rx_sensor[j], f, FLEXARM_SENSOR_J1_LENGTH, ((n->got >> j) & 1u) != 0u,
                                    &before, &cause);
    struct flexarm_sensor_j1_t m;
    if (cls == E2E_OK || cls == E2E_LOST_SOME) {
        (void)flexarm_sensor_j1_unpack(&m, f->data, f->len);
        if ((m.status & 0x2u) != 0u) {
            cls = E2E_WRONG;  /* the sensor node reports an encoder error */
            cause = E2E_CAUSE_VALUE;
        } else {
            /* implausible values refused here too, so a later good frame can still serve */
            unsigned bad = node_implausible(n, j, m.encoder, m.accel);
            if (bad != SUP_BAD_MISSING) {
                cls = E2E_WRONG;
                cause = E2E_CAUSE_VALUE;
                sup_note(&n->sup, j, (sup_bad_t)bad);
            }
        }
        if (cls == E2E_WRONG) {
            n->rx_sensor[j] = before;
        }
    }
    e2e_count(&n->e2e, cls, cause);
    if (cls == E2E_WRONG && cause != E2E_CAUSE_COUNTER && n->tick_open) {
        n->got_bad |= 1u << j;
    }
    if (cls == E2E_OK || cls == E2E_LOST_SOME) {
        n->rx.encoder[j] = m.encoder;
        n->rx.accel[j] = m.accel;
        n->got |= 1u << j;
    }
}

static void node_aux_frame(node_t *n, unsigned j, const hal_can_frame_t *f)
{
    e2e_cause_t cause;
    e2e_rx_t before;
    e2e_class_t cls = node_rx_fresh(n, &n->rx_aux[j], f, FLEXARM_SENSOR_AUX_J1_LENGTH,
                                    ((n->got_aux >> j) & 1u) != 0u, &before, &cause);
    e2e_count(&n->e2e, cls, cause);
    if (cls == E2E_OK || cls == E2E_LOST_SOME) {
        struct flexarm_sensor_aux_j1_t m;
        (void)flexarm_sensor_aux_j1_unpack(&m, f->data, f->len);
        n->rx.tach[j] = m.tach;
        n->rx.strain[j] = m.strain;
        n->got_aux |= 1u << j;
    }
}

/* SENSOR_MODAL_M<i>: layout of M1 for every mode (DBC). A saturated value is refused
 * as implausible: joint 0's sample of this tick is then bad (the supervisor counts it). */
static void node_modal_frame(node_t *n, unsigned i, const hal_can_frame_t *f)
{
    e2e_cause_t cause;
    e2e_rx_t before;
    e2e_class_t cls = node_rx_fresh(n, &n->rx_modal[i], f, FLEXARM_SENSOR_MODAL_M1_LENGTH,
                                    ((n->got_modal >> i) & 1u) != 0u, &before, &cause);
    struct flexarm_sensor_modal_m1_t m;
    if (cls == E2E_OK || cls == E2E_LOST_SOME) {
        (void)flexarm_sensor_modal_m1_unpack(&m, f->data, f->len);
        if ((m.status & 0x1u) != 0u) {
            cls = E2E_WRONG;
            cause = E2E_CAUSE_VALUE;
            n->rx_modal[i] = before;
        }
    }
    e2e_count(&n->e2e, cls, cause);
    if (cls == E2E_WRONG && cause != E2E_CAUSE_COUNTER && n->tick_open) {
        n->got_bad |= 1u;
    }
    if (cls == E2E_OK || cls == E2E_LOST_SOME) {
        n->rx.modal_delta[i] = m.delta;
        n->rx.modal_rate[i] = m.delta_dot;
        n->got_modal |= 1u << i;
    }
}

/* SENSOR_TRACKER (node.tracker_enable): the end-point position of this tick; a clipped reading
 * (Status bit0) is refused as a value error. */
static void node_tracker_frame(node_t *n, const hal_can_frame_t *f)
{
    e2e_cause_t cause;
    e2e_rx_t before;
    e2e_class_t cls = node_rx_fresh(n, &n->rx_tracker, f, FLEXARM_SENSOR_TRACKER_LENGTH, n->got_tracker, &before,
                                    &cause);
    struct flexarm_sensor_tracker_t m;
    if (cls == E2E_OK || cls == E2E_LOST_SOME) {
        (void)flexarm_sensor_tracker_unpack(&m, f->data, f->len);
        if ((m.status & 0x1u) != 0u) {
            cls = E2E_WRONG;
            cause = E2E_CAUSE_VALUE;
            n->rx_tracker = before;
        }
    }
    e2e_count(&n->e2e, cls, cause);
    if (cls == E2E_WRONG && cause != E2E_CAUSE_COUNTER && n->tick_open) {
        n->tracker_bad = true;
    }
    if (cls == E2E_OK || cls == E2E_LOST_SOME) {
        n->rx.tracker[0] = m.x;
        n->rx.tracker[1] = m.y;
        n->rx.tracker[2] = m.z;
        n->got_tracker = true;
    }
}

static void node_param_rsp(node_t *n, uint8_t op, uint8_t status, uint8_t seq, uint16_t id,
                           int32_t value)
{
    struct flexarm_param_rsp_t m;
    m.op = (uint8_t)(op & 0xFu);
    m.status = (uint8_t)(status & 0xFu);
    m.seq = seq;
    m.param_id = id;
    m.value = value;
    uint8_t d[FLEXARM_PARAM_RSP_LENGTH];
    (void)flexarm_param_rsp_pack(d, &m, sizeof d);
    node_send(n, FLEXARM_PARAM_RSP_FRAME_ID, d, FLEXARM_PARAM_RSP_LENGTH);
    if (status != PAR_OK) {
        n->bad_request++;
    }
}

static void node_cmd_rsp(node_t *n, uint8_t req, int status, uint8_t seq, uint8_t joint,
                         int32_t value)
{
    struct flexarm_cmd_rsp_t m;
    m.req = req;
    m.status = (uint8_t)status;
    m.seq = seq;
    m.joint = joint;
    m.value = value;
    uint8_t d[FLEXARM_CMD_RSP_LENGTH];
    (void)flexarm_cmd_rsp_pack(d, &m, sizeof d);
    node_send(n, FLEXARM_CMD_RSP_FRAME_ID, d, FLEXARM_CMD_RSP_LENGTH);
    if (status != PAR_OK) {
        n->bad_request++;
    }
}

/* Requests of the wrong length are answered with PAR_EBADREQ (seq from the byte
 * where the DBC puts it, when present) and change nothing. */
static bool node_len_ok(node_t *n, const hal_can_frame_t *f, uint8_t want, uint8_t req,
                        unsigned seq_byte)
{
    if (f->len == want) {
        return true;
    }
    n->bad_length++;
    uint8_t seq = f->len > seq_byte ? f->data[seq_byte] : 0u;
    if (req == 0u) {
        node_param_rsp(n, f->len > 0u ? (uint8_t)(f->data[0] & 0xFu) : 0u, PAR_EBADREQ, seq, 0, 0);
    } else {
        node_cmd_rsp(n, req, PAR_EBADREQ, seq, 0, 0);
    }
    return false;
}

/* A cyclic sensor frame (SENSOR_J*, SENSOR_AUX_J*, SENSOR_MODAL_M*, SENSOR_TRACKER) to the tick's
 * inputs; false when the id is none of them. */
static bool node_on_sensor_frame(node_t *n, const hal_can_frame_t *f)
{
    uint16_t id = f->id;
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        if (id == FLEXARM_SENSOR_J1_FRAME_ID + j) {
            if (j < node_joints(n)) {
                node_sensor_frame(n, j, f);
            } else {
                n->unknown_id++;
            }
            return true;
        }
        if (id == FLEXARM_SENSOR_AUX_J1_FRAME_ID + j) {
            if (!n->aux_tick) {
                return true;  /* auxiliary sensors not used: their frames are ignored */
            }
            if (j < node_joints(n)) {
                node_aux_frame(n, j, f);
            } else {
                n->unknown_id++;
            }
            return true;
        }
    }
    if (id == FLEXARM_SENSOR_TRACKER_FRAME_ID) {
        if (par_get(&n->par, PRM_NODE_TRACKER_ENABLE) != 0) {
            node_tracker_frame(n, f);
        } else {
            n->unknown_id++;  /* not read without node.tracker_enable */
        }
        return true;
    }
    if (id >= FLEXARM_SENSOR_MODAL_M1_FRAME_ID && id < FLEXARM_SENSOR_MODAL_M1_FRAME_ID + NODE_MODES) {
        unsigned i = (unsigned)(id - FLEXARM_SENSOR_MODAL_M1_FRAME_ID);
        if (((n->modal_need >> i) & 1u) != 0u) {
            node_modal_frame(n, i, f);  /* modes the node does not read are ignored */
        }
        return true;
    }
    return false;
}

/* A request frame for this node, decoded, served and answered; other ids are counted
 * unknown. */
static void node_on_request(node_t *n, const hal_can_frame_t *f)
{
    uint16_t id = f->id;
    if (id == node_can_id(n, FLEXARM_PARAM_REQ_FRAME_ID)) {
        if (!node_len_ok(n, f, FLEXARM_PARAM_REQ_LENGTH, 0u, 1u)) {
            return;
        }
        struct flexarm_param_req_t m;
        (void)flexarm_param_req_unpack(&m, f->data, f->len);
        int32_t result = 0;
        int st = node_param(n, m.op, m.param_id, m.value, &result);
        node_param_rsp(n, m.op, (uint8_t)st, m.seq, m.param_id, result);
    } else if (id == node_can_id(n, FLEXARM_STOP_REQ_FRAME_ID)) {
        if (!node_len_ok(n, f, FLEXARM_STOP_REQ_LENGTH, NODE_REQ_STOP, 1u)) {
            return;
        }
        struct flexarm_stop_req_t m;
        (void)flexarm_stop_req_unpack(&m, f->data, f->len);
        node_cmd_rsp(n, NODE_REQ_STOP, node_stop(n, m.joint_mask), m.seq, m.joint_mask, 0);
    } else if (id == node_can_id(n, FLEXARM_MOVE_REQ_FRAME_ID)) {
        if (!node_len_ok(n, f, FLEXARM_MOVE_REQ_LENGTH, NODE_REQ_MOVE, 1u)) {
            return;
        }
        struct flexarm_move_req_t m;
        (void)flexarm_move_req_unpack(&m, f->data, f->len);
        int st = node_move(n, m.joint, m.target, m.duration_ms, m.profile);
        node_cmd_rsp(n, NODE_REQ_MOVE, st, m.seq, m.joint, m.target);
    } else if (id == node_can_id(n, FLEXARM_MOVE_AT_REQ_FRAME_ID)) {
        if (!node_len_ok(n, f, FLEXARM_MOVE_AT_REQ_LENGTH, NODE_REQ_MOVE_AT, 1u)) {
            return;
        }
        struct flexarm_move_at_req_t m;
        (void)flexarm_move_at_req_unpack(&m, f->data, f->len);
        uint32_t earliest = 0;
        int st = node_move_at(n, m.joint_mask, m.start_tick, &earliest);
        node_cmd_rsp(n, NODE_REQ_MOVE_AT, st, m.seq, m.joint_mask,
                     (int32_t)(st == PAR_OK ? m.start_tick : earliest));
    } else if (id == node_can_id(n, FLEXARM_MODE_REQ_FRAME_ID)) {
        if (!node_len_ok(n, f, FLEXARM_MODE_REQ_LENGTH, NODE_REQ_MODE, 1u)) {
            return;
        }
        struct flexarm_mode_req_t m;
        (void)flexarm_mode_req_unpack(&m, f->data, f->len);
        node_cmd_rsp(n, NODE_REQ_MODE, node_set_mode(n, m.joint, m.mode), m.seq, m.joint, m.mode);
    } else if (id == node_can_id(n, FLEXARM_CLEAR_REQ_FRAME_ID)) {
        if (!node_len_ok(n, f, FLEXARM_CLEAR_REQ_LENGTH, NODE_REQ_CLEAR, 2u)) {
            return;
        }
        struct flexarm_clear_req_t m;
        (void)flexarm_clear_req_unpack(&m, f->data, f->len);
        int st = node_clear(n, m.fault_mask);
        node_cmd_rsp(n, NODE_REQ_CLEAR, st, m.seq, 0, (int32_t)node_faults(n));
    } else if (id == node_can_id(n, FLEXARM_TRACE_REQ_FRAME_ID)) {
        if (!node_len_ok(n, f, FLEXARM_TRACE_REQ_LENGTH, NODE_REQ_TRACE, 1u)) {
            return;
        }
        struct flexarm_trace_req_t m;
        (void)flexarm_trace_req_unpack(&m, f->data, f->len);
        int32_t result = 0;
        int st = node_trace(n, m.op, m.arg, &result);
        node_cmd_rsp(n, NODE_REQ_TRACE, st, m.seq, m.op, result);
    } else {
        n->unknown_id++;
    }
}

void node_on_frame(node_t *n, const hal_can_frame_t *f)
{
    uint16_t id = f->id;
    if (id == FLEXARM_SYNC_FRAME_ID || id == FLEXARM_COMMAND_FRAME_ID ||
        id == node_can_id(n, FLEXARM_HEARTBEAT_FRAME_ID)) {
        /* a port never receives its own frames: another node transmits with our ids */
        n->id_clash++;
        sup_raise(&n->sup, SUP_F_ID_CLASH);
        return;
    }
    if (!node_on_sensor_frame(n, f)) {
        node_on_request(n, f);
    }
}
