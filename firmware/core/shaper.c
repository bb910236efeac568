/* shaper.c - input shaper design and application; contract in shaper.h. */
#include "shaper.h"

#include <stddef.h>

#define SHAPER_MASK (SHAPER_HISTORY - 1u)
#define SHAPER_T_ONE ((int64_t)1 << 24) /* one tick in time_q24 */

typedef char shaper_check_pow2[(SHAPER_HISTORY & SHAPER_MASK) == 0u ? 1 : -1];

/* Per-mode sequence before convolution: times in ticks Q24, amplitudes W56. */
typedef struct {
    uint32_t n;
    int64_t t[SHAPER_MAX_N];
    int64_t a[SHAPER_MAX_N];
} shaper_mode_seq_t;

/* W56 of a decimal constant given in units of 1e-9 (the published coefficients have at
 * most five decimals; EI's V-dependent ones, with V = 5 % folded in, nine): an integer
 * constant expression, exact to the nearest W56 LSB. m = q 1e9 + r, r 2^56 / 1e9 split
 * as (r 2^33 / 1e9) 2^23 so that nothing overflows int64. */
#define SHP_E9 INT64_C(1000000000)
#define SHP_FRAC9(r) (((((int64_t)(r) << 33) / SHP_E9) << 23) + \
                      (((((int64_t)(r) << 33) % SHP_E9) << 23) + SHP_E9 / 2) / SHP_E9)
#define SHP_POS9(m) (((int64_t)(m) / SHP_E9) * FX_W56_ONE + SHP_FRAC9((int64_t)(m) % SHP_E9))
#define SHP_W9(m) ((m) < 0 ? -SHP_POS9(-(int64_t)(m)) : SHP_POS9(m))
/* a published coefficient with five decimals (c 1e-5) */
#define SHP_C5(c) SHP_W9((int64_t)(c) * 10000)
/* c0 + c1 V and (c0 + c1 V) V at V = 0.05 for five-decimal c0, c1 (EI fit) */
#define SHP_V(c0, c1) SHP_W9((int64_t)(c0) * 10000 + (int64_t)(c1) * 500)
#define SHP_VV(c0, c1) SHP_W9((int64_t)(c0) * 500 + (int64_t)(c1) * 25)

/* Impulses per mode (0: n, the N-impulse type) and the first refused damping ratio (Q30)
 * of each type. EI and the multi-hump EI fits hold over the damping ranges they were fitted
 * on (Klipper's shaper_defs.py max_damping_ratio: 0.4, 0.3, 0.2), the closed forms below 0.99. */
static const struct {
    uint8_t impulses;
    int32_t zeta_limit_q30;
} shaper_types[SHAPER_TYPE_COUNT] = {
    {0u, SHAPER_ZETA_MAX_Q30}, /* SHAPER_NIMPULSE */
    {3u, SHAPER_ZETA_MAX_Q30}, /* SHAPER_MZV */
    {3u, SHAPER_EI_ZETA_LIMIT_Q30},
    {2u, SHAPER_ZETA_MAX_Q30}, /* SHAPER_ZV */
    {3u, SHAPER_ZETA_MAX_Q30}, /* SHAPER_ZVD */
    {4u, SHAPER_EI2_ZETA_LIMIT_Q30},
    {5u, SHAPER_EI3_ZETA_LIMIT_Q30},
};

bool shaper_type_info(shaper_type_t type, uint32_t *impulses, int32_t *zeta_limit_q30)
{
    if ((unsigned)type >= (unsigned)SHAPER_TYPE_COUNT) {
        return false;
    }
    if (impulses != NULL) {
        *impulses = shaper_types[type].impulses;
    }
    if (zeta_limit_q30 != NULL) {
        *zeta_limit_q30 = shaper_types[type].zeta_limit_q30;
    }
    return true;
}

/* What every type needs of one mode: zeta (W56), 1/sqrt(1 - zeta^2) (W56), half the
 * undamped period fs / (2 f) and half the damped period t_1 = fs / (2 f sqrt(1 - zeta^2))
 * (eqs. 5, 16), both in ticks Q24. */
