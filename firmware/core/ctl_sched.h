/*
 * ctl_sched.h - scheduled shaping inside the controller (ctl.h, "Scheduled shaping"):
 * internal to the core (ctl.c calls these; the public interface is ctl.h).
 */
#ifndef FLEXARM_CTL_SCHED_H
#define FLEXARM_CTL_SCHED_H

#include <stdbool.h>
#include <stddef.h>

#include "ctl.h"

/* Joint 1 is the elbow whose angle is the configuration. */
#define CTL_SCHED_ELBOW 1u

/* Checks of the schedule in p (cur: the running controller or NULL; a table and shaper
 * unchanged from cur's passed them already): CTL_OK, CTL_ERR_PARAM (table malformed, fewer
 * than two joints, a joint without modes, more than SHAPER_PART_MAX_IMPULSES impulses) or
 * CTL_ERR_DEPENDENCY (the shaper refuses the modes of a breakpoint). Designs every
 * breakpoint once per distinct joint mask. */
int ctl_sched_validate(const ctl_params_t *p, const ctl_t *cur);

/* Whether a move of joint j asked for now is scheduled (table on, shaped mode with a shaper,
 * the reference at rest). */
bool ctl_sched_applies(const ctl_t *ctl, unsigned j);

/* Make the move pending (t: its trajectory from the current reference, started at tick;
 * NULL for a STEP move). Every other pending move is planned again (the elbow's path may
 * have changed). */
void ctl_sched_move(ctl_t *ctl, unsigned j, int32_t target, const traj_t *t, ctl_profile_t profile, uint32_t tick);

/* Drop joint j's pending move and the parts still to come (stop, hold, idle). */
void ctl_sched_cancel(ctl_t *ctl, unsigned j);

/* After a change of parameters: pending moves are designed again, parts still to come of
 * moves in progress are dropped (their shaper goes on as it is). */
void ctl_sched_replan(ctl_t *ctl);

/* Once per tick, before the joints step: design steps, starts of pending moves, switches of
 * parts. */
void ctl_sched_step(ctl_t *ctl, uint32_t tick);

/* ctl.c: arm the composite's phase logic for the move of cj (t = T at the end of the shaped
 * profile). */
void ctl_composite_arm(ctl_joint_t *cj, uint32_t tick);

/* ctl.c: byte-wise equality of two parameter blocks of n bytes; blocks built differently
 * (padding) compare unequal, which only costs a state reset or a design. */
bool ctl_bytes_same(const void *a, const void *b, size_t n);

#endif /* FLEXARM_CTL_SCHED_H */
