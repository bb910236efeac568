/* shaper.c - input shaper design and application; contract in shaper.h. */
#include "shaper.h"

#include <stddef.h>

#define SHAPER_MASK (SHAPER_HISTORY - 1u)
#define SHAPER_T_ONE ((int64_t)1 << 24) /* one tick in time_q24 */

typedef char shaper_check_pow2[(SHAPER_HISTORY & SHAPER_MASK) == 0u ? 1 : -1];


/* W56 of a decimal constant given in units of 1e-9 (the published coefficients have at
 * most five decimals; EI's V-dependent ones, with V = 5 % folded in, nine): an integer
 * constant expression, exact to the nearest W56 LSB. m = q 1e9 + r, r 2^56 / 1e9 split
 * as (r 2^33 / 1e9) 2^23 so that nothing overflows int64. */
#define SHP_E9 INT64_C(1000000000)
#define SHP_2_33 (INT64_C(1) << 33)
#define SHP_2_23 (INT64_C(1) << 23)
/* multiplications, not shifts: SHP_W9 expands both signs' branches, and a shift of the
 * (unused) negative one is undefined even where it is never evaluated (clang warns) */
#define SHP_FRAC9(r) ((((int64_t)(r) * SHP_2_33) / SHP_E9) * SHP_2_23 + \
                      ((((int64_t)(r) * SHP_2_33) % SHP_E9) * SHP_2_23 + SHP_E9 / 2) / SHP_E9)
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

/* sqrt(2) in W56, rounded to nearest (MZV) */
#define SHP_SQRT2 INT64_C(101904826760412362)

/* ---------------------------------------------------------------- the design job
 * shaper_design's computation as a sequence of steps (phases below); one step is at most one
 * W56 division (or a bounded number of multiplies, compares and moves of the same order), so
 * that shaper_job_run(job, k) costs about k divisions. The sqrt and exp of each mode are the
 * Newton iteration and Taylor series of fx_w56_sqrt and fx_w56_exp, one iteration (four
 * terms) per step. */
enum {
    J_MODE, J_SQRT, J_INV, J_EXP0, J_EXPT, J_SHAPE, J_PSI, J_NIMP, J_EI, J_FIT, J_NSUM, J_NORM, J_CONV,
    J_SORT, J_TICKS, J_Q30, J_LRR, J_DONE
};

static void job_fail(shaper_job_t *jb, shaper_status_t st)
{
    jb->status = (int32_t)st;
    jb->phase = J_DONE;
}

/* per-type amplitude/time shape once K (or the fit) is known: next phase */
static void job_after_k(shaper_job_t *jb)
{
    shaper_type_t t = (shaper_type_t)jb->type;
    if (t == SHAPER_MZV) {
        jb->qn = 3u;
        jb->qt[0] = 0;
        jb->qt[1] = (jb->t1_q24 * 3 + 2) / 4;
        jb->qt[2] = (jb->t1_q24 * 3 + 1) / 2;
        jb->qa[0] = FX_W56_ONE;
        jb->qa[1] = fx_w56_mul(SHP_SQRT2, jb->k);
        jb->qa[2] = fx_w56_mul(jb->k, jb->k);
        jb->phase = J_NSUM;
    } else {
        jb->phase = J_SHAPE; /* N-impulse family */
    }
}

/* J_MODE: validate mode m and compute what every type needs (zeta, half period), start sqrt */
static void job_mode(shaper_job_t *jb)
{
    const shaper_mode_t *m = &jb->modes[jb->m];
    shaper_type_t t = (shaper_type_t)jb->type;
    uint64_t ua;
    int e = 0;

    if (m->zeta_q30 < 0 || m->zeta_q30 >= shaper_types[t].zeta_limit_q30) {
        job_fail(jb, SHAPER_E_ZETA);
        return;
    }
    if (m->freq_q16 == 0u || (uint64_t)m->freq_q16 > (uint64_t)jb->fs_hz * 16384u) { /* fs/4 in Q16 */
        job_fail(jb, SHAPER_E_FREQ);
        return;
    }
    jb->zeta = fx_w56_from_q(m->zeta_q30, 30u);
    /* fs / (2 f) in ticks Q24 = fs * 2^16 * 2^24 / (2 f_q16); fs < 2^17 keeps it < 2^57 */
    jb->half_q24 = (int64_t)(((uint64_t)jb->fs_hz << 39) / m->freq_q16);
    if (jb->half_q24 > (int64_t)SHAPER_HISTORY * SHAPER_T_ONE) {
        job_fail(jb, SHAPER_E_DURATION); /* even half a period exceeds the history */
        return;
    }
    /* sqrt(1 - zeta^2) >= 0.141: Newton from above, as fx_w56_sqrt */
    jb->x = FX_W56_ONE - fx_w56_mul(jb->zeta, jb->zeta);
    ua = (uint64_t)jb->x;
    while ((ua >> e) > 1u) {
        e++;
    }
    jb->y = (int64_t)((uint64_t)1 << ((e + 57) / 2 + 1));
    jb->i = 0u;
    jb->phase = J_SQRT;
}

