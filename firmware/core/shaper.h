/*
 * shaper.h - input shaper of the flexarm core (Hillsley & Yurkovich, section 4).
 *
 * An impulse sequence  u(t) = sum_i A_i delta(t - t_i)  is designed in fixed point
 * from the modes to cancel (undamped natural frequency f, damping ratio zeta) and
 * convolved in real time with the unshaped reference r(k):
 *
 *     y(k) = sum_i A_i r(k - tick_i)
 *
 * Types (per mode; several modes are convolved, eq. 23):
 * - SHAPER_NIMPULSE, N impulses (N = 2 is ZV, N = 3 is ZVD), eqs. 16-22:
 *       K = exp(-zeta pi / sqrt(1 - zeta^2)),  t_j = j pi / (w_n sqrt(1 - zeta^2)),
 *       A_j = C(N-1, j) K^j / (1 + K)^(N-1),    j = 0..N-1.
 *   Note: eq. 21 as printed has exp(+(j-1) zeta pi / sqrt(1 - zeta^2)), which makes
 *   the amplitudes grow with j and contradicts eqs. 8-9 (N = 2) and 18-20 (N = 3)
 *   and the zero-vibration condition (eq. 2 requires A_0/A_1 = exp(+zeta pi / ...),
 *   i.e. A_1 < A_0). The sign is negative here: A_j / C(N-1, j) decreases with j,
 *   and the residual vibration at the design point is zero (tests check both).
 * - SHAPER_MZV, modified ZV (3 impulses, spacing 3/8 of the damped period):
 *       K' = exp(-0.75 zeta pi / sqrt(1 - zeta^2)),  t = (0, 3/4, 3/2) * t_1,
 *       A proportional to (1, sqrt(2) K', K'^2).   Zero vibration at the design point.
 * - SHAPER_EI, extra-insensitive, 5 % vibration tolerance V (3 impulses):
 *       t = (0, 1, 2) * t_1,  A proportional to ((1+V)/4, (1-V)/2 K, (1+V)/4 K^2).
 *   Residual vibration at the design point: V * K^2 * (sum of the unnormalised
 *   weights)^-1 <= 5 %, zero at two frequencies either side.
 * where t_1 = 1 / (2 f sqrt(1 - zeta^2)) is half the damped period.
 *
 * Fixed point and rounding:
 * - mode frequency f in Hz as Q16 (uint32), damping ratio zeta in Q30; sample rate
 *   fs in Hz (uint32, tick = 1/fs).
 * - design math in W56 (fx.h); design times kept in ticks Q24 (time_q24), then
 *   rounded to the NEAREST tick (section 4.3: error bound dt/2, not dt).
 * - amplitudes quantised to Q30 so that they sum to exactly 2^30 (largest-remainder
 *   rounding: each within 1 LSB of the exact value); the shaped output of a
 *   constant reference is therefore exactly that constant.
 * - real time: y(k) accumulated in int64 (|A| <= 2^30, |r| < 2^31, sum of A = 2^30,
 *   no overflow), rounded once to int32.
 *
 * Refusals (error code returned, the previously active shaper stays active):
 * zeta outside [0, 0.99), f == 0 or f > fs/4, N outside its range, a total duration
 * longer than the history buffer (SHAPER_HISTORY - 1 ticks), too many impulses
 * after convolution, fs outside [1, SHAPER_FS_MAX].
 *
 * Sizes: sizeof(shaper_t) is about 18 KB (history 4096 x int32 + one sequence).
 *
 * Memory and reentrancy: the design-time workspace of shaper_design, shaper_configure,
 * shaper_check and shaper_install (about 4.4 KB: convolution amplitudes, rounding
 * remainders, one candidate sequence) is ONE module-static scratch area, not stack, so
 * that a parameter write stays within the firmware's 4 KB tick-path stack. These four
 * functions are therefore not reentrant: call them from one context at a time (the
 * firmware designs only from its parameter service, never from an interrupt).
 * shaper_step, shaper_reset and the accessors use only their shaper_t and are reentrant
 * per instance.
 *
 * History reset in O(1): shaper_reset stores the rest value as `fill` and the count of
 * samples pushed since (`valid`); a history entry older than `valid` reads as `fill`,
 * which is exactly what filling the whole buffer gave (same outputs bit for bit).
 */
#ifndef FLEXARM_SHAPER_H
#define FLEXARM_SHAPER_H

#include <stdint.h>
#include <stdbool.h>

#include "fx.h"

/* History (ring buffer) capacity in samples: a power of two. 4096 samples hold
 * 4.095 s at 1 kHz: the two-link modes of section 5.2 (1.07 Hz / 0.11 and
 * 2.33 Hz / 0.065) convolved need 0.685 s (ZV x ZV), 1.371 s (ZVD x ZVD),
 * 3.427 s (N = 6 x N = 6); the 1.07 Hz mode alone with N = 9: 3.76 s. */
#define SHAPER_HISTORY 4096u
#define SHAPER_MAX_DURATION (SHAPER_HISTORY - 1u) /* ticks */
#define SHAPER_MAX_MODES 4u
#define SHAPER_MAX_N 16u          /* impulses per mode, N-impulse type */
#define SHAPER_MAX_IMPULSES 128u  /* after convolution of all modes */
#define SHAPER_FS_MAX 100000u     /* Hz */
#define SHAPER_ZETA_MAX_Q30 1063004406 /* first Q30 value >= 0.99 (refused) */
/* EI tolerance: 5 % less 64 LSB (6e-8) so that the Q30-quantised sequence stays <= 5 % */
#define SHAPER_EI_VTOL_Q30 53687027