typedef struct {
    int64_t zeta;
    int64_t inv_d;
    int64_t half_q24;
    int64_t t1_q24;
} shaper_mode_base_t;

static shaper_status_t shaper_mode_base(const shaper_mode_t *m, shaper_type_t type, uint32_t fs_hz,
                                        shaper_mode_base_t *b)
{
    int64_t d;

    if (m->zeta_q30 < 0 || m->zeta_q30 >= shaper_types[type].zeta_limit_q30) {
        return SHAPER_E_ZETA;
    }
    if (m->freq_q16 == 0u || (uint64_t)m->freq_q16 > (uint64_t)fs_hz * 16384u) { /* fs/4 in Q16 */
        return SHAPER_E_FREQ;
    }
    b->zeta = fx_w56_from_q(m->zeta_q30, 30u);
    d = fx_w56_sqrt(FX_W56_ONE - fx_w56_mul(b->zeta, b->zeta)); /* sqrt(1 - zeta^2) >= 0.141 */
    b->inv_d = fx_w56_div(FX_W56_ONE, d);
    /* fs / (2 f) in ticks Q24 = fs * 2^16 * 2^24 / (2 f_q16); fs < 2^17 keeps it < 2^57 */
    b->half_q24 = (int64_t)(((uint64_t)fs_hz << 39) / m->freq_q16);
    if (b->half_q24 > (int64_t)SHAPER_HISTORY * SHAPER_T_ONE) {
        return SHAPER_E_DURATION; /* even half a period exceeds the history */
    }
    b->t1_q24 = fx_w56_mul(b->half_q24, b->inv_d); /* scale-free: base * (1/d) */
    return SHAPER_OK;
}

/* K = exp(-s zeta pi / sqrt(1 - zeta^2)) in W56 (eq. 7; s = 0.75 for MZV) */
static int64_t shaper_k(const shaper_mode_base_t *b, int64_t scale_w56)
{
    return fx_w56_exp(-fx_w56_mul(scale_w56, fx_w56_mul(fx_w56_mul(b->zeta, FX_W56_PI), b->inv_d)));
}

/* N-impulse (eqs. 16-22 with the sign of eqs. 8-9, 18-20): A_j = C(N-1,j) phi^(N-1-j) psi^j,
 * phi = 1/(1+K), psi = K/(1+K): the terms of (phi + psi)^(N-1), each <= 1. */
static void shaper_nimpulse(shaper_mode_seq_t *q, uint32_t n, int64_t t1, int64_t k)
{
    int64_t phi = fx_w56_div(FX_W56_ONE, FX_W56_ONE + k);
    int64_t psi = fx_w56_div(k, FX_W56_ONE + k);
    int64_t binom = 1; /* C(n-1, j) */
    uint32_t j;
    uint32_t i;

    q->n = n;
    for (j = 0; j < n; j++) {
        int64_t p = FX_W56_ONE;
        for (i = 0; i < n - 1u - j; i++) {
            p = fx_w56_mul(p, phi);
        }
        for (i = 0; i < j; i++) {
            p = fx_w56_mul(p, psi);
        }
        q->a[j] = p * binom; /* a term of the binomial expansion of 1: <= 1, no overflow */
        q->t[j] = t1 * (int64_t)j; /* eq. 22 */
        binom = binom * (int64_t)(n - 1u - j) / (int64_t)(j + 1u);
    }
}

/* Normalise amplitudes of a per-mode sequence to sum 1 (W56). */
static void shaper_normalise(shaper_mode_seq_t *q)
{
    int64_t sum = 0;
    uint32_t j;

    for (j = 0; j < q->n; j++) {
        sum += q->a[j];
    }
    for (j = 0; j < q->n; j++) {
        q->a[j] = fx_w56_div(q->a[j], sum);
    }
}

/* c[0] + c[1] z + ... + c[deg] z^deg (Horner, W56) */
static int64_t shaper_poly(const int64_t *c, unsigned deg, int64_t z)
{
    int64_t u = c[deg];
    while (deg-- > 0u) {
        u = fx_w56_mul(u, z) + c[deg];
    }
    return u;
}

