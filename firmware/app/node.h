/*
 * node.h - the firmware CAN node: SYNC producer, sensor collection, core step, command
 * frame, heartbeat, parameter service, move/mode/stop/clear, safety supervisor, trace.
 *
 * Two ways in, one behaviour:
 *   1. node_step(): transport-independent per-tick function, raw device values in, raw
 *      DAC codes out. The CAN path calls it and so does Python SIL (ctypes, through
 *      build/host/libflexarm_node.so), so a HIL trace can equal a SIL trace bit for bit.
 *   2. The CAN path (hal.h tick loop): node_tick_begin / node_on_frame /
 *      node_tick_complete / node_tick_end, or node_run_tick() for the whole loop body.
 *
 * Frames and ids: protocol/flexarm.dbc. Node-relative frames (PARAM_*, *_REQ, CMD_RSP,
 * TRACE_DATA, HEARTBEAT, CAN_STATUS) use the DBC id + (node_id - 1). Device units (fx_signals.h):
 * encoder counts int32 wrapping, accelerometer ADC int16 (+-32767 = +-5 g), DAC int16
 * (+-32767 = +-10 V). SI values inside: angle Q27 rad, tip acceleration Q24 m/s^2,
 * command Q24 rad/s (velocity amplifier) or Q20 N m (torque amplifier).
 */
#ifndef NODE_H
#define NODE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "e2e.h"
#include "flexarm.h"
#include "flexarm_consts.h"
#include "hal.h"
#include "node_ctl.h"
#include "params.h"
#include "pstore.h"
#include "superv.h"
#include "trace.h"

#define NODE_JOINTS 3u
#define NODE_ALL_JOINTS FLEXARM_MOVE_REQ_JOINT_ALL_CHOICE  /* joint field value meaning "every joint" */

/* HEARTBEAT.State (the DBC's value table, cantools' *_CHOICE in flexarm.h) */
#define NODE_STATE_BOOT FLEXARM_HEARTBEAT_STATE_BOOT_CHOICE
#define NODE_STATE_STOPPED FLEXARM_HEARTBEAT_STATE_STOPPED_CHOICE
#define NODE_STATE_OPERATIONAL FLEXARM_HEARTBEAT_STATE_OPERATIONAL_CHOICE
#define NODE_STATE_PREOPERATIONAL FLEXARM_HEARTBEAT_STATE_PREOPERATIONAL_CHOICE
#define NODE_STATE_FAULT FLEXARM_HEARTBEAT_STATE_FAULT_CHOICE

/* CAN_STATUS (controller error state, hal_can_status): sent on ticks k with
 * k % NODE_CAN_STATUS_PERIOD == NODE_CAN_STATUS_PHASE (1 s; not on a heartbeat tick
 * for heartbeat periods of 100, 200, 500 or 1000 ms). Counts saturate at the signal maximum. */
#define NODE_CAN_STATUS_PERIOD 1000u
#define NODE_CAN_STATUS_PHASE 550u

/* COMMAND.Flags: NODE_CMD_SAFE, NODE_CMD_DISABLE(j); trace signal ids (trace.sigN, 16 *
 * joint + kind): NODE_SIG_*; both declared in protocol/params.toml [const.*]
 * (flexarm_consts.h). */

/* PARAM_REQ.Op */
#define NODE_OP_GET FLEXARM_PARAM_REQ_OP_GET_CHOICE
#define NODE_OP_SET FLEXARM_PARAM_REQ_OP_SET_CHOICE
#define NODE_OP_SAVE FLEXARM_PARAM_REQ_OP_SAVE_CHOICE
#define NODE_OP_LOAD FLEXARM_PARAM_REQ_OP_LOAD_CHOICE
#define NODE_OP_DEFAULTS FLEXARM_PARAM_REQ_OP_DEFAULTS_CHOICE
#define NODE_OP_GET_SAVED FLEXARM_PARAM_REQ_OP_GET_SAVED_CHOICE
#define NODE_OP_GET_MIN FLEXARM_PARAM_REQ_OP_GET_MIN_CHOICE
#define NODE_OP_GET_MAX FLEXARM_PARAM_REQ_OP_GET_MAX_CHOICE
#define NODE_OP_GET_DEFAULT FLEXARM_PARAM_REQ_OP_GET_DEFAULT_CHOICE
#define NODE_OP_IDENTIFY FLEXARM_PARAM_REQ_OP_IDENTIFY_CHOICE

