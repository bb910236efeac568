/*
 * node_internal.h - INTERNAL to the node's own sources (firmware/app/node*.c): the
 * functions they share. Not part of the node's contract, which is node.h; nothing else
 * includes this header, and what is declared here may change with the node's files.
 *
 * One node (node_t, node.h), served by these files:
 *   node.c         start (node_init), CAN ids and sending, state queries
 *   node_param.c   the parameter service (get/set/save/load/defaults), the boot record
 *   node_motion.c  move, synchronised start, mode, stop, clear
 *   node_step.c    the transport-independent tick (node_step) and the trace signals
 *   node_rx.c      received frames: sensor frames (E2E, freshness, plausibility) and
 *                  requests (decoded, served, answered)
 *   node_tick.c    the CAN tick: SYNC, collection, COMMAND, the hal.h loop body
 *   node_status.c  HEARTBEAT and CAN_STATUS frames
 *   node_trace.c   the trace service and the TRACE_DATA upload
 */
#ifndef NODE_INTERNAL_H
#define NODE_INTERNAL_H

#include <stdbool.h>
#include <stdint.h>

#include "node.h"

/* Joints served (node.joints). Inline: node_step and the tick use it every tick. */
static inline uint32_t node_joints(const node_t *n)
{
    return (uint32_t)par_get(&n->par, PRM_NODE_JOINTS);
}

/* node.c: send DBC frame dbc_id (this node's CAN id for it, node_can_id), len bytes of
 * data, the rest of the 8 zero; a send the HAL refuses is counted in tx_dropped. */
void node_send(node_t *n, uint16_t dbc_id, const uint8_t *data, uint8_t len);

/* node_param.c: at start, replace the defaults by the newest saved record when its
 * values pass the table's checks and the controller accepts them (the controller is
 * then configured from them, and they are the saved values); a refused record raises
 * SUP_F_PARAM_LOAD, a storage error SUP_F_STORAGE, and the defaults stay. */
void node_load_boot_record(node_t *n);

/* node_step.c: is the sample (encoder count, accelerometer code) of joint j physical?
 * SUP_BAD_MISSING when it is, else the cause (SUP_BAD_ENC_JUMP, SUP_BAD_ACCEL). Reads
 * the held inputs and the controller's state, changes nothing. */
unsigned node_implausible(const node_t *n, unsigned j, int32_t enc, int16_t accel);

/* node_motion.c: the staged moves of a synchronised start (node_move_at), at the step
 * of `tick`, before the controller steps: all start, or none (at_dropped) when the node
 * is in the safe state (`safe`), a joint is idle or unstaged, or the controller refuses
 * one. Disarms in every case. */
void node_start_staged(node_t *n, uint32_t tick, bool safe);

/* node_status.c: HEARTBEAT (state, faults, modes, moving joints, trace done, tick). */
void node_send_heartbeat(node_t *n);

/* node_status.c: CAN_STATUS (hal_can_status; zeros from a port that cannot tell). */
void node_send_can_status(node_t *n);

/* node_trace.c: the TRACE_DATA frames of a running upload due this tick (at most
 * trace.upload_per_tick); ends the upload after its last frame. */
void node_upload(node_t *n);

#endif /* NODE_INTERNAL_H */