/* Damped EI at V = 5 % (Singhose, Seering and Singer's curve fit, as Klipper's
 * shaper_defs.py get_ei_shaper): A = (a1, 1 - a1 - a3, a3) at t = (0, t2, 1) t_d, t_d the
 * damped period,
 *   a1 = (0.24968 + 0.24961 V) + (0.80008 + 1.23328 V) z + (0.49599 + 3.17316 V) z^2
 *   a3 = (0.25149 + 0.21474 V) + (-0.83249 + 1.41498 V) z + (0.85181 - 4.90094 V) z^2
 *   t2 = 0.4999 + (0.46159 + 8.57843 V) V z + (4.26169 - 108.644 V) V z^2
 *               + (1.75601 + 336.989 V) V z^3                       (0 <= z <= 0.4) */
static const int64_t shaper_ei_a1[3] = {SHP_V(24968, 24961), SHP_V(80008, 123328), SHP_V(49599, 317316)};
static const int64_t shaper_ei_a3[3] = {SHP_V(25149, 21474), SHP_V(-83249, 141498), SHP_V(85181, -490094)};
static const int64_t shaper_ei_t2[4] = {SHP_C5(49990), SHP_VV(46159, 857843), SHP_VV(426169, -10864400),
                                        SHP_VV(175601, 33698900)};

/* 2-hump and 3-hump EI at V = 5 % (Singhose, Seering and Singer, "Vibration reduction using
 * multi-hump input shapers", curve fits in z as Klipper's shaper_defs.py): impulse i at
 * t_i(z) undamped periods 1/f with amplitude a_i(z), each a cubic in z; amplitudes are then
 * normalised to sum 1 (the fits sum to 1 only approximately). Coefficients c0..c3. */
static const int64_t shaper_ei2_t[4][4] = {
    {0, 0, 0, 0},
    {SHP_C5(49890), SHP_C5(16270), SHP_C5(-54262), SHP_C5(616180)},
    {SHP_C5(99748), SHP_C5(18382), SHP_C5(-158270), SHP_C5(817120)},
    {SHP_C5(149920), SHP_C5(-9297), SHP_C5(-28338), SHP_C5(185710)}};
static const int64_t shaper_ei2_a[4][4] = {
    {SHP_C5(16054), SHP_C5(76699), SHP_C5(226560), SHP_C5(-122750)},
    {SHP_C5(33911), SHP_C5(45081), SHP_C5(-258080), SHP_C5(173650)},
    {SHP_C5(34089), SHP_C5(-61533), SHP_C5(-68765), SHP_C5(42261)},
    {SHP_C5(15997), SHP_C5(-60246), SHP_C5(100280), SHP_C5(-93145)}};
static const int64_t shaper_ei3_t[5][4] = {
    {0, 0, 0, 0},
    {SHP_C5(49974), SHP_C5(23834), SHP_C5(44559), SHP_C5(1247200)},
    {SHP_C5(99849), SHP_C5(29808), SHP_C5(-236460), SHP_C5(2339900)},
    {SHP_C5(149870), SHP_C5(10306), SHP_C5(-201390), SHP_C5(1703200)},
    {SHP_C5(199960), SHP_C5(-28231), SHP_C5(61536), SHP_C5(540450)}};
static const int64_t shaper_ei3_a[5][4] = {
    {SHP_C5(11275), SHP_C5(76632), SHP_C5(329160), SHP_C5(-144380)},
    {SHP_C5(23698), SHP_C5(61164), SHP_C5(-257850), SHP_C5(485220)},
    {SHP_C5(30008), SHP_C5(-19062), SHP_C5(-214560), SHP_C5(13744)},
    {SHP_C5(23775), SHP_C5(-73297), SHP_C5(46885), SHP_C5(-208650)},
    {SHP_C5(11244), SHP_C5(-45439), SHP_C5(96382), SHP_C5(-146000)}};

/* a fitted sequence of n impulses: t_i = u_i(z) * period (ticks Q24), a_i(z), normalised;
 * refused when a fitted amplitude is not positive (outside the fitted range) */
