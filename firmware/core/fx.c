/* fx.c - fixed-point primitives; contract and accuracy in fx.h. */
#include "fx.h"

#include <limits.h>

/* The rounding shifts rely on >> of a negative value being arithmetic
 * (implementation-defined in C99; true for gcc/clang on every target we build). */
typedef char fx_check_arith_shift[((-8) >> 1) == -4 ? 1 : -1];

/* ---------------- run-time helpers ---------------- */

/* external definitions of the inline helpers of fx.h (C99 6.7.4) */
extern inline int32_t fx_sat32(int64_t x);
extern inline int32_t fx_add_sat(int32_t a, int32_t b);
extern inline int32_t fx_sub_sat(int32_t a, int32_t b);
extern inline int64_t fx_rshift_round64(int64_t x, unsigned s);
extern inline int32_t fx_rshift_round_sat(int64_t x, unsigned s);
extern inline int32_t fx_mul_q(int32_t a, int32_t b, unsigned q);

int32_t fx_neg_sat(int32_t a) { return fx_sat32(-(int64_t)a); }
int32_t fx_abs_sat(int32_t a) { return fx_sat32(a < 0 ? -(int64_t)a : (int64_t)a); }

int64_t fx_add_sat64(int64_t a, int64_t b)
{
    if (b > 0 && a > INT64_MAX - b) {
        return INT64_MAX;
    }
    if (b < 0 && a < INT64_MIN - b) {
        return INT64_MIN;
    }
    return a + b;
}

int64_t fx_sub_sat64(int64_t a, int64_t b)
{
    if (b < 0 && a > INT64_MAX + b) {
        return INT64_MAX;
    }
    if (b > 0 && a < INT64_MIN + b) {
        return INT64_MIN;
    }
    return a - b;
}


int32_t fx_lshift_sat(int32_t x, unsigned s)
{
    if (s > 31u) {
        s = 31u;
    }
    /* multiplication, not <<, so negative values are well defined */
    return fx_sat32((int64_t)x * ((int64_t)1 << s));
}


int64_t fx_mac(int64_t acc, int32_t a, int32_t b) { return fx_add_sat64(acc, (int64_t)a * b); }

int32_t fx_q_convert(int32_t x, unsigned from_q, unsigned to_q)
{
    if (from_q > 31u) {
        from_q = 31u;
    }
    if (to_q > 31u) {
        to_q = 31u;
    }
    if (to_q >= from_q) {
        return fx_lshift_sat(x, to_q - from_q);
    }
    return fx_rshift_round_sat(x, from_q - to_q);
}

static uint64_t fxi_mag64(int64_t x) { return x < 0 ? (uint64_t)0 - (uint64_t)x : (uint64_t)x; }

/* magnitude + sign back to int64, saturating the magnitude at INT64_MAX */
static int64_t fxi_signed64(uint64_t mag, bool neg)
{
    int64_t v = mag > (uint64_t)INT64_MAX ? INT64_MAX : (int64_t)mag;
    return neg ? -v : v;
}

int32_t fx_div_q(int32_t num, int32_t den, unsigned q)
{
    uint64_t n;
    uint64_t d;
    uint64_t quo;
    bool neg = (num < 0) != (den < 0);

    if (q > 31u) {
        q = 31u;
    }
    if (den == 0) {
        return num > 0 ? INT32_MAX : (num < 0 ? INT32_MIN : 0);
    }
    n = fxi_mag64(num) << q; /* < 2^62 */
    d = fxi_mag64(den);
    quo = (n + d / 2u) / d; /* ties away from zero */
    return fx_sat32(fxi_signed64(quo, neg));
}

int32_t fx_recip_q(int32_t x, unsigned q)
{
    if (q > 30u) {
        q = 30u;
    }
    return fx_div_q(FX_ONE(q), x, q);
}

uint32_t fx_isqrt64(uint64_t x)
{
    uint64_t op = x;
    uint64_t res = 0u;
    uint64_t one = (uint64_t)1 << 62;

    while (one > op) {
        one >>= 2;
    }
    while (one != 0u) {
        if (op >= res + one) {
            op -= res + one;
            res = (res >> 1) + one;
        } else {
            res >>= 1;
        }
        one >>= 2;
    }
    return (uint32_t)res;
}

