/*
 * node_motion.c - motion requests: move, synchronised start (move_at) and its start
 * at the step, mode, stop, clear of latched faults.
 */
#include "node.h"

#include "node_internal.h"

/* The staged moves of a synchronised start, at the step of `tick` (node_move_at). */
void node_start_staged(node_t *n, uint32_t tick, bool safe)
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
        if (target_q27 < par_get(&n->par, PRM_CTL_POS_MIN_J1 + j) ||
            target_q27 > par_get(&n->par, PRM_CTL_POS_MAX_J1 + j)) {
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
        uint32_t dur = duration_ms != 0u ? duration_ms : (uint32_t)par_get(&n->par, PRM_CTL_MOVE_MS_J1 + j);
        unsigned prof = profile != 0u ? profile - 1u : (unsigned)par_get(&n->par, PRM_CTL_PROFILE_J1 + j);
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
    if (!par_in_range(PRM_CTL_MODE_J1, mode)) {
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
        n->par.value[PRM_CTL_MODE_J1 + j] = mode;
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
            n->par.value[PRM_CTL_MODE_J1 + j] = CTL_MODE_HOLD;
        }
    }
    return PAR_OK;
}

void node_start_safe(node_t *n)
{
    sup_raise(&n->sup, SUP_F_RESTART);
    nctl_idle_all(&n->ctl, n->tick);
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
            n->par.value[PRM_CTL_MODE_J1 + j] = CTL_MODE_HOLD;
        }
        n->was_safe = false;
    }
    return PAR_OK;
}
