/*
 * node_step.c - the transport-independent tick (node_step): plausibility, the
 * supervisor, raw -> SI at the edge, the controller, SI -> DAC codes, the safe state,
 * the trace sample; and the trace signals (node_signal).
 */
#include "node.h"

#include "fx.h"
#include "fx_signals.h"
#include "node_internal.h"

static int32_t node_angle_q27(const node_t *n, unsigned j, int32_t enc)
{
    int32_t d = (int32_t)((uint32_t)enc - (uint32_t)par_get(&n->par, PRM_CONV_ENC_OFFSET_J1 + j));
    int64_t v = (int64_t)d * par_get(&n->par, PRM_CONV_ENC_RAD_PER_COUNT_J1 + j); /* Q32 */
    return fx_rshift_round_sat(v, 32 - FXS_ANGLE_Q);
}

static int32_t node_tip_acc_q24(const node_t *n, unsigned j, int16_t adc)
{
    int32_t d = (int32_t)adc - par_get(&n->par, PRM_CONV_ACC_OFFSET_J1 + j);
    return fx_sat32((int64_t)d * par_get(&n->par, PRM_CONV_ACC_PER_COUNT_J1 + j));
}

static int16_t node_dac(const node_t *n, unsigned j, int32_t cmd)
{
    unsigned q = par_get(&n->par, PRM_AMP_TYPE_J1 + j) == 0 ? FXS_ANG_VEL_Q : FXS_TORQUE_Q;
    int64_t v = (int64_t)cmd * par_get(&n->par, PRM_AMP_DAC_PER_UNIT_J1 + j); /* Q(q+16) */
    int32_t d = fx_rshift_round_sat(v, q + 16u);
    int32_t lim = par_get(&n->par, PRM_AMP_DAC_LIMIT_J1 + j);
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
    case NODE_SIG_CF_PHASE:
        return (int32_t)n->ctl.out.cf.phase;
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

unsigned node_implausible(const node_t *n, unsigned j, int32_t enc, int16_t accel)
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

/* Keep this tick's inputs of the joints whose sample is valid, and the modal state when
 * it came in; the others hold their last good values. */
static void node_hold_inputs(node_t *n, const node_inputs_t *in)
{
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
    for (unsigned i = 0; i < 3u; i++) {
        n->in.tracker[i] = in->tracker[i];  /* this tick's reading only (NODE_IN_TRACKER) */
    }
    n->in.valid = in->valid;
}

/* The served joints whose sample this tick is a held one (bit j): not valid now, but a
 * good one came in before. A bad tick below the latch limit holds the last good sample
 * for exactly that sample: the law runs on it as a held sample (docs/faults.md,
 * "Faults and reactions"). */
static uint32_t node_held_joints(node_t *n, uint32_t valid, uint32_t joints)
{
    uint32_t held = 0;
    for (unsigned j = 0; j < NODE_JOINTS && j < joints; j++) {
        if ((valid >> j) & 1u) {
            n->sampled |= 1u << j;
        } else if ((n->sampled >> j) & 1u) {
            held |= 1u << j;
        }
    }
    return held;
}

/* The held raw inputs -> SI (angle Q27, tip acceleration Q24, tachometer rate Q24, 0 when
 * the auxiliary frame is off). Returns the joints whose tachometer rate the controller
 * may use (node.aux_enable and conv.tach_per_count.jN != 0). */
static uint32_t node_convert_inputs(node_t *n)
{
    bool aux = par_get(&n->par, PRM_NODE_AUX_ENABLE) != 0;
    uint32_t rate_valid = 0;
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        n->angle_q27[j] = node_angle_q27(n, j, n->in.encoder[j]);
        n->tip_acc_q24[j] = node_tip_acc_q24(n, j, n->in.accel[j]);
        int32_t k = par_get(&n->par, PRM_CONV_TACH_PER_COUNT_J1 + j);
        n->rate_q24[j] = aux ? fx_sat32((int64_t)n->in.tach[j] * k) : 0;
        if (aux && k != 0) {
            rate_valid |= 1u << j;
        }
    }
    return rate_valid;
}

/* The controller's step on the SI inputs (valid or held joints; held ones flagged), with
 * the last modal state received when node.modal_enable is on, held through a lost tick
 * as the other inputs are. Writes n->command. */