static shaper_status_t shaper_fitted(shaper_mode_seq_t *q, uint32_t n, const int64_t (*tc)[4],
                                     const int64_t (*ac)[4], int64_t z, int64_t period_q24)
{
    uint32_t i;

    q->n = n;
    for (i = 0; i < n; i++) {
        q->t[i] = fx_w56_mul(shaper_poly(tc[i], 3u, z), period_q24);
        q->a[i] = shaper_poly(ac[i], 3u, z);
        if (q->a[i] <= 0 || (i > 0u && q->t[i] < q->t[i - 1u])) {
            return SHAPER_E_ZETA;
        }
    }
    shaper_normalise(q);
    return SHAPER_OK;
}

static shaper_status_t shaper_design_mode(shaper_mode_seq_t *q, shaper_type_t type, const shaper_mode_t *m,
                                          uint32_t n, uint32_t fs_hz)
{
    shaper_mode_base_t b;
    shaper_status_t st;
    int64_t k;

    if ((unsigned)type >= (unsigned)SHAPER_TYPE_COUNT) {
        return SHAPER_E_TYPE;
    }
    if (type == SHAPER_NIMPULSE && (n < 2u || n > SHAPER_MAX_N)) {
        return SHAPER_E_N;
    }
    st = shaper_mode_base(m, type, fs_hz, &b);
    if (st != SHAPER_OK) {
        return st;
    }
    switch (type) {
    case SHAPER_NIMPULSE:
    case SHAPER_ZV:
    case SHAPER_ZVD:
        /* ZV and ZVD are the N-impulse shapers N = 2 and N = 3 (eqs. 8-9, 18-20) */
        shaper_nimpulse(q, type == SHAPER_NIMPULSE ? n : shaper_types[type].impulses, b.t1_q24,
                        shaper_k(&b, FX_W56_ONE));
        break;
    case SHAPER_MZV:
        /* modified ZV: t = (0, 3/4, 3/2) t_1, A proportional to (1, sqrt(2) K', K'^2),
         * K' = exp(-0.75 zeta pi / sqrt(1 - zeta^2)) */
        k = shaper_k(&b, (FX_W56_ONE / 4) * 3);
        q->n = 3u;
        q->t[0] = 0;
        q->t[1] = (b.t1_q24 * 3 + 2) / 4;
        q->t[2] = (b.t1_q24 * 3 + 1) / 2;
        q->a[0] = FX_W56_ONE;
        q->a[1] = fx_w56_mul(fx_w56_sqrt(2 * FX_W56_ONE), k);
        q->a[2] = fx_w56_mul(k, k);
        shaper_normalise(q);
        break;
    case SHAPER_EI: {
        int64_t a1 = shaper_poly(shaper_ei_a1, 2u, b.zeta);
        int64_t a3 = shaper_poly(shaper_ei_a3, 2u, b.zeta);
        q->n = 3u;
        q->t[0] = 0;
        q->t[1] = fx_w56_mul(shaper_poly(shaper_ei_t2, 3u, b.zeta), 2 * b.t1_q24);
        q->t[2] = 2 * b.t1_q24;
        q->a[0] = a1;
        q->a[1] = FX_W56_ONE - a1 - a3;
        q->a[2] = a3;
        break;
    }
    case SHAPER_EI2:
        return shaper_fitted(q, 4u, shaper_ei2_t, shaper_ei2_a, b.zeta, 2 * b.half_q24);
    case SHAPER_EI3:
        return shaper_fitted(q, 5u, shaper_ei3_t, shaper_ei3_a, b.zeta, 2 * b.half_q24);
    default:
        return SHAPER_E_TYPE;
    }
    return SHAPER_OK;
}

/* Design-time scratch (about 4.4 KB), module-static instead of on the stack so that a
 * parameter write fits the tick path's stack budget; see "Memory" in shaper.h. */
static struct {
    int64_t amp[SHAPER_MAX_IMPULSES]; /* W56, convolution workspace */
    int64_t rem[SHAPER_MAX_IMPULSES]; /* rounding remainders */
    shaper_mode_seq_t q;              /* one mode's sequence */
    shaper_seq_t seq;                 /* candidate sequence (configure, install, check) */
} shaper_scratch;

