/*
 * xn.h - extended-range fixed-point numbers for configure-time model math.
 *
 * An xn_t is an integer mantissa with a binary exponent: value = m * 2^e,
 * m an int32 normalised to 2^29 <= |m| < 2^30 (or m == 0, e == 0). It gives
 * ~9 significant digits over any range a physical model needs (stiffness of
 * 1e5 N/m next to masses of 1e-3 kg), which the fixed Q formats of
 * fx_signals.h cannot hold at once. Integer arithmetic only.
 *
 * Uses:
 * - configure time (when parameters change): model algebra of the inversion
 *   law (B22^-1, Gamma(eta), ...), observer checks, gain conversions;
 * - run time: an xn_t is also a precomputed coefficient; xn_apply() multiplies
 *   an int32 Q signal by it with one rounding (no division per tick).
 *
 * Rounding: results are rounded to nearest (mantissa products and sums);
 * xn_div truncates the 62-bit quotient before normalising (relative error
 * below 2^-29). All functions are pure.
 */
#ifndef FLEXARM_XN_H
#define FLEXARM_XN_H

#include <stdint.h>
#include <stdbool.h>

#include "fx.h"

typedef struct {
    int32_t m; /* mantissa, 2^29 <= |m| < 2^30, or 0 */
    int16_t e; /* exponent: value = m * 2^e */
} xn_t;

/* 0 and 1 as xn_t. */
xn_t xn_zero(void);
xn_t xn_one(void);

/* x / 2^q for an int32 Q q value (q in [0, 62]). */
xn_t xn_from_q(int32_t x, unsigned q);

/* n / d of two integers, d != 0 (d == 0 gives 0). */
xn_t xn_ratio(int64_t n, int64_t d);

/* Arithmetic, rounded to nearest; exponents saturate at the int16 range. */
xn_t xn_add(xn_t a, xn_t b);
xn_t xn_sub(xn_t a, xn_t b);
xn_t xn_neg(xn_t a);
xn_t xn_mul(xn_t a, xn_t b);
/* a / b; b == 0 gives 0 (callers check xn_is_zero(b) first). */
xn_t xn_div(xn_t a, xn_t b);

/* -1, 0, +1 by the sign of a; xn_cmp gives the sign of a - b. */
int xn_sign(xn_t a);
int xn_cmp(xn_t a, xn_t b);
bool xn_is_zero(xn_t a);

/* a in Q q as int32, rounded, saturated; *sat (may be NULL) set true when
 * the value did not fit. */
int32_t xn_to_q(xn_t a, unsigned q, bool *sat);

/* round(c * x) with x in Q qx, result in Q qout (both in [0, 62]), as an int64
 * (saturated to the int64 range). The per-tick coefficient multiply: a C99 inline
 * definition here (xn.c has its one external definition) so that the tick path inlines
 * it with qx - qout folded at each call site (on the Cortex-M4 the call, the struct on
 * the stack and the shift arithmetic cost more than the multiply itself). */
inline int64_t xn_apply64(xn_t c, int32_t x, unsigned qx, unsigned qout)
{
    int64_t p = (int64_t)c.m * x; /* |p| < 2^61 */
    int32_t sh = (int32_t)qx - (int32_t)qout - c.e; /* result = p / 2^sh */
    if (sh > 0) { /* the usual case: fx_rshift_round64(p, sh), its checks done here */
        if (sh > 62) {
            return 0;
        }
        int64_t t = p >> (unsigned)(sh - 1);
        return (t >> 1) + (t & 1);
    }
    if (p == 0) {
        return 0;
    }
    uint64_t mag = p < 0 ? (uint64_t)0 - (uint64_t)p : (uint64_t)p;
    if (sh < -62 || mag > ((uint64_t)INT64_MAX >> (unsigned)(-sh))) {
        return p > 0 ? INT64_MAX : INT64_MIN;
    }
    return p * ((int64_t)1 << (unsigned)(-sh));
}

/* The same saturated to int32. */
inline int32_t xn_apply(xn_t c, int32_t x, unsigned qx, unsigned qout) { return fx_sat32(xn_apply64(c, x, qx, qout)); }

#endif /* FLEXARM_XN_H */
