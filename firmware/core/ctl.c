/* ctl.c - per-joint controller step; contract and mode table in ctl.h. */
#include "ctl.h"

#include "ctl_sched.h"
#include "fx.h"

#include <stddef.h>

#define CTL_MAX_TARGET_Q27 1686629713 /* 4 pi rad in Q27 */
#define CTL_MAX_DURATION 600000u
#define CTL_VEL_FILTER_MAX_Q16 (500u << 16)

static void ctl_zero(void *p, size_t n)
{
    unsigned char *b = (unsigned char *)p;
    for (size_t i = 0; i < n; i++) {
        b[i] = 0u;
    }
}

void ctl_init(ctl_t *ctl)
{
    if (ctl != NULL) {
        ctl_zero(ctl, sizeof *ctl);
        ctl->job_joint = -1;
    }
}

static bool ctl_mode_needs_fb(unsigned m)
{
    return m == CTL_MODE_FEEDBACK || m == CTL_MODE_COMPOSITE || m == CTL_MODE_SHAPED_FB;
}

static bool ctl_mode_needs_slew(unsigned m)
{
    return m == CTL_MODE_SHAPED || m == CTL_MODE_COMPOSITE || m == CTL_MODE_SHAPED_FB;
}

static bool ctl_mode_is_inv(unsigned m) { return m == CTL_MODE_INV_OL || m == CTL_MODE_INV_CL; }

/* exp(-1/tau) in Q30 (bumpless offset decay per tick) */
static int32_t ctl_decay_q30(uint32_t tau)
{
    if (tau == 0u) {
        return 0;
    }
    fx_w56_t x = -fx_w56_ratio(1, (int64_t)tau);
    return fx_w56_to_q(fx_w56_exp(x), 30u);
}

/* 1 - exp(-2 pi f dt): first-order low-pass coefficient at 1 kHz, Q30 */
static int32_t ctl_lowpass_q30(uint32_t f_q16)
{
    fx_w56_t r = fx_w56_ratio((int64_t)f_q16, (int64_t)1000 << 16); /* f dt <= 0.5 */
    fx_w56_t x = fx_w56_mul(r, 2 * FX_W56_PI);
    return fx_w56_to_q(FX_W56_ONE - fx_w56_exp(-x), 30u);
}

/* byte-wise equality; structs built differently (padding) compare unequal, which only
 * costs a state reset or a design */
static bool ctl_same(const void *a, const void *b, size_t n)
{
    const unsigned char *x = (const unsigned char *)a;
    const unsigned char *y = (const unsigned char *)b;
    for (size_t i = 0; i < n; i++) {
        if (x[i] != y[i]) {
            return false;
        }
    }
    return true;
}

/* the blocks a new parameter set leaves as they are (old -> new): the validation does not
 * design them again and ctl_reconfigure keeps them */
static bool ctl_filter_same(const ctl_joint_params_t *a, const ctl_joint_params_t *b)
{
    return a->fb_enabled && b->fb_enabled && a->fb.filter_order == b->fb.filter_order &&
           a->fb.filter_cutoff_q16 == b->fb.filter_cutoff_q16;
}

static bool ctl_slew_same(const ctl_joint_params_t *a, const ctl_joint_params_t *b)
{
    return a->slew_enabled && b->slew_enabled && ctl_same(&a->slew, &b->slew, sizeof a->slew);
}

static bool ctl_obs_same(const ctl_joint_params_t *a, const ctl_joint_params_t *b)
{
    return a->obs_enabled && b->obs_enabled && a->amp == b->amp && ctl_same(&a->obs, &b->obs, sizeof a->obs);
}

static bool ctl_inv_same(const ctl_params_t *a, const ctl_params_t *b)
{
    return a->inv_enabled && b->inv_enabled && ctl_same(&a->inv, &b->inv, sizeof a->inv);
}

static int ctl_check_joint(const ctl_joint_params_t *jp, unsigned j, const ctl_params_t *p)
{
    if (jp->amp != CTL_AMP_VELOCITY && jp->amp != CTL_AMP_TORQUE) {
        return CTL_ERR_PARAM;
    }
    if (jp->out_limit <= 0 || jp->rate_limit < 0) {
        return CTL_ERR_PARAM;
    }
    if (jp->vel_filter_hz_q16 == 0u || jp->vel_filter_hz_q16 > CTL_VEL_FILTER_MAX_Q16) {
        return CTL_ERR_PARAM;
    }
    if (jp->obs_enabled && jp->obs.u_q != (jp->amp == CTL_AMP_VELOCITY ? 24u : 20u)) {
        return CTL_ERR_PARAM;
    }
    if (j == 0u && p->inv_enabled && jp->amp != CTL_AMP_TORQUE) {
        return CTL_ERR_MODE;
    }
    return CTL_OK;
}