/* Recompute duration and centroid lag from ticks and amplitudes. */
static void shaper_summarise(shaper_seq_t *seq)
{
    int64_t acc = 0;
    uint32_t i;

    for (i = 0; i < seq->count; i++) {
        acc += (int64_t)seq->amp_q30[i] * (int64_t)seq->tick[i]; /* < 2^30 * 2^12 */
    }
    seq->duration_ticks = seq->tick[seq->count - 1u];
    seq->centroid_q16 = (uint32_t)fx_rshift_round64(acc, 14u); /* Q30 -> Q16 */
}

shaper_status_t shaper_design(shaper_seq_t *out, shaper_type_t type, const shaper_mode_t *modes,
                              uint32_t n_modes, uint32_t n, uint32_t fs_hz)
{
    int64_t *amp = shaper_scratch.amp;
    int64_t *rem = shaper_scratch.rem;
    shaper_mode_seq_t *q = &shaper_scratch.q;
    uint32_t count = 1u;
    uint32_t m;
    uint32_t i;
    uint32_t j;
    int64_t total = 0;
    int64_t sum_w = 0;
    int64_t diff;

    if (fs_hz == 0u || fs_hz > SHAPER_FS_MAX) {
        return SHAPER_E_FS;
    }
    if (n_modes == 0u || n_modes > SHAPER_MAX_MODES || modes == NULL) {
        return SHAPER_E_MODES;
    }
    out->time_q24[0] = 0;
    amp[0] = FX_W56_ONE;
    for (m = 0; m < n_modes; m++) {
        shaper_status_t st = shaper_design_mode(q, type, &modes[m], n, fs_hz);
        if (st != SHAPER_OK) {
            return st;
        }
        if ((uint64_t)count * q->n > SHAPER_MAX_IMPULSES) {
            return SHAPER_E_IMPULSES;
        }
        total += q->t[q->n - 1u];
        if (total > (int64_t)SHAPER_MAX_DURATION * SHAPER_T_ONE + SHAPER_T_ONE / 2 - 1) {
            return SHAPER_E_DURATION; /* would round to more than the maximum */
        }
        /* eq. 23, in place, from the last entry down: slot i*n+j >= i is free once read */
        for (i = count; i-- > 0u;) {
            int64_t ti = out->time_q24[i];
            int64_t ai = amp[i];
            for (j = q->n; j-- > 0u;) {
                out->time_q24[i * q->n + j] = ti + q->t[j];
                amp[i * q->n + j] = fx_w56_mul(ai, q->a[j]);
            }
        }
        count *= q->n;
    }
    /* order by design time (insertion sort, stable) */
    for (i = 1u; i < count; i++) {
        int64_t t = out->time_q24[i];
        int64_t a = amp[i];
        j = i;
        while (j > 0u && out->time_q24[j - 1u] > t) {
            out->time_q24[j] = out->time_q24[j - 1u];
            amp[j] = amp[j - 1u];
            j--;
        }
        out->time_q24[j] = t;
        amp[j] = a;
    }
    out->count = count;
    for (i = 0; i < count; i++) {
        out->tick[i] = (uint32_t)fx_rshift_round64(out->time_q24[i], 24u); /* nearest tick */
        sum_w += amp[i];
    }
    /* Q30 amplitudes summing to exactly 2^30: round, then largest remainder */
    diff = (int64_t)1 << 30;
    for (i = 0; i < count; i++) {
        int64_t e = fx_w56_div(amp[i], sum_w);
        int64_t r = fx_rshift_round64(e, 26u);
        rem[i] = e - r * ((int64_t)1 << 26);
        out->amp_q30[i] = (int32_t)r;
        diff -= r;
    }
    while (diff != 0) {
        uint32_t best = count;
        for (i = 0u; i < count; i++) {
            if (diff < 0 && out->amp_q30[i] == 0) {
                continue; /* never below zero */
            }
            if (best == count || (diff > 0 ? rem[i] > rem[best] : rem[i] < rem[best])) {
                best = i;
            }
        }
        if (best == count) {
            break; /* unreachable: the rounded amplitudes exceed 2^30 only if some are > 0 */
        }
        if (diff > 0) {
            out->amp_q30[best] += 1;
            rem[best] -= (int64_t)1 << 26;
            diff--;
        } else {
            out->amp_q30[best] -= 1;
            rem[best] += (int64_t)1 << 26;
            diff++;
        }
    }
    shaper_summarise(out);
    return SHAPER_OK;
}