/* J_SQRT: one Newton iteration y <- (y + x / y) / 2, down to the fixed point */
static void job_sqrt(shaper_job_t *jb)
{
    int64_t ynew = (int64_t)(((uint64_t)jb->y + (uint64_t)fx_w56_div(jb->x, jb->y)) >> 1);
    if (ynew >= jb->y || ++jb->i >= 80u) {
        jb->phase = J_INV; /* jb->y = sqrt(1 - zeta^2) */
    } else {
        jb->y = ynew;
    }
}

/* J_INV: 1/d and t_1 (eqs. 5, 16); exp argument of K (eq. 7, x 0.75 for MZV) */
static void job_inv(shaper_job_t *jb)
{
    shaper_type_t t = (shaper_type_t)jb->type;
    jb->inv_d = fx_w56_div(FX_W56_ONE, jb->y);
    jb->t1_q24 = fx_w56_mul(jb->half_q24, jb->inv_d); /* scale-free: base * (1/d) */
    if (t == SHAPER_EI) {
        jb->phase = J_EI;
    } else if (t == SHAPER_EI2 || t == SHAPER_EI3) {
        jb->i = 0u;
        jb->qn = shaper_types[t].impulses;
        jb->phase = J_FIT;
    } else {
        int64_t scale = t == SHAPER_MZV ? (FX_W56_ONE / 4) * 3 : FX_W56_ONE;
        jb->e_r = -fx_w56_mul(scale, fx_w56_mul(fx_w56_mul(jb->zeta, FX_W56_PI), jb->inv_d));
        jb->phase = J_EXP0;
    }
}

/* J_EXP0: exp(a) = 2^k exp(a - k ln 2), |a - k ln2| <= ln2 / 2 (as fx_w56_exp; a <= 0 here) */
static void job_exp0(shaper_job_t *jb)
{
    int64_t a = jb->e_r;
    if (a < -(INT64_C(41) << 56)) {
        jb->k = 0;
        job_after_k(jb);
        return;
    }
    jb->e_k = (int32_t)fx_rshift_round64(fx_w56_div(a, FX_W56_LN2), FX_W56_FRAC);
    jb->e_r = a - (int64_t)jb->e_k * FX_W56_LN2;
    jb->e_sum = FX_W56_ONE;
    jb->e_term = FX_W56_ONE;
    jb->e_n = 1u;
    jb->phase = J_EXPT;
}

/* J_EXPT: four Taylor terms of exp(r) per step; then K = 2^k sum */
static void job_expt(shaper_job_t *jb)
{
    uint32_t t;
    for (t = 0; t < 4u && jb->e_n < 40u && jb->e_term != 0; t++, jb->e_n++) {
        int64_t n = (int64_t)jb->e_n;
        jb->e_term = fx_w56_mul(jb->e_term, jb->e_r);
        jb->e_term = (jb->e_term >= 0 ? jb->e_term + n / 2 : jb->e_term - n / 2) / n;
        jb->e_sum += jb->e_term;
    }
    if (jb->e_n < 40u && jb->e_term != 0) {
        return;
    }
    if (jb->e_k >= 0) {
        uint64_t m = (uint64_t)jb->e_sum << jb->e_k; /* k <= 0 for a <= 0: k = 0 */
        jb->k = m > (uint64_t)INT64_MAX ? INT64_MAX : (int64_t)m;
    } else {
        jb->k = fx_rshift_round64(jb->e_sum, (unsigned)(-jb->e_k));
    }
    job_after_k(jb);
}