int32_t fx_sqrt_q(int32_t x, unsigned q)
{
    uint64_t v;
    uint64_t r;

    if (x <= 0) {
        return 0;
    }
    if (q > 31u) {
        q = 31u;
    }
    v = (uint64_t)x << q;
    r = fx_isqrt64(v);
    if (v - r * r > r) { /* v >= r^2 + r + 1  <=>  sqrt(v) > r + 1/2 */
        r += 1u;
    }
    return r > (uint64_t)INT32_MAX ? INT32_MAX : (int32_t)r;
}

/* ---------------- design-time wide arithmetic (W56) ---------------- */

/* exact 64x64 -> 128-bit unsigned product */
static void fxi_mul128(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo)
{
    const uint64_t m32 = 0xFFFFFFFFu;
    uint64_t a0 = a & m32;
    uint64_t a1 = a >> 32;
    uint64_t b0 = b & m32;
    uint64_t b1 = b >> 32;
    uint64_t p00 = a0 * b0;
    uint64_t p01 = a0 * b1;
    uint64_t p10 = a1 * b0;
    uint64_t p11 = a1 * b1;
    uint64_t mid = (p00 >> 32) + (p01 & m32) + (p10 & m32);

    *lo = (p00 & m32) | (mid << 32);
    *hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
}

/* round(ua * 2^56 / ub) for magnitudes, saturating at 2^63 (ties away). */
static uint64_t fxi_udiv56(uint64_t ua, uint64_t ub)
{
    uint64_t ip;
    uint64_t rem;
    uint64_t quo;
    int i;

    ip = ua / ub;
    if (ip >= 128u) {
        return (uint64_t)1 << 63;
    }
    rem = ua % ub;
    quo = ip;
    for (i = 0; i < FX_W56_FRAC; i++) {
        /* rem < ub <= 2^63, so the doubling cannot overflow */
        rem <<= 1;
        quo <<= 1;
        if (rem >= ub) {
            rem -= ub;
            quo |= 1u;
        }
    }
    if (rem >= ub - rem) { /* 2 rem >= ub */
        quo += 1u;
    }
    return quo;
}

/* uint64 wrapped difference reinterpreted as int64 without impl-defined casts */
static int64_t fxi_u2s(uint64_t u)
{
    if (u > (uint64_t)INT64_MAX) {
        return -(int64_t)(~u) - 1;
    }
    return (int64_t)u;
}

fx_w56_t fx_w56_from_q(int32_t x, unsigned q)
{
    int64_t lim;

    if (q > 31u) {
        q = 31u;
    }
    if (q < 24u) {
        lim = (int64_t)1 << (q + 7u);
        if (x >= lim) {
            return INT64_MAX;
        }
        if (x < -lim) {
            return INT64_MIN;
        }
    }
    return (int64_t)x * ((int64_t)1 << (FX_W56_FRAC - q));
}

int32_t fx_w56_to_q(fx_w56_t w, unsigned q)
{
    if (q > 31u) {
        q = 31u;
    }
    return fx_rshift_round_sat(w, FX_W56_FRAC - q);
}

fx_w56_t fx_w56_mul(fx_w56_t a, fx_w56_t b)
{
    uint64_t hi;
    uint64_t lo;
    uint64_t lo2;
    uint64_t mag;
    bool neg = (a < 0) != (b < 0);

    fxi_mul128(fxi_mag64(a), fxi_mag64(b), &hi, &lo);
    lo2 = lo + ((uint64_t)1 << 55); /* round half away from zero */
    if (lo2 < lo) {
        hi += 1u;
    }
    if ((hi >> 55) != 0u) {
        mag = (uint64_t)1 << 63;
    } else {
        mag = (hi << 8) | (lo2 >> 56);
    }
    return fxi_signed64(mag, neg);
}

