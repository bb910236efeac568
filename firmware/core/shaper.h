/*
 * shaper.h - input shaper of the flexarm core (Hillsley & Yurkovich, section 4).
 *
 * An impulse sequence  u(t) = sum_i A_i delta(t - t_i)  is designed in fixed point
 * from the modes to cancel (undamped natural frequency f, damping ratio zeta) and
 * convolved in real time with the unshaped reference r(k):
 *
 *     y(k) = sum_i A_i r(k - tick_i)
 *
 * Types (per mode; several modes are convolved, eq. 23), t_1 = 1 / (2 f sqrt(1 - zeta^2))
 * half the damped period, t_d = 2 t_1 the damped period, K = exp(-zeta pi / sqrt(1 - zeta^2)):
 * - SHAPER_NIMPULSE, N impulses, eqs. 16-22:
 *       t_j = j t_1,  A_j = C(N-1, j) K^j / (1 + K)^(N-1),    j = 0..N-1.
 *   Note: eq. 21 as printed has exp(+(j-1) zeta pi / sqrt(1 - zeta^2)), which makes
 *   the amplitudes grow with j and contradicts eqs. 8-9 (N = 2) and 18-20 (N = 3)
 *   and the zero-vibration condition (eq. 2 requires A_0/A_1 = exp(+zeta pi / ...),
 *   i.e. A_1 < A_0). The sign is negative here: A_j / C(N-1, j) decreases with j,
 *   and the residual vibration at the design point is zero (tests check both).
 * - SHAPER_ZV, SHAPER_ZVD: the N-impulse shaper with N = 2 (eqs. 8-9: A = (1, K) / (1 + K)
 *   at t = (0, t_1)) and N = 3 (eqs. 18-20: A = (1, 2K, K^2) / (1 + K)^2 at (0, t_1, 2 t_1)).
 * - SHAPER_MZV, modified ZV (3 impulses, spacing 3/8 of the damped period):
 *       K' = exp(-0.75 zeta pi / sqrt(1 - zeta^2)),  t = (0, 3/4, 3/2) t_1,
 *       A proportional to (1, sqrt(2) K', K'^2).   Zero vibration at the design point.
 * - SHAPER_EI, the damped extra-insensitive shaper at V = 5 % vibration tolerance
 *   (Singhose, Seering, Singer: curve fit over 0 <= zeta <= 0.4, as Klipper's `ei`):
 *       t = (0, t2(zeta), 1) t_d,  A = (a1(zeta), 1 - a1 - a3, a3(zeta)),
 *   a1, a3 quadratics and t2 a cubic in zeta (coefficients in shaper.c).
 * - SHAPER_EI2, SHAPER_EI3: 2-hump and 3-hump EI at V = 5 % (Singhose, Seering, Singer,
 *   multi-hump input shapers; 4 and 5 impulses, as Klipper's `2hump_ei`, `3hump_ei`): each
 *   impulse time (in undamped periods 1/f) and amplitude a cubic fit in zeta, valid for
 *   zeta <= 0.3 and <= 0.2; amplitudes normalised to sum 1.
 * A fixed-count type (all but SHAPER_NIMPULSE) ignores the impulse count n.
 * Damping ranges (refused outside, SHAPER_E_ZETA): [0, 0.99) for the closed forms,
 * [0, 0.4], [0, 0.3], [0, 0.2] for EI, 2-hump EI, 3-hump EI (shaper_type_info).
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
 * zeta outside the type's range, f == 0 or f > fs/4, N outside 2..16 (N-impulse), a total duration
 * longer than the history buffer (SHAPER_HISTORY - 1 ticks), too many impulses
 * after convolution, fs outside [1, SHAPER_FS_MAX].
 *
 * Sizes: sizeof(shaper_t) is about 19 KB (history 4096 x int32, one sequence, the parts of
 * shaper_switch); shaper_job_t about 5.3 KB.
 *
 * Memory and reentrancy: the design-time workspace of shaper_design, shaper_configure,
 * shaper_check (about 5.3 KB: one design job, whose output is the candidate sequence)
 * is ONE module-static scratch area, not stack, so
 * that a parameter write stays within the firmware's 4 KB tick-path stack (shaper_install
 * works in place). These functions are therefore not reentrant: call them from one context at a time (the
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
#define SHAPER_MAX_PARTS 4u       /* earlier sequences still shaping after shaper_switch */
#define SHAPER_PART_MAX_IMPULSES 32u /* impulses of a sequence that goes on as a part */
#define SHAPER_ZETA_MAX_Q30 1063004406 /* first Q30 value >= 0.99 (refused) */
/* first refused damping ratio (Q30) of the fitted EI types: round(limit 2^30) + 1 */
#define SHAPER_EI_ZETA_LIMIT_Q30 429496731  /* EI: zeta <= 0.4 */
#define SHAPER_EI2_ZETA_LIMIT_Q30 322122548 /* 2-hump EI: zeta <= 0.3 */
#define SHAPER_EI3_ZETA_LIMIT_Q30 214748366 /* 3-hump EI: zeta <= 0.2 */