void shaper_reset(shaper_t *s, int32_t value)
{
    s->fill = value;
    s->valid = 0u;
    s->head = 0u;
}

void shaper_init(shaper_t *s, int32_t initial)
{
    s->seq.count = 1u;
    s->seq.tick[0] = 0u;
    s->seq.amp_q30[0] = FX_ONE(30);
    s->seq.time_q24[0] = 0;
    shaper_summarise(&s->seq);
    shaper_reset(s, initial);
}

static void shaper_copy(shaper_seq_t *dst, const shaper_seq_t *src)
{
    uint32_t i;
    dst->count = src->count;
    for (i = 0; i < src->count; i++) {
        dst->tick[i] = src->tick[i];
        dst->amp_q30[i] = src->amp_q30[i];
        dst->time_q24[i] = src->time_q24[i];
    }
    dst->duration_ticks = src->duration_ticks;
    dst->centroid_q16 = src->centroid_q16;
}

shaper_status_t shaper_configure(shaper_t *s, shaper_type_t type, const shaper_mode_t *modes,
                                 uint32_t n_modes, uint32_t n, uint32_t fs_hz)
{
    shaper_status_t st = shaper_design(&shaper_scratch.seq, type, modes, n_modes, n, fs_hz);
    if (st == SHAPER_OK) {
        shaper_copy(&s->seq, &shaper_scratch.seq);
    }
    return st;
}

shaper_status_t shaper_check(shaper_type_t type, const shaper_mode_t *modes, uint32_t n_modes, uint32_t n,
                             uint32_t fs_hz)
{
    return shaper_design(&shaper_scratch.seq, type, modes, n_modes, n, fs_hz);
}

shaper_status_t shaper_install(shaper_t *s, const shaper_seq_t *seq)
{
    shaper_seq_t *tmp = &shaper_scratch.seq;
    int64_t sum = 0;
    uint32_t i;

    if (seq->count == 0u || seq->count > SHAPER_MAX_IMPULSES || seq->tick[0] != 0u) {
        return SHAPER_E_SEQUENCE;
    }
    for (i = 0; i < seq->count; i++) {
        if (seq->amp_q30[i] < 0 || (i > 0u && seq->tick[i] < seq->tick[i - 1u])) {
            return SHAPER_E_SEQUENCE;
        }
        sum += seq->amp_q30[i];
    }
    if (sum != ((int64_t)1 << 30)) {
        return SHAPER_E_SEQUENCE;
    }
    if (seq->tick[seq->count - 1u] > SHAPER_MAX_DURATION) {
        return SHAPER_E_DURATION;
    }
    shaper_copy(tmp, seq);
    shaper_summarise(tmp);
    shaper_copy(&s->seq, tmp);
    return SHAPER_OK;
}

int32_t shaper_step(shaper_t *s, int32_t r)
{
    int64_t acc = 0;
    uint32_t i;

    s->hist[s->head] = r;
    if (s->valid < SHAPER_HISTORY) {
        s->valid++; /* lags < valid were written since the last reset */
    }
    for (i = 0; i < s->seq.count; i++) {
        uint32_t lag = s->seq.tick[i];
        int32_t x = lag < s->valid ? s->hist[(s->head - lag) & SHAPER_MASK] : s->fill;
        acc += (int64_t)s->seq.amp_q30[i] * x;
    }
    s->head = (s->head + 1u) & SHAPER_MASK;
    return fx_rshift_round_sat(acc, 30u);
}

uint32_t shaper_duration_ticks(const shaper_t *s) { return s->seq.duration_ticks; }

uint32_t shaper_centroid_q16(const shaper_t *s) { return s->seq.centroid_q16; }
