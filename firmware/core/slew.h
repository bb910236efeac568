/*
 * slew.h - input-shaped slew reference (Hillsley & Yurkovich section 4,
 * eqs. 21-23; section 5.2 composite control).
 *
 * The joint's reference position stream theta_r(k) is convolved with the
 * impulse sequence of shaper.h (signal core); the shaped velocity is the
 * exact difference of the shaped position:
 *   theta_s(k) = sum_i A_i theta_r(k - t_i)
 *   w_s(k)     = (theta_s(k+1) - theta_s(k)) / dt
 * so for a position ramp (the paper's velocity pulse, CTL_PROFILE_VPULSE) w_s
 * is the shaped voltage pulse of the paper scaled to rad/s, and for any
 * profile the open-loop velocity command integrates exactly to theta_s.
 * The stream is fed one tick ahead (theta_r(k+1) at tick k) for that.
 *
 * Composite control (sec. 5.2) is sequenced by ctl.c: shaped slew until the
 * shaped profile ends (t = T = end of the move + slew_duration_ticks), then
 * feedback (accfb.h) with a bumpless switch.
 */
#ifndef FLEXARM_SLEW_H
#define FLEXARM_SLEW_H

#include <stdint.h>
#include <stdbool.h>

#include "shaper.h"

#define SLEW_MAX_MODES 3

typedef struct {
    uint8_t type;                       /* shaper_type_t (SHAPER_NIMPULSE, ...) */
    uint8_t n_impulses;                 /* impulses per mode (2 = the paper's two-impulse) */
    uint8_t n_modes;                    /* 0 = no shaping (identity), 1..SLEW_MAX_MODES */
    shaper_mode_t modes[SLEW_MAX_MODES];/* undamped frequency Hz Q16, zeta Q30 */
    uint8_t mask;                       /* scheduled shaping: table slots taken (bit i = slot i+1) */
} slew_params_t;

typedef struct {
    shaper_t sh;                        /* the signal core's shaper (history of theta_r) */
    int32_t s_now;                      /* theta_s(k), rad Q27 */
    int32_t s_next;                     /* theta_s(k+1) */
} slew_t;

/* Design the shaper (fs = FXS_TICK_HZ) and reset to rest at theta (rad Q27).
 * CTL_OK, CTL_ERR_ARG or CTL_ERR_DEPENDENCY (shaper refused the design). */
int slew_configure(slew_t *s, const slew_params_t *p, int32_t theta);

/* Rest at theta: history filled, no pending motion. */
void slew_reset(slew_t *s, int32_t theta);

/* Push theta_r(k+1) (rad Q27); afterwards slew_pos() = theta_s(k) and
 * slew_vel() = w_s(k). */
void slew_step(slew_t *s, int32_t theta_r_next);

int32_t slew_pos(const slew_t *s);      /* rad Q27 */
int32_t slew_vel(const slew_t *s);      /* rad/s Q24 */

/* Length of the shaped tail after the unshaped reference stops, ticks. */
uint32_t slew_duration_ticks(const slew_t *s);

#endif /* FLEXARM_SLEW_H */
