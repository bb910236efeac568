/*
 * fuzz_frames.c - libFuzzer target: every received frame the node can see.
 *
 * 1. The generated decoder of every DBC message on the raw bytes: unpack never fails
 *    on a frame of the right length, and pack(unpack(d)) unpacks to the same values.
 * 2. The node's receive path: the input is a sequence of 12-byte records
 *      [ctl][id hi][id lo][len][data 0..7]
 *    id = 11 bits (any id, sensors and requests included), len = byte % 9; ctl bit 0:
 *    end the open tick after this frame and begin the next one (so sensor frames meet a
 *    tick, requests meet ticks in progress). The invariants of fuzz_common.h are checked
 *    after every frame and every tick.
 */
#include <string.h>

#include "fuzz_common.h"

#define FZ_ROUNDTRIP(name)                                                       \
    do {                                                                         \
        struct flexarm_##name##_t a, b;                                          \
        uint8_t p[8];                                                            \
        memset(&a, 0, sizeof a);                                                 \
        memset(&b, 0, sizeof b);                                                 \
        memset(p, 0, sizeof p);                                                  \
        if (len >= FLEXARM_##name##_LENGTH_UC) {                                 \
            FZ_REQUIRE(flexarm_##name##_unpack(&a, d, len) == 0, #name " unpack");  \
            FZ_REQUIRE(flexarm_##name##_pack(p, &a, sizeof p) >= 0, #name " pack"); \
            FZ_REQUIRE(flexarm_##name##_unpack(&b, p, sizeof p) == 0, #name " re-unpack"); \
            FZ_REQUIRE(memcmp(&a, &b, sizeof a) == 0, #name " round trip");      \
        } else {                                                                 \
            (void)flexarm_##name##_unpack(&a, d, len);                           \
        }                                                                        \
    } while (0)

/* upper-case lengths through one indirection so the macro can paste lower-case names */
#define FLEXARM_sync_LENGTH_UC FLEXARM_SYNC_LENGTH
#define FLEXARM_sensor_j1_LENGTH_UC FLEXARM_SENSOR_J1_LENGTH
#define FLEXARM_sensor_j2_LENGTH_UC FLEXARM_SENSOR_J2_LENGTH
#define FLEXARM_sensor_j3_LENGTH_UC FLEXARM_SENSOR_J3_LENGTH
#define FLEXARM_sensor_aux_j1_LENGTH_UC FLEXARM_SENSOR_AUX_J1_LENGTH
#define FLEXARM_sensor_aux_j2_LENGTH_UC FLEXARM_SENSOR_AUX_J2_LENGTH
#define FLEXARM_sensor_aux_j3_LENGTH_UC FLEXARM_SENSOR_AUX_J3_LENGTH
#define FLEXARM_command_LENGTH_UC FLEXARM_COMMAND_LENGTH
#define FLEXARM_stop_req_LENGTH_UC FLEXARM_STOP_REQ_LENGTH
#define FLEXARM_param_rsp_LENGTH_UC FLEXARM_PARAM_RSP_LENGTH
#define FLEXARM_cmd_rsp_LENGTH_UC FLEXARM_CMD_RSP_LENGTH
#define FLEXARM_trace_data_LENGTH_UC FLEXARM_TRACE_DATA_LENGTH
#define FLEXARM_param_req_LENGTH_UC FLEXARM_PARAM_REQ_LENGTH
#define FLEXARM_move_req_LENGTH_UC FLEXARM_MOVE_REQ_LENGTH
#define FLEXARM_mode_req_LENGTH_UC FLEXARM_MODE_REQ_LENGTH
#define FLEXARM_clear_req_LENGTH_UC FLEXARM_CLEAR_REQ_LENGTH
#define FLEXARM_trace_req_LENGTH_UC FLEXARM_TRACE_REQ_LENGTH
#define FLEXARM_heartbeat_LENGTH_UC FLEXARM_HEARTBEAT_LENGTH

static void fz_decoders(const uint8_t *d, uint8_t len)
{
    FZ_ROUNDTRIP(sync);
    FZ_ROUNDTRIP(sensor_j1);
    FZ_ROUNDTRIP(sensor_j2);
    FZ_ROUNDTRIP(sensor_j3);
    FZ_ROUNDTRIP(sensor_aux_j1);
    FZ_ROUNDTRIP(sensor_aux_j2);
    FZ_ROUNDTRIP(sensor_aux_j3);
    FZ_ROUNDTRIP(command);
    FZ_ROUNDTRIP(stop_req);
    FZ_ROUNDTRIP(param_rsp);
    FZ_ROUNDTRIP(cmd_rsp);
    FZ_ROUNDTRIP(trace_data);
    FZ_ROUNDTRIP(param_req);
    FZ_ROUNDTRIP(move_req);
    FZ_ROUNDTRIP(mode_req);
    FZ_ROUNDTRIP(clear_req);
    FZ_ROUNDTRIP(trace_req);
    FZ_ROUNDTRIP(heartbeat);
    /* the E2E receiver on any bytes, from a fresh and from a synchronised state */
    e2e_rx_t rx;
    e2e_cause_t cause;
    e2e_rx_init(&rx);
    e2e_class_t c = e2e_check(&rx, 0x181u, d, len, 8u, 2u, &cause);
    FZ_REQUIRE(c <= E2E_WRONG, "E2E class");
    FZ_REQUIRE((c == E2E_WRONG) == (cause != E2E_CAUSE_NONE), "E2E cause");
    rx.seen = true;
    rx.last = (uint8_t)(len % E2E_COUNTER_MOD);
    (void)e2e_check(&rx, 0x181u, d, len, 8u, 7u, NULL);
    FZ_REQUIRE(rx.last < E2E_COUNTER_MOD, "E2E state counter");
}

static node_t fz_node;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_boot(&fz_node);
    uint32_t tick = 0;
    node_tick_begin(&fz_node, tick);
    for (size_t off = 0; off + 12u <= size; off += 12u) {
        const uint8_t *r = data + off;
        hal_can_frame_t f;
        f.id = (uint16_t)(((r[1] << 8) | r[2]) & 0x7FF);
        f.len = (uint8_t)(r[3] % 9u);
        memset(f.data, 0, sizeof f.data);
        memcpy(f.data, r + 4, f.len);
        fz_decoders(f.data, f.len);
        node_on_frame(&fz_node, &f);
        fz_check_params(&fz_node);
        if (r[0] & 1u) {
            node_tick_end(&fz_node);
            fz_check_command(&fz_node);
            fake_hal_tx_clear();
            node_tick_begin(&fz_node, ++tick);
        }
    }
    node_tick_end(&fz_node);
    fz_check_command(&fz_node);
    fz_check_params(&fz_node);
    return 0;
}
