/* ctl_sched.c - scheduled shaping in the controller; contract in ctl.h ("Scheduled shaping")
 * and ctl_sched.h. */
#include "ctl_sched.h"

#include <stddef.h>

#include "fx.h"
#include "fx_signals.h"

static bool ctl_sched_shaped(unsigned m)
{
    return m == CTL_MODE_SHAPED || m == CTL_MODE_COMPOSITE || m == CTL_MODE_SHAPED_FB;
}

static bool ctl_sched_slew_same(const slew_params_t *a, const slew_params_t *b)
{
    return a->type == b->type && a->n_impulses == b->n_impulses && a->mask == b->mask;
}

int ctl_sched_validate(const ctl_params_t *p, const ctl_t *cur)
{
    const sched_table_t *t = &p->sched;
    shaper_mode_t modes[SCHED_MODES];

    if (t->points == 0u) {
        return CTL_OK;
    }
    if (p->n_joints < 2u || sched_check(t) != SCHED_OK) {
        return CTL_ERR_PARAM;
    }
    bool known = cur != NULL && cur->configured && ctl_bytes_same(&cur->p.sched, t, sizeof *t);
    for (unsigned j = 0; j < p->n_joints; j++) {
        const ctl_joint_params_t *jp = &p->joint[j];
        if (!jp->slew_enabled) {
            continue;
        }
        if (known && j < cur->p.n_joints && cur->p.joint[j].slew_enabled &&
            ctl_sched_slew_same(&cur->p.joint[j].slew, &jp->slew)) {
            continue; /* checked when it was configured */
        }
        bool dup = false;
        for (unsigned i = 0; i < j; i++) {
            dup = dup || (p->joint[i].slew_enabled && ctl_sched_slew_same(&p->joint[i].slew, &jp->slew));
        }
        if (dup) {
            continue; /* the same designs as joint i's */
        }
        if (sched_impulses(t, (shaper_type_t)jp->slew.type, jp->slew.n_impulses, jp->slew.mask) >
            SHAPER_PART_MAX_IMPULSES) {
            return CTL_ERR_PARAM;
        }
        for (unsigned k = 0; k < t->points; k++) {
            uint32_t n = sched_modes_at(t, t->elbow_q27[k], jp->slew.mask, modes);
            if (n == 0u) {
                return CTL_ERR_PARAM;
            }
            /* the modes between two breakpoints lie between theirs: frequency, damping and
             * duration within the shaper's limits when both ends are */
            if (shaper_check((shaper_type_t)jp->slew.type, modes, n, jp->slew.n_impulses, FXS_TICK_HZ) != SHAPER_OK) {
                return CTL_ERR_DEPENDENCY;
            }
        }
    }
    return CTL_OK;
}

bool ctl_sched_applies(const ctl_t *ctl, unsigned j)
{
    const ctl_joint_t *cj = &ctl->j[j];
    return ctl->p.sched.points > 0u && ctl->p.n_joints > CTL_SCHED_ELBOW && ctl->p.joint[j].slew_enabled &&
           ctl_sched_shaped(cj->mode) && !cj->ref_moving;
}

static void ctl_sched_unplan(ctl_t *ctl, unsigned j)
{
    ctl_sched_joint_t *sj = &ctl->j[j].sj;
    sj->planned = 0u;
    sj->next = 0u;
    sj->ready = false;
    if (ctl->job_joint == (int8_t)j) {
        ctl->job_joint = -1;
    }
}

void ctl_sched_move(ctl_t *ctl, unsigned j, int32_t target, const traj_t *t, ctl_profile_t profile, uint32_t tick)
{
    ctl_sched_joint_t *sj = &ctl->j[j].sj;
    uint8_t parts = ctl->p.sched.parts;
    (void)tick;
    sj->pending = true;
    sj->target = target;
    sj->profile = (uint8_t)profile;
    if (t != NULL) {
        sj->traj = *t;
    }
    if (t == NULL || t->duration_ticks < parts) {
        parts = 1u;
    }
    sj->parts = parts;
    ctl_sched_unplan(ctl, j);
    for (unsigned i = 0; i < ctl->p.n_joints; i++) {
        if (i != j && ctl->j[i].sj.pending) {
            ctl_sched_unplan(ctl, i); /* the elbow's path may have changed */
        }
    }
}

void ctl_sched_cancel(ctl_t *ctl, unsigned j)
{
    ctl_sched_joint_t *sj = &ctl->j[j].sj;
    sj->pending = false;
    sj->parts = sj->next;
    sj->ready = false;
    if (ctl->job_joint == (int8_t)j) {
        ctl->job_joint = -1;
    }
}