/* every check of ctl_configure; *inv gets the configured inversion when enabled and
 * different from cur's. cur (NULL: none) is the running controller: a block whose
 * parameters equal its running ones passed these checks already and is not designed
 * again (a parameter write then costs no Butterworth, shaper or model design). */
static int ctl_validate(const ctl_params_t *p, inversion_t *inv, const ctl_t *cur)
{
    if (p->n_joints < 1u || p->n_joints > CTL_MAX_JOINTS) {
        return CTL_ERR_PARAM;
    }
    for (unsigned j = 0; j < p->n_joints; j++) {
        const ctl_joint_params_t *jp = &p->joint[j];
        int rc = ctl_check_joint(jp, j, p);
        if (rc != CTL_OK) {
            return rc;
        }
        unsigned q = jp->amp == CTL_AMP_VELOCITY ? 24u : 20u;
        pd_t pd;
        rc = pd_configure(&pd, &jp->pd, q);
        if (rc != CTL_OK) {
            return rc;
        }
        const ctl_joint_params_t *cj = cur != NULL && j < cur->p.n_joints ? &cur->p.joint[j] : NULL;
        if (jp->fb_enabled) {
            accfb_t fb;
            if (cj != NULL && ctl_filter_same(cj, jp)) {
                fb = cur->j[j].fb;
                rc = accfb_set_gains(&fb, &jp->fb, q);
            } else {
                rc = accfb_configure(&fb, &jp->fb, q);
            }
            if (rc != CTL_OK) {
                return rc;
            }
        }
        if (jp->slew_enabled) {
            if (jp->slew.n_modes > SLEW_MAX_MODES) {
                return CTL_ERR_PARAM;
            }
            bool known = cj != NULL && ctl_slew_same(cj, jp);
            if (!known && jp->slew.n_modes > 0u && shaper_check((shaper_type_t)jp->slew.type, jp->slew.modes,
                                                      jp->slew.n_modes, jp->slew.n_impulses, 1000u) != SHAPER_OK) {
                return CTL_ERR_DEPENDENCY;
            }
        }
        if (jp->obs_enabled && !(cj != NULL && ctl_obs_same(cj, jp))) {
            observer_t o;
            rc = observer_configure(&o, &jp->obs, 0);
            if (rc != CTL_OK) {
                return rc;
            }
        }
    }
    int rc = ctl_sched_validate(p, cur);
    if (rc != CTL_OK) {
        return rc;
    }
    if (p->inv_enabled && !(cur != NULL && ctl_inv_same(&cur->p, p))) {
        return inversion_configure(inv, &p->inv);
    }
    return CTL_OK;
}

/* a joint's laws from its parameters (the joint's reference and command state untouched) */
static void ctl_joint_laws(ctl_joint_t *cj, const ctl_joint_params_t *jp)
{
    cj->out_q = jp->amp == CTL_AMP_VELOCITY ? 24u : 20u;
    (void)pd_configure(&cj->pd, &jp->pd, cj->out_q);
    if (jp->fb_enabled) {
        (void)accfb_configure(&cj->fb, &jp->fb, cj->out_q);
    }
    if (jp->slew_enabled) {
        (void)slew_configure(&cj->slew, &jp->slew, 0);
    }
    if (jp->obs_enabled) {
        (void)observer_configure(&cj->obs, &jp->obs, 0);
    }
    cj->bump_decay_q30 = ctl_decay_q30(jp->bumpless_ticks);
    cj->vel_alpha_q30 = ctl_lowpass_q30(jp->vel_filter_hz_q16);
}

int ctl_configure(ctl_t *ctl, const ctl_params_t *p)
{
    if (ctl == NULL || p == NULL) {
        return CTL_ERR_ARG;
    }
    inversion_t inv;
    int rc = ctl_validate(p, &inv, NULL); /* everything is checked before ctl is touched */
    if (rc != CTL_OK) {
        return rc;
    }
    ctl_init(ctl);
    ctl->p = *p;
    if (p->inv_enabled) {
        ctl->inv = inv;
    }
    for (unsigned j = 0; j < p->n_joints; j++) {
        ctl_joint_t *cj = &ctl->j[j];
        ctl_joint_laws(cj, &p->joint[j]);
        cj->mode = CTL_MODE_IDLE;
        cj->leaving_idle = false;
        cj->ref_unset = true;
    }
    ctl->configured = true;
    return CTL_OK;
}

