/* ctl.c - per-joint controller step; contract and mode table in ctl.h. */
#include "ctl.h"

#include "ctl_sched.h"
#include "fx.h"
#include "fx_signals.h"

#include <stddef.h>

#define CTL_MAX_TARGET_Q27 1686629713 /* 4 pi rad in Q27 */
#define CTL_MAX_DURATION (600u * FXS_TICK_HZ)            /* ticks: ten minutes */
#define CTL_VEL_FILTER_MAX_Q16 ((FXS_TICK_HZ / 2u) << 16)  /* Hz Q16: the Nyquist frequency */
/* Bound of the held-sample gap counter, ticks: the angle difference after a gap is divided
 * by at most this many ticks (the supervisor faults a sensor loss long before). */
#define CTL_HELD_GAP_MAX 1000u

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

/* the coarse/fine law runs on two joints with velocity amplifiers (it integrates its
 * acceleration law into their rate commands, cfine.h) */
static bool ctl_cf_possible(const ctl_params_t *p)
{
    return p->n_joints == 2u && p->joint[0].amp == CTL_AMP_VELOCITY && p->joint[1].amp == CTL_AMP_VELOCITY;
}

/* exp(-1/tau) in Q30 (bumpless offset decay per tick) */
static int32_t ctl_decay_q30(uint32_t tau)
{
    if (tau == 0u) {
        return 0;
    }
    fx_w56_t x = -fx_w56_ratio(1, (int64_t)tau);
    return fx_w56_to_q(fx_w56_exp(x), 30u);
}

/* 1 - exp(-2 pi f dt): first-order low-pass coefficient at the tick rate, Q30 */
static int32_t ctl_lowpass_q30(uint32_t f_q16)
{
    fx_w56_t r = fx_w56_ratio((int64_t)f_q16, (int64_t)FXS_TICK_HZ << 16); /* f dt <= 0.5 */
    fx_w56_t x = fx_w56_mul(r, 2 * FX_W56_PI);
    return fx_w56_to_q(FX_W56_ONE - fx_w56_exp(-x), 30u);
}

bool ctl_bytes_same(const void *a, const void *b, size_t n)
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
    return a->slew_enabled && b->slew_enabled && ctl_bytes_same(&a->slew, &b->slew, sizeof a->slew);
}

static bool ctl_obs_same(const ctl_joint_params_t *a, const ctl_joint_params_t *b)
{
    return a->obs_enabled && b->obs_enabled && a->amp == b->amp && ctl_bytes_same(&a->obs, &b->obs, sizeof a->obs);
}

static bool ctl_inv_same(const ctl_params_t *a, const ctl_params_t *b)
{
    return a->inv_enabled && b->inv_enabled && ctl_bytes_same(&a->inv, &b->inv, sizeof a->inv);
}