/* The values are the indices of the parameter table's shaper.type choices (protocol/
 * params.toml; the node checks them against the generated PRM_CHOICE_SHAPER_TYPE_*). */
typedef enum {
    SHAPER_NIMPULSE = 0, /* eqs. 16-22, N impulses per mode */
    SHAPER_MZV = 1,      /* 3 impulses */
    SHAPER_EI = 2,       /* damped EI, V = 5 %, 3 impulses */
    SHAPER_ZV = 3,       /* 2 impulses */
    SHAPER_ZVD = 4,      /* 3 impulses */
    SHAPER_EI2 = 5,      /* 2-hump EI, 4 impulses */
    SHAPER_EI3 = 6,      /* 3-hump EI, 5 impulses */
    SHAPER_TYPE_COUNT = 7
} shaper_type_t;

typedef enum {
    SHAPER_OK = 0,
    SHAPER_E_ZETA = 1,      /* damping ratio outside the type's range (shaper_type_info) */
    SHAPER_E_FREQ = 2,      /* frequency 0 or above fs/4 */
    SHAPER_E_N = 3,         /* N-impulse: impulse count outside 2..SHAPER_MAX_N */
    SHAPER_E_DURATION = 4,  /* total duration > SHAPER_MAX_DURATION ticks */
    SHAPER_E_IMPULSES = 5,  /* more than SHAPER_MAX_IMPULSES after convolution */
    SHAPER_E_MODES = 6,     /* no mode, or more than SHAPER_MAX_MODES */
    SHAPER_E_TYPE = 7,      /* unknown shaper type */
    SHAPER_E_FS = 8,        /* sample rate 0 or above SHAPER_FS_MAX */
    SHAPER_E_SEQUENCE = 9,  /* a given sequence is malformed (shaper_install, shaper_switch) */
    SHAPER_E_BUSY = 10,     /* shaper_switch: SHAPER_MAX_PARTS earlier sequences still shaping */
    SHAPER_BUSY = 11        /* shaper_job_run: the design is not finished yet (not an error) */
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

/* An earlier sequence that still shapes the increments pushed while it was the active one
 * (shaper_switch): segment [from, hi] of the sample indices, reference base subtracted. */
typedef struct {
    uint32_t count;
    uint32_t tick[SHAPER_PART_MAX_IMPULSES];
    int32_t amp_q30[SHAPER_PART_MAX_IMPULSES];
    uint32_t duration_ticks;
    bool bounded;                    /* false: no lower end (the first sequence since the reset) */
    uint32_t from;                   /* first sample index of its segment (bounded) */
    uint32_t hi;                     /* last sample index of its segment */
    int32_t base;                    /* reference before its segment (0 unbounded) */
    int32_t top;                     /* reference at hi minus base: its contribution once past hi */
} shaper_part_t;

typedef struct {
    shaper_seq_t seq;                /* active sequence */
    int32_t hist[SHAPER_HISTORY];    /* unshaped reference, ring buffer (any Q) */
    uint32_t head;                   /* index of the next sample to write */
    int32_t fill;                    /* value of every entry not written since the reset */
    uint32_t valid;                  /* samples written since the reset, 0..SHAPER_HISTORY */
    /* switched sequences (shaper_switch); none since the reset: the plain convolution */
    uint32_t pushed;                 /* samples pushed since the reset (sample index of the next) */
    int32_t last;                    /* newest sample (fill after the reset) */
    uint32_t still;                  /* pushes equal to the one before, up to SHAPER_HISTORY */
    int64_t offset;                  /* contributions of retired sequences (constant) */
    bool cur_bounded;                /* the active sequence shapes from cur_from on */
    uint32_t cur_from;
    int32_t cur_base;
    uint32_t n_parts;
    shaper_part_t part[SHAPER_MAX_PARTS];
} shaper_t;

/* The design as a resumable job (shaper_job_*): every field is internal. */
typedef struct {
    uint8_t type, n, n_modes, phase;
    uint32_t fs_hz;
    shaper_mode_t modes[SHAPER_MAX_MODES];
    int32_t status;
    uint32_t steps, m, i, count, qn;
    int32_t e_k;
    uint32_t e_n;
    int64_t zeta, x, y, inv_d, half_q24, t1_q24, k, e_r, e_sum, e_term, binom, total, sum_w, diff;
    int64_t qt[SHAPER_MAX_N];        /* one mode's sequence: times ticks Q24, amplitudes W56 */
    int64_t qa[SHAPER_MAX_N];
    int64_t amp[SHAPER_MAX_IMPULSES]; /* W56, convolution workspace */
    int64_t rem[SHAPER_MAX_IMPULSES]; /* rounding remainders */
    shaper_seq_t out;
} shaper_job_t;

/* Impulses per mode of a type (0: the n given to the design, SHAPER_NIMPULSE) and the
 * first refused damping ratio in Q30 (the type takes [0, limit)); false for an unknown type
 * (outputs untouched). Either pointer may be NULL. */
bool shaper_type_info(shaper_type_t type, uint32_t *impulses, int32_t *zeta_limit_q30);

/* Design a sequence for n_modes modes (convolved in the given order, eq. 23),
 * n impulses per mode (SHAPER_NIMPULSE; ignored by the other types), at sample rate fs_hz. Writes only *out and the module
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

/* Switch to another sequence without a jump: the samples pushed from now on have their
 * increments shaped by seq, those pushed before keep the sequence that was active when they
 * came (y = sum over segments of that segment's sequence convolved with the segment's part
 * of the reference). A constant reference therefore still comes out exactly, the shaped
 * output is continuous, and it ends exactly at the reference once every sequence has seen
 * it constant. The previous sequence goes on as a part (at most SHAPER_MAX_PARTS, with at
 * most SHAPER_PART_MAX_IMPULSES impulses) unless it has seen a constant over its whole span
 * (at rest), when it is folded into a constant. seq is checked as shaper_install does.
 * Returns SHAPER_OK, SHAPER_E_SEQUENCE/SHAPER_E_DURATION or SHAPER_E_BUSY (no room for the
 * previous sequence); on error nothing changes. shaper_reset drops every part. O(count). */
shaper_status_t shaper_switch(shaper_t *s, const shaper_seq_t *seq);

/* Pushes of a constant after which the output is that constant (0: at rest now). */
uint32_t shaper_rest_in(const shaper_t *s);

/* Resumable design: shaper_design split into steps of at most one W56 division (or as many
 * multiplies and compares), so that a design can be spread over control ticks. start takes
 * the same arguments as shaper_design (copied); run executes up to `steps` steps and returns
 * SHAPER_BUSY while unfinished, then the design's status (SHAPER_OK or the shaper_design error)
 * on every later call. shaper_job_seq: the sequence once SHAPER_OK (NULL before / on error);
 * shaper_job_steps: steps executed. The result equals shaper_design's bit for bit (shaper_design
 * runs this job to completion). Reentrant per job. */
void shaper_job_start(shaper_job_t *job, shaper_type_t type, const shaper_mode_t *modes, uint32_t n_modes,
                      uint32_t n, uint32_t fs_hz);
shaper_status_t shaper_job_run(shaper_job_t *job, uint32_t steps);
const shaper_seq_t *shaper_job_seq(const shaper_job_t *job);
uint32_t shaper_job_steps(const shaper_job_t *job);

#endif /* FLEXARM_SHAPER_H */
