/*
 * butter.h - Butterworth low-pass filter of the flexarm core, orders 1 to 8
 * (the eighth-order 7 Hz filter of Hillsley & Yurkovich, sections 3.1 and 5.1,
 * filters the tip accelerometers).
 *
 * Design (in the firmware, fixed point, at parameter-change time):
 *   prewarped analog cutoff  W = tan(pi fc / fs)   (bilinear transform, so the
 *   digital -3 dB point is exactly fc up to coefficient rounding);
 *   analog Butterworth poles W exp(j(pi - theta)), theta = (2k - 1) pi / (2N)
 *   (N even) or k pi / N plus one real pole (N odd); each pole pair gives
 *       H(s) = W^2 / (s^2 + 2 zeta W s + W^2),  zeta = cos(theta),
 *   and after s -> (1 - z^-1) / (1 + z^-1), with D = 1 + 2 zeta W + W^2:
 *       a1 = 2 (W^2 - 1) / D,  a2 = (1 - 2 zeta W + W^2) / D,
 *       b  = (1 + a1 + a2) / 4 * [1, 2, 1].
 *   The real pole gives a first-order section (a2 = b2 = 0, b = (1 + a1)/2 [1, 1]).
 *   Computed in W56 (fx.h), rounded to Q30.
 *
 * Coefficient format: Q30 int32 for b0, b1, b2, a1, a2 (a0 = 1 implied);
 *   |a1| < 2, |a2| < 1 fit Q30's [-2, 2). Each section has EXACTLY unity DC gain:
 *   b0 + b1 + b2 = 2^30 + a1 + a2 as integers (b0 = b2 = round(S/4), b1 = S - 2 b0).
 *   Sections are ordered most damped first, least damped last (the peaking section
 *   sees the already attenuated signal, so intermediate signals stay in range).
 *
 * Structure: direct form I cascade, one int64 accumulator per section:
 *       acc = b0 x(k) + b1 x(k-1) + b2 x(k-2) - a1 y(k-1) - a2 y(k-2) + 2 e(k-1) - e(k-2)
 *       y(k) = round(acc / 2^30) (saturated),  e(k) = acc - 2^30 y(k)
 *   The second-order error feedback (2 e1 - e2, i.e. -a1 ~ 2, -a2 ~ -1) shapes the
 *   rounding noise by (1 - z^-1)^2 / A(z): the noise no longer sees the large
 *   low-frequency gain 1/A(z) of poles close to z = 1, and the DC gain of the noise
 *   is zero (no rounding bias). Samples are int32 in any Q (e.g. tip acceleration
 *   Q24); the output has the input's format. No overflow: with fc <= fs/4 the
 *   coefficient magnitudes sum to <= 3, so |acc| < 3 * 2^61.
 *
 * Precision (8th order, 7 Hz, 1 kHz, versus float64 filtering with the same Q30
 * coefficients; measured by `make bench`): SNR >= 125 dB at 0.2 full scale and
 * >= 110 dB at 1e-3 full scale, |DC bias| < 1e-8 full scale; -3 dB point within
 * 0.01 % of fc for fs/1000 <= fc <= fs/4 (tests/python/binding/test_core_butter.py).
 *
 * Retuning (butter_configure) keeps the previous filter on error; on success all
 * states are set to the last input, so a steady input passes without transient
 * and any transient is the new filter's response from that input.
 *
 * Cost: 5 multiplies, 1 int64 rounding shift per section and sample.
 */
#ifndef FLEXARM_BUTTER_H
#define FLEXARM_BUTTER_H

#include <stddef.h>
#include <stdint.h>

#include "fx.h"

#define BUTTER_MAX_ORDER 8u
#define BUTTER_MAX_SECTIONS 4u
#define BUTTER_FS_MAX 100000u /* Hz */

typedef enum {
    BUTTER_OK = 0,
    BUTTER_E_ORDER = 1,  /* order outside 1..8 */
    BUTTER_E_CUTOFF = 2, /* cutoff below fs/1000 or above fs/4 */
    BUTTER_E_FS = 3,      /* sample rate 0 or above BUTTER_FS_MAX */
    BUTTER_E_SECTIONS = 4, /* butter_install: section count outside 1..BUTTER_MAX_SECTIONS */
    BUTTER_E_UNSTABLE = 5, /* butter_install: a section is not strictly stable */
    BUTTER_E_COEFS = 6     /* butter_install: DC gain not exactly 1, or coefficients too large */
} butter_status_t;

/* One second-order section, Q30; a0 = 1 implied. First-order: b2 = a2 = 0. */
typedef struct {
    int32_t b0, b1, b2;
    int32_t a1, a2;
} butter_sos_t;

typedef struct {
    uint32_t order;       /* 0 = identity (after butter_init), else 1..8 */
    uint32_t n_sections;  /* ceil(order / 2) */
    uint32_t cutoff_q16;  /* Hz, Q16 */
    uint32_t fs_hz;       /* Hz */
    butter_sos_t sos[BUTTER_MAX_SECTIONS];
    /* h[i][0..1]: signal i at k-1, k-2; signal 0 = input, i = output of section i */
    int32_t h[BUTTER_MAX_SECTIONS + 1u][2];
    int32_t e[BUTTER_MAX_SECTIONS][2]; /* rounding residuals of section i, k-1 and k-2 */
    int32_t last_input;
} butter_t;

/* Design the sections of an order-N low-pass with cutoff fc (Hz, Q16) at fs_hz.
 * Pure: writes sos[0..ceil(N/2)-1] and *n_sections on success only. */
butter_status_t butter_design(butter_sos_t sos[BUTTER_MAX_SECTIONS], uint32_t *n_sections, uint32_t order,
                              uint32_t cutoff_q16, uint32_t fs_hz);

/* Identity filter (order 0) with every state at `initial`. */
void butter_init(butter_t *f, int32_t initial);

/* Set every state to `value` (a steady input), residuals to 0. */
void butter_reset(butter_t *f, int32_t value);

/* Design and activate; on error the active filter is unchanged. On success the
 * states are reset to the last input (butter_reset(f, last input)). */
butter_status_t butter_configure(butter_t *f, uint32_t order, uint32_t cutoff_q16, uint32_t fs_hz);

/* Activate sections designed elsewhere (e.g. on the host), after checking them:
 * 1..BUTTER_MAX_SECTIONS sections; each strictly stable (|a2| < 2^30 and
 * |a1| < 2^30 + a2, the stability triangle); exactly unity DC gain
 * (b0 + b1 + b2 == 2^30 + a1 + a2); |b0| + |b1| + |b2| + |a1| + |a2| <= 3 * 2^30
 * (the no-overflow bound of the accumulator). A first-order section has
 * b2 = a2 = 0. On success order = 2 * n_sections (minus 1 if the first section is
 * first order), cutoff_q16 = 0 (unknown), fs_hz kept, states reset to the last
 * input. On error nothing changes. */
butter_status_t butter_install(butter_t *f, const butter_sos_t *sos, uint32_t n_sections);

/* One sample in, one sample out (same format). */
int32_t butter_step(butter_t *f, int32_t x);

/* n samples: out[k] = butter_step(f, in[k]); in and out may be the same array. */
void butter_run(butter_t *f, const int32_t *in, int32_t *out, size_t n);

#endif /* FLEXARM_BUTTER_H */
