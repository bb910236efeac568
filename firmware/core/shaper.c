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

/* Validate one mode and return t_1 = fs / (2 f sqrt(1 - zeta^2)) in ticks Q24
 * (eqs. 5, 16) and K = exp(-zeta pi / sqrt(1 - zeta^2)) scaled by `kscale`
 * (1 for eq. 7, 0.75 for MZV) in W56. */
static shaper_status_t shaper_mode_params(const shaper_mode_t *m, uint32_t fs_hz, int64_t kscale_w56,
                                          int64_t *t1_q24, int64_t *k_w56)
{
    int64_t zeta;
    int64_t d;
    int64_t inv_d;
    int64_t base;

    if (m->zeta_q30 < 0 || m->zeta_q30 >= SHAPER_ZETA_MAX_Q30) {
        return SHAPER_E_ZETA;
    }
    if (m->freq_q16 == 0u || (uint64_t)m->freq_q16 > (uint64_t)fs_hz * 16384u) { /* fs/4 in Q16 */
        return SHAPER_E_FREQ;
    }
    zeta = fx_w56_from_q(m->zeta_q30, 30u);
    d = fx_w56_sqrt(FX_W56_ONE - fx_w56_mul(zeta, zeta)); /* sqrt(1 - zeta^2) >= 0.141 */
    inv_d = fx_w56_div(FX_W56_ONE, d);
    /* fs / (2 f) in ticks Q24 = fs * 2^16 * 2^24 / (2 f_q16); fs < 2^17 keeps it < 2^57 */
    base = (int64_t)(((uint64_t)fs_hz << 39) / m->freq_q16);
    if (base > (int64_t)SHAPER_HISTORY * SHAPER_T_ONE) {
        return SHAPER_E_DURATION; /* even t_1 alone exceeds the history */
    }
    *t1_q24 = fx_w56_mul(base, inv_d); /* scale-free: base * (1/d) */
    *k_w56 = fx_w56_exp(-fx_w56_mul(kscale_w56, fx_w56_mul(fx_w56_mul(zeta, FX_W56_PI), inv_d)));
    return SHAPER_OK;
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

static shaper_status_t shaper_design_mode(shaper_mode_seq_t *q, shaper_type_t type, const shaper_mode_t *m,
                                          uint32_t n, uint32_t fs_hz)
{
    int64_t t1;
    int64_t k;
    shaper_status_t st;

    switch (type) {
    case SHAPER_NIMPULSE:
        if (n < 2u || n > SHAPER_MAX_N) {
            return SHAPER_E_N;
        }
        st = shaper_mode_params(m, fs_hz, FX_W56_ONE, &t1, &k);
        if (st != SHAPER_OK) {
            return st;
        }
        shaper_nimpulse(q, n, t1, k);
        break;
    case SHAPER_MZV:
        if (n != 3u) {
            return SHAPER_E_N;
        }
        st = shaper_mode_params(m, fs_hz, (FX_W56_ONE / 4) * 3, &t1, &k);
        if (st != SHAPER_OK) {
            return st;
        }
        q->n = 3u;
        q->t[0] = 0;
        q->t[1] = (t1 * 3 + 2) / 4;
        q->t[2] = (t1 * 3 + 1) / 2;
        q->a[0] = FX_W56_ONE;
        q->a[1] = fx_w56_mul(fx_w56_sqrt(2 * FX_W56_ONE), k);
        q->a[2] = fx_w56_mul(k, k);
        shaper_normalise(q);
        break;
    case SHAPER_EI: {
        int64_t v = fx_w56_from_q(SHAPER_EI_VTOL_Q30, 30u);
        if (n != 3u) {
            return SHAPER_E_N;
        }
        st = shaper_mode_params(m, fs_hz, FX_W56_ONE, &t1, &k);
        if (st != SHAPER_OK) {
            return st;
        }
        q->n = 3u;
        q->t[0] = 0;
        q->t[1] = t1;
        q->t[2] = 2 * t1;
        q->a[0] = (FX_W56_ONE + v) / 4;
        q->a[1] = fx_w56_mul((FX_W56_ONE - v) / 2, k);
        q->a[2] = fx_w56_mul(q->a[0], fx_w56_mul(k, k));
        shaper_normalise(q);
        break;
    }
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
