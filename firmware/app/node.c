#include "node.h"

#include "flexarm.h"
#include "fx.h"
#include "fx_signals.h"

#define NODE_PROTOCOL_VERSION 1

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

static uint32_t node_joints(const node_t *n)
{
    return (uint32_t)par_get(&n->par, PRM_NODE_JOINTS);
}

static void node_send(node_t *n, uint16_t dbc_id, const uint8_t *data, uint8_t len)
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

/* Check a full value set before it replaces the RAM values. */
static bool node_values_ok(const int32_t value[PRM_COUNT])
{
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        if ((prm_table[i].flags & PRM_F_LIVE) == 0u && !par_in_range(i, value[i])) {
            return false;
        }
    }
    return par_consistent(value);
}

static void node_apply_filters(node_t *n)
{
    static const uint16_t req[] = {FLEXARM_STOP_REQ_FRAME_ID, FLEXARM_PARAM_REQ_FRAME_ID,
                                   FLEXARM_MOVE_REQ_FRAME_ID, FLEXARM_MODE_REQ_FRAME_ID,
                                   FLEXARM_CLEAR_REQ_FRAME_ID, FLEXARM_TRACE_REQ_FRAME_ID,
                                   FLEXARM_MOVE_AT_REQ_FRAME_ID};
    hal_can_filter_t flt[1u + sizeof req / sizeof req[0] + 3u];
    flt[0].id = 0x180u; /* SENSOR_J* 0x181..0x183 and SENSOR_AUX_J* 0x191..0x193 */
    flt[0].mask = 0x7E0u;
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

    static int32_t loaded[PRM_COUNT];
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        loaded[i] = prm_table[i].def;
    }
    int r = pst_load(&n->pst, loaded);
    if (r == PST_OK) {
        static par_t trial;
        for (unsigned i = 0; i < PRM_COUNT; i++) {
            trial.value[i] = loaded[i];
        }
        if (node_values_ok(loaded) && nctl_configure(&n->ctl, &trial, 0) == PAR_OK) {
            for (unsigned i = 0; i < PRM_COUNT; i++) {
                n->par.value[i] = loaded[i];
                n->saved[i] = loaded[i];
            }
            n->saved_valid = true;
        } else {
            sup_raise(&n->sup, SUP_F_PARAM_LOAD);
        }
    } else if (r == PST_EIO) {
        sup_raise(&n->sup, SUP_F_STORAGE);
    }
    if (!n->ctl.configured) {
        (void)nctl_configure(&n->ctl, &n->par, 0);
    }
    node_apply_filters(n);
}

/* ---- per-tick function ---- */

static int32_t node_angle_q27(const node_t *n, unsigned j, int32_t enc)
{
    int32_t d = (int32_t)((uint32_t)enc - (uint32_t)par_get(&n->par, PRM_CONV_ENC_OFFSET_J0 + j));
    int64_t v = (int64_t)d * par_get(&n->par, PRM_CONV_ENC_RAD_PER_COUNT_J0 + j); /* Q32 */
    return fx_rshift_round_sat(v, 32 - FXS_ANGLE_Q);
}

static int32_t node_tip_acc_q24(const node_t *n, unsigned j, int16_t adc)
{
    int32_t d = (int32_t)adc - par_get(&n->par, PRM_CONV_ACC_OFFSET_J0 + j);
    return fx_sat32((int64_t)d * par_get(&n->par, PRM_CONV_ACC_PER_COUNT_J0 + j));
}

static int16_t node_dac(const node_t *n, unsigned j, int32_t cmd)
{
    unsigned q = par_get(&n->par, PRM_AMP_TYPE_J0 + j) == 0 ? FXS_ANG_VEL_Q : FXS_TORQUE_Q;
    int64_t v = (int64_t)cmd * par_get(&n->par, PRM_AMP_DAC_PER_UNIT_J0 + j); /* Q(q+16) */
    int32_t d = fx_rshift_round_sat(v, q + 16u);
    int32_t lim = par_get(&n->par, PRM_AMP_DAC_LIMIT_J0 + j);
    if (d > lim) {
        d = lim;
    } else if (d < -lim) {
        d = -lim;
    }
    return (int16_t)d;
}

