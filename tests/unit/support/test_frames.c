#include "test_frames.h"

#include "e2e.h"
#include "fake_hal.h"
#include "flexarm.h"

static hal_can_frame_t tf_frame(uint16_t id, const uint8_t *d, uint8_t len)
{
    hal_can_frame_t f;
    f.id = id;
    f.len = len;
    for (unsigned i = 0; i < 8u; i++) {
        f.data[i] = i < len ? d[i] : 0u;
    }
    return f;
}

hal_can_frame_t tf_sensor(unsigned joint, uint32_t counter, int32_t enc, int16_t acc, uint8_t status)
{
    struct flexarm_sensor_j1_t m = {0, 0, status, enc, acc};
    uint8_t d[8];
    (void)flexarm_sensor_j1_pack(d, &m, sizeof d);
    uint16_t id = (uint16_t)(FLEXARM_SENSOR_J1_FRAME_ID + joint);
    e2e_protect(id, d, 8, counter);
    return tf_frame(id, d, 8);
}

hal_can_frame_t tf_aux(unsigned joint, uint32_t counter, int16_t tach, int16_t strain)
{
    struct flexarm_sensor_aux_j1_t m = {0, 0, 0, tach, strain};
    uint8_t d[6];
    (void)flexarm_sensor_aux_j1_pack(d, &m, sizeof d);
    uint16_t id = (uint16_t)(FLEXARM_SENSOR_AUX_J1_FRAME_ID + joint);
    e2e_protect(id, d, 6, counter);
    return tf_frame(id, d, 6);
}

hal_can_frame_t tf_modal(unsigned mode, uint32_t counter, int32_t delta, int32_t rate, uint8_t status)
{
    struct flexarm_sensor_modal_m1_t m = {0, 0, status, delta, rate};
    uint8_t d[8];
    (void)flexarm_sensor_modal_m1_pack(d, &m, sizeof d);
    uint16_t id = (uint16_t)(FLEXARM_SENSOR_MODAL_M1_FRAME_ID + mode);
    e2e_protect(id, d, 8, counter);
    return tf_frame(id, d, 8);
}

hal_can_frame_t tf_tracker(uint32_t counter, int16_t x, int16_t y, int16_t z, uint8_t status)
{
    struct flexarm_sensor_tracker_t m = {0};
    m.status = status;
    m.x = x;
    m.y = y;
    m.z = z;
    uint8_t d[8];
    (void)flexarm_sensor_tracker_pack(d, &m, sizeof d);
    e2e_protect(FLEXARM_SENSOR_TRACKER_FRAME_ID, d, 8, counter);
    return tf_frame(FLEXARM_SENSOR_TRACKER_FRAME_ID, d, 8);
}

hal_can_frame_t tf_param_req(const node_t *n, uint8_t op, uint8_t seq, uint16_t id, int32_t value)
{
    struct flexarm_param_req_t m = {op, seq, id, value};
    uint8_t d[8];
    (void)flexarm_param_req_pack(d, &m, sizeof d);
    return tf_frame(node_can_id(n, FLEXARM_PARAM_REQ_FRAME_ID), d, 8);
}

hal_can_frame_t tf_move_req(const node_t *n, uint8_t joint, uint8_t seq, int32_t target_q27, uint16_t ms)
{
    struct flexarm_move_req_t m = {joint, 0, seq, ms, target_q27};
    uint8_t d[8];
    (void)flexarm_move_req_pack(d, &m, sizeof d);
    return tf_frame(node_can_id(n, FLEXARM_MOVE_REQ_FRAME_ID), d, 8);
}

hal_can_frame_t tf_mode_req(const node_t *n, uint8_t joint, uint8_t seq, uint8_t mode)
{
    struct flexarm_mode_req_t m = {joint, seq, mode};
    uint8_t d[3];
    (void)flexarm_mode_req_pack(d, &m, sizeof d);
    return tf_frame(node_can_id(n, FLEXARM_MODE_REQ_FRAME_ID), d, 3);
}