/* CMD_RSP.Req */
#define NODE_REQ_STOP FLEXARM_CMD_RSP_REQ_STOP_CHOICE
#define NODE_REQ_MOVE FLEXARM_CMD_RSP_REQ_MOVE_CHOICE
#define NODE_REQ_MODE FLEXARM_CMD_RSP_REQ_MODE_CHOICE
#define NODE_REQ_CLEAR FLEXARM_CMD_RSP_REQ_CLEAR_CHOICE
#define NODE_REQ_TRACE FLEXARM_CMD_RSP_REQ_TRACE_CHOICE
#define NODE_REQ_MOVE_AT FLEXARM_CMD_RSP_REQ_MOVE_AT_CHOICE

/* TRACE_REQ.Op */
#define NODE_TRACE_ARM FLEXARM_TRACE_REQ_OP_ARM_CHOICE
#define NODE_TRACE_TRIGGER FLEXARM_TRACE_REQ_OP_TRIGGER_CHOICE
#define NODE_TRACE_UPLOAD FLEXARM_TRACE_REQ_OP_UPLOAD_CHOICE
#define NODE_TRACE_ABORT FLEXARM_TRACE_REQ_OP_ABORT_CHOICE
#define NODE_TRACE_STATUS FLEXARM_TRACE_REQ_OP_STATUS_CHOICE

#define NODE_MODES CTL_MAX_MODES   /* modal inputs of joint 0's link (SENSOR_MODAL_M*) */
#define NODE_IN_MODAL (1u << 8)     /* node_inputs_t.valid: the modal state of this tick is in */
#define NODE_IN_TRACKER (1u << 9)   /* node_inputs_t.valid: an end-point tracker reading of this tick */
#define NODE_TRACKER_LSB_BITS 11    /* SENSOR_TRACKER X, Y, Z: counts of 2^-11 m */

/* Raw inputs of one tick (device units). valid bit j = joint j's sensor frame was good
 * for this tick; values of an invalid joint are ignored (the last good ones are held).
 * With node.aux_enable, tach/strain come from SENSOR_AUX (part of "good"); the
 * tachometer feeds the controller when conv.tach_per_count.jN != 0. With
 * node.modal_enable, modal_* come from SENSOR_MODAL_M1 .. M(inv.n_modes) (part of
 * joint 0's "good"; NODE_IN_MODAL), held as the other inputs through a lost tick, and go
 * to the controller as its modal inputs (CTL_IN_MODAL, used by INV_CL). With node.tracker_enable, the
 * end-point tracker's SENSOR_TRACKER (E2E, the counter of this tick's SYNC; a clipped
 * reading, Status bit0, is refused) is expected on the ticks that are multiples of
 * ctl.period_ticks and goes to the controller (CTL_IN_TRACKER, m Q24 = counts << 13); it
 * is not held: the coarse/fine law holds its last reading itself. */
typedef struct {
    int32_t encoder[NODE_JOINTS];  /* counts, wrapping */
    int16_t accel[NODE_JOINTS];    /* ADC counts */
    int16_t tach[NODE_JOINTS];     /* ADC counts (optional aux frame) */
    int16_t strain[NODE_JOINTS];   /* ADC counts (optional aux frame) */
    int32_t modal_delta[NODE_MODES];  /* modal amplitude, m Q27, |.| < 2^23 (optional modal frames) */
    int32_t modal_rate[NODE_MODES];   /* modal rate, m/s Q24, |.| < 2^23 */
    int16_t tracker[3];            /* end-point (x*, y*, z*), counts of 2^-11 m (SENSOR_TRACKER, node.tracker_enable) */
    uint32_t valid;                /* bit j: joint j; NODE_IN_MODAL; NODE_IN_TRACKER */
} node_inputs_t;

/* Raw outputs of one tick. */
typedef struct {
    int16_t dac[NODE_JOINTS];  /* -32767..32767 */
    uint8_t flags;             /* NODE_CMD_* */
} node_outputs_t;

