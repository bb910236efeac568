/*
 * node_ctl.h - the one seam between the node and the per-joint controller of the core.
 *
 * The node converts raw sensor values to SI (angle Q27 rad, tip acceleration Q24 m/s^2)
 * and hands them here once per tick; the command comes back in SI: Q24 rad/s for a
 * velocity-loop amplifier, Q20 N m for a torque amplifier (amp.type.jN). Everything
 * the controller needs from the parameter table is read in nctl_configure().
 *
 * INTERIM: until firmware/core/ctl.h (issue3) is integrated, this is a joint position
 * servo: reference = smoothstep blend start -> target over the move duration
 * (3 s^2 - 2 s^3, s in Q30), command = reference velocity + kp * (ref - angle) for a
 * velocity amplifier, kp * (ref - angle) - kv * angle rate for a torque amplifier;
 * mode "off" commands 0. Modes other than off run this same servo.
 */
#ifndef NODE_CTL_H
#define NODE_CTL_H

#include <stdbool.h>
#include <stdint.h>

#include "params.h"

typedef struct {
    unsigned joint;
    /* configuration (from parameters) */
    int32_t mode;        /* ctl.mode.jN index, 0 = off */
    int32_t amp_type;    /* 0 velocity (command Q24 rad/s), 1 torque (command Q20 N m) */
    int32_t kp_q16;
    int32_t kv_q16;
    /* state */
    bool have_angle;
    int32_t angle_q27;      /* last angle seen */
    int32_t prev_angle_q27;
    int32_t start_q27;      /* move start reference */
    int32_t target_q27;     /* move target (= reference when not moving) */
    int32_t ref_q27;        /* reference of the last step */
    uint32_t t0;            /* tick the move started */
    uint32_t len;           /* move duration in ticks, >= 1 */
    bool moving;
} nctl_t;

/* Reset joint `joint`'s controller (not moving, reference taken from the first angle). */
void nctl_init(nctl_t *c, unsigned joint);

/* Read the joint's parameters. Returns PAR_OK, or PAR_ERANGE when the combination would
 * not be a usable controller (then the previous configuration stays). */
int nctl_configure(nctl_t *c, const par_t *p);

/* One tick: angle (Q27 rad), tip acceleration (Q24 m/s^2) -> command (Q24 rad/s or Q20
 * N m as configured). */
int32_t nctl_step(nctl_t *c, uint32_t tick, int32_t angle_q27, int32_t tip_acc_q24);

/* Start a move from the current reference to target (Q27 rad) over duration_ticks
 * (>= 1) beginning at tick. Returns PAR_OK. */
int nctl_move(nctl_t *c, uint32_t tick, int32_t target_q27, uint32_t duration_ticks);

/* Stop: end any move, hold the last measured angle. */
void nctl_stop(nctl_t *c);

/* After a safe-state period: forget the reference so the next step holds where the
 * joint is (no jump when the fault is cleared). */
void nctl_resync(nctl_t *c);

bool nctl_moving(const nctl_t *c);

/* Reference of the last step (Q27 rad), for traces. */
int32_t nctl_reference(const nctl_t *c);

#endif /* NODE_CTL_H */