static bool ctl_cf_same(const ctl_params_t *a, const ctl_params_t *b)
{
    return a->cf_enabled && b->cf_enabled && ctl_bytes_same(&a->cf, &b->cf, sizeof a->cf);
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
    if (p->cf_enabled) {
        if (!ctl_cf_possible(p)) {
            return CTL_ERR_MODE;
        }
        if (!(cur != NULL && ctl_cf_same(&cur->p, p))) {
            int rc = cfine_check(&p->cf);
            if (rc != CTL_OK) {
                return rc;
            }
        }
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
                                                      jp->slew.n_modes, jp->slew.n_impulses, FXS_TICK_HZ) != SHAPER_OK) {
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

/* the candidate inversion of ctl_configure and ctl_reconfigure: static, ~1.2 kB off the
 * stack; one for both (ctl_reconfigure calls ctl_configure only instead of using it, and
 * configuration is not reentrant), so the flash image's RAM holds it once */
static inversion_t ctl_inv_scratch;

int ctl_configure(ctl_t *ctl, const ctl_params_t *p)
{
    if (ctl == NULL || p == NULL) {
        return CTL_ERR_ARG;
    }
    inversion_t *inv = &ctl_inv_scratch;
    int rc = ctl_validate(p, inv, NULL); /* everything is checked before ctl is touched */
    if (rc != CTL_OK) {
        return rc;
    }
    ctl_init(ctl);
    ctl->p = *p;
    if (p->inv_enabled) {
        ctl->inv = *inv;
    }
    if (p->cf_enabled) {
        (void)cfine_configure(&ctl->cf, &p->cf);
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
    if (m == CTL_MODE_COARSE_FINE) {
        return p->cf_enabled && ctl_cf_possible(p);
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
    inversion_t *inv = &ctl_inv_scratch;
    int rc = ctl_validate(p, inv, ctl);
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
        ctl->inv = *inv; /* a new model: reference deflection at rest */
    }
    if (p->cf_enabled && !ctl_cf_same(&ctl->p, p)) {
        /* a new design: coarse control restarts from the measured angles at the next step */
        (void)cfine_configure(&ctl->cf, &p->cf);
    } else if (!p->cf_enabled) {
        cfine_stop(&ctl->cf);
    }
    bool sched_same = ctl_bytes_same(&ctl->p.sched, &p->sched, sizeof p->sched);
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
 * kept for the next step (traj_eval of the cycloid costs a sin/cos) */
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
    if (mode == CTL_MODE_COARSE_FINE && !ctl_mode_available(&ctl->p, joint, mode)) {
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
        traj_type_t type = profile == CTL_PROFILE_CYCLOID ? TRAJ_CYCLOID
                         : (profile == CTL_PROFILE_VPULSE ? TRAJ_PULSE : TRAJ_QUINTIC);
        traj_t t;
        /* a distance beyond int32 (start saturated at one end, target at the other) is
         * refused: target - start would overflow int32 */
        int64_t dist = (int64_t)target - start;
        if (dist > INT32_MAX || dist < INT32_MIN ||
            traj_init(&t, type, tick, duration, FXS_TICK_HZ, start, (int32_t)dist) != TRAJ_OK) {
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

/* ---------------------------------------------------------------- one tick of one joint
 * ctl_step_joint runs the blocks below in this order; each is named for what it does.
 * The double twin, host/flexarm/twins/ctl.py, has the same blocks under the same names
 * without the ctl_ prefix. */

/* What the blocks of one joint's tick hand on to each other. */
typedef struct {
    int32_t theta;              /* measured angle, rad Q27 */
    bool held;                  /* the inputs are a sample held from an earlier tick */
    int32_t acc_in;             /* tip acceleration fed to the filter (0 when invalid), Q24 */
    int32_t omega;              /* joint rate the laws use, rad/s Q24 */
    int32_t ths, ws;            /* shaped reference (the unshaped one without a shaper) */
    inversion_ref_t ir;         /* the move reference as the inversion's desired output */
    inversion_state_t st;       /* the state the inversion law used (have_state) */
    bool have_state;
    int32_t raw;                /* law output, before the switch offset and the limits */
    int32_t bump_from;          /* bumpless reference: the last command, or the old law now */
    bool bump_from_law;         /* bump_from is the old law's output (composite switch) */
    uint8_t flags;              /* CTL_OF_* */
} ctl_tick_t;

/* no angle, no law: command 0, the laws restart from the next valid sample */
static void ctl_no_angle(ctl_joint_t *cj, ctl_joint_out_t *o)
{
    o->flags = CTL_OF_NO_THETA;
    cj->cmd_prev = 0;
    cj->active_prev = false;
    cj->have_prev = false;
    cj->bump_off = 0;
}

/* the first valid angle (after configuration or a loss): the rate estimate, the shaper and
 * the observer restart there; IDLE follows the arm, and so does a joint without a reference
 * yet (configured, or added by ctl_reconfigure, e.g. HOLD set at configuration): it holds
 * where the arm is, not at 0 */
static void ctl_first_angle(ctl_joint_t *cj, const ctl_joint_params_t *jp, int32_t theta, uint32_t tick)
{
    cj->theta_prev = theta;
    cj->omega_f = 0;
    cj->have_prev = true;
    cj->prev_gap = 1u;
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

/* joint rate: first-order low-pass of the angle difference (always run, so it is warm).
 * A held sample adds no difference (it would read as 0 rad/s, then twice the rate): the
 * estimate keeps its value and the next fresh difference spans the gap. */
static void ctl_rate_estimate(ctl_joint_t *cj, int32_t theta, bool held)
{
    if (held) {
        if (cj->prev_gap < CTL_HELD_GAP_MAX) {
            cj->prev_gap = cj->prev_gap < 1u ? 2u : cj->prev_gap + 1u;
        }
        return;
    }
    int64_t d = ((int64_t)theta - cj->theta_prev) * FXS_ANGLE_DIFF_TO_ANG_VEL; /* Q27 per tick -> Q24 rad/s */
    if (cj->prev_gap > 1u) {
        int64_t g = (int64_t)cj->prev_gap; /* round to nearest, ties away from zero */
        d = d >= 0 ? (d + g / 2) / g : -((-d + g / 2) / g);
    }
    int32_t w_raw = fx_sat32(d);
    cj->omega_f = fx_add_sat(cj->omega_f, fx_mul_q(cj->vel_alpha_q30, fx_sub_sat(w_raw, cj->omega_f), 30u));
    cj->theta_prev = theta;
    cj->prev_gap = 1u;
}

/* the move reference at `tick`; ends the move when its last point is reached */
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

/* the references of this tick: in IDLE the reference follows the arm; the first active
 * tick after IDLE restarts the shaper and the inversion's reference deflection there;
 * the shaper is fed theta_r(k+1) (slew.h) */
static void ctl_reference_step(ctl_t *ctl, unsigned j, uint32_t tick, int32_t theta)
{
    const ctl_joint_params_t *jp = &ctl->p.joint[j];
    ctl_joint_t *cj = &ctl->j[j];
    if (cj->mode == CTL_MODE_IDLE) {
        cj->ref_moving = false;
        cj->ref_target = theta;
    }
    if (cj->leaving_idle) {
        cj->leaving_idle = false;
        if (jp->slew_enabled) {
            slew_reset(&cj->slew, ctl_ref_pos_at(cj, tick));
        }
        if (j == 0u && ctl->p.inv_enabled) {
            inversion_reset(&ctl->inv);
        }
    }
    ctl_reference(cj, tick);
    if (jp->slew_enabled) {
        slew_step(&cj->slew, ctl_ref_pos_at(cj, tick + 1u));
    }
}

/* tip acceleration into the Butterworth (always run, so it is warm); an invalid one is
 * fed as 0 (CTL_OF_NO_ACC) */
static void ctl_filter_acc(ctl_joint_t *cj, const ctl_joint_params_t *jp, const ctl_inputs_t *in, unsigned j,
                           ctl_tick_t *t)
{
    t->acc_in = 0;
    if ((in->valid & CTL_IN_ACC(j)) != 0u) {
        t->acc_in = in->tip_acc[j];
    } else {
        t->flags |= CTL_OF_NO_ACC;
    }
    if (jp->fb_enabled) {
        (void)accfb_filter(&cj->fb, t->acc_in);
    }
}

/* observer measurement update with the command applied over the last tick; skipped when
 * one of its measurements is invalid or the sample is held (no new measurement) */
static void ctl_observer_correct(ctl_joint_t *cj, const ctl_joint_params_t *jp, const ctl_inputs_t *in, unsigned j,
                                 const ctl_tick_t *t)
{
    int32_t y[OBS_MAX_OUTPUTS] = {0, 0, 0};
    y[OBS_Y_THETA] = t->theta;
    y[OBS_Y_TIP_ACC] = in->tip_acc[j];
    y[OBS_Y_STRAIN] = in->strain[j];
    bool ok = !t->held;
    for (unsigned k = 0; k < jp->obs.n_outputs; k++) {
        uint8_t kind = jp->obs.out_kind[k];
        uint32_t bit = kind == OBS_Y_THETA ? CTL_IN_THETA(j) : (kind == OBS_Y_TIP_ACC ? CTL_IN_ACC(j) : CTL_IN_STRAIN(j));
        ok = ok && (in->valid & bit) != 0u;
    }
    if (ok) {
        observer_correct(&cj->obs, y, cj->cmd_prev);
    }
}

/* the joint rate the laws use: the tachometer, else the observer's estimate, else the
 * filtered angle difference */
static int32_t ctl_joint_rate(const ctl_joint_t *cj, const ctl_joint_params_t *jp, const ctl_inputs_t *in, unsigned j)
{
    if ((in->valid & CTL_IN_OMEGA(j)) != 0u) {
        return in->omega[j];
    }
    if (jp->obs_enabled) {
        return observer_theta_dot(&cj->obs);
    }
    return cj->omega_f;
}

/* the shaped reference theta_s(k), w_s(k) (slew.h); the move reference without a shaper */
static void ctl_shaped_reference(const ctl_joint_t *cj, const ctl_joint_params_t *jp, ctl_tick_t *t)
{
    t->ths = cj->theta_r;
    t->ws = cj->omega_r;
    if (jp->slew_enabled) {
        t->ths = slew_pos(&cj->slew);
        t->ws = slew_vel(&cj->slew);
    }
}

/* the shaped slew (sec. 4): velocity amplifier: the shaped velocity w_s open loop;
 * torque amplifier: PD on the shaped position theta_s */
static int32_t ctl_slew_law(ctl_joint_t *cj, const ctl_joint_params_t *jp, const ctl_tick_t *t)
{
    if (jp->amp == CTL_AMP_VELOCITY) {
        return t->ws;
    }
    return pd_step(&cj->pd, t->ths, t->theta, t->ws, t->omega, 0, false);
}

/* composite control (sec. 5.2): the shaped slew until t = T (the end of the shaped
 * profile), then eqs. 24-25 on the target, bumpless against the slew law at T */
static void ctl_law_composite(ctl_joint_t *cj, const ctl_joint_params_t *jp, uint32_t tick, ctl_tick_t *t)
{
    int32_t slew_cmd = ctl_slew_law(cj, jp, t);
    if (!cj->comp_fb && (int32_t)(tick - cj->comp_switch_tick) >= 0) {
        cj->comp_fb = true;
        cj->need_bump = true;
        t->bump_from = slew_cmd;
        t->bump_from_law = true;
    }
    if (cj->comp_fb) {
        t->raw = accfb_law(&cj->fb, cj->ref_target, t->theta);
        t->flags |= CTL_OF_FB_PHASE;
    } else {
        t->raw = slew_cmd;
    }
}

/* the modal state of u_CL,PD: the modal inputs when valid, else the observer's estimate,
 * else the reference deflection (CTL_OF_STATE_FALLBACK) */
static void ctl_inv_cl_state(ctl_t *ctl, unsigned j, const ctl_inputs_t *in, ctl_tick_t *t)
{
    const ctl_joint_t *cj = &ctl->j[j];
    inversion_state_t *st = &t->st;
    st->theta = t->theta;
    st->theta_dot = t->omega;
    if ((in->valid & CTL_IN_MODAL) != 0u) {
        for (unsigned i = 0; i < INV_MAX_MODES; i++) {
            st->delta[i] = in->delta[i];
            st->delta_dot[i] = in->delta_dot[i];
        }
    } else if (ctl->p.joint[j].obs_enabled) {
        for (unsigned i = 0; i < INV_MAX_MODES; i++) {
            st->delta[i] = observer_delta(&cj->obs, i);
            st->delta_dot[i] = observer_delta_dot(&cj->obs, i);
        }
    } else {
        inversion_state_t d;
        inversion_ref_state(&ctl->inv, &t->ir, &d);
        for (unsigned i = 0; i < INV_MAX_MODES; i++) {
            st->delta[i] = d.delta[i];
            st->delta_dot[i] = d.delta_dot[i];
        }
        t->flags |= CTL_OF_STATE_FALLBACK;
    }
}

/* the law of the joint's mode (ctl.h mode table): t->raw */
static void ctl_law(ctl_t *ctl, unsigned j, uint32_t tick, const ctl_inputs_t *in, ctl_tick_t *t)
{
    const ctl_joint_params_t *jp = &ctl->p.joint[j];
    ctl_joint_t *cj = &ctl->j[j];
    switch (cj->mode) {
    case CTL_MODE_HOLD:
    case CTL_MODE_PD:
        t->raw = pd_step(&cj->pd, cj->theta_r, t->theta, cj->omega_r, t->omega, cj->acc_r, false);
        break;
    case CTL_MODE_PD_FF:
        t->raw = pd_step(&cj->pd, cj->theta_r, t->theta, cj->omega_r, t->omega, cj->acc_r, true);
        break;
    case CTL_MODE_FEEDBACK:
        t->raw = accfb_law(&cj->fb, cj->theta_r, t->theta); /* eqs. 24-25 */
        break;
    case CTL_MODE_COMPOSITE:
        ctl_law_composite(cj, jp, tick, t);
        break;
    case CTL_MODE_SHAPED:
        t->raw = ctl_slew_law(cj, jp, t);
        break;
    case CTL_MODE_SHAPED_FB:
        /* velocity amplifier: w_s + eq. 24 on theta_s; torque: PD(theta_s) - Ka alpha */
        if (jp->amp == CTL_AMP_VELOCITY) {
            t->raw = fx_add_sat(t->ws, accfb_law(&cj->fb, t->ths, t->theta));
        } else {
            t->raw = fx_add_sat(pd_step(&cj->pd, t->ths, t->theta, t->ws, t->omega, 0, false),
                                accfb_law(&cj->fb, t->theta, t->theta));
        }
        break;
    case CTL_MODE_INV_OL:
        t->raw = inversion_ol(&ctl->inv, &t->ir, t->theta, t->omega);
        inversion_ref_state(&ctl->inv, &t->ir, &t->st);
        t->have_state = true;
        break;
    case CTL_MODE_INV_CL:
        ctl_inv_cl_state(ctl, j, in, t);
        t->raw = inversion_cl_step(&ctl->inv, &t->ir, &t->st); /* the configured form (inversion.h) */
        t->have_state = true;
        break;
    case CTL_MODE_COARSE_FINE:
        t->raw = ctl->cf_w[j]; /* cfine.h: computed for both joints in ctl_coarse_fine */
        break;
    default:
        t->raw = 0;
        break;
    }
}

/* x * f / 2^30 for |x| < 2^62 and f in [0, 2^30], without overflow */
static int64_t ctl_scale_q30(int64_t x, int32_t f)
{
    int64_t hi = x >> 30; /* floor; arithmetic shift (as fx.c) */
    int64_t lo = x - hi * ((int64_t)1 << 30);
    return hi * f + fx_rshift_round64(lo * f, 30u);
}

/* the law plus the switch offset: a pending switch takes up the step from bump_from to
 * the new law (when a law ran before, or the old law is given); the offset decays by
 * exp(-1/bumpless_ticks) per tick */
static int32_t ctl_bumpless(ctl_joint_t *cj, const ctl_tick_t *t)
{
    if (cj->need_bump) {
        cj->need_bump = false;
        cj->bump_off = ((cj->active_prev || t->bump_from_law) && cj->bump_decay_q30 > 0)
                           ? ((int64_t)t->bump_from - t->raw) * 65536 : 0;
    }
    int64_t c = (int64_t)t->raw + fx_rshift_round64(cj->bump_off, 16u);
    cj->bump_off = ctl_scale_q30(cj->bump_off, cj->bump_decay_q30);
    return fx_sat32(c);
}

/* |cmd| <= out_limit, then |cmd - cmd_prev| <= rate_limit */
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

/* the amplifier command: the law with the switch offset, limited; IDLE: exactly 0 */
static int32_t ctl_command(ctl_joint_t *cj, const ctl_joint_params_t *jp, ctl_tick_t *t)
{
    if (cj->mode == CTL_MODE_IDLE) {
        cj->need_bump = false;
        cj->bump_off = 0;
        cj->active_prev = false;
        return 0;
    }
    int32_t cmd = ctl_limit(jp, cj, ctl_bumpless(cj, t), &t->flags);
    cj->active_prev = true;
    return cmd;
}

/* the traced signals of the tick; the estimate is the one this tick's law used (after the
 * measurement update, before the time update) */
static void ctl_trace(const ctl_t *ctl, unsigned j, const ctl_tick_t *t, int32_t cmd, ctl_joint_out_t *o)
{
    const ctl_joint_params_t *jp = &ctl->p.joint[j];
    const ctl_joint_t *cj = &ctl->j[j];
    uint8_t flags = t->flags;
    if (cj->ref_moving || cj->sj.pending) {
        flags |= CTL_OF_MOVING;
    }
    if (jp->slew_enabled && (t->ths != cj->theta_r || t->ws != 0)) {
        flags |= CTL_OF_SHAPING;
    }
    o->cmd = cmd;
    o->raw_cmd = t->raw;
    o->flags = flags;
    o->theta_ref = cj->theta_r;
    o->omega_ref = cj->omega_r;
    o->acc_ref = cj->acc_r;
    o->theta_sref = t->ths;
    o->omega_sref = t->ws;
    o->acc_filt = jp->fb_enabled ? cj->fb.acc_f : t->acc_in;
    o->omega_used = t->omega;
    o->est_theta = jp->obs_enabled ? observer_theta(&cj->obs) : t->theta;
    o->est_omega = jp->obs_enabled ? observer_theta_dot(&cj->obs) : t->omega;
    for (unsigned i = 0; i < CTL_MAX_MODES; i++) {
        o->est_delta[i] = t->have_state ? t->st.delta[i] : (jp->obs_enabled ? observer_delta(&cj->obs, i) : 0);
    }
    if (cj->mode == CTL_MODE_COARSE_FINE && ctl->cf.phase != CF_PHASE_OFF) {
        /* the joint's estimate; the whole estimate (deflections too) is in out->cf.x */
        o->est_theta = cfine_est_angle(&ctl->cf, j);
        o->est_omega = cfine_est_rate(&ctl->cf, j);
    }
    o->y_out = (j == 0u && ctl->p.inv_enabled && t->have_state) ? inversion_output(&ctl->inv, &t->st) : t->theta;
}

static void ctl_step_joint(ctl_t *ctl, unsigned j, uint32_t tick, const ctl_inputs_t *in, ctl_joint_out_t *o)
{
    const ctl_joint_params_t *jp = &ctl->p.joint[j];
    ctl_joint_t *cj = &ctl->j[j];
    o->cmd_kind = jp->amp; /* *o is zero (ctl_step) */
    o->mode = cj->mode;
    if ((in->valid & CTL_IN_THETA(j)) == 0u) {
        ctl_no_angle(cj, o);
        return;
    }
    ctl_tick_t t; /* every field is set before it is read (st: by the inversion laws, have_state) */
    t.theta = in->theta[j];
    t.held = (in->valid & CTL_IN_HELD(j)) != 0u;
    t.flags = 0;
    t.have_state = false;
    t.raw = 0;
    t.bump_from = cj->cmd_prev;
    t.bump_from_law = false;
    if (!cj->have_prev) {
        ctl_first_angle(cj, jp, t.theta, tick);
    }
    ctl_rate_estimate(cj, t.theta, t.held);
    ctl_reference_step(ctl, j, tick, t.theta);
    ctl_filter_acc(cj, jp, in, j, &t);
    if (jp->obs_enabled) {
        ctl_observer_correct(cj, jp, in, j, &t);
    }
    t.omega = ctl_joint_rate(cj, jp, in, j);
    ctl_shaped_reference(cj, jp, &t);
    t.ir.y = cj->theta_r;
    t.ir.y_d = cj->omega_r;
    t.ir.y_dd = cj->acc_r;
    ctl_law(ctl, j, tick, in, &t);
    if (j == 0u && ctl->p.inv_enabled) {
        inversion_advance(&ctl->inv, &t.ir); /* reference deflection along the desired trajectory, one tick */
    }
    int32_t cmd = ctl_command(cj, jp, &t);
    ctl_trace(ctl, j, &t, cmd, o);
    if (jp->obs_enabled) {
        observer_predict(&cj->obs, cmd);
    }
    cj->cmd_prev = cmd;
}

/* the coarse/fine law of the two joints (cfine.h), before the joints' steps: starts when a
 * joint enters COARSE_FINE (from the measured angles and the last commands: bumpless),
 * stops when none is in it or an angle is invalid (the joints then command 0) */
static void ctl_coarse_fine(ctl_t *ctl, uint32_t tick, const ctl_inputs_t *in, ctl_cf_out_t *o)
{
    bool any = false;
    for (unsigned j = 0; j < ctl->p.n_joints; j++) {
        any = any || ctl->j[j].mode == CTL_MODE_COARSE_FINE;
    }
    bool angles = (in->valid & CTL_IN_THETA(0)) != 0u && (in->valid & CTL_IN_THETA(1)) != 0u;
    if (!ctl->p.cf_enabled || !any || !angles) {
        if (ctl->p.cf_enabled) {
            cfine_stop(&ctl->cf);
        }
        return;
    }
    if (ctl->cf.phase == CF_PHASE_OFF) {
        int32_t w0[CF_AXES] = {ctl->j[0].active_prev ? ctl->j[0].cmd_prev : 0,
                               ctl->j[1].active_prev ? ctl->j[1].cmd_prev : 0};
        cfine_start(&ctl->cf, tick, in->theta, w0);
    }
    bool trk = (in->valid & CTL_IN_TRACKER) != 0u;
    o->phase = (uint8_t)cfine_step(&ctl->cf, tick, in->tracker, trk, ctl->cf_w);
    o->update = (uint8_t)(tick % ctl->cf.p.period_ticks == 0u);
    o->switch_tick = ctl->cf.switch_tick;
    for (unsigned a = 0; a < CF_AXES; a++) {
        o->u[a] = ctl->cf.u[a];
        for (unsigned i = 0; i < CF_MAX_STATES; i++) {
            o->x[a][i] = ctl->cf.x_used[a][i];
        }
    }
    for (unsigned i = 0; i < 3u; i++) {
        o->delta[i] = ctl->cf.delta[i];
    }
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
    if (ctl->p.cf_enabled) {
        ctl_coarse_fine(ctl, tick, in, &out->cf);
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
                              (uint32_t)sizeof(observer_t), (uint32_t)sizeof(cfine_params_t),
                              (uint32_t)sizeof(cfine_t)};
    unsigned count = (unsigned)(sizeof sizes / sizeof sizes[0]);
    unsigned i = 0;
    for (; out != NULL && i < n && i < count; i++) {
        out[i] = sizes[i];
    }
    return i;
}
