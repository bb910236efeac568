#include "scen_node.h"

#include "node.h"
#include "replay_hal.h"

#define SCEN_NODE_MAX_REQ ((REPLAY_MAX_CFG - 2u) / 5u)

static node_t scen_node;
static int32_t scen_node_req[SCEN_NODE_MAX_REQ][5];
static uint32_t scen_node_nreq;
static uint32_t scen_node_next;

static int scen_node_init(const int32_t *cfg, uint32_t n_cfg)
{
    if (n_cfg < 2u || cfg[1] < 0 || (uint32_t)cfg[1] > SCEN_NODE_MAX_REQ || n_cfg != 2u + 5u * (uint32_t)cfg[1]) {
        return -1;
    }
    scen_node_nreq = (uint32_t)cfg[1];
    for (uint32_t i = 0; i < scen_node_nreq; i++) {
        for (uint32_t w = 0; w < 5u; w++) {
            scen_node_req[i][w] = cfg[2u + 5u * i + w];
        }
    }
    scen_node_next = 0u;
    replay_hal_reset();
    node_init(&scen_node, (uint8_t)cfg[0]);
    return 0;
}

static void scen_node_prepare(uint32_t tick)
{
    while (scen_node_next < scen_node_nreq && (uint32_t)scen_node_req[scen_node_next][0] == tick) {
        const int32_t *r = scen_node_req[scen_node_next++];
        int32_t result = 0;
        switch (r[1]) {
        case 1:
            (void)node_param(&scen_node, NODE_OP_SET, (uint16_t)r[2], r[3], &result);
            break;
        case 2:
            (void)node_move(&scen_node, (uint8_t)r[2], r[3], (uint16_t)((uint32_t)r[4] & 0xFFFFu),
                            (uint8_t)((uint32_t)r[4] >> 16));
            break;
        case 3:
            (void)node_set_mode(&scen_node, (uint8_t)r[2], (uint8_t)r[3]);
            break;
        default:
            break;
        }
    }
}

static void scen_node_step(uint32_t tick, const int32_t *in, int32_t *out)
{
    node_inputs_t ni;
    node_outputs_t no;
    hal_can_frame_t f;
    for (uint32_t j = 0; j < NODE_JOINTS; j++) {
        ni.encoder[j] = in[j];
        ni.accel[j] = (int16_t)in[3u + j];
        ni.tach[j] = (int16_t)in[6u + j];
        ni.strain[j] = (int16_t)in[9u + j];
    }
    ni.valid = (uint32_t)in[12];
    node_step(&scen_node, tick, &ni, &no);
    while (replay_hal_pop_tx(&f)) {
        /* node_step is transport-independent; anything sent is dropped here */
    }
    for (uint32_t j = 0; j < NODE_JOINTS; j++) {
        out[j] = no.dac[j];
    }
    out[3] = no.flags;
    out[4] = node_faults(&scen_node);
    out[5] = node_state(&scen_node);
    out[6] = node_moving(&scen_node) ? 1 : 0;
    for (uint32_t j = 0; j < 2u; j++) {
        out[7u + 4u * j] = node_signal(&scen_node, 16u * j + NODE_SIG_ANGLE);
        out[8u + 4u * j] = node_signal(&scen_node, 16u * j + NODE_SIG_TIP_ACC);
        out[9u + 4u * j] = node_signal(&scen_node, 16u * j + NODE_SIG_COMMAND);
        out[10u + 4u * j] = node_signal(&scen_node, 16u * j + NODE_SIG_REFERENCE);
    }
}

const replay_scenario_t scen_node_two_link = { 5u, "two_link_node", 13u, 15u, scen_node_init, scen_node_prepare,
                                               scen_node_step };
const replay_scenario_t scen_node_one_link = { 6u, "one_link_node", 13u, 15u, scen_node_init, scen_node_prepare,
                                               scen_node_step };