hal_can_frame_t tf_clear_req(const node_t *n, uint16_t mask, uint8_t seq)
{
    struct flexarm_clear_req_t m = {mask, seq};
    uint8_t d[3];
    (void)flexarm_clear_req_pack(d, &m, sizeof d);
    return tf_frame(node_can_id(n, FLEXARM_CLEAR_REQ_FRAME_ID), d, 3);
}

hal_can_frame_t tf_stop_req(const node_t *n, uint8_t mask, uint8_t seq)
{
    struct flexarm_stop_req_t m = {mask, seq};
    uint8_t d[2];
    (void)flexarm_stop_req_pack(d, &m, sizeof d);
    return tf_frame(node_can_id(n, FLEXARM_STOP_REQ_FRAME_ID), d, 2);
}

hal_can_frame_t tf_trace_req(const node_t *n, uint8_t op, uint8_t seq, uint16_t arg)
{
    struct flexarm_trace_req_t m = {op, seq, arg};
    uint8_t d[4];
    (void)flexarm_trace_req_pack(d, &m, sizeof d);
    return tf_frame(node_can_id(n, FLEXARM_TRACE_REQ_FRAME_ID), d, 4);
}

int tf_last_param_rsp(const node_t *n, tf_param_rsp_t *r)
{
    const hal_can_frame_t *f = fake_hal_tx_last(node_can_id(n, FLEXARM_PARAM_RSP_FRAME_ID));
    struct flexarm_param_rsp_t m;
    if (f == NULL || flexarm_param_rsp_unpack(&m, f->data, f->len) != 0) {
        return 0;
    }
    r->op = m.op;
    r->status = m.status;
    r->seq = m.seq;
    r->id = m.param_id;
    r->value = m.value;
    return 1;
}

int tf_last_cmd_rsp(const node_t *n, tf_cmd_rsp_t *r)
{
    const hal_can_frame_t *f = fake_hal_tx_last(node_can_id(n, FLEXARM_CMD_RSP_FRAME_ID));
    struct flexarm_cmd_rsp_t m;
    if (f == NULL || flexarm_cmd_rsp_unpack(&m, f->data, f->len) != 0) {
        return 0;
    }
    r->req = m.req;
    r->status = m.status;
    r->seq = m.seq;
    r->joint = m.joint;
    r->value = m.value;
    return 1;
}

int tf_last_command(tf_command_t *c)
{
    const hal_can_frame_t *f = fake_hal_tx_last(FLEXARM_COMMAND_FRAME_ID);
    struct flexarm_command_t m;
    if (f == NULL || flexarm_command_unpack(&m, f->data, f->len) != 0) {
        return 0;
    }
    c->counter = m.counter;
    c->flags = m.flags;
    c->dac[0] = m.dac1;
    c->dac[1] = m.dac2;
    c->dac[2] = m.dac3;
    c->crc_ok = e2e_crc(f->id, f->data, f->len) == f->data[0];
    return 1;
}

void tf_deliver(node_t *n, const hal_can_frame_t *f)
{
    hal_can_frame_t g;
    if (fake_hal_rx_push(f)) {
        while (hal_can_receive(&g) == 1) {
            node_on_frame(n, &g);
        }
    }
}

void tf_tick(node_t *n, uint32_t k, uint32_t send_mask, const int32_t enc[3], const int16_t acc[3])
{
    node_tick_begin(n, k);
    for (unsigned j = 0; j < 3u; j++) {
        if ((send_mask >> j) & 1u) {
            hal_can_frame_t f = tf_sensor(j, k, enc[j], acc[j], 0);
            tf_deliver(n, &f);
        }
    }
    node_tick_end(n);
}

int tf_param(node_t *n, uint8_t op, uint16_t id, int32_t value, int32_t *answered)
{
    static uint8_t seq;
    seq++;
    hal_can_frame_t f = tf_param_req(n, op, seq, id, value);
    tf_deliver(n, &f);
    tf_param_rsp_t r;
    if (!tf_last_param_rsp(n, &r) || r.seq != seq) {
        return -1;
    }
    if (answered != NULL) {
        *answered = r.value;
    }
    return r.status;
}
