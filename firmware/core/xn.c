/* xn.c - extended-range numbers; contract in xn.h. */
#include "xn.h"

#include "fx.h"

#include <stddef.h>

#include <limits.h>

#define XN_MHI ((int64_t)1 << 30)
#define XN_MLO ((int64_t)1 << 29)

static uint64_t xn_mag(int64_t v) { return v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v; }

static int16_t xn_exp_clamp(int32_t e)
{
    if (e > INT16_MAX) {
        return INT16_MAX;
    }
    if (e < INT16_MIN) {
        return INT16_MIN;
    }
    return (int16_t)e;
}

/* v * 2^e normalised; |v| < 2^62. */
static xn_t xn_norm(int64_t v, int32_t e)
{
    xn_t r;
    if (v == 0) {
        r.m = 0;
        r.e = 0;
        return r;
    }
    uint64_t mag = xn_mag(v);
    int s = 0;
    while ((mag >> s) >= (uint64_t)XN_MHI) {
        s++;
    }
    if (s > 0) {
        v = fx_rshift_round64(v, (unsigned)s);
        e += s;
        if (xn_mag(v) >= (uint64_t)XN_MHI) { /* rounding carried into a new bit */
            v = fx_rshift_round64(v, 1u);
            e += 1;
        }
    } else {
        while (xn_mag(v) < (uint64_t)XN_MLO) {
            v *= 2;
            e -= 1;
        }
    }
    r.m = (int32_t)v;
    r.e = xn_exp_clamp(e);
    return r;
}

xn_t xn_zero(void) { return xn_norm(0, 0); }
xn_t xn_one(void) { return xn_norm(1, 0); }

xn_t xn_from_q(int32_t x, unsigned q)
{
    if (q > 62u) {
        q = 62u;
    }
    return xn_norm(x, -(int32_t)q);
}

xn_t xn_ratio(int64_t n, int64_t d)
{
    if (d == 0) {
        return xn_zero();
    }
    /* split into two normalised numbers so 64-bit inputs lose nothing important */
    int32_t en = 0, ed = 0;
    while (xn_mag(n) >= ((uint64_t)1 << 61)) {
        n /= 2;
        en++;
    }
    while (xn_mag(d) >= ((uint64_t)1 << 61)) {
        d /= 2;
        ed++;
    }
    return xn_div(xn_norm(n, en), xn_norm(d, ed));
}

xn_t xn_neg(xn_t a)
{
    a.m = -a.m;
    return a;
}

xn_t xn_add(xn_t a, xn_t b)
{
    if (a.m == 0) {
        return b;
    }
    if (b.m == 0) {
        return a;
    }
    int32_t emax = a.e > b.e ? a.e : b.e;
    int32_t eb = emax - 31; /* common exponent: mantissas scaled to < 2^61 */
    int64_t va, vb;
    int32_t da = a.e - eb, db = b.e - eb;
    va = da >= 0 ? (int64_t)a.m * ((int64_t)1 << da) : (-da > 62 ? 0 : fx_rshift_round64(a.m, (unsigned)(-da)));
    vb = db >= 0 ? (int64_t)b.m * ((int64_t)1 << db) : (-db > 62 ? 0 : fx_rshift_round64(b.m, (unsigned)(-db)));
    return xn_norm(va + vb, eb);
}

xn_t xn_sub(xn_t a, xn_t b) { return xn_add(a, xn_neg(b)); }

xn_t xn_mul(xn_t a, xn_t b)
{
    if (a.m == 0 || b.m == 0) {
        return xn_zero();
    }
    return xn_norm((int64_t)a.m * b.m, (int32_t)a.e + b.e);
}

xn_t xn_div(xn_t a, xn_t b)
{
    if (b.m == 0 || a.m == 0) {
        return xn_zero();
    }
    int64_t num = (int64_t)a.m * ((int64_t)1 << 32);
    int64_t q = num / b.m;
    return xn_norm(q, (int32_t)a.e - 32 - b.e);
}

int xn_sign(xn_t a) { return a.m > 0 ? 1 : (a.m < 0 ? -1 : 0); }
int xn_cmp(xn_t a, xn_t b) { return xn_sign(xn_sub(a, b)); }
bool xn_is_zero(xn_t a) { return a.m == 0; }

int32_t xn_to_q(xn_t a, unsigned q, bool *sat)
{
    bool s = false;
    int32_t r;
    int32_t sh = (int32_t)a.e + (int32_t)q; /* value in Q q = m * 2^sh */
    if (a.m == 0) {
        r = 0;
    } else if (sh >= 0) {
        if (sh > 2) {
            s = true;
            r = a.m > 0 ? INT32_MAX : INT32_MIN;
        } else {
            int64_t v = (int64_t)a.m * ((int64_t)1 << sh);
            r = fx_sat32(v);
            s = (int64_t)r != v;
        }
    } else {
        r = (-sh > 62) ? 0 : fx_rshift_round_sat(a.m, (unsigned)(-sh));
    }
    if (sat != NULL) {
        *sat = s;
    }
    return r;
}

/* external definitions of the inline per-tick multiplies of xn.h (C99 6.7.4) */
extern inline int64_t xn_apply64(xn_t c, int32_t x, unsigned qx, unsigned qout);
extern inline int32_t xn_apply(xn_t c, int32_t x, unsigned qx, unsigned qout);