typedef enum {
    SHAPER_NIMPULSE = 0, /* eqs. 16-22; N = 2 ZV, N = 3 ZVD */
    SHAPER_MZV = 1,      /* N must be 3 */
    SHAPER_EI = 2        /* N must be 3, V = 5 % */
} shaper_type_t;

typedef enum {
    SHAPER_OK = 0,
    SHAPER_E_ZETA = 1,      /* damping ratio outside [0, 0.99) */
    SHAPER_E_FREQ = 2,      /* frequency 0 or above fs/4 */
    SHAPER_E_N = 3,         /* impulse count invalid for the type */
    SHAPER_E_DURATION = 4,  /* total duration > SHAPER_MAX_DURATION ticks */
    SHAPER_E_IMPULSES = 5,  /* more than SHAPER_MAX_IMPULSES after convolution */
    SHAPER_E_MODES = 6,     /* no mode, or more than SHAPER_MAX_MODES */
    SHAPER_E_TYPE = 7,      /* unknown shaper type */
    SHAPER_E_FS = 8,        /* sample rate 0 or above SHAPER_FS_MAX */
    SHAPER_E_SEQUENCE = 9   /* a given sequence is malformed (shaper_install) */
} shaper_status_t;

typedef struct {
    uint32_t freq_q16; /* undamped natural frequency, Hz, Q16, (0, fs/4] */
    int32_t zeta_q30;  /* damping ratio, Q30, [0, 0.99) */
} shaper_mode_t;

/* One impulse sequence, as applied. */
typedef struct {
    uint32_t count;                         /* impulses, 1..SHAPER_MAX_IMPULSES */
    uint32_t tick[SHAPER_MAX_IMPULSES];     /* delay, ticks, non-decreasing, tick[0] = 0 */
    int32_t amp_q30[SHAPER_MAX_IMPULSES];   /* amplitude, Q30, >= 0, sum exactly 2^30 */
    int64_t time_q24[SHAPER_MAX_IMPULSES];  /* design (unrounded) delay, ticks, Q24 */
    uint32_t duration_ticks;                /* tick[count - 1] */
    uint32_t centroid_q16;                  /* sum(amp * tick) / 2^30: lag, ticks, Q16 */
} shaper_seq_t;

typedef struct {
    shaper_seq_t seq;                /* active sequence */
    int32_t hist[SHAPER_HISTORY];    /* unshaped reference, ring buffer (any Q) */
    uint32_t head;                   /* index of the next sample to write */
    int32_t fill;                    /* value of every entry not written since the reset */
    uint32_t valid;                  /* samples written since the reset, 0..SHAPER_HISTORY */
} shaper_t;

/* Design a sequence for n_modes modes (convolved in the given order, eq. 23),
 * n impulses per mode, at sample rate fs_hz. Writes only *out and the module
 * scratch (not reentrant, see above); returns SHAPER_OK only with *out valid; on
 * error *out is unspecified. */
shaper_status_t shaper_design(shaper_seq_t *out, shaper_type_t type, const shaper_mode_t *modes,
                              uint32_t n_modes, uint32_t n, uint32_t fs_hz);

/* Validate a design without activating it: shaper_design into the module scratch
 * (not reentrant, see above); returns what shaper_configure would. */
shaper_status_t shaper_check(shaper_type_t type, const shaper_mode_t *modes, uint32_t n_modes, uint32_t n,
                             uint32_t fs_hz);

/* Identity shaper (one impulse of 2^30 at tick 0), history filled with `initial`. */
void shaper_init(shaper_t *s, int32_t initial);

/* Fill the history with `value` (a reference at rest); keeps the sequence. O(1):
 * entries not written since read as `value`. */
void shaper_reset(shaper_t *s, int32_t value);

/* Design and activate. On error the active shaper and its history are unchanged. */
shaper_status_t shaper_configure(shaper_t *s, shaper_type_t type, const shaper_mode_t *modes,
                                 uint32_t n_modes, uint32_t n, uint32_t fs_hz);

/* Check a sequence given from outside (e.g. designed on the host) and activate it:
 * 1 <= count <= max, tick[0] = 0, ticks non-decreasing, duration <= max,
 * amplitudes >= 0 summing to exactly 2^30. duration_ticks and centroid_q16 are
 * recomputed. On error nothing changes (SHAPER_E_SEQUENCE or SHAPER_E_DURATION). */
shaper_status_t shaper_install(shaper_t *s, const shaper_seq_t *seq);

/* One tick: push the unshaped reference r (any Q format, e.g. angle Q27) and
 * return the shaped reference in the same format. Call once per tick. */
int32_t shaper_step(shaper_t *s, int32_t r);

/* Active shaper: total duration in ticks and centroid lag in ticks, Q16. */
uint32_t shaper_duration_ticks(const shaper_t *s);
uint32_t shaper_centroid_q16(const shaper_t *s);

#endif /* FLEXARM_SHAPER_H */