typedef struct {
    uint8_t node_id;   /* 1..15 */
    par_t par;         /* RAM values */
    int32_t saved[PRM_COUNT];
    bool saved_valid;
    pst_t pst;
    sup_t sup;
    trc_t trc;
    nctl_t ctl;        /* the controller of all joints (core ctl.h) */
    e2e_rx_t rx_sensor[NODE_JOINTS];
    e2e_rx_t rx_aux[NODE_JOINTS];
    e2e_rx_t rx_modal[NODE_MODES];
    e2e_rx_t rx_tracker;
    e2e_counts_t e2e;
    /* tick state */
    uint32_t tick;          /* current (or last) tick index */
    bool started;           /* a tick has begun */
    bool tick_open;         /* between node_tick_begin and node_tick_end */
    uint32_t got;           /* joints whose sensor frame of this tick is in */
    uint32_t got_aux;
    uint32_t got_modal;     /* modes whose SENSOR_MODAL frame of this tick is in */
    bool got_tracker;       /* the SENSOR_TRACKER frame of this tick is in */
    bool tracker_need;      /* this tick expects one (node.tracker_enable, tick % ctl.period_ticks == 0) */
    bool tracker_bad;       /* this tick's tracker frame was refused */
    uint32_t got_bad;       /* joints whose frame of this tick was refused (not stale) */
    uint32_t sampled;       /* joints with a good sample so far (one can be held) */
    bool aux_tick;          /* node.aux_enable as of this tick's start */
    uint32_t modal_need;    /* modal frames this tick needs (bit i = mode i): node.modal_enable, inv.n_modes */
    bool modal_sampled;     /* a modal state has come in (since node.modal_enable was set) */
    node_inputs_t rx;       /* raw values received this tick */
    int32_t last_enc[NODE_JOINTS];   /* last plausible encoder count (jump check) */
    bool enc_seen[NODE_JOINTS];
    uint32_t accel_same[NODE_JOINTS];   /* ticks with an unchanged ADC code while moving */
    uint32_t follow_ticks[NODE_JOINTS]; /* consecutive ticks beyond the following limit */
    bool follow_active[NODE_JOINTS];    /* a commanded move not yet caught up with */
    bool was_safe;
    uint16_t prev_faults;
    /* SI values of the last node_step (for traces / telemetry) */
    node_inputs_t in;       /* inputs held (last good) */
    int32_t angle_q27[NODE_JOINTS];
    int32_t tip_acc_q24[NODE_JOINTS];
    int32_t rate_q24[NODE_JOINTS];  /* tachometer rate (0 when not used) */
    int32_t command[NODE_JOINTS];
    node_outputs_t out;
    /* diagnostics */
    uint32_t ticks;
    uint32_t unknown_id;
    uint32_t bad_length;      /* non-cyclic frames of the wrong length */
    uint32_t deadline_miss;
    uint32_t overruns;
    uint32_t bad_request;
    uint32_t param_busy;      /* parameter requests refused (PAR_EBUSY) because a joint moves */
    uint32_t tx_dropped;
    uint32_t id_clash;        /* frames received with this node's own transmit ids */
    /* trace upload in progress */
    bool uploading;
    uint32_t up_sample;        /* next sample to send (record index) */
    uint32_t up_channel;
    uint32_t up_end;           /* the upload ends before this sample (trc_count at the request) */
    /* synchronised start (node_move_at): joints armed, their staged moves, start tick */
    uint32_t at_mask;          /* armed joints (bit j) */
    uint32_t at_staged;        /* armed joints with a staged move */
    uint32_t at_tick;          /* tick whose step starts them */
    int32_t at_target[NODE_JOINTS];   /* staged move: target, rad Q27 */
    uint32_t at_duration[NODE_JOINTS]; /* ticks (ctl.move_ms resolved at staging) */
    uint8_t at_profile[NODE_JOINTS];  /* CTL_PROFILE_* (ctl.profile resolved at staging) */
    uint32_t at_dropped;       /* synchronised starts dropped (incomplete or refused at start) */
} node_t;

/* sizeof(node_t), for hosts that allocate the node (ctypes). */
size_t node_sizeof(void);

/* Start the node: defaults, then the newest valid saved record (values checked; a
 * refused record raises SUP_F_PARAM_LOAD and keeps defaults), controller configured,
 * CAN acceptance filters set. node_id 1..15 (others are taken as 1). */
void node_init(node_t *n, uint8_t node_id);

/* ---- transport-independent per-tick function ---- */

/* One tick k: supervisor (in->valid), raw -> SI, controller step, SI -> DAC codes,
 * safe state when a fault is latched, trace sample. Deterministic: the same inputs
 * after the same requests give the same outputs. */
void node_step(node_t *n, uint32_t tick, const node_inputs_t *in, node_outputs_t *out);

/* ---- CAN path (see the tick loop in hal.h) ---- */

/* Tick k starts: counts an overrun when k skips indices, sends SYNC(k). */
void node_tick_begin(node_t *n, uint32_t tick);

/* Handle one received frame (any id; sensors, requests; others counted unknown). */
void node_on_frame(node_t *n, const hal_can_frame_t *f);

/* True when every expected sensor frame of the current tick has arrived. */
bool node_tick_complete(const node_t *n);

/* Tick k ends: deadline misses counted, node_step, COMMAND(k), heartbeat when due,
 * CAN_STATUS when due (hal_can_status), trace upload frames. */
void node_tick_end(node_t *n);

/* The whole loop body of hal.h: hal_tick_wait, begin, collect until complete or
 * deadline, end, drain. Returns false when hal_tick_wait asks to stop. */
bool node_run_tick(node_t *n);

/* ---- services (the CAN requests call these; SIL may call them directly) ---- */

