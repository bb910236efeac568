/*
 * fx.h - fixed-point primitives of the flexarm core (C99, integers only).
 *
 * Two families:
 *
 * 1. Run-time helpers on int32 Q-format values with int64 intermediates:
 *    saturation, rounding shifts, saturating add/sub/mul, multiply-accumulate,
 *    conversions between Q formats, division. Cheap, used every tick.
 *
 * 2. Design-time math (executed when a parameter changes, never per sample):
 *    exp, sqrt, reciprocal/division, sin, cos, tan, atan2. They work in the
 *    "wide" format W56: int64 with 56 fractional bits (range +-128,
 *    LSB 1.4e-17) using an exact 64x64->128-bit multiply built from 32-bit
 *    halves (no compiler extensions), so the results are far more precise
 *    than any int32 Q format they are narrowed into. Int32 wrappers
 *    (fx_exp_q, fx_sqrt_q, fx_sin_q30, ...) narrow with round-to-nearest.
 *
 * Conventions (all functions):
 * - "round" means round to nearest, ties toward +infinity (add half, floor),
 *   unless a function says otherwise.
 * - "sat" means the result is clamped to the destination range
 *   (int32: [INT32_MIN, INT32_MAX]; int64: [INT64_MIN, INT64_MAX]), never wraps.
 * - Shift counts q, s are in [0, 62] for 64-bit shifts and [0, 31] for
 *   Q formats of int32; other values are clamped to those bounds.
 * - Every function is pure: no state, no I/O, re-entrant.
 *
 * Signal formats (which Q each physical quantity uses) are in fx_signals.h.
 * The reference twin (64-bit IEEE) of the design-time functions is Python's math
 * module; tests/python/binding/test_core_fx.py compares them.
 */
#ifndef FLEXARM_FX_H
#define FLEXARM_FX_H

#include <stdint.h>
#include <stdbool.h>

/* Q-format aliases: the name says the number of fractional bits. */
typedef int32_t fx_q30_t; /* [-2, 2),      LSB 9.3e-10 */
typedef int32_t fx_q27_t; /* [-16, 16),    LSB 7.5e-9  */
typedef int32_t fx_q24_t; /* [-128, 128),  LSB 6.0e-8  */
typedef int32_t fx_q20_t; /* [-2048,2048), LSB 9.5e-7  */
typedef int32_t fx_q16_t; /* [-32768, 32768), LSB 1.5e-5 */
typedef int64_t fx_w56_t; /* design-time wide: [-128, 128), LSB 1.4e-17 */

#define FX_W56_FRAC 56
#define FX_W56_ONE ((int64_t)1 << 56)
/* pi, pi/2, ln 2 and 1/(2 pi) in W56 (rounded to nearest). */
#define FX_W56_PI INT64_C(226375608064910089)
#define FX_W56_PI_2 INT64_C(113187804032455044)
#define FX_W56_LN2 INT64_C(49946518145322874)
#define FX_W56_INV_2PI INT64_C(11468322278445317) /* 1 / (2 pi) */

/* 1.0 in Q q (q <= 30) as int32. */
#define FX_ONE(q) ((int32_t)((int32_t)1 << (q)))

/* ---------------- run-time helpers (int32 / int64) ----------------
 * The hottest helpers (fx_sat32, fx_add_sat, fx_sub_sat, fx_rshift_round64,
 * fx_rshift_round_sat, fx_mul_q) are C99 inline definitions here so that the tick
 * path inlines them (a call and a variable 64-bit shift cost more than the work on
 * the Cortex-M4); fx.c provides their one external definition (same results). */

/* Clamp an int64 to int32 range. */
inline int32_t fx_sat32(int64_t x)
{
    return x > INT32_MAX ? INT32_MAX : (x < INT32_MIN ? INT32_MIN : (int32_t)x);
}

/* a + b, a - b, -a, |a| in int32, saturating (so -INT32_MIN = INT32_MAX). */
inline int32_t fx_add_sat(int32_t a, int32_t b) { return fx_sat32((int64_t)a + b); }
inline int32_t fx_sub_sat(int32_t a, int32_t b) { return fx_sat32((int64_t)a - b); }
int32_t fx_neg_sat(int32_t a);
int32_t fx_abs_sat(int32_t a);

/* a + b, a - b in int64, saturating. */
int64_t fx_add_sat64(int64_t a, int64_t b);
int64_t fx_sub_sat64(int64_t a, int64_t b);

/* round(x / 2^s) as int64, s in [0, 62]; ties toward +inf. Never overflows.
 * (floor(x / 2^s + 1/2) without forming x + half; >> of a negative value is
 * arithmetic on every compiler we build with, checked in fx.c) */
inline int64_t fx_rshift_round64(int64_t x, unsigned s)
{
    if (s == 0u) {
        return x;
    }
    if (s > 62u) {
        s = 62u;
    }
    /* (x >> s) + ((x >> (s - 1)) & 1) with one variable 64-bit shift: t = x >> (s - 1)
     * gives both (t >> 1 = x >> s); the same value, half the work on a 32-bit core */
    int64_t t = x >> (s - 1u);
    return (t >> 1) + (t & 1);
}