fx_w56_t fx_w56_div(fx_w56_t a, fx_w56_t b)
{
    bool neg = (a < 0) != (b < 0);

    if (b == 0) {
        return a > 0 ? INT64_MAX : (a < 0 ? -INT64_MAX : 0);
    }
    return fxi_signed64(fxi_udiv56(fxi_mag64(a), fxi_mag64(b)), neg);
}

fx_w56_t fx_w56_ratio(int64_t n, int64_t d) { return fx_w56_div(n, d); }

fx_w56_t fx_w56_sqrt(fx_w56_t a)
{
    uint64_t ua;
    uint64_t y;
    uint64_t ynew;
    int e = 0;
    int i;

    if (a <= 0) {
        return 0;
    }
    ua = (uint64_t)a;
    while ((ua >> e) > 1u) {
        e++;
    }
    /* sqrt(a * 2^56) < 2^((e + 1 + 56) / 2) + 1: start above, Newton descends */
    y = (uint64_t)1 << ((e + 57) / 2 + 1);
    for (i = 0; i < 80; i++) {
        ynew = (y + fxi_udiv56(ua, y)) >> 1;
        if (ynew >= y) {
            break;
        }
        y = ynew;
    }
    return (int64_t)y;
}

/* exp(a) = 2^k * e with e = exp(a - k ln2) in W56, |a - k ln2| <= ln2/2. */
static fx_w56_t fxi_exp_reduced(fx_w56_t a, int *k_out)
{
    int64_t k = fx_rshift_round64(fx_w56_div(a, FX_W56_LN2), FX_W56_FRAC);
    int64_t r = a - k * FX_W56_LN2; /* |k| <= 185: no overflow */
    int64_t sum = FX_W56_ONE;
    int64_t term = FX_W56_ONE;
    int64_t n;

    for (n = 1; n < 40 && term != 0; n++) {
        term = fx_w56_mul(term, r);
        term = (term >= 0 ? term + n / 2 : term - n / 2) / n;
        sum += term;
    }
    *k_out = (int)k;
    return sum;
}

fx_w56_t fx_w56_exp(fx_w56_t a)
{
    int k;
    int64_t e;

    if (a > INT64_C(349668763455040576)) { /* ln(128) * 2^56, rounded down */
        return INT64_MAX;
    }
    if (a < -(INT64_C(41) << 56)) {
        return 0;
    }
    e = fxi_exp_reduced(a, &k);
    if (k >= 0) {
        uint64_t m = (uint64_t)e << k; /* k <= 7, e < 1.5 * 2^56 */
        return m > (uint64_t)INT64_MAX ? INT64_MAX : (int64_t)m;
    }
    return fx_rshift_round64(e, (unsigned)(-k));
}

int32_t fx_exp_q(int32_t x, unsigned q_in, unsigned q_out)
{
    fx_w56_t a;
    int k;
    int64_t e;
    int shift;

    if (q_out > 31u) {
        q_out = 31u;
    }
    a = fx_w56_from_q(x, q_in);
    if (a >= (INT64_C(22) << 56)) { /* exp(22) > 2^31 */
        return INT32_MAX;
    }
    if (a < -(INT64_C(44) << 56)) { /* exp(-44) < 2^-63 */
        return 0;
    }
    e = fxi_exp_reduced(a, &k);
    shift = FX_W56_FRAC - (int)q_out - k; /* result = e * 2^(k + q_out - 56) */
    if (shift <= 0) { /* result >= e >= 0.7 * 2^56: far beyond int32 */
        return INT32_MAX;
    }
    if (shift > 62) {
        return 0;
    }
    return fx_rshift_round_sat(e, (unsigned)shift);
}

