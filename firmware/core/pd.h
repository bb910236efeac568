/*
 * pd.h - joint PD law with optional velocity and acceleration feed-forward.
 *
 * cmd = kff_v * w_d + kff_a * a_d + kp * (theta_d - theta) + kv * (w_d - w)
 *
 * The same law serves both amplifier kinds; the unit of the command and of the
 * gains follows the amplifier (ctl.h, CTL_AMP_*):
 *
 * | gain  | format | velocity amplifier (cmd rad/s, Q24) | torque amplifier (cmd N m, Q20) |
 * |-------|--------|-------------------------------------|---------------------------------|
 * | kp    | Q16    | (rad/s)/rad = 1/s                   | N m/rad                         |
 * | kv    | Q16    | (rad/s)/(rad/s) = 1                 | N m s/rad                       |
 * | kff_v | Q16    | 1 (1.0 = pass the reference speed)  | N m s/rad (viscous compensation)|
 * | kff_a | Q16    | s (velocity-loop lag)               | kg m^2 (inertia: acc. feed-forward, De Luca-Siciliano sec. 5 "PD + feedforward") |
 *
 * PD alone uses kp, kv, kff_v; PD + acceleration feed-forward adds kff_a.
 * De Luca-Siciliano section 5 PD gains kp = 2500 1/s^2, kv = 100 1/s act on
 * the acceleration, so in torque units they are multiplied by the joint
 * inertia b11(0); that scaling is done where the gains are designed (on the
 * host), the firmware takes the torque-unit gains as parameters (ctl.kp, ctl.kv).
 */
#ifndef FLEXARM_PD_H
#define FLEXARM_PD_H

#include <stdint.h>
#include <stdbool.h>

typedef struct {
    int32_t kp;    /* Q16, see table */
    int32_t kv;    /* Q16 */
    int32_t kff_v; /* Q16 */
    int32_t kff_a; /* Q16 */
} pd_params_t;

typedef struct {
    pd_params_t p;
    unsigned out_q; /* 24 (velocity command) or 20 (torque) */
} pd_t;

/* Check and store the gains for a command in Q out_q (20 or 24).
 * Returns CTL_OK or CTL_ERR_ARG / CTL_ERR_PARAM (negative kp or kv). */
int pd_configure(pd_t *pd, const pd_params_t *p, unsigned out_q);

/* The law above. theta_d, theta: rad Q27; w_d, w: rad/s Q24; a_d: rad/s^2
 * Q20; use_ff_acc selects the kff_a term. Result in Q out_q, saturated to
 * int32 (the controller applies its own output limit afterwards). */
int32_t pd_step(const pd_t *pd, int32_t theta_d, int32_t theta, int32_t w_d, int32_t w, int32_t a_d, bool use_ff_acc);

#endif /* FLEXARM_PD_H */