static void node_step_controller(node_t *n, uint32_t tick, uint32_t valid, uint32_t held,
                                 uint32_t rate_valid)
{
    bool modal = n->modal_sampled && par_get(&n->par, PRM_NODE_MODAL_ENABLE) != 0;
    int32_t trk[3];
    bool tracker = (n->in.valid & NODE_IN_TRACKER) != 0u && par_get(&n->par, PRM_NODE_TRACKER_ENABLE) != 0;
    for (unsigned i = 0; i < 3u; i++) {
        /* counts of 2^-11 m -> m Q24: exact */
        trk[i] = (int32_t)n->in.tracker[i] * (1 << (CF_LEN_Q - NODE_TRACKER_LSB_BITS));
    }
    nctl_step(&n->ctl, tick, n->angle_q27, n->tip_acc_q24, n->rate_q24, valid | held, held,
              rate_valid, modal ? n->in.modal_delta : NULL, modal ? n->in.modal_rate : NULL,
              tracker ? trk : NULL, n->command, NODE_JOINTS);
}

/* COMMAND.Flags in the safe state: NODE_CMD_SAFE, and the amplifier disabled of each
 * served joint whose safe state (sup.safe.jN) is zero_torque. */
static uint8_t node_safe_flags(const node_t *n, uint32_t joints)
{
    uint8_t flags = (uint8_t)NODE_CMD_SAFE;
    for (unsigned j = 0; j < NODE_JOINTS && j < joints; j++) {
        if (par_get(&n->par, PRM_SUP_SAFE_J1 + j) == 1) {
            flags = (uint8_t)(flags | NODE_CMD_DISABLE(j));
        }
    }
    return flags;
}

/* The safe state's outputs: zero command and zero DAC code on every joint. */
static void node_zero_outputs(node_t *n, node_outputs_t *out)
{
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        n->command[j] = 0;
        out->dac[j] = 0;
    }
}

/* Outside the safe state: the commands of the served joints as DAC codes, each joint
 * checked for a following error (which may latch); 0 for the joints not served. */
static void node_command_outputs(node_t *n, uint32_t joints, node_outputs_t *out)
{
    for (unsigned j = 0; j < NODE_JOINTS; j++) {
        if (j >= joints) {
            n->command[j] = 0;
            out->dac[j] = 0;
        } else {
            out->dac[j] = node_dac(n, j, n->command[j]);
            node_follow_check(n, j);
        }
    }
}

/* One trace sample: the signal of each channel (trace.sigN, NODE_SIG_*). */
static void node_trace_sample(node_t *n)
{
    int32_t v[TRC_CHANNELS];
    static const unsigned sig_idx[TRC_CHANNELS] = {PRM_TRACE_SIG0, PRM_TRACE_SIG1,
                                                   PRM_TRACE_SIG2, PRM_TRACE_SIG3};
    for (unsigned c = 0; c < TRC_CHANNELS; c++) {
        v[c] = node_signal(n, (uint32_t)par_get(&n->par, sig_idx[c]));
    }
    trc_sample(&n->trc, v);
}

void node_step(node_t *n, uint32_t tick, const node_inputs_t *in_raw, node_outputs_t *out)
{
    uint32_t joints = node_joints(n);
    n->tick = tick;
    n->ticks++;
    node_inputs_t in = *in_raw;
    in.valid = node_plausible(n, in_raw, joints);
    node_hold_inputs(n, &in);
    uint16_t faults = sup_step_at(&n->sup, tick, in.valid, joints,
                                  (uint32_t)par_get(&n->par, PRM_SUP_MISS_LIMIT));
    uint32_t held = node_held_joints(n, in.valid, joints);
    bool safe = sup_safe_state(&n->sup);
    if (safe && !n->was_safe) {
        nctl_idle_all(&n->ctl, tick);  /* command 0, references follow the arm */
    }
    if (n->at_mask != 0u && (safe || (int32_t)(tick - n->at_tick) >= 0)) {
        node_start_staged(n, tick, safe);  /* before the step: as a move requested just before it */
    }
    uint32_t rate_valid = node_convert_inputs(n);
    node_step_controller(n, tick, in.valid, held, rate_valid);
    uint8_t flags = 0u;
    if (safe) {
        node_zero_outputs(n, out);  /* zero command; zero_torque also disables the amplifier */
        flags = node_safe_flags(n, joints);
    } else {
        node_command_outputs(n, joints, out);
        if (sup_safe_state(&n->sup)) {
            /* latched during this step (following error): this tick's command is already safe */
            faults = n->sup.faults;
            safe = true;
            nctl_idle_all(&n->ctl, tick);
            node_zero_outputs(n, out);
            flags = node_safe_flags(n, joints);
        }
    }
    out->flags = flags;
    n->out = *out;
    if ((uint16_t)(faults & ~n->prev_faults) != 0u) {
        (void)trc_trigger(&n->trc, TRC_TRIG_FAULT, tick);
    }
    n->prev_faults = faults;
    n->was_safe = safe;
    node_trace_sample(n);
}