static bool ctl_mode_available(const ctl_params_t *p, unsigned j, unsigned m)
{
    const ctl_joint_params_t *jp = &p->joint[j];
    if ((ctl_mode_needs_fb(m) && !jp->fb_enabled) || (ctl_mode_needs_slew(m) && !jp->slew_enabled)) {
        return false;
    }
    return !ctl_mode_is_inv(m) || (j == 0u && p->inv_enabled && jp->amp == CTL_AMP_TORQUE);
}

static int32_t ctl_ref_pos_at(ctl_joint_t *cj, uint32_t tick);

/* one joint of ctl_reconfigure: new laws, same reference and command history */
static void ctl_reconfigure_joint(ctl_t *ctl, unsigned j, const ctl_params_t *p, uint32_t tick)
{
    const ctl_joint_params_t *old = &ctl->p.joint[j];
    const ctl_joint_params_t *jp = &p->joint[j];
    ctl_joint_t *cj = &ctl->j[j];
    int32_t ref_pos = ctl_ref_pos_at(cj, tick);
    bool filt_same = ctl_filter_same(old, jp);
    bool fb_kept = filt_same && old->amp == jp->amp;
    bool slew_kept = ctl_slew_same(old, jp);
    bool obs_kept = ctl_obs_same(old, jp);
    int32_t acc_f = old->fb_enabled ? cj->fb.acc_f : 0;
    cj->out_q = jp->amp == CTL_AMP_VELOCITY ? 24u : 20u;
    (void)pd_configure(&cj->pd, &jp->pd, cj->out_q);
    if (jp->fb_enabled) {
        /* the same filter is not designed again (its coefficients would come out the same) */
        if (filt_same) {
            (void)accfb_set_gains(&cj->fb, &jp->fb, cj->out_q);
        } else {
            (void)accfb_configure(&cj->fb, &jp->fb, cj->out_q);
        }
        if (!fb_kept) {
            accfb_reset(&cj->fb, acc_f); /* a new filter or amplifier starts at the last alpha */
        }
        /* else: same filter and amplifier, alpha continues */
    }
    if (jp->slew_enabled && !slew_kept) {
        /* a new shaper starts at rest at the reference (a move in progress is shaped from here) */
        (void)slew_configure(&cj->slew, &jp->slew, ref_pos);
        if (cj->mode == CTL_MODE_COMPOSITE && !cj->comp_fb) {
            uint32_t end = cj->ref_moving ? cj->traj.start_tick + cj->traj.duration_ticks : tick;
            cj->comp_switch_tick = end + slew_duration_ticks(&cj->slew);
        }
    }
    if (jp->obs_enabled && !obs_kept) {
        (void)observer_configure(&cj->obs, &jp->obs, cj->have_prev ? cj->theta_prev : ref_pos);
    }
    cj->bump_decay_q30 = ctl_decay_q30(jp->bumpless_ticks);
    cj->vel_alpha_q30 = ctl_lowpass_q30(jp->vel_filter_hz_q16);
    if (old->amp != jp->amp) {
        /* another amplifier: the last command means nothing to it; restart from 0 */
        cj->cmd_prev = 0;
        cj->active_prev = false;
        cj->bump_off = 0;
    }
    if (!ctl_mode_available(p, j, cj->mode)) {
        cj->ref_target = ref_pos;
        cj->ref_moving = false;
        cj->mode = CTL_MODE_HOLD;
        cj->comp_fb = false;
    }
    if (cj->mode != CTL_MODE_IDLE) {
        cj->need_bump = true; /* offset = last command - new law, decaying with the new tau */
    }
}

int ctl_reconfigure(ctl_t *ctl, const ctl_params_t *p, uint32_t tick)
{
    if (ctl == NULL || p == NULL) {
        return CTL_ERR_ARG;
    }
    if (!ctl->configured) {
        return ctl_configure(ctl, p);
    }
    static inversion_t inv; /* static: ~2 kB not on the stack */
    int rc = ctl_validate(p, &inv, ctl);
    if (rc != CTL_OK) {
        return rc;
    }
    unsigned kept = ctl->p.n_joints < p->n_joints ? ctl->p.n_joints : p->n_joints;
    for (unsigned j = 0; j < kept; j++) {
        ctl_reconfigure_joint(ctl, j, p, tick);
    }
    for (unsigned j = kept; j < CTL_MAX_JOINTS; j++) {
        /* joints added or removed: fresh, IDLE, reference taken from the arm */
        ctl_zero(&ctl->j[j], sizeof ctl->j[j]);
        if (j < p->n_joints) {
            ctl_joint_laws(&ctl->j[j], &p->joint[j]);
            ctl->j[j].ref_unset = true;
        }
    }
    if (p->inv_enabled && !ctl_inv_same(&ctl->p, p)) {
        ctl->inv = inv; /* a new model: reference deflection at rest */
    }
    bool sched_same = ctl_same(&ctl->p.sched, &p->sched, sizeof p->sched);
    for (unsigned j = 0; j < kept; j++) {
        sched_same = sched_same && ctl_slew_same(&ctl->p.joint[j], &p->joint[j]);
    }
    ctl->p = *p;
    if (!sched_same || kept < p->n_joints) {
        ctl_sched_replan(ctl); /* pending moves designed again, parts to come dropped */
    }
    for (unsigned j = 0; j < p->n_joints; j++) {
        if (ctl->j[j].sj.pending && ctl->j[j].mode == CTL_MODE_HOLD) {
            ctl_sched_cancel(ctl, j); /* held: the new parameters no longer offer its mode */
        }
    }
    return CTL_OK;
}