/* J_SHAPE, J_PSI, J_NIMP: N-impulse (eqs. 16-22 with the sign of eqs. 8-9, 18-20):
 * A_j = C(N-1,j) phi^(N-1-j) psi^j, phi = 1/(1+K), psi = K/(1+K): the terms of
 * (phi + psi)^(N-1), each <= 1; ZV, ZVD are N = 2, 3 */
static void job_shape(shaper_job_t *jb)
{
    shaper_type_t t = (shaper_type_t)jb->type;
    jb->qn = t == SHAPER_NIMPULSE ? jb->n : shaper_types[t].impulses;
    jb->e_sum = fx_w56_div(FX_W56_ONE, FX_W56_ONE + jb->k); /* phi */
    jb->phase = J_PSI;
}

static void job_psi(shaper_job_t *jb)
{
    jb->e_term = fx_w56_div(jb->k, FX_W56_ONE + jb->k); /* psi */
    jb->binom = 1;
    jb->i = 0u;
    jb->phase = J_NIMP;
}

static void job_nimp(shaper_job_t *jb)
{
    uint32_t n = jb->qn;
    uint32_t j = jb->i;
    uint32_t i;
    int64_t p = FX_W56_ONE;
    for (i = 0; i < n - 1u - j; i++) {
        p = fx_w56_mul(p, jb->e_sum);
    }
    for (i = 0; i < j; i++) {
        p = fx_w56_mul(p, jb->e_term);
    }
    jb->qa[j] = p * jb->binom; /* a term of the binomial expansion of 1: <= 1, no overflow */
    jb->qt[j] = jb->t1_q24 * (int64_t)j; /* eq. 22 */
    jb->binom = jb->binom * (int64_t)(n - 1u - j) / (int64_t)(j + 1u);
    if (++jb->i >= n) {
        jb->i = 0u;
        jb->phase = J_CONV;
    }
}

/* J_EI: the damped EI fit (amplitudes sum to 1 by construction: a2 = 1 - a1 - a3) */
static void job_ei(shaper_job_t *jb)
{
    int64_t a1 = shaper_poly(shaper_ei_a1, 2u, jb->zeta);
    int64_t a3 = shaper_poly(shaper_ei_a3, 2u, jb->zeta);
    jb->qn = 3u;
    jb->qt[0] = 0;
    jb->qt[1] = fx_w56_mul(shaper_poly(shaper_ei_t2, 3u, jb->zeta), 2 * jb->t1_q24);
    jb->qt[2] = 2 * jb->t1_q24;
    jb->qa[0] = a1;
    jb->qa[1] = FX_W56_ONE - a1 - a3;
    jb->qa[2] = a3;
    jb->i = 0u;
    jb->phase = J_CONV;
}

/* J_FIT: impulse i of the 2-hump / 3-hump fit: t_i(z) undamped periods, a_i(z); refused when a
 * fitted amplitude is not positive or the times not increasing (outside the fitted range) */
static void job_fit(shaper_job_t *jb)
{
    bool two = jb->type == (uint8_t)SHAPER_EI2;
    const int64_t *tc = two ? shaper_ei2_t[jb->i] : shaper_ei3_t[jb->i];
    const int64_t *ac = two ? shaper_ei2_a[jb->i] : shaper_ei3_a[jb->i];
    uint32_t i = jb->i;
    jb->qt[i] = fx_w56_mul(shaper_poly(tc, 3u, jb->zeta), 2 * jb->half_q24);
    jb->qa[i] = shaper_poly(ac, 3u, jb->zeta);
    if (jb->qa[i] <= 0 || (i > 0u && jb->qt[i] < jb->qt[i - 1u])) {
        job_fail(jb, SHAPER_E_ZETA);
        return;
    }
    if (++jb->i >= jb->qn) {
        jb->phase = J_NSUM;
    }
}

/* J_NSUM, J_NORM: normalise one mode's amplitudes to sum 1, one division per step */
static void job_nsum(shaper_job_t *jb)
{
    uint32_t j;
    jb->e_sum = 0;
    for (j = 0; j < jb->qn; j++) {
        jb->e_sum += jb->qa[j];
    }
    jb->i = 0u;
    jb->phase = J_NORM;
}