int32_t node_signal(const node_t *n, uint32_t sig)
{
    if (sig == NODE_SIG_TICK) {
        return (int32_t)n->tick;
    }
    unsigned j = (sig >> 4) & 0xFu;
    unsigned kind = sig & 0xFu;
    if (j >= NODE_JOINTS) {
        return 0;
    }
    switch (kind) {
    case NODE_SIG_ENCODER:
        return n->in.encoder[j];
    case NODE_SIG_ACCEL:
        return n->in.accel[j];
    case NODE_SIG_DAC:
        return n->out.dac[j];
    case NODE_SIG_ANGLE:
        return n->angle_q27[j];
    case NODE_SIG_TIP_ACC:
        return n->tip_acc_q24[j];
    case NODE_SIG_COMMAND:
        return n->command[j];
    case NODE_SIG_FAULTS:
        return n->sup.faults;
    case NODE_SIG_REFERENCE:
        return nctl_out(&n->ctl, j)->theta_ref;
    case NODE_SIG_SHAPED_REF:
        return nctl_out(&n->ctl, j)->theta_sref;
    case NODE_SIG_ACC_FILT:
        return nctl_out(&n->ctl, j)->acc_filt;
    case NODE_SIG_RATE:
        return nctl_out(&n->ctl, j)->omega_used;
    case NODE_SIG_CTL_FLAGS:
        return nctl_out(&n->ctl, j)->flags;
    case NODE_SIG_TACH:
        return n->in.tach[j];
    default:
        return 0;
    }
}

/* Sensor plausibility: a frame that passed E2E but whose values cannot be
 * physical is not used (the last good sample is held) and names its cause to the
 * supervisor: encoder step (wrapping difference) above sup.enc_step_max in one tick,
 * accelerometer at its rail (|code| >= sup.acc_rail), or the same accelerometer code for
 * sup.acc_stuck_ticks ticks while the joint moves. */
/* The accelerometer feeds the control law only in the modes with eqs. 24-25 (feedback,
 * composite, shaped_fb): only there is an unchanging ADC code during a move a stuck
 * sensor. */
static bool node_uses_accel(const node_t *n, unsigned j)
{
    unsigned mode = nctl_mode(&n->ctl, j);
    return mode == CTL_MODE_FEEDBACK || mode == CTL_MODE_COMPOSITE || mode == CTL_MODE_SHAPED_FB;
}

static unsigned node_implausible(const node_t *n, unsigned j, int32_t enc, int16_t accel)
{
    if (n->enc_seen[j]) {
        int32_t step = (int32_t)((uint32_t)enc - (uint32_t)n->last_enc[j]);
        uint32_t mag = step < 0 ? (uint32_t)0 - (uint32_t)step : (uint32_t)step;
        if (mag > (uint32_t)par_get(&n->par, PRM_SUP_ENC_STEP_MAX)) {
            return SUP_BAD_ENC_JUMP;
        }
    }
    bool same = nctl_moving(&n->ctl, j) && node_uses_accel(n, j) && accel == n->in.accel[j];
    int32_t rail = par_get(&n->par, PRM_SUP_ACC_RAIL);
    uint32_t stuck = (uint32_t)par_get(&n->par, PRM_SUP_ACC_STUCK_TICKS);
    if (accel >= rail || accel <= -rail || (same && n->accel_same[j] + 1u >= stuck)) {
        return SUP_BAD_ACCEL;
    }
    return SUP_BAD_MISSING;  /* plausible */
}

static uint32_t node_plausible(node_t *n, const node_inputs_t *in, uint32_t joints)
{
    uint32_t valid = in->valid;
    for (unsigned j = 0; j < NODE_JOINTS && j < joints; j++) {
        if (((valid >> j) & 1u) == 0u) {
            continue;
        }
        unsigned bad = node_implausible(n, j, in->encoder[j], in->accel[j]);
        if (nctl_moving(&n->ctl, j) && node_uses_accel(n, j) && in->accel[j] == n->in.accel[j]) {
            if (n->accel_same[j] < 0xFFFFFFFFu) {
                n->accel_same[j]++;
            }
        } else {
            n->accel_same[j] = 0;
        }
        if (bad != SUP_BAD_MISSING) {
            sup_note(&n->sup, j, (sup_bad_t)bad);
            valid &= ~(1u << j);
            continue;
        }
        n->last_enc[j] = in->encoder[j];
        n->enc_seen[j] = true;
    }
    return valid;
}