static bool ctl_joint_ok(const ctl_t *ctl, unsigned joint)
{
    return ctl != NULL && ctl->configured && joint < ctl->p.n_joints;
}

/* the move's point at a tick; the point of tick + 1 evaluated for the shaper is
 * kept for the next step (traj_eval of the cosine profile costs a sin/cos) */
static void ctl_traj_at(ctl_joint_t *cj, uint32_t tick, traj_point_t *pt)
{
    if (cj->next_valid && cj->next_tick == tick) {
        *pt = cj->next_pt;
        return;
    }
    traj_eval(&cj->traj, tick, pt);
    cj->next_pt = *pt;
    cj->next_tick = tick;
    cj->next_valid = true;
}

/* reference position at a tick (move in progress or frozen target) */
static int32_t ctl_ref_pos_at(ctl_joint_t *cj, uint32_t tick)
{
    if (!cj->ref_moving) {
        return cj->ref_target;
    }
    traj_point_t pt;
    ctl_traj_at(cj, tick, &pt);
    return pt.pos_q27;
}

static void ctl_freeze(ctl_joint_t *cj, uint32_t tick)
{
    cj->ref_target = ctl_ref_pos_at(cj, tick);
    cj->ref_moving = false;
}

void ctl_composite_arm(ctl_joint_t *cj, uint32_t tick)
{
    uint32_t end = cj->ref_moving ? cj->traj.start_tick + cj->traj.duration_ticks : tick;
    if (cj->comp_fb) {
        cj->need_bump = true; /* back from feedback to the slew phase */
    }
    cj->comp_fb = false;
    cj->comp_switch_tick = end + slew_duration_ticks(&cj->slew);
}

int ctl_set_mode(ctl_t *ctl, unsigned joint, ctl_mode_t mode, uint32_t tick)
{
    if (ctl == NULL || (unsigned)mode >= CTL_MODE_COUNT) {
        return CTL_ERR_ARG;
    }
    if (!ctl->configured) {
        return CTL_ERR_STATE;
    }
    if (joint >= ctl->p.n_joints) {
        return CTL_ERR_ARG;
    }
    const ctl_joint_params_t *jp = &ctl->p.joint[joint];
    ctl_joint_t *cj = &ctl->j[joint];
    if ((ctl_mode_needs_fb(mode) && !jp->fb_enabled) || (ctl_mode_needs_slew(mode) && !jp->slew_enabled)) {
        return CTL_ERR_MODE;
    }
    if (ctl_mode_is_inv(mode) && (joint != 0u || !ctl->p.inv_enabled || jp->amp != CTL_AMP_TORQUE)) {
        return CTL_ERR_MODE;
    }
    if (mode == cj->mode && mode != CTL_MODE_COMPOSITE) {
        return CTL_OK;
    }
    if (cj->mode == CTL_MODE_IDLE && mode != CTL_MODE_IDLE) {
        cj->leaving_idle = true;
    }
    if (mode == CTL_MODE_HOLD || mode == CTL_MODE_IDLE) {
        ctl_sched_cancel(ctl, joint); /* a move waiting for its design does not start */
    }
    if (mode == CTL_MODE_HOLD) {
        ctl_freeze(cj, tick);
    }
    if (mode == CTL_MODE_COMPOSITE) {
        ctl_composite_arm(cj, tick);
    }
    if (mode != cj->mode) {
        cj->need_bump = true;
    }
    cj->mode = (uint8_t)mode;
    return CTL_OK;
}