static void job_norm(shaper_job_t *jb)
{
    jb->qa[jb->i] = fx_w56_div(jb->qa[jb->i], jb->e_sum);
    if (++jb->i >= jb->qn) {
        jb->i = 0u;
        jb->phase = J_CONV;
    }
}

/* J_CONV: eq. 23, this mode's sequence convolved into the running one in place, from the last
 * entry down (slot i*n+j >= i is free once read); at most 16 products per step */
static void job_conv(shaper_job_t *jb)
{
    uint32_t n = jb->qn;
    uint32_t done = 0u;
    if (jb->i == 0u) { /* first step of this mode */
        if ((uint64_t)jb->count * n > SHAPER_MAX_IMPULSES) {
            job_fail(jb, SHAPER_E_IMPULSES);
            return;
        }
        jb->total += jb->qt[n - 1u];
        if (jb->total > (int64_t)SHAPER_MAX_DURATION * SHAPER_T_ONE + SHAPER_T_ONE / 2 - 1) {
            job_fail(jb, SHAPER_E_DURATION); /* would round to more than the maximum */
            return;
        }
        jb->i = jb->count; /* entries still to spread, counted down */
    }
    while (jb->i > 0u && (done == 0u || done + n <= 16u)) {
        uint32_t i = --jb->i;
        int64_t ti = jb->out.time_q24[i];
        int64_t ai = jb->amp[i];
        uint32_t j;
        for (j = n; j-- > 0u;) {
            jb->out.time_q24[i * n + j] = ti + jb->qt[j];
            jb->amp[i * n + j] = fx_w56_mul(ai, jb->qa[j]);
        }
        done += n;
    }
    if (jb->i == 0u) {
        jb->count *= n;
        if (++jb->m < jb->n_modes) {
            jb->phase = J_MODE;
        } else {
            jb->i = 1u;
            jb->phase = J_SORT;
        }
    }
}

/* J_SORT: order by design time (insertion sort, stable), one insertion per step */
static void job_sort(shaper_job_t *jb)
{
    if (jb->i < jb->count) {
        uint32_t i = jb->i;
        int64_t t = jb->out.time_q24[i];
        int64_t a = jb->amp[i];
        uint32_t j = i;
        while (j > 0u && jb->out.time_q24[j - 1u] > t) {
            jb->out.time_q24[j] = jb->out.time_q24[j - 1u];
            jb->amp[j] = jb->amp[j - 1u];
            j--;
        }
        jb->out.time_q24[j] = t;
        jb->amp[j] = a;
        jb->i++;
    }
    if (jb->i >= jb->count) {
        jb->phase = J_TICKS;
    }
}

/* J_TICKS: nearest ticks (section 4.3: error bound dt/2) and the amplitude sum */
static void job_ticks(shaper_job_t *jb)
{
    uint32_t i;
    jb->out.count = jb->count;
    jb->sum_w = 0;
    for (i = 0; i < jb->count; i++) {
        jb->out.tick[i] = (uint32_t)fx_rshift_round64(jb->out.time_q24[i], 24u);
        jb->sum_w += jb->amp[i];
    }
    jb->diff = (int64_t)1 << 30;
    jb->i = 0u;
    jb->phase = J_Q30;
}

/* J_Q30: one amplitude normalised and rounded to Q30 per step (remainder kept) */
static void job_q30(shaper_job_t *jb)
{
    uint32_t i = jb->i;
    int64_t e = fx_w56_div(jb->amp[i], jb->sum_w);
    int64_t r = fx_rshift_round64(e, 26u);
    jb->rem[i] = e - r * ((int64_t)1 << 26);
    jb->out.amp_q30[i] = (int32_t)r;
    jb->diff -= r;
    if (++jb->i >= jb->count) {
        jb->phase = J_LRR;
    }
}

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