/* Following error: reference and measured angle apart by more than
 * sup.follow_max for sup.follow_ticks ticks (amplifier ignores or saturates). */
static void node_follow_check(node_t *n, unsigned j)
{
    unsigned m = nctl_mode(&n->ctl, j);
    bool shaped = m == CTL_MODE_SHAPED || m == CTL_MODE_COMPOSITE || m == CTL_MODE_SHAPED_FB;
    const ctl_joint_out_t *o = nctl_out(&n->ctl, j);
    int64_t e = (int64_t)(shaped ? o->theta_sref : o->theta_ref) - n->angle_q27[j];
    /* only for a commanded move, until the joint has caught up with its end: a joint
     * holding still that is pushed off by the other link's motion is a disturbance-
     * rejection matter, not a drive fault */
    int64_t lim = par_get(&n->par, PRM_SUP_FOLLOW_MAX); /* Q27 rad */
    bool over = e > lim || e < -lim;
    if (!over && !nctl_moving(&n->ctl, j)) {
        n->follow_active[j] = false;
    }
    if (nctl_mode(&n->ctl, j) != CTL_MODE_IDLE && n->follow_active[j] && over) {
        if (++n->follow_ticks[j] >= (uint32_t)par_get(&n->par, PRM_SUP_FOLLOW_TICKS)) {
            sup_raise(&n->sup, SUP_F_FOLLOW);
        }
    } else {
        n->follow_ticks[j] = 0;
    }
}

/* The staged moves of a synchronised start, at the step of `tick` (node_move_at). */
static void node_start_staged(node_t *n, uint32_t tick, bool safe)
{
    bool ok = !safe && n->at_staged == n->at_mask;
    for (unsigned j = 0; ok && j < NODE_JOINTS; j++) {
        if (((n->at_mask >> j) & 1u) != 0u && nctl_mode(&n->ctl, j) == CTL_MODE_IDLE) {
            ok = false;
        }
    }
    for (unsigned j = 0; ok && j < NODE_JOINTS; j++) {
        if (((n->at_mask >> j) & 1u) != 0u &&
            nctl_move(&n->ctl, j, tick, n->at_target[j], n->at_duration[j], n->at_profile[j]) != PAR_OK) {
            ok = false;
        }
    }
    if (ok) {
        for (unsigned j = 0; j < NODE_JOINTS; j++) {
            if (((n->at_mask >> j) & 1u) != 0u) {
                n->follow_active[j] = true;  /* a commanded move: the following check applies */
            }
        }
        (void)trc_trigger(&n->trc, TRC_TRIG_MOVE, tick);
    } else {
        n->at_dropped++;
    }
    n->at_mask = 0;
    n->at_staged = 0;
}