/* round(x / 2^s) saturated to int32, s in [0, 62]. */
inline int32_t fx_rshift_round_sat(int64_t x, unsigned s) { return fx_sat32(fx_rshift_round64(x, s)); }

/* x * 2^s saturated to int32, s in [0, 31]. */
int32_t fx_lshift_sat(int32_t x, unsigned s);

/* round(a * b / 2^q) saturated to int32: product of Q(qa) and Q(qb) values
 * gives Q(qa + qb - q). q in [0, 62]. Exact before the single rounding. */
inline int32_t fx_mul_q(int32_t a, int32_t b, unsigned q) { return fx_rshift_round_sat((int64_t)a * b, q); }

/* acc + a * b (exact 62-bit product), saturating at the int64 range. */
int64_t fx_mac(int64_t acc, int32_t a, int32_t b);

/* Re-express x from Q(from_q) to Q(to_q), both in [0, 31]: left shifts
 * saturate, right shifts round. */
int32_t fx_q_convert(int32_t x, unsigned from_q, unsigned to_q);

/* round(num * 2^q / den) saturated to int32, q in [0, 31]; num and den in the
 * same Q (or any Q, the quotient gets q fractional bits). Ties away from
 * zero. den == 0 gives INT32_MAX, INT32_MIN or 0 according to the sign of num. */
int32_t fx_div_q(int32_t num, int32_t den, unsigned q);

/* 1/x with x and the result in Q q (q in [0, 30]): fx_div_q(2^q, x, q). */
int32_t fx_recip_q(int32_t x, unsigned q);

/* floor(sqrt(x)) for a 64-bit unsigned x (exact). */
uint32_t fx_isqrt64(uint64_t x);

/* sqrt(x) with x and result in Q q (q in [0, 31]), rounded to nearest
 * (|error| <= 0.5 LSB). x < 0 gives 0. */
int32_t fx_sqrt_q(int32_t x, unsigned q);

/* exp(x) for x in Q q_in (q_in in [0, 31]), result in Q q_out (q_out in
 * [0, 31]), rounded; saturates at INT32_MAX when exp(x) >= 2^(31-q_out).
 * |error| <= 0.5 LSB + 1e-15 relative. */
int32_t fx_exp_q(int32_t x, unsigned q_in, unsigned q_out);

/* sin, cos of an angle in rad, Q27 (the angle format, +-16 rad); result Q30,
 * |error| <= 0.5 LSB + 1e-15 (the input is taken as exact). */
fx_q30_t fx_sin_q30(fx_q27_t angle);
fx_q30_t fx_cos_q30(fx_q27_t angle);

/* atan2(y, x) in rad, Q27, result in (-pi, pi]; y and x in any common Q.
 * atan2(0, 0) = 0. |error| <= 0.5 LSB + 1e-15. */
fx_q27_t fx_atan2_q27(int32_t y, int32_t x);

/* ---------------- design-time wide arithmetic (W56) ---------------- */

/* x in Q q (q in [0, 31]) to W56, saturating at the W56 range. */
fx_w56_t fx_w56_from_q(int32_t x, unsigned q);

/* W56 to int32 Q q (q in [0, 31]), rounded and saturated. */
int32_t fx_w56_to_q(fx_w56_t w, unsigned q);

/* n / d (integers) as W56, rounded; d == 0 saturates by the sign of n. */
fx_w56_t fx_w56_ratio(int64_t n, int64_t d);

/* a * b, rounded (ties away from zero), saturating. */
fx_w56_t fx_w56_mul(fx_w56_t a, fx_w56_t b);

/* a / b, rounded (ties away from zero), saturating; b == 0 saturates by the
 * sign of a (0/0 = 0). */
fx_w56_t fx_w56_div(fx_w56_t a, fx_w56_t b);

/* sqrt(a), a >= 0 (a < 0 gives 0); |error| <= 1 LSB. */
fx_w56_t fx_w56_sqrt(fx_w56_t a);

/* exp(a), saturating at the W56 maximum (a > ln 128); |rel error| <= 1e-15. */
fx_w56_t fx_w56_exp(fx_w56_t a);

/* sin, cos, tan of a (rad, any W56 value); |error| <= 1e-15 (tan: relative,
 * saturating near the poles). */
fx_w56_t fx_w56_sin(fx_w56_t a);
fx_w56_t fx_w56_cos(fx_w56_t a);
fx_w56_t fx_w56_tan(fx_w56_t a);

/* sin(a) and cos(a) together (one reduction, one series): *s, *c. */
void fx_w56_sincos(fx_w56_t a, fx_w56_t *s, fx_w56_t *c);

/* atan2(y, x) in rad, result in (-pi, pi]; atan2(0, 0) = 0; |error| <= 1e-15. */
fx_w56_t fx_w56_atan2(fx_w56_t y, fx_w56_t x);

#endif /* FLEXARM_FX_H */