/* Parameter service: op NODE_OP_*, id, value (SET) -> status PAR_*, *result = value
 * answered (current value after the op, or the meta value asked for). While any joint
 * moves, SET of a PRM_F_IDLE entry, SAVE, LOAD and DEFAULTS answer PAR_EBUSY and change
 * nothing; each such refusal is counted in param_busy (diag.param_busy). */
int node_param(node_t *n, uint8_t op, uint16_t id, int32_t value, int32_t *result);

/* Move joint (0..joints-1, or NODE_ALL_JOINTS) to target_q27 over duration_ms (0 =
 * ctl.move_ms) with profile (0 = ctl.profile of the joint, else 1 + CTL_PROFILE_*).
 * PAR_EUNKNOWN (joint), PAR_ERANGE (target outside ctl.pos_min/max, profile, or refused
 * by the controller), PAR_EBUSY (safe state, or the joint is idle), PAR_OK. The move starts with the next node_step
 * (the open tick's, when called between node_tick_begin and node_tick_end; else the
 * following one); that step is the first sample after a move trigger of an armed trace. */
int node_move(node_t *n, uint8_t joint, int32_t target_q27, uint16_t duration_ms, uint8_t profile);

/* Synchronised start at a given tick (MOVE_AT_REQ). Arms the joints of joint_mask (bit j):
 * the next node_move of each of them is checked as usual, then staged instead of started
 * (PAR_OK), or answered PAR_ELATE (and the arm dropped) when start_tick has passed by then.
 * The node_step of tick start_tick (or the first one after it, if ticks were skipped)
 * starts all staged moves together, exactly as node_move calls made right before that
 * step would; all or nothing: if an armed joint has no staged move then, or the node is in
 * the safe state, or the controller refuses one, none starts (counted in at_dropped).
 * node_stop of an armed joint, and the safe state, cancel the arm. Returns PAR_OK;
 * PAR_OK with joint_mask 0: cancel every arm; PAR_EUNKNOWN: a joint >= node.joints;
 * PAR_EBUSY: safe state; PAR_ELATE: start_tick is before the next step's tick (the
 * earliest start a request can still get), which *earliest receives (also on PAR_OK). */
int node_move_at(node_t *n, uint8_t joint_mask, uint32_t start_tick, uint32_t *earliest);

/* Set the mode of joint (or all) and ctl.mode: PAR_EUNKNOWN, PAR_ERANGE (no such mode or
 * not available with this configuration), PAR_EBUSY (moving, or safe state), PAR_OK. */
int node_set_mode(node_t *n, uint8_t joint, uint8_t mode);

/* Stop the joints in joint_mask (bit j): reference frozen, mode hold. PAR_OK. */
int node_stop(node_t *n, uint8_t joint_mask);

/* Start in the safe state (call after node_init, before the first tick): latches
 * SUP_F_RESTART, so every joint is IDLE (command 0, references follow the measured
 * angles) and moves are refused (PAR_EBUSY) until node_clear removes the bit; the clear
 * puts every joint in hold where the arm is. For a node that may restart while the arm
 * moves (flexarm-fw --start-safe): it never takes over with a stale reference. */
void node_start_safe(node_t *n);

/* Clear latched faults in mask (0xFFFF = all). Leaving the safe state puts every joint
 * in hold at its measured angle. A mask with SUP_F_ENC_JUMP(j) also acknowledges joint
 * j's encoder position: its next count is the new reference of the jump check. PAR_OK. */
int node_clear(node_t *n, uint16_t mask);

/* Trace control: op NODE_TRACE_*, arg (arm: trigger mask; upload: first sample, its
 * record index mod 2^16, which must still be held). An upload sends the samples from
 * there to the current count; it may run while a streaming record (trace.stream) grows,
 * otherwise it needs TRC_DONE. *result: trace state | trc_count << 8 (every op). */
int node_trace(node_t *n, uint8_t op, uint16_t arg, int32_t *result);

/* Recorded trace: samples available (0 unless triggered/done) and sample i (0 = oldest)
 * of channel ch, exactly the values a TRACE_DATA upload carries. */
uint32_t node_trace_count(const node_t *n);
int32_t node_trace_value(const node_t *n, uint32_t sample, uint32_t ch);

/* Latched fault bits, HEARTBEAT state, true if a joint is moving. */
uint16_t node_faults(const node_t *n);
uint8_t node_state(const node_t *n);
bool node_moving(const node_t *n);

/* Value of trace signal sig (NODE_SIG_*) after the last step. */
int32_t node_signal(const node_t *n, uint32_t sig);

/* CAN id of a DBC frame for this node: node-relative ids get + (node_id - 1). */
uint16_t node_can_id(const node_t *n, uint16_t dbc_id);

#endif /* NODE_H */