int ctl_move(ctl_t *ctl, unsigned joint, int32_t target, uint32_t duration, ctl_profile_t profile, uint32_t tick)
{
    if (ctl == NULL || (unsigned)profile >= CTL_PROFILE_COUNT) {
        return ctl == NULL ? CTL_ERR_ARG : CTL_ERR_MOVE;
    }
    if (!ctl->configured) {
        return CTL_ERR_STATE;
    }
    if (joint >= ctl->p.n_joints) {
        return CTL_ERR_ARG;
    }
    if (target > CTL_MAX_TARGET_Q27 || target < -CTL_MAX_TARGET_Q27) {
        return CTL_ERR_MOVE;
    }
    if (profile != CTL_PROFILE_STEP && (duration < 1u || duration > CTL_MAX_DURATION)) {
        return CTL_ERR_MOVE;
    }
    ctl_joint_t *cj = &ctl->j[joint];
    if (cj->mode == CTL_MODE_IDLE) {
        return CTL_ERR_MODE;
    }
    int32_t start = ctl_ref_pos_at(cj, tick);
    bool sched = ctl_sched_applies(ctl, joint);
    if (!sched) {
        ctl_sched_cancel(ctl, joint); /* a pending move is replaced by this one */
    }
    if (profile == CTL_PROFILE_STEP) {
        if (sched) {
            ctl_sched_move(ctl, joint, target, NULL, profile, tick);
            return CTL_OK;
        }
        cj->ref_moving = false;
        cj->ref_target = target;
    } else {
        traj_type_t type = profile == CTL_PROFILE_CYCLOID ? TRAJ_COSINE
                         : (profile == CTL_PROFILE_VPULSE ? TRAJ_PULSE : TRAJ_QUINTIC);
        traj_t t;
        /* a distance beyond int32 (start saturated at one end, target at the other) is
         * refused: target - start overflowed here (found by fuzz_cmds, issue 9) */
        int64_t dist = (int64_t)target - start;
        if (dist > INT32_MAX || dist < INT32_MIN ||
            traj_init(&t, type, tick, duration, 1000u, start, (int32_t)dist) != TRAJ_OK) {
            return CTL_ERR_MOVE;
        }
        if (sched) {
            /* starts once the design of its first part is done (ctl_sched_step) */
            ctl_sched_move(ctl, joint, target, &t, profile, tick);
            return CTL_OK;
        }
        cj->traj = t;
        cj->next_valid = false;
        cj->ref_moving = true;
        cj->ref_target = target;
    }
    if (cj->mode == CTL_MODE_COMPOSITE) {
        ctl_composite_arm(cj, tick);
    }
    return CTL_OK;
}

int ctl_stop(ctl_t *ctl, unsigned joint, uint32_t tick)
{
    if (!ctl_joint_ok(ctl, joint)) {
        return ctl == NULL ? CTL_ERR_ARG : (ctl->configured ? CTL_ERR_ARG : CTL_ERR_STATE);
    }
    ctl_joint_t *cj = &ctl->j[joint];
    ctl_sched_cancel(ctl, joint);
    ctl_freeze(cj, tick);
    if (cj->mode != CTL_MODE_HOLD && cj->mode != CTL_MODE_IDLE) {
        cj->need_bump = true;
        cj->mode = CTL_MODE_HOLD;
    }
    return CTL_OK;
}

ctl_mode_t ctl_mode(const ctl_t *ctl, unsigned joint)
{
    if (ctl == NULL || joint >= CTL_MAX_JOINTS) {
        return CTL_MODE_IDLE;
    }
    return (ctl_mode_t)ctl->j[joint].mode;
}

bool ctl_moving(const ctl_t *ctl, unsigned joint)
{
    if (ctl == NULL || joint >= CTL_MAX_JOINTS) {
        return false;
    }
    return ctl->j[joint].ref_moving || ctl->j[joint].sj.pending;
}

static void ctl_out_zero(ctl_joint_out_t *o)
{
    ctl_zero(o, sizeof *o);
}

/* the reference at `tick`; ends the move when its last point is reached */
static void ctl_reference(ctl_joint_t *cj, uint32_t tick)
{
    if (cj->ref_moving) {
        traj_point_t pt;
        ctl_traj_at(cj, tick, &pt);
        cj->theta_r = pt.pos_q27;
        cj->omega_r = pt.vel_q24;
        cj->acc_r = pt.acc_q20;
        if (traj_done(&cj->traj, tick)) {
            cj->ref_moving = false;
            cj->ref_target = pt.pos_q27;
        }
    } else {
        cj->theta_r = cj->ref_target;
        cj->omega_r = 0;
        cj->acc_r = 0;
    }
}

/* x * f / 2^30 for |x| < 2^62 and f in [0, 2^30], without overflow */
static int64_t ctl_scale_q30(int64_t x, int32_t f)
{
    int64_t hi = x >> 30; /* floor; arithmetic shift (as fx.c) */
    int64_t lo = x - hi * ((int64_t)1 << 30);
    return hi * f + fx_rshift_round64(lo * f, 30u);
}