void ctl_sched_replan(ctl_t *ctl)
{
    for (unsigned j = 0; j < CTL_MAX_JOINTS; j++) {
        ctl_sched_joint_t *sj = &ctl->j[j].sj;
        sj->seq_valid = false; /* designed with other parameters */
        if (sj->pending && j < ctl->p.n_joints && ctl_sched_shaped(ctl->j[j].mode)) {
            ctl_sched_unplan(ctl, j);
        } else if (sj->pending) {
            ctl_sched_cancel(ctl, j); /* no longer in a shaped mode (held) */
        } else {
            sj->parts = sj->next;
            sj->ready = false;
        }
    }
    ctl->job_joint = -1;
}

/* the elbow's reference at tick `at`; a pending elbow move counted as starting at `now` */
static int32_t ctl_sched_elbow_ref(const ctl_t *ctl, uint32_t at, uint32_t now)
{
    const ctl_joint_t *e = &ctl->j[CTL_SCHED_ELBOW];
    traj_point_t pt;
    if (e->sj.pending) {
        if (e->sj.profile == (uint8_t)CTL_PROFILE_STEP) {
            return e->sj.target;
        }
        traj_t t = e->sj.traj;
        t.start_tick = now;
        traj_eval(&t, at, &pt);
        return pt.pos_q27;
    }
    if (e->ref_moving) {
        traj_eval(&e->traj, at, &pt);
        return pt.pos_q27;
    }
    return e->ref_target;
}

/* the configuration of part `planned` of joint j's move: the elbow angle at its middle */
static void ctl_sched_plan(ctl_t *ctl, unsigned j, uint32_t now)
{
    ctl_joint_t *cj = &ctl->j[j];
    ctl_sched_joint_t *sj = &cj->sj;
    uint32_t p = sj->planned;
    uint32_t at = now;
    if (sj->profile != (uint8_t)CTL_PROFILE_STEP) {
        uint32_t base = sj->pending ? now : sj->start_tick;
        uint32_t d = sj->pending ? sj->traj.duration_ticks : cj->traj.duration_ticks;
        uint64_t num = (uint64_t)(2u * p + 1u) * d + sj->parts;
        at = base + (uint32_t)(num / (2u * (uint64_t)sj->parts));
    }
    sj->elbow_q27[p] = sched_elbow(ctl_sched_elbow_ref(ctl, at, now));
    sj->planned++;
}

/* the next design the schedule needs: a joint whose move (pending or in progress) has a part
 * to come without a design; -1 none */
static int ctl_sched_wanted(const ctl_t *ctl)
{
    for (unsigned j = 0; j < ctl->p.n_joints; j++) {
        const ctl_joint_t *cj = &ctl->j[j];
        const ctl_sched_joint_t *sj = &cj->sj;
        if (!sj->ready && sj->next < sj->parts && (sj->pending || cj->ref_moving)) {
            return (int)j;
        }
    }
    return -1;
}

static void ctl_sched_take(ctl_sched_joint_t *sj, const shaper_seq_t *q, int32_t elbow_q27)
{
    uint32_t i;
    sj->seq_valid = q != NULL;
    sj->seq_elbow_q27 = elbow_q27;
    sj->seq.count = q != NULL ? q->count : 0u; /* 0: no design, the shaper stays as it is */
    for (i = 0; q != NULL && i < q->count; i++) {
        sj->seq.tick[i] = q->tick[i];
        sj->seq.amp_q30[i] = q->amp_q30[i];
        sj->seq.time_q24[i] = q->time_q24[i];
    }
    if (q != NULL) {
        sj->seq.duration_ticks = q->duration_ticks;
        sj->seq.centroid_q16 = q->centroid_q16;
    }
    sj->ready = true;
}

static void ctl_sched_design(ctl_t *ctl, uint32_t tick)
{
    uint32_t budget = CTL_SCHED_STEPS;
    shaper_mode_t modes[SCHED_MODES];
    while (budget > 0u) {
        if (ctl->job_joint >= 0) {
            uint32_t before = shaper_job_steps(&ctl->job);
            shaper_status_t st = shaper_job_run(&ctl->job, budget);
            uint32_t used = shaper_job_steps(&ctl->job) - before;
            budget = used >= budget ? 0u : budget - used;
            if (st == SHAPER_BUSY) {
                return;
            }
            ctl_sched_joint_t *sj = &ctl->j[ctl->job_joint].sj;
            if (sj->next == ctl->job_part) {
                /* refused (not expected): none */
                ctl_sched_take(sj, shaper_job_seq(&ctl->job), ctl->job_elbow_q27);
            }
            ctl->job_joint = -1;
            continue;
        }
        int j = ctl_sched_wanted(ctl);
        if (j < 0) {
            return;
        }
        ctl_joint_t *cj = &ctl->j[j];
        ctl_sched_joint_t *sj = &cj->sj;
        budget--;
        if (sj->planned <= sj->next) {
            ctl_sched_plan(ctl, (unsigned)j, tick);
            continue;
        }
        const slew_params_t *sp = &ctl->p.joint[j].slew;
        int32_t e = sj->elbow_q27[sj->next];
        bool shared = false;
        for (unsigned i = 0; i < ctl->p.n_joints && !shared; i++) {
            const ctl_sched_joint_t *si = &ctl->j[i].sj;
            if (i != (unsigned)j && si->seq_valid && si->seq_elbow_q27 == e &&
                ctl_sched_slew_same(&ctl->p.joint[i].slew, sp)) {
                ctl_sched_take(sj, &si->seq, e); /* the same shaper at the same configuration */
                shared = true;
            }
        }
        if (shared) {
            continue;
        }
        uint32_t n = sched_modes_at(&ctl->p.sched, e, sp->mask, modes);
        shaper_job_start(&ctl->job, (shaper_type_t)sp->type, modes, n, sp->n_impulses, FXS_TICK_HZ);
        ctl->job_joint = (int8_t)j;
        ctl->job_part = sj->next;
        ctl->job_elbow_q27 = e;
    }
}

