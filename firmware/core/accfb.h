/*
 * accfb.h - joint-position + endpoint-acceleration feedback (Hillsley &
 * Yurkovich, section 5.1, eqs. 24-25), one joint:
 *
 *   u_i(k) = Kp_i (theta_i^d - theta_i(k)) - Ka_i alpha_i(k)        (24), (25)
 *
 * alpha_i is the link-tip acceleration passed through a Butterworth low-pass
 * (the paper: 8th order, 7 Hz cutoff; butter.h of the signal core).
 *
 * SI gains (the paper's are in V/count and V/V, see docs/control-laws.md "Feedback gains"):
 * | gain | format | velocity amplifier (u: rad/s Q24) | torque amplifier (u: N m Q20) |
 * |------|--------|-----------------------------------|-------------------------------|
 * | kp   | Q16    | (rad/s)/rad                       | N m/rad                       |
 * | ka   | Q20    | (rad/s)/(m/s^2) = s/m             | N m/(m/s^2) = kg m            |
 * ka has 20 fractional bits (not the generic Q16) because the paper's
 * Ka = -0.04 V/V becomes ~ -4e-3 s/m for the emulated apparatus.
 */
#ifndef FLEXARM_ACCFB_H
#define FLEXARM_ACCFB_H

#include <stdint.h>
#include <stdbool.h>

#include "butter.h"

#define ACCFB_KA_Q 20

typedef struct {
    int32_t kp;               /* Q16, see table, >= 0 */
    int32_t ka;               /* Q20, see table (the paper's are negative) */
    uint8_t filter_order;     /* Butterworth order: 0 = no filter, else 1..8 (the paper: 8) */
    uint32_t filter_cutoff_q16; /* Hz, Q16 (the paper: 7 Hz) */
} accfb_params_t;

typedef struct {
    accfb_params_t p;
    unsigned out_q;           /* 24 or 20 */
    butter_t filt;
    int32_t acc_f;            /* last filtered acceleration, m/s^2 Q24 */
} accfb_t;

/* Check the gains, design the filter for fs = FXS_TICK_HZ. CTL_OK, CTL_ERR_ARG,
 * CTL_ERR_PARAM (kp < 0) or CTL_ERR_DEPENDENCY (filter refused). */
int accfb_configure(accfb_t *a, const accfb_params_t *p, unsigned out_q);

/* New gains and output format for a configured law whose filter (order and cutoff)
 * stays the same: no filter design, the filter and its state are kept (a parameter
 * write re-tunes in a few instructions instead of a Butterworth design). CTL_OK,
 * CTL_ERR_ARG, CTL_ERR_PARAM (kp < 0, or another filter: use accfb_configure);
 * on error *a is unchanged. */
int accfb_set_gains(accfb_t *a, const accfb_params_t *p, unsigned out_q);

/* Reset the filter state to a constant input acc (m/s^2 Q24). */
void accfb_reset(accfb_t *a, int32_t acc);

/* One tick of the tip-acceleration filter; returns and stores alpha (Q24). */
int32_t accfb_filter(accfb_t *a, int32_t acc);

/* Eqs. 24-25 with the last filtered acceleration: theta_d, theta rad Q27.
 * Result in Q out_q, saturated to int32. */
int32_t accfb_law(const accfb_t *a, int32_t theta_d, int32_t theta);

#endif /* FLEXARM_ACCFB_H */
