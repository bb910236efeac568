/*
 * traj.h - rest-to-rest trajectory generators of the flexarm core.
 *
 * A move of distance D from p0, starting at tick k0, lasting N ticks (T = N / fs):
 * with s = (k - k0) / N in [0, 1] and theta = 2 pi s,
 *
 * - TRAJ_CYCLOID: cycloidal motion, the desired output of De Luca & Siciliano, section 5:
 *   velocity y_d'(t) = (D/T) [1 - cos(2 pi t/T)] (their study: D = 90 deg, T = 2 s,
 *   written (90/T)[1 - cos(360 t/T)] deg/s); its integral, the position below, traces
 *   a cycloid (the path of a point on a rolling circle):
 *       p = p0 + D (s - sin(theta) / (2 pi))
 *       v = (D / T) (1 - cos(theta))
 *       a = (D / T^2) 2 pi sin(theta)
 * - TRAJ_QUINTIC: minimum jerk:
 *       p = p0 + D (10 s^3 - 15 s^4 + 6 s^5)
 *       v = (D / T) (30 s^2 - 60 s^3 + 30 s^4)
 *       a = (D / T^2) (60 s - 180 s^2 + 120 s^3)
 * - TRAJ_PULSE: velocity pulse of area D (an open-loop slew command, to be shaped):
 *       v = D / T for 0 <= k - k0 < N, else 0;  p = p0 + D s;
 *       a = the velocity change per tick times fs: +(D/T) fs at k = k0,
 *           -(D/T) fs at k = k0 + N, 0 elsewhere (the discrete derivative).
 *
 * Before k0 the point is (p0, 0, 0); from k0 + N on it is exactly (p0 + D, 0, 0).
 * The cycloid and quintic profiles are exact at both ends: s = 0 and s = 1 give
 * p0 / p0 + D, zero velocity and zero acceleration without rounding residue.
 *
 * Formats (fx_signals.h): position Q27 rad, velocity Q24 rad/s, acceleration Q20
 * rad/s^2; results are rounded to nearest and saturate at the format limits.
 * Time is the tick index passed in (uint32, wrapping: ticks more than 2^31 before
 * k0 count as "before"). Evaluation uses the W56 math of fx.h, accurate to 1 LSB of
 * each format, without any division in traj_eval: traj_init precomputes per-move
 * constants (2^56 / N as integer part + Q32 fraction, so s = el / N is within 2 LSB of
 * W56; D fs / (8 N) with 14 extra fraction bits for the velocity; D fs^2 / (2^7 N^2)
 * with 15 extra bits for the acceleration, or a flag to take the per-tick division path
 * when that scale does not fit int64). TRAJ_CYCLOID evaluates sin/cos of 2 pi s by an
 * exact quarter-turn reduction of s and a Horner polynomial on |r| <= pi/4 (truncation
 * below 2^-44). Cost on the Cortex-M4: see `make bench-target` (traj_eval rows).
 */
#ifndef FLEXARM_TRAJ_H
#define FLEXARM_TRAJ_H

#include <stdint.h>
#include <stdbool.h>

#include "fx.h"

#define TRAJ_FS_MAX 100000u

typedef enum { TRAJ_CYCLOID = 0, TRAJ_QUINTIC = 1, TRAJ_PULSE = 2 } traj_type_t;

typedef enum {
    TRAJ_OK = 0,
    TRAJ_E_TYPE = 1,     /* unknown type */
    TRAJ_E_DURATION = 2, /* N == 0 or N >= 2^31 */
    TRAJ_E_FS = 3,       /* fs == 0 or fs > TRAJ_FS_MAX */
    TRAJ_E_RANGE = 4     /* p0 + D outside the Q27 range */
} traj_status_t;

typedef struct {
    int32_t pos_q27; /* rad, Q27 */
    int32_t vel_q24; /* rad/s, Q24 */
    int32_t acc_q20; /* rad/s^2, Q20 */
} traj_point_t;

typedef struct {
    traj_type_t type;
    uint32_t start_tick;     /* k0 */
    uint32_t duration_ticks; /* N >= 1 */
    uint32_t fs_hz;          /* ticks per second */
    int32_t p0_q27;          /* start position, rad, Q27 */
    int32_t dist_q27;        /* D, rad, Q27 */
    /* per-move constants, set by traj_init (derived, never set by hand) */
    uint64_t inv_n_w56;      /* floor(2^56 / N) */
    uint32_t inv_n_frac;     /* fraction of 2^56 / N, Q32 */
    int32_t pulse_vel_q24;   /* D / T, rad/s, Q24 (TRAJ_PULSE velocity) */
    int64_t vel_k;           /* D fs / (8 N): velocity per unit shape factor, Q24 + 14 bits */
    int64_t acc_k;           /* D fs^2 / (2^7 N^2): acceleration per unit shape, Q20 + 15 bits */
    bool acc_k_ok;           /* acc_k fits int64 (else traj_eval divides per tick) */
} traj_t;

/* Set up a move; on error *t is unchanged. */
traj_status_t traj_init(traj_t *t, traj_type_t type, uint32_t start_tick, uint32_t duration_ticks, uint32_t fs_hz,
                        int32_t p0_q27, int32_t dist_q27);

/* Position, velocity and acceleration at tick `tick`. */
void traj_eval(const traj_t *t, uint32_t tick, traj_point_t *out);

/* true once tick >= k0 + N (the end point has been reached). */
bool traj_done(const traj_t *t, uint32_t tick);

#endif /* FLEXARM_TRAJ_H */