void node_step(node_t *n, uint32_t tick, const node_inputs_t *in_raw, node_outputs_t *out)
{
    uint32_t joints = node_joints(n);
    n->tick = tick;
    n->ticks++;
    node_inputs_t in_checked = *in_raw;
    in_checked.valid = node_plausible(n, in_raw, joints);
    const node_inputs_t *in = &in_checked;
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        if ((in->valid >> j) & 1u) {
            n->in.encoder[j] = in->encoder[j];
            n->in.accel[j] = in->accel[j];
            n->in.tach[j] = in->tach[j];
            n->in.strain[j] = in->strain[j];
        }
    }
    if ((in->valid & NODE_IN_MODAL) != 0u) {
        for (unsigned i = 0; i < NODE_MODES; i++) {
            n->in.modal_delta[i] = in->modal_delta[i];
            n->in.modal_rate[i] = in->modal_rate[i];
        }
        n->modal_sampled = true;
    }
    n->in.valid = in->valid;
    uint16_t faults = sup_step_at(&n->sup, tick, in->valid, joints,
                                  (uint32_t)par_get(&n->par, PRM_SUP_MISS_LIMIT));
    /* a bad tick below the latch limit holds the last good sample, for exactly that
     * sample: the law runs on it as a held sample (README, "Faults and reactions") */
    uint32_t held = 0;
    for (unsigned j = 0; j < NODE_JOINTS && j < joints; j++) {
        if ((in->valid >> j) & 1u) {
            n->sampled |= 1u << j;
        } else if ((n->sampled >> j) & 1u) {
            held |= 1u << j;
        }
    }
    bool safe = sup_safe_state(&n->sup);
    uint8_t flags = safe ? (uint8_t)NODE_CMD_SAFE : 0u;
    if (safe && !n->was_safe) {
        nctl_idle_all(&n->ctl, tick);  /* command 0, references follow the arm */
    }
    if (n->at_mask != 0u && (safe || (int32_t)(tick - n->at_tick) >= 0)) {
        node_start_staged(n, tick, safe);  /* before the step: as a move requested just before it */
    }
    bool aux = par_get(&n->par, PRM_NODE_AUX_ENABLE) != 0;
    uint32_t rate_valid = 0;
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        n->angle_q27[j] = node_angle_q27(n, j, n->in.encoder[j]);
        n->tip_acc_q24[j] = node_tip_acc_q24(n, j, n->in.accel[j]);
        int32_t k = par_get(&n->par, PRM_CONV_TACH_PER_COUNT_J0 + j);
        n->rate_q24[j] = aux ? fx_sat32((int64_t)n->in.tach[j] * k) : 0;
        if (aux && k != 0) {
            rate_valid |= 1u << j;
        }
    }
    /* the last modal state received, as the other inputs held through a lost tick */
    bool modal = n->modal_sampled && par_get(&n->par, PRM_NODE_MODAL_ENABLE) != 0;
    nctl_step(&n->ctl, tick, n->angle_q27, n->tip_acc_q24, n->rate_q24, in->valid | held, held,
              rate_valid, modal ? n->in.modal_delta : NULL, modal ? n->in.modal_rate : NULL,
              n->command, NODE_JOINTS);
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        if (j >= joints || safe) {
            /* safe state: zero command; zero_torque also disables the amplifier */
            n->command[j] = 0;
            out->dac[j] = 0;
            if (safe && j < joints && par_get(&n->par, PRM_SUP_SAFE_J0 + j) == 1) {
                flags = (uint8_t)(flags | NODE_CMD_DISABLE(j));
            }
        } else {
            out->dac[j] = node_dac(n, j, n->command[j]);
            node_follow_check(n, j);
        }
    }
    if (!safe && sup_safe_state(&n->sup)) {
        /* latched during this step (following error): this tick's command is already safe */
        faults = n->sup.faults;
        safe = true;
        flags = (uint8_t)NODE_CMD_SAFE;
        nctl_idle_all(&n->ctl, tick);
        for (unsigned j = 0; j < NODE_JOINTS; j++) {
            n->command[j] = 0;
            out->dac[j] = 0;
            if (j < joints && par_get(&n->par, PRM_SUP_SAFE_J0 + j) == 1) {
                flags = (uint8_t)(flags | NODE_CMD_DISABLE(j));
            }
        }
    }
    out->flags = flags;
    n->out = *out;
    if ((uint16_t)(faults & ~n->prev_faults) != 0u) {
        (void)trc_trigger(&n->trc, TRC_TRIG_FAULT, tick);
    }
    n->prev_faults = faults;
    n->was_safe = safe;
    int32_t v[TRC_CHANNELS];
    static const unsigned sig_idx[TRC_CHANNELS] = {PRM_TRACE_SIG0, PRM_TRACE_SIG1,
                                                   PRM_TRACE_SIG2, PRM_TRACE_SIG3};
    for (unsigned c = 0; c < TRC_CHANNELS; c++) {
        v[c] = node_signal(n, (uint32_t)par_get(&n->par, sig_idx[c]));
    }
    trc_sample(&n->trc, v);
}

/* ---- CAN path ---- */