/* J_LRR: Q30 amplitudes summing to exactly 2^30, largest remainder, one unit per step */
static void job_lrr(shaper_job_t *jb)
{
    uint32_t count = jb->count;
    uint32_t best = count;
    uint32_t i;
    if (jb->diff != 0) {
        for (i = 0u; i < count; i++) {
            if (jb->diff < 0 && jb->out.amp_q30[i] == 0) {
                continue; /* never below zero */
            }
            if (best == count || (jb->diff > 0 ? jb->rem[i] > jb->rem[best] : jb->rem[i] < jb->rem[best])) {
                best = i;
            }
        }
        if (best == count) {
            jb->diff = 0; /* unreachable: the rounded amplitudes exceed 2^30 only if some are > 0 */
        } else if (jb->diff > 0) {
            jb->out.amp_q30[best] += 1;
            jb->rem[best] -= (int64_t)1 << 26;
            jb->diff--;
        } else {
            jb->out.amp_q30[best] -= 1;
            jb->rem[best] += (int64_t)1 << 26;
            jb->diff++;
        }
    }
    if (jb->diff == 0) {
        shaper_summarise(&jb->out);
        jb->status = (int32_t)SHAPER_OK;
        jb->phase = J_DONE;
    }
}

void shaper_job_start(shaper_job_t *jb, shaper_type_t type, const shaper_mode_t *modes, uint32_t n_modes,
                      uint32_t n, uint32_t fs_hz)
{
    uint32_t m;
    jb->steps = 0u;
    jb->status = (int32_t)SHAPER_BUSY;
    jb->phase = J_MODE;
    jb->type = (uint8_t)type;
    jb->n = (uint8_t)(n > 255u ? 255u : n);
    jb->n_modes = (uint8_t)(n_modes <= SHAPER_MAX_MODES ? n_modes : 0u);
    jb->fs_hz = fs_hz;
    jb->m = 0u;
    jb->i = 0u;
    jb->count = 1u;
    jb->total = 0;
    jb->out.time_q24[0] = 0;
    jb->amp[0] = FX_W56_ONE;
    if (fs_hz == 0u || fs_hz > SHAPER_FS_MAX) {
        job_fail(jb, SHAPER_E_FS);
        return;
    }
    if (n_modes == 0u || n_modes > SHAPER_MAX_MODES || modes == NULL) {
        job_fail(jb, SHAPER_E_MODES);
        return;
    }
    if ((unsigned)type >= (unsigned)SHAPER_TYPE_COUNT) {
        job_fail(jb, SHAPER_E_TYPE);
        return;
    }
    if (type == SHAPER_NIMPULSE && (n < 2u || n > SHAPER_MAX_N)) {
        job_fail(jb, SHAPER_E_N);
        return;
    }
    for (m = 0; m < n_modes; m++) {
        jb->modes[m] = modes[m];
    }
}

shaper_status_t shaper_job_run(shaper_job_t *jb, uint32_t steps)
{
    while (steps > 0u && jb->phase != J_DONE) {
        steps--;
        jb->steps++;
        switch (jb->phase) {
        case J_MODE: job_mode(jb); break;
        case J_SQRT: job_sqrt(jb); break;
        case J_INV: job_inv(jb); break;
        case J_EXP0: job_exp0(jb); break;
        case J_EXPT: job_expt(jb); break;
        case J_SHAPE: job_shape(jb); break;
        case J_PSI: job_psi(jb); break;
        case J_NIMP: job_nimp(jb); break;
        case J_EI: job_ei(jb); break;
        case J_FIT: job_fit(jb); break;
        case J_NSUM: job_nsum(jb); break;
        case J_NORM: job_norm(jb); break;
        case J_CONV: job_conv(jb); break;
        case J_SORT: job_sort(jb); break;
        case J_TICKS: job_ticks(jb); break;
        case J_Q30: job_q30(jb); break;
        case J_LRR: job_lrr(jb); break;
        default: job_fail(jb, SHAPER_E_TYPE); break;
        }
    }
    return (shaper_status_t)jb->status;
}

const shaper_seq_t *shaper_job_seq(const shaper_job_t *jb)
{
    return jb->status == (int32_t)SHAPER_OK ? &jb->out : NULL;
}

uint32_t shaper_job_steps(const shaper_job_t *jb) { return jb->steps; }

/* Design-time scratch, module-static instead of on the stack so that a parameter write fits
 * the tick path's stack budget; see "Memory" in shaper.h. */