/* sin and cos of a together: quadrant reduction then Taylor on |r| <= pi/4. */
static void fxi_sincos(fx_w56_t a, fx_w56_t *s_out, fx_w56_t *c_out)
{
    int64_t k = fx_rshift_round64(fx_w56_div(a, FX_W56_PI_2), FX_W56_FRAC);
    int64_t r = fxi_u2s((uint64_t)a - (uint64_t)k * (uint64_t)FX_W56_PI_2);
    int64_t r2 = fx_w56_mul(r, r);
    int64_t s = r;
    int64_t c = FX_W56_ONE;
    int64_t ts = r;
    int64_t tc = FX_W56_ONE;
    int64_t n;
    int quad;

    for (n = 1; n < 30 && (ts != 0 || tc != 0); n++) {
        int64_t ds = (2 * n) * (2 * n + 1); /* sin: r^(2n+1)/(2n+1)! */
        int64_t dc = (2 * n - 1) * (2 * n); /* cos: r^(2n)/(2n)! */
        ts = -fx_w56_mul(ts, r2);
        ts = (ts >= 0 ? ts + ds / 2 : ts - ds / 2) / ds;
        tc = -fx_w56_mul(tc, r2);
        tc = (tc >= 0 ? tc + dc / 2 : tc - dc / 2) / dc;
        s += ts;
        c += tc;
    }
    quad = (int)(((k % 4) + 4) % 4);
    switch (quad) {
    case 0:
        *s_out = s;
        *c_out = c;
        break;
    case 1:
        *s_out = c;
        *c_out = -s;
        break;
    case 2:
        *s_out = -s;
        *c_out = -c;
        break;
    default:
        *s_out = -c;
        *c_out = s;
        break;
    }
}

void fx_w56_sincos(fx_w56_t a, fx_w56_t *s, fx_w56_t *c) { fxi_sincos(a, s, c); }

fx_w56_t fx_w56_sin(fx_w56_t a)
{
    fx_w56_t s;
    fx_w56_t c;
    fxi_sincos(a, &s, &c);
    return s;
}

fx_w56_t fx_w56_cos(fx_w56_t a)
{
    fx_w56_t s;
    fx_w56_t c;
    fxi_sincos(a, &s, &c);
    return c;
}

fx_w56_t fx_w56_tan(fx_w56_t a)
{
    fx_w56_t s;
    fx_w56_t c;
    fxi_sincos(a, &s, &c);
    return fx_w56_div(s, c);
}

/* atan(t), 0 <= t <= 1 (W56): two half-angle reductions, then Taylor. */
static fx_w56_t fxi_atan_unit(fx_w56_t t)
{
    int64_t u = t;
    int64_t u2;
    int64_t pw;
    int64_t sum;
    int64_t n;
    int i;

    for (i = 0; i < 2; i++) { /* atan(u) = 2 atan(u / (1 + sqrt(1 + u^2))) */
        u = fx_w56_div(u, FX_W56_ONE + fx_w56_sqrt(FX_W56_ONE + fx_w56_mul(u, u)));
    }
    u2 = fx_w56_mul(u, u);
    pw = u;
    sum = u;
    for (n = 1; n < 40 && pw != 0; n++) {
        int64_t d = 2 * n + 1;
        int64_t term;
        pw = -fx_w56_mul(pw, u2);
        term = (pw >= 0 ? pw + d / 2 : pw - d / 2) / d;
        sum += term;
    }
    return 4 * sum;
}

fx_w56_t fx_w56_atan2(fx_w56_t y, fx_w56_t x)
{
    uint64_t uy = fxi_mag64(y);
    uint64_t ux = fxi_mag64(x);
    int64_t ang;

    if (ux == 0u && uy == 0u) {
        return 0;
    }
    if (uy <= ux) {
        ang = fxi_atan_unit((int64_t)fxi_udiv56(uy, ux));
    } else {
        ang = FX_W56_PI_2 - fxi_atan_unit((int64_t)fxi_udiv56(ux, uy));
    }
    if (x < 0) {
        ang = FX_W56_PI - ang;
    }
    return y < 0 ? -ang : ang;
}

fx_q30_t fx_sin_q30(fx_q27_t angle) { return fx_w56_to_q(fx_w56_sin(fx_w56_from_q(angle, 27u)), 30u); }

fx_q30_t fx_cos_q30(fx_q27_t angle) { return fx_w56_to_q(fx_w56_cos(fx_w56_from_q(angle, 27u)), 30u); }

fx_q27_t fx_atan2_q27(int32_t y, int32_t x) { return fx_w56_to_q(fx_w56_atan2(y, x), 27u); }