void node_tick_begin(node_t *n, uint32_t tick)
{
    if (n->started && tick != n->tick + 1u) {
        uint32_t gap = tick - n->tick - 1u;
        n->overruns += gap;
        sup_raise(&n->sup, SUP_F_OVERRUN);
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
    return !n->aux_tick || (n->got_aux & need) == need;
}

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
    e2e_class_t cls = node_rx_fresh(n, &n->rx_sensor[j], f, FLEXARM_SENSOR_J0_LENGTH, ((n->got >> j) & 1u) != 0u,
                                    &before, &cause);
    struct flexarm_sensor_j0_t m;
    if (cls == E2E_OK || cls == E2E_LOST_SOME) {
        (void)flexarm_sensor_j0_unpack(&m, f->data, f->len);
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
    e2e_class_t cls = node_rx_fresh(n, &n->rx_aux[j], f, FLEXARM_SENSOR_AUX_J0_LENGTH,
                                    ((n->got_aux >> j) & 1u) != 0u, &before, &cause);
    e2e_count(&n->e2e, cls, cause);
    if (cls == E2E_OK || cls == E2E_LOST_SOME) {
        struct flexarm_sensor_aux_j0_t m;
        (void)flexarm_sensor_aux_j0_unpack(&m, f->data, f->len);
        n->rx.tach[j] = m.tach;
        n->rx.strain[j] = m.strain;
        n->got_aux |= 1u << j;
    }
}

/* SENSOR_MODAL_M<i>: layout of M0 for every mode (DBC). A saturated value is refused
 * as implausible: joint 0's sample of this tick is then bad (the supervisor counts it). */
static void node_modal_frame(node_t *n, unsigned i, const hal_can_frame_t *f)
{
    e2e_cause_t cause;
    e2e_rx_t before;
    e2e_class_t cls = node_rx_fresh(n, &n->rx_modal[i], f, FLEXARM_SENSOR_MODAL_M0_LENGTH,
                                    ((n->got_modal >> i) & 1u) != 0u, &before, &cause);
    struct flexarm_sensor_modal_m0_t m;
    if (cls == E2E_OK || cls == E2E_LOST_SOME) {
        (void)flexarm_sensor_modal_m0_unpack(&m, f->data, f->len);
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
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        if (id == FLEXARM_SENSOR_J0_FRAME_ID + j) {
            if (j < node_joints(n)) {
                node_sensor_frame(n, j, f);
            } else {
                n->unknown_id++;
            }
            return;
        }
        if (id == FLEXARM_SENSOR_AUX_J0_FRAME_ID + j) {
            if (!n->aux_tick) {
                return;  /* auxiliary sensors not used: their frames are ignored */
            }
            if (j < node_joints(n)) {
                node_aux_frame(n, j, f);
            } else {
                n->unknown_id++;
            }
            return;
        }
    }
    if (id >= FLEXARM_SENSOR_MODAL_M0_FRAME_ID && id < FLEXARM_SENSOR_MODAL_M0_FRAME_ID + NODE_MODES) {
        unsigned i = (unsigned)(id - FLEXARM_SENSOR_MODAL_M0_FRAME_ID);
        if (((n->modal_need >> i) & 1u) != 0u) {
            node_modal_frame(n, i, f);  /* modes the node does not read are ignored */
        }
        return;
    }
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

static void node_send_heartbeat(node_t *n)
{
    struct flexarm_heartbeat_t m;
    m.state = node_state(n);
    m.faults = node_faults(n);
    m.mode_j0 = (uint8_t)nctl_mode(&n->ctl, 0);
    m.mode_j1 = (uint8_t)nctl_mode(&n->ctl, 1);
    m.mode_j2 = (uint8_t)nctl_mode(&n->ctl, 2);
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

static void node_send_can_status(node_t *n)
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

static void node_upload(node_t *n)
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
    in.valid = good | (modal_in && (good & 1u) != 0u ? NODE_IN_MODAL : 0u);
    node_outputs_t out;
    node_step(n, n->tick, &in, &out);
    n->tick_open = false;

    struct flexarm_command_t m;
    m.crc = 0;
    m.counter = 0;
    m.flags = out.flags;
    m.dac0 = out.dac[0];
    m.dac1 = out.dac[1];
    m.dac2 = out.dac[2];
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

/* ---- services ---- */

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

static void node_refresh_live(node_t *n)
{
    par_put(&n->par, PRM_NODE_SCHEMA_CRC, (int32_t)PRM_SCHEMA_CRC);
    par_put(&n->par, PRM_NODE_PROTOCOL_VERSION, NODE_PROTOCOL_VERSION);
    par_put(&n->par, PRM_DIAG_TICKS, (int32_t)n->ticks);
    par_put(&n->par, PRM_DIAG_E2E_OK, (int32_t)n->e2e.n[E2E_OK]);
    par_put(&n->par, PRM_DIAG_E2E_REPEATED, (int32_t)n->e2e.n[E2E_REPEATED]);
    par_put(&n->par, PRM_DIAG_E2E_LOST_SOME, (int32_t)n->e2e.n[E2E_LOST_SOME]);
    par_put(&n->par, PRM_DIAG_E2E_WRONG, (int32_t)n->e2e.n[E2E_WRONG]);
    par_put(&n->par, PRM_DIAG_BAD_CRC, (int32_t)n->e2e.bad_crc);
    par_put(&n->par, PRM_DIAG_BAD_LENGTH, (int32_t)(n->e2e.bad_length + n->bad_length));
    par_put(&n->par, PRM_DIAG_UNKNOWN_ID, (int32_t)n->unknown_id);
    par_put(&n->par, PRM_DIAG_DEADLINE_MISS, (int32_t)n->deadline_miss);
    par_put(&n->par, PRM_DIAG_OVERRUNS, (int32_t)n->overruns);
    par_put(&n->par, PRM_DIAG_BAD_REQUEST, (int32_t)n->bad_request);
    par_put(&n->par, PRM_DIAG_SAVES, (int32_t)n->pst.seq);
    par_put(&n->par, PRM_DIAG_TX_DROPPED, (int32_t)n->tx_dropped);
}

/* Configure the controller from the RAM values; PAR_ERANGE (nothing changed) if refused. */
static int node_reconfigure(node_t *n)
{
    int st = nctl_configure(&n->ctl, &n->par, n->tick);
    if (st == PAR_OK && sup_safe_state(&n->sup)) {
        nctl_idle_all(&n->ctl, n->tick);  /* still faulted: idle until node_clear holds */
    }
    return st;
}

/* Replace all RAM values by value[] if they are acceptable to the table and the
 * controller; otherwise keep the old ones. */
static int node_replace_values(node_t *n, const int32_t value[PRM_COUNT])
{
    static int32_t old[PRM_COUNT];
    if (!node_values_ok(value)) {
        return PAR_ERANGE;
    }
    for (unsigned i = 0; i < PRM_COUNT; i++) {
        old[i] = n->par.value[i];
        if ((prm_table[i].flags & PRM_F_LIVE) == 0u) {
            n->par.value[i] = value[i];
        }
    }
    int st = node_reconfigure(n);
    if (st != PAR_OK) {
        for (unsigned i = 0; i < PRM_COUNT; i++) {
            n->par.value[i] = old[i];  /* the controller refused: it is unchanged too */
        }
    }
    return st;
}

int node_param(node_t *n, uint8_t op, uint16_t id, int32_t value, int32_t *result)
{
    int i = prm_find(id);
    bool busy = node_moving(n);
    *result = 0;
    switch (op) {
    case NODE_OP_GET:
    case NODE_OP_GET_SAVED:
    case NODE_OP_GET_MIN:
    case NODE_OP_GET_MAX:
    case NODE_OP_GET_DEFAULT:
        if (i < 0) {
            return PAR_EUNKNOWN;
        }
        if (op == NODE_OP_GET) {
            node_refresh_live(n);
            *result = n->par.value[i];
        } else if (op == NODE_OP_GET_SAVED) {
            if (!n->saved_valid) {
                return PAR_ENOSAVED;
            }
            *result = n->saved[i];
        } else if (op == NODE_OP_GET_MIN) {
            *result = prm_table[i].min;
        } else if (op == NODE_OP_GET_MAX) {
            *result = prm_table[i].max;
        } else {
            *result = prm_table[i].def;
        }
        return PAR_OK;
    case NODE_OP_SET: {
        unsigned idx = 0;
        int32_t old = 0;
        if (i >= 0) {
            old = n->par.value[i];
        }
        int st = par_write(&n->par, id, value, busy, &idx);
        if (st == PAR_OK && (prm_table[idx].flags & PRM_F_RECONFIGURE) != 0u && old != value) {
            st = node_reconfigure(n);
            if (st != PAR_OK) {
                n->par.value[idx] = old;  /* refused by the controller, which is unchanged */
            }
        }
        if (i >= 0) {
            *result = n->par.value[i];
        }
        return st;
    }
    case NODE_OP_SAVE:
        if (busy) {
            return PAR_EBUSY;
        }
        if (pst_save(&n->pst, n->par.value) != PST_OK) {
            sup_raise(&n->sup, SUP_F_STORAGE);
            return PAR_ESTORAGE;
        }
        for (unsigned k = 0; k < PRM_COUNT; k++) {
            n->saved[k] = (prm_table[k].flags & PRM_F_LIVE) ? prm_table[k].def : n->par.value[k];
        }
        n->saved_valid = true;
        *result = (int32_t)n->pst.seq;
        return PAR_OK;
    case NODE_OP_LOAD: {
        static int32_t loaded[PRM_COUNT];
        if (busy) {
            return PAR_EBUSY;
        }
        for (unsigned k = 0; k < PRM_COUNT; k++) {
            loaded[k] = n->par.value[k];
        }
        int r = pst_load(&n->pst, loaded);
        if (r == PST_ENONE) {
            return PAR_ENOSAVED;
        }
        if (r != PST_OK) {
            return PAR_ESTORAGE;
        }
        int st = node_replace_values(n, loaded);
        if (st == PAR_OK) {
            for (unsigned k = 0; k < PRM_COUNT; k++) {
                n->saved[k] = loaded[k];
            }
            n->saved_valid = true;
            *result = (int32_t)n->pst.seq;
        }
        return st;
    }
    case NODE_OP_DEFAULTS: {
        static int32_t def[PRM_COUNT];
        if (busy) {
            return PAR_EBUSY;
        }
        for (unsigned k = 0; k < PRM_COUNT; k++) {
            def[k] = prm_table[k].def;
        }
        return node_replace_values(n, def);
    }
    case NODE_OP_IDENTIFY:
        *result = (int32_t)PRM_SCHEMA_CRC;
        return PAR_OK;
    default:
        return PAR_EBADREQ;
    }
}

/* Tick of the next node_step: this tick's if one is open (or none ran yet). */
static uint32_t node_next_step_tick(const node_t *n)
{
    return (n->tick_open || n->ticks == 0u) ? n->tick : n->tick + 1u;
}

int node_move(node_t *n, uint8_t joint, int32_t target_q27, uint16_t duration_ms, uint8_t profile)
{
    uint32_t joints = node_joints(n);
    unsigned first = joint;
    unsigned last = joint;
    if (joint == NODE_ALL_JOINTS) {
        first = 0;
        last = joints - 1u;
    } else if (joint >= joints) {
        return PAR_EUNKNOWN;
    }
    for (unsigned j = first; j <= last; j++) {
        if (target_q27 < par_get(&n->par, PRM_CTL_POS_MIN_J0 + j) ||
            target_q27 > par_get(&n->par, PRM_CTL_POS_MAX_J0 + j)) {
            return PAR_ERANGE;
        }
        if (nctl_mode(&n->ctl, j) == CTL_MODE_IDLE) {
            return PAR_EBUSY;
        }
    }
    if (profile > CTL_PROFILE_COUNT) {
        return PAR_ERANGE;
    }
    if (sup_safe_state(&n->sup)) {
        return PAR_EBUSY;
    }
    /* the move starts with the next node_step: this tick's if one is open (or none ran yet) */
    uint32_t t0 = node_next_step_tick(n);
    uint32_t armed = 0;
    for (unsigned j = first; j <= last; j++) {
        armed |= n->at_mask & (1u << j);
    }
    if (armed != 0u && (int32_t)(n->at_tick - t0) < 0) {
        n->at_mask = 0;  /* the synchronised start is lost: none of it may start */
        n->at_staged = 0;
        n->at_dropped++;
        return PAR_ELATE;
    }
    bool started = false;
    for (unsigned j = first; j <= last; j++) {
        uint32_t dur = duration_ms != 0u ? duration_ms : (uint32_t)par_get(&n->par, PRM_CTL_MOVE_MS_J0 + j);
        unsigned prof = profile != 0u ? profile - 1u : (unsigned)par_get(&n->par, PRM_CTL_PROFILE_J0 + j);
        if (((armed >> j) & 1u) != 0u) {
            if (prof != CTL_PROFILE_STEP && dur == 0u) {
                return PAR_ERANGE;
            }
            n->at_target[j] = target_q27;   /* staged: started by node_step(at_tick) */
            n->at_duration[j] = dur;
            n->at_profile[j] = (uint8_t)prof;
            n->at_staged |= 1u << j;
        } else {
            if (nctl_move(&n->ctl, j, t0, target_q27, dur, prof) != PAR_OK) {
                return PAR_ERANGE;
            }
            started = true;
        }
        n->follow_active[j] = true;
    }
    if (started) {
        (void)trc_trigger(&n->trc, TRC_TRIG_MOVE, t0);
    }
    return PAR_OK;
}

int node_move_at(node_t *n, uint8_t joint_mask, uint32_t start_tick, uint32_t *earliest)
{
    uint32_t t0 = node_next_step_tick(n);
    *earliest = t0;
    if (joint_mask == 0u) {
        n->at_mask = 0;
        n->at_staged = 0;
        return PAR_OK;
    }
    if ((joint_mask >> node_joints(n)) != 0u) {
        return PAR_EUNKNOWN;
    }
    if (sup_safe_state(&n->sup)) {
        return PAR_EBUSY;
    }
    if ((int32_t)(start_tick - t0) < 0) {
        return PAR_ELATE;
    }
    n->at_mask = joint_mask;  /* a new arm replaces the previous one and its staged moves */
    n->at_staged = 0;
    n->at_tick = start_tick;
    return PAR_OK;
}

int node_set_mode(node_t *n, uint8_t joint, uint8_t mode)
{
    uint32_t joints = node_joints(n);
    if (joint != NODE_ALL_JOINTS && joint >= joints) {
        return PAR_EUNKNOWN;
    }
    unsigned first = joint == NODE_ALL_JOINTS ? 0u : joint;
    unsigned last = joint == NODE_ALL_JOINTS ? joints - 1u : joint;
    if (!par_in_range(PRM_CTL_MODE_J0, mode)) {
        return PAR_ERANGE;
    }
    if (node_moving(n) || sup_safe_state(&n->sup)) {
        return PAR_EBUSY;
    }
    for (unsigned j = first; j <= last; j++) {
        int st = nctl_set_mode(&n->ctl, j, mode, n->tick);
        if (st != PAR_OK) {
            return st;
        }
        n->par.value[PRM_CTL_MODE_J0 + j] = mode;
    }
    return PAR_OK;
}

int node_stop(node_t *n, uint8_t joint_mask)
{
    if ((n->at_mask & joint_mask) != 0u) {
        n->at_mask = 0;  /* a stopped joint cancels the synchronised start it was part of */
        n->at_staged = 0;
    }
    for (unsigned j = 0; j < node_joints(n); j++) {
        if ((joint_mask >> j) & 1u) {
            nctl_stop(&n->ctl, j, n->tick);
            n->par.value[PRM_CTL_MODE_J0 + j] = CTL_MODE_HOLD;
        }
    }
    return PAR_OK;
}

int node_clear(node_t *n, uint16_t mask)
{
    bool was = sup_safe_state(&n->sup);
    sup_clear(&n->sup, mask);
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        if (mask & SUP_F_ENC_JUMP(j)) {
            n->enc_seen[j] = false;  /* acknowledged: the next frame is the new reference */
        }
        if (mask & SUP_F_FOLLOW) {
            n->follow_ticks[j] = 0;
        }
    }
    n->prev_faults = n->sup.faults;
    if (was && !sup_safe_state(&n->sup)) {
        for (unsigned j = 0; j < node_joints(n); j++) {
            (void)nctl_set_mode(&n->ctl, j, CTL_MODE_HOLD, n->tick);
            n->par.value[PRM_CTL_MODE_J0 + j] = CTL_MODE_HOLD;
        }
        n->was_safe = false;
    }
    return PAR_OK;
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