static struct {
    shaper_job_t job; /* the job of shaper_design, shaper_configure and shaper_check: its
                         output is the candidate sequence (no copy of its own: RAM) */
} shaper_scratch;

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

/* the design run to completion in the scratch job; its sequence is shaper_scratch.job.out */
static shaper_status_t shaper_design_scratch(shaper_type_t type, const shaper_mode_t *modes, uint32_t n_modes,
                                             uint32_t n, uint32_t fs_hz)
{
    shaper_job_t *jb = &shaper_scratch.job;
    shaper_job_start(jb, type, modes, n_modes, n, fs_hz);
    return shaper_job_run(jb, UINT32_MAX);
}

shaper_status_t shaper_design(shaper_seq_t *out, shaper_type_t type, const shaper_mode_t *modes,
                              uint32_t n_modes, uint32_t n, uint32_t fs_hz)
{
    shaper_status_t st = shaper_design_scratch(type, modes, n_modes, n, fs_hz);
    if (st == SHAPER_OK) {
        shaper_copy(out, &shaper_scratch.job.out);
    }
    return st;
}

/* ---------------------------------------------------------------- application */

void shaper_reset(shaper_t *s, int32_t value)
{
    s->fill = value;
    s->valid = 0u;
    s->head = 0u;
    s->pushed = 0u;
    s->still = SHAPER_HISTORY; /* every entry reads as value */
    s->last = value;
    s->offset = 0;
    s->cur_bounded = false;
    s->cur_base = 0;
    s->cur_from = 0u;
    s->n_parts = 0u;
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

shaper_status_t shaper_configure(shaper_t *s, shaper_type_t type, const shaper_mode_t *modes,
                                 uint32_t n_modes, uint32_t n, uint32_t fs_hz)
{
    shaper_status_t st = shaper_design_scratch(type, modes, n_modes, n, fs_hz);
    if (st == SHAPER_OK) {
        shaper_copy(&s->seq, &shaper_scratch.job.out);
    }
    return st;
}

shaper_status_t shaper_check(shaper_type_t type, const shaper_mode_t *modes, uint32_t n_modes, uint32_t n,
                             uint32_t fs_hz)
{
    return shaper_design_scratch(type, modes, n_modes, n, fs_hz);
}

static shaper_status_t shaper_seq_ok(const shaper_seq_t *seq)
{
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
    return SHAPER_OK;
}

shaper_status_t shaper_install(shaper_t *s, const shaper_seq_t *seq)
{
    shaper_status_t st = shaper_seq_ok(seq);
    if (st != SHAPER_OK) {
        return st;
    }
    if (seq != &s->seq) {
        shaper_copy(&s->seq, seq);   /* checked above: it cannot fail from here */
    }
    shaper_summarise(&s->seq);
    return SHAPER_OK;
}

/* the reference pushed as sample index k (k < s->pushed); entries older than the history or
 * than the last reset read as fill */
static int32_t shaper_sample(const shaper_t *s, uint32_t k)
{
    uint32_t age = s->pushed - 1u - k; /* 0 = newest */
    return age < s->valid ? s->hist[k & SHAPER_MASK] : s->fill;
}

shaper_status_t shaper_switch(shaper_t *s, const shaper_seq_t *seq)
{
    shaper_status_t st = shaper_seq_ok(seq);
    uint32_t i;
    if (st != SHAPER_OK) {
        return st;
    }
    /* the current sequence's contribution once its segment ends at the newest sample */
    int32_t top = s->last - s->cur_base;
    if (s->still < s->seq.duration_ticks) {
        /* still shaping increments: it goes on as a part of its own, bounded above */
        shaper_part_t *p;
        if (s->n_parts >= SHAPER_MAX_PARTS || s->seq.count > SHAPER_PART_MAX_IMPULSES) {
            return SHAPER_E_BUSY;
        }
        p = &s->part[s->n_parts++];
        p->count = s->seq.count;
        for (i = 0; i < s->seq.count; i++) {
            p->tick[i] = s->seq.tick[i];
            p->amp_q30[i] = s->seq.amp_q30[i];
        }
        p->duration_ticks = s->seq.duration_ticks;
        p->bounded = s->cur_bounded;
        p->from = s->cur_from;
        p->hi = s->pushed - 1u;
        p->base = s->cur_base;
        p->top = top;
    } else {
        /* at rest over its whole span: its contribution is the constant top from now on */
        s->offset += top;
    }
    shaper_copy(&s->seq, seq);
    shaper_summarise(&s->seq);
    s->cur_bounded = true;
    s->cur_base = s->last;
    s->cur_from = s->pushed;
    return SHAPER_OK;
}

/* sum_i A_i x(k - t_i) / 2^30 of one sequence over segment [from, hi] of the reference with
 * base subtracted: x = 0 before the segment (bounded), top after it */
static int64_t shaper_apply(const shaper_t *s, uint32_t count, const uint32_t *tick, const int32_t *amp,
                            bool bounded, uint32_t from, bool capped, uint32_t hi, int32_t base, int32_t top)
{
    int64_t acc = 0;
    uint32_t newest = s->pushed - 1u;
    uint32_t i;
    for (i = 0; i < count; i++) {
        uint32_t k = newest - tick[i];
        int32_t x;
        if (bounded && (int32_t)(k - from) < 0) {
            continue; /* before the segment: x = 0 */
        }
        if (capped && (int32_t)(k - hi) > 0) {
            x = top;
        } else {
            x = shaper_sample(s, k) - base;
        }
        acc += (int64_t)amp[i] * x;
    }
    return fx_rshift_round64(acc, 30u);
}

int32_t shaper_step(shaper_t *s, int32_t r)
{
    int64_t y;
    uint32_t q;

    s->hist[s->head] = r;
    s->head = (s->head + 1u) & SHAPER_MASK;
    s->pushed++;
    if (s->valid < SHAPER_HISTORY) {
        s->valid++; /* lags < valid were written since the last reset */
    }
    if (r == s->last) {
        if (s->still < SHAPER_HISTORY) {
            s->still++;
        }
    } else {
        s->still = 0u;
        s->last = r;
    }
    if (!s->cur_bounded && s->n_parts == 0u) {
        /* one sequence since the reset: y(k) = sum_i A_i r(k - t_i) */
        int64_t acc = 0;
        uint32_t i;
        for (i = 0; i < s->seq.count; i++) {
            uint32_t lag = s->seq.tick[i];
            int32_t x = lag < s->valid ? s->hist[(s->head - 1u - lag) & SHAPER_MASK] : s->fill;
            acc += (int64_t)s->seq.amp_q30[i] * x;
        }
        return fx_rshift_round_sat(acc, 30u);
    }
    /* switched sequences: each shapes the increments of its own segment (shaper_switch) */
    y = s->offset + shaper_apply(s, s->seq.count, s->seq.tick, s->seq.amp_q30, s->cur_bounded, s->cur_from, false,
                                 0u, s->cur_base, 0);
    for (q = 0; q < s->n_parts;) {
        shaper_part_t *p = &s->part[q];
        if ((int32_t)(s->pushed - 1u - p->duration_ticks - p->hi) >= 0) {
            /* every lag reads past its segment: constant from now on, retired */
            s->offset += p->top;
            y += p->top;
            *p = s->part[--s->n_parts];
            continue;
        }
        y += shaper_apply(s, p->count, p->tick, p->amp_q30, p->bounded, p->from, true, p->hi, p->base, p->top);
        q++;
    }
    return fx_sat32(y);
}

uint32_t shaper_duration_ticks(const shaper_t *s) { return s->seq.duration_ticks; }

uint32_t shaper_centroid_q16(const shaper_t *s) { return s->seq.centroid_q16; }

uint32_t shaper_rest_in(const shaper_t *s)
{
    /* pushes of a constant until every sequence reads only that constant */
    uint32_t need = s->still >= s->seq.duration_ticks ? 0u : s->seq.duration_ticks - s->still;
    uint32_t q;
    for (q = 0; q < s->n_parts; q++) {
        const shaper_part_t *p = &s->part[q];
        uint32_t end = p->hi + p->duration_ticks + 1u; /* first push index with every lag > hi */
        uint32_t left = (int32_t)(end - s->pushed) > 0 ? end - s->pushed : 0u;
        if (left > need) {
            need = left;
        }
    }
    return need;
}