static int32_t ctl_limit(const ctl_joint_params_t *jp, ctl_joint_t *cj, int32_t cmd, uint8_t *flags)
{
    if (cmd > jp->out_limit) {
        cmd = jp->out_limit;
        *flags |= CTL_OF_SAT;
    } else if (cmd < -jp->out_limit) {
        cmd = -jp->out_limit;
        *flags |= CTL_OF_SAT;
    }
    if (jp->rate_limit > 0) { /* from the last command sent (0 after IDLE) */
        int64_t lo = (int64_t)cj->cmd_prev - jp->rate_limit, hi = (int64_t)cj->cmd_prev + jp->rate_limit;
        if (cmd > hi) {
            cmd = (int32_t)hi;
            *flags |= CTL_OF_RATE;
        } else if (cmd < lo) {
            cmd = (int32_t)lo;
            *flags |= CTL_OF_RATE;
        }
    }
    return cmd;
}

static void ctl_step_joint(ctl_t *ctl, unsigned j, uint32_t tick, const ctl_inputs_t *in, ctl_joint_out_t *o)
{
    const ctl_joint_params_t *jp = &ctl->p.joint[j];
    ctl_joint_t *cj = &ctl->j[j];
    bool inv_here = (j == 0u) && ctl->p.inv_enabled;
    uint8_t flags = 0;
    ctl_out_zero(o);
    o->cmd_kind = jp->amp;
    o->mode = cj->mode;

    if ((in->valid & CTL_IN_THETA(j)) == 0u) {
        /* no angle, no law: command 0, laws restart from the next valid sample */
        o->flags = CTL_OF_NO_THETA;
        cj->cmd_prev = 0;
        cj->active_prev = false;
        cj->have_prev = false;
        cj->bump_off = 0;
        return;
    }
    int32_t theta = in->theta[j];
    if (!cj->have_prev) {
        cj->theta_prev = theta;
        cj->omega_f = 0;
        cj->have_prev = true;
        cj->prev_gap = 1u;
        /* IDLE follows the arm; so does a joint without a reference yet (configured, or
         * added by ctl_reconfigure, e.g. HOLD set at configuration): hold where the arm is, not at 0 */
        if (cj->mode == CTL_MODE_IDLE || (cj->ref_unset && !cj->ref_moving)) {
            cj->ref_target = theta;
            cj->ref_moving = false;
        }
        cj->ref_unset = false;
        if (jp->slew_enabled) {
            slew_reset(&cj->slew, ctl_ref_pos_at(cj, tick));
        }
        if (jp->obs_enabled) {
            observer_reset(&cj->obs, theta);
        }
    }
    /* joint rate: filtered difference of the angle (always run, so it is warm); a held
     * sample adds no difference (it would read as 0 rad/s, then twice the rate): the
     * estimate keeps its value and the next fresh difference spans the gap */
    bool held = (in->valid & CTL_IN_HELD(j)) != 0u;
    if (held) {
        if (cj->prev_gap < 1000u) {
            cj->prev_gap = cj->prev_gap < 1u ? 2u : cj->prev_gap + 1u;
        }
    } else {
        int64_t d = ((int64_t)theta - cj->theta_prev) * 125; /* Q27 per ms -> Q24 rad/s */
        if (cj->prev_gap > 1u) {
            int64_t g = (int64_t)cj->prev_gap; /* round to nearest, ties away from zero */
            d = d >= 0 ? (d + g / 2) / g : -((-d + g / 2) / g);
        }
        int32_t w_raw = fx_sat32(d);
        cj->omega_f = fx_add_sat(cj->omega_f, fx_mul_q(cj->vel_alpha_q30, fx_sub_sat(w_raw, cj->omega_f), 30u));
        cj->theta_prev = theta;
        cj->prev_gap = 1u;
    }

    /* reference generator; IDLE: the reference follows the arm */
    if (cj->mode == CTL_MODE_IDLE) {
        cj->ref_moving = false;
        cj->ref_target = theta;
    }
    if (cj->leaving_idle) {
        cj->leaving_idle = false;
        if (jp->slew_enabled) {
            slew_reset(&cj->slew, ctl_ref_pos_at(cj, tick));
        }
        if (inv_here) {
            inversion_reset(&ctl->inv);
        }
    }
    ctl_reference(cj, tick);
    if (jp->slew_enabled) {
        slew_step(&cj->slew, ctl_ref_pos_at(cj, tick + 1u));
    }

    /* tip acceleration filter (always run) */
    int32_t acc_in = 0;
    if ((in->valid & CTL_IN_ACC(j)) != 0u) {
        acc_in = in->tip_acc[j];
    } else {
        flags |= CTL_OF_NO_ACC;
    }
    if (jp->fb_enabled) {
        (void)accfb_filter(&cj->fb, acc_in);
    }

    /* observer measurement update with the command applied over the last tick */
    if (jp->obs_enabled) {
        int32_t y[OBS_MAX_OUTPUTS] = {0, 0, 0};
        y[OBS_Y_THETA] = theta;
        y[OBS_Y_TIP_ACC] = in->tip_acc[j];
        y[OBS_Y_STRAIN] = in->strain[j];
        bool ok = !held; /* a held sample is no new measurement */
        for (unsigned k = 0; k < jp->obs.n_outputs; k++) {
            uint8_t kind = jp->obs.out_kind[k];
            uint32_t bit = kind == OBS_Y_THETA ? CTL_IN_THETA(j) : (kind == OBS_Y_TIP_ACC ? CTL_IN_ACC(j) : CTL_IN_STRAIN(j));
            ok = ok && (in->valid & bit) != 0u;
        }
        if (ok) {
            observer_correct(&cj->obs, y, cj->cmd_prev);
        }
    }
    /* the estimate this tick's law uses (after the measurement update) is the one traced */
    int32_t est_th = theta, est_w = 0;
    int32_t est_d[CTL_MAX_MODES] = {0, 0, 0, 0};
    if (jp->obs_enabled) {
        est_th = observer_theta(&cj->obs);
        est_w = observer_theta_dot(&cj->obs);
        for (unsigned i = 0; i < CTL_MAX_MODES; i++) {
            est_d[i] = observer_delta(&cj->obs, i);
        }
    }
    int32_t omega;
    if ((in->valid & CTL_IN_OMEGA(j)) != 0u) {
        omega = in->omega[j];
    } else if (jp->obs_enabled) {
        omega = observer_theta_dot(&cj->obs);
    } else {
        omega = cj->omega_f;
    }

    /* shaped reference */
    int32_t ths = cj->theta_r, ws = cj->omega_r;
    if (jp->slew_enabled) {
        ths = slew_pos(&cj->slew);
        ws = slew_vel(&cj->slew);
    }

    inversion_ref_t ir;
    inversion_state_t st;
    ir.y = cj->theta_r;
    ir.y_d = cj->omega_r;
    ir.y_dd = cj->acc_r;
    ctl_zero(&st, sizeof st);
    bool have_state = false;

    int32_t raw = 0;
    int32_t bump_from = cj->cmd_prev; /* bumpless reference: the last command, or the old law now */
    bool bump_from_law = false;
    bool vel_amp = jp->amp == CTL_AMP_VELOCITY;
    switch (cj->mode) {
    case CTL_MODE_HOLD:
    case CTL_MODE_PD:
        raw = pd_step(&cj->pd, cj->theta_r, theta, cj->omega_r, omega, cj->acc_r, false);
        break;
    case CTL_MODE_PD_FF:
        raw = pd_step(&cj->pd, cj->theta_r, theta, cj->omega_r, omega, cj->acc_r, true);
        break;
    case CTL_MODE_FEEDBACK:
        raw = accfb_law(&cj->fb, cj->theta_r, theta); /* eqs. 24-25 */
        break;
    case CTL_MODE_COMPOSITE: {
        int32_t slew_cmd = vel_amp ? ws : pd_step(&cj->pd, ths, theta, ws, omega, 0, false);
        if (!cj->comp_fb && (int32_t)(tick - cj->comp_switch_tick) >= 0) {
            /* t = T: the shaped profile has ended (sec. 5.2); bumpless against the slew law at T */
            cj->comp_fb = true;
            cj->need_bump = true;
            bump_from = slew_cmd;
            bump_from_law = true;
        }
        if (cj->comp_fb) {
            raw = accfb_law(&cj->fb, cj->ref_target, theta);
            flags |= CTL_OF_FB_PHASE;
            break;
        }
        raw = slew_cmd;
        break;
    }
    case CTL_MODE_SHAPED:
        raw = vel_amp ? ws : pd_step(&cj->pd, ths, theta, ws, omega, 0, false);
        break;
    case CTL_MODE_SHAPED_FB:
        if (vel_amp) {
            raw = fx_add_sat(ws, accfb_law(&cj->fb, ths, theta));
        } else {
            raw = fx_add_sat(pd_step(&cj->pd, ths, theta, ws, omega, 0, false), accfb_law(&cj->fb, theta, theta));
        }
        break;
    case CTL_MODE_INV_OL:
        raw = inversion_ol(&ctl->inv, &ir, theta, omega);
        inversion_ref_state(&ctl->inv, &ir, &st);
        have_state = true;
        break;
    case CTL_MODE_INV_CL:
        st.theta = theta;
        st.theta_dot = omega;
        if ((in->valid & CTL_IN_MODAL) != 0u) {
            for (unsigned i = 0; i < INV_MAX_MODES; i++) {
                st.delta[i] = in->delta[i];
                st.delta_dot[i] = in->delta_dot[i];
            }
        } else if (jp->obs_enabled) {
            for (unsigned i = 0; i < INV_MAX_MODES; i++) {
                st.delta[i] = observer_delta(&cj->obs, i);
                st.delta_dot[i] = observer_delta_dot(&cj->obs, i);
            }
        } else {
            inversion_state_t d;
            inversion_ref_state(&ctl->inv, &ir, &d);
            for (unsigned i = 0; i < INV_MAX_MODES; i++) {
                st.delta[i] = d.delta[i];
                st.delta_dot[i] = d.delta_dot[i];
            }
            flags |= CTL_OF_STATE_FALLBACK;
        }
        raw = inversion_cl(&ctl->inv, &ir, &st);
        have_state = true;
        break;
    default:
        raw = 0;
        break;
    }
    if (inv_here) {
        inversion_advance(&ctl->inv, &ir); /* reference deflection along the desired trajectory, 1 kHz */
    }

    int32_t cmd = 0;
    if (cj->mode != CTL_MODE_IDLE) {
        if (cj->need_bump) {
            cj->need_bump = false;
            cj->bump_off = ((cj->active_prev || bump_from_law) && cj->bump_decay_q30 > 0)
                               ? ((int64_t)bump_from - raw) * 65536 : 0;
        }
        int64_t c = (int64_t)raw + fx_rshift_round64(cj->bump_off, 16u);
        cj->bump_off = ctl_scale_q30(cj->bump_off, cj->bump_decay_q30);
        cmd = ctl_limit(jp, cj, fx_sat32(c), &flags);
        cj->active_prev = true;
    } else {
        cj->need_bump = false;
        cj->bump_off = 0;
        cj->active_prev = false;
    }
    if (jp->obs_enabled) {
        observer_predict(&cj->obs, cmd);
    }

    if (cj->ref_moving || cj->sj.pending) {
        flags |= CTL_OF_MOVING;
    }
    if (jp->slew_enabled && (ths != cj->theta_r || ws != 0)) {
        flags |= CTL_OF_SHAPING;
    }
    o->cmd = cmd;
    o->raw_cmd = raw;
    o->flags = flags;
    o->theta_ref = cj->theta_r;
    o->omega_ref = cj->omega_r;
    o->acc_ref = cj->acc_r;
    o->theta_sref = ths;
    o->omega_sref = ws;
    o->acc_filt = jp->fb_enabled ? cj->fb.acc_f : acc_in;
    o->omega_used = omega;
    o->est_theta = est_th;
    o->est_omega = jp->obs_enabled ? est_w : omega;
    for (unsigned i = 0; i < CTL_MAX_MODES; i++) {
        o->est_delta[i] = have_state ? st.delta[i] : est_d[i];
    }
    o->y_out = (inv_here && have_state) ? inversion_output(&ctl->inv, &st) : theta;
    cj->cmd_prev = cmd;
}