static bool ctl_sched_later(uint32_t a, uint32_t b) { return (int32_t)(a - b) > 0; }

/* the composite's t = T: every sequence at rest */
static void ctl_sched_composite_t(ctl_joint_t *cj)
{
    if (cj->mode != CTL_MODE_COMPOSITE || cj->comp_fb) {
        return;
    }
    uint32_t end = cj->ref_moving ? cj->traj.start_tick + cj->traj.duration_ticks : cj->sj.start_tick;
    uint32_t t = end + slew_duration_ticks(&cj->slew);
    cj->comp_switch_tick = ctl_sched_later(cj->sj.parts_rest, t) ? cj->sj.parts_rest : t;
}

/* switch joint j's shaper to the design waiting in sj->seq at `tick` (before this tick's
 * reference is pushed: it shapes the increments from the next one on) */
static void ctl_sched_switch(ctl_joint_t *cj, uint32_t tick)
{
    ctl_sched_joint_t *sj = &cj->sj;
    if (sj->seq.count > 0u) {
        uint32_t d_old = slew_duration_ticks(&cj->slew);
        uint32_t parts = cj->slew.sh.n_parts;
        if (shaper_switch(&cj->slew.sh, &sj->seq) == SHAPER_OK && cj->slew.sh.n_parts > parts &&
            ctl_sched_later(tick + d_old, sj->parts_rest)) {
            sj->parts_rest = tick + d_old; /* the previous sequence shapes increments up to now */
        }
    }
    sj->ready = false;
    sj->next++;
}

static void ctl_sched_start(ctl_t *ctl, unsigned j, uint32_t tick)
{
    ctl_joint_t *cj = &ctl->j[j];
    ctl_sched_joint_t *sj = &cj->sj;
    if (sj->profile == (uint8_t)CTL_PROFILE_STEP) {
        cj->ref_moving = false;
    } else {
        cj->traj = sj->traj;
        cj->traj.start_tick = tick;
        cj->next_valid = false;
        cj->ref_moving = true;
    }
    cj->ref_target = sj->target;
    sj->pending = false;
    sj->start_tick = tick;
    sj->parts_rest = tick;
    if (ctl->p.sched.points > 0u && sj->ready) {
        ctl_sched_switch(cj, tick);
    } else {
        sj->parts = 0u; /* the table went away: the shaper stays as it is */
        sj->ready = false;
    }
    if (cj->mode == CTL_MODE_COMPOSITE) {
        ctl_composite_arm(cj, tick);
        ctl_sched_composite_t(cj);
    }
}

void ctl_sched_step(ctl_t *ctl, uint32_t tick)
{
    bool any = false;
    bool all = true;
    unsigned j;
    if (ctl->p.sched.points == 0u && !ctl->j[0].sj.pending && !ctl->j[1].sj.pending) {
        return; /* no table and nothing waiting: the fixed shaper */
    }
    if (ctl->p.sched.points > 0u) {
        ctl_sched_design(ctl, tick);
    }
    for (j = 0; j < ctl->p.n_joints; j++) {
        const ctl_sched_joint_t *sj = &ctl->j[j].sj;
        if (sj->pending) {
            any = true;
            all = all && (sj->ready || ctl->p.sched.points == 0u);
        }
    }
    for (j = 0; j < ctl->p.n_joints; j++) {
        ctl_joint_t *cj = &ctl->j[j];
        ctl_sched_joint_t *sj = &cj->sj;
        if (sj->pending) {
            if (any && all) {
                ctl_sched_start(ctl, j, tick); /* every move asked for together starts together */
            }
            continue;
        }
        if (!sj->ready || sj->next == 0u || sj->next >= sj->parts) {
            continue;
        }
        if (!cj->ref_moving) {
            sj->parts = sj->next; /* the move is over: nothing left to shape */
            sj->ready = false;
            continue;
        }
        uint32_t d = cj->traj.duration_ticks;
        uint32_t b = sj->start_tick + (uint32_t)(((uint64_t)sj->next * d + sj->parts / 2u) / sj->parts);
        if (!ctl_sched_later(b, tick)) {
            ctl_sched_switch(cj, tick);
            ctl_sched_composite_t(cj);
        }
    }
}
