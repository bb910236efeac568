/*
 * sched.h - the table of modes over the arm's configuration that the scheduled shaper
 * designs from (ctl.h, "Scheduled shaping").
 *
 * The two-link arm's modes move with the elbow (Hillsley & Yurkovich, Table 1: upper arm
 * 1.074-1.172 Hz, forearm 2.344-2.588 Hz over 45-180 deg), so one fixed shaper is wrong for
 * most of the workspace. The table holds, at K breakpoints of the elbow angle, each mode's
 * undamped frequency and damping ratio; between breakpoints both are interpolated linearly,
 * outside the table they are held at the first / last breakpoint.
 *
 * Configuration variable: the elbow angle e = pi - |theta_1| (rad; theta_1 the elbow joint
 * angle, joint index 1 of the core (the papers' joint 2), 0 = extended), i.e. the angle between the links of Table 1 (180 deg =
 * extended). The modes of the planar arm depend on the elbow only through it (the arm is
 * symmetric about the extended line). |theta_1| > pi is clamped to e = 0.
 *
 * Formats: e rad Q27 (int32, [0, pi]); frequency Hz Q16 (uint32), damping ratio Q30, as
 * shaper.h. Interpolation weight w = (e - e_k) / (e_k+1 - e_k) in Q30 (one int64 division),
 * f = f_k + round(w (f_k+1 - f_k) / 2^30), zeta likewise: exact at the breakpoints, within
 * 1 LSB of the linear interpolant between them.
 *
 * A table is valid (sched_check) when 2 <= points <= SCHED_MAX_POINTS, the elbow angles are
 * strictly increasing within [0, pi], and every mode slot is used (frequency > 0) at every
 * breakpoint or at none, slot 1 at all. Whether the shaper can be built from it is the
 * controller's check (ctl_configure: every breakpoint designed once).
 */
#ifndef FLEXARM_SCHED_H
#define FLEXARM_SCHED_H

#include <stdint.h>
#include <stdbool.h>

#include "shaper.h"

#define SCHED_MAX_POINTS 8
#define SCHED_MODES 3        /* mode slots, as shaper.f1..f3 */
#define SCHED_MAX_PARTS 4
#define SCHED_PI_Q27 421657428 /* pi rad in Q27 */

typedef struct {
    uint8_t points;                                     /* 0: no schedule (the fixed shaper) */
    uint8_t parts;                                      /* parts of a move (ctl.h), 1..SCHED_MAX_PARTS */
    int32_t elbow_q27[SCHED_MAX_POINTS];                /* e_k, rad Q27, strictly increasing */
    shaper_mode_t mode[SCHED_MAX_POINTS][SCHED_MODES];  /* freq 0: slot unused */
} sched_table_t;

typedef enum {
    SCHED_OK = 0,
    SCHED_E_POINTS = 1,   /* points 1 or above SCHED_MAX_POINTS, or parts outside 1..SCHED_MAX_PARTS */
    SCHED_E_ORDER = 2,    /* elbow angles not strictly increasing or outside [0, pi] */
    SCHED_E_SLOTS = 3     /* a slot used at some breakpoints only, or slot 1 unused */
} sched_status_t;

/* Structural check of a table (see top); points == 0 is valid (no schedule). */
sched_status_t sched_check(const sched_table_t *t);

/* Elbow angle e = pi - |theta_1| (rad Q27), clamped to [0, pi]. */
int32_t sched_elbow(int32_t theta1_q27);

/* The modes at elbow angle e (rad Q27) of the slots selected by mask (bit i = slot i+1),
 * in slot order, into out[] (room for SCHED_MODES). Returns how many (0 for an empty table
 * or mask). The table must be valid. */
uint32_t sched_modes_at(const sched_table_t *t, int32_t elbow_q27, uint32_t mask, shaper_mode_t *out);

/* Impulses of the shaper designed from `mask`'s slots: the product of the type's impulses
 * per mode (n for the N-impulse type) over the used slots, saturating at UINT32_MAX. */
uint32_t sched_impulses(const sched_table_t *t, shaper_type_t type, uint32_t n, uint32_t mask);

#endif /* FLEXARM_SCHED_H */