int ctl_step(ctl_t *ctl, uint32_t tick, const ctl_inputs_t *in, ctl_outputs_t *out)
{
    if (ctl == NULL || in == NULL || out == NULL) {
        return CTL_ERR_ARG;
    }
    ctl_zero(out, sizeof *out);
    out->tick = tick;
    if (!ctl->configured) {
        return CTL_ERR_STATE;
    }
    ctl_sched_step(ctl, tick); /* scheduled shaping: design steps, starts, part switches */
    for (unsigned j = 0; j < ctl->p.n_joints; j++) {
        ctl_step_joint(ctl, j, tick, in, &out->j[j]);
        out->j[j].cmd_kind = ctl->p.joint[j].amp;
    }
    ctl->started = true;
    ctl->tick = tick;
    return CTL_OK;
}

unsigned ctl_abi_sizes(uint32_t *out, unsigned n)
{
    const uint32_t sizes[] = {(uint32_t)sizeof(ctl_t), (uint32_t)sizeof(ctl_params_t), (uint32_t)sizeof(ctl_inputs_t),
                              (uint32_t)sizeof(ctl_outputs_t), (uint32_t)sizeof(inversion_params_t),
                              (uint32_t)sizeof(observer_params_t), (uint32_t)sizeof(slew_params_t),
                              (uint32_t)sizeof(accfb_params_t), (uint32_t)sizeof(inversion_t),
                              (uint32_t)sizeof(observer_t)};
    unsigned count = (unsigned)(sizeof sizes / sizeof sizes[0]);
    unsigned i = 0;
    for (; out != NULL && i < n && i < count; i++) {
        out[i] = sizes[i];
    }
    return i;
}
