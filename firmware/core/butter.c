/* butter.c - Butterworth low-pass design and DF-I cascade with error feedback; see butter.h. */
#include "butter.h"

#define BUTTER_Q 30u

/* b from the quantised a so that b0 + b1 + b2 = 2^30 + a1 + a2 exactly (unity DC gain) */
static void butter_set_b(butter_sos_t *s, bool first_order)
{
    int64_t sum = ((int64_t)1 << BUTTER_Q) + s->a1 + s->a2;
    if (first_order) {
        s->b0 = (int32_t)((sum + 1) / 2);
        s->b1 = (int32_t)(sum - s->b0);
        s->b2 = 0;
    } else {
        s->b0 = (int32_t)((sum + 2) / 4);
        s->b2 = s->b0;
        s->b1 = (int32_t)(sum - 2 * (int64_t)s->b0);
    }
}

butter_status_t butter_design(butter_sos_t sos[BUTTER_MAX_SECTIONS], uint32_t *n_sections, uint32_t order,
                              uint32_t cutoff_q16, uint32_t fs_hz)
{
    butter_sos_t tmp[BUTTER_MAX_SECTIONS];
    int64_t w;
    int64_t w2;
    uint32_t ns = 0u;
    uint32_t k;
    uint32_t pairs;

    if (fs_hz == 0u || fs_hz > BUTTER_FS_MAX) {
        return BUTTER_E_FS;
    }
    if (order < 1u || order > BUTTER_MAX_ORDER) {
        return BUTTER_E_ORDER;
    }
    /* fs/1000 <= fc <= fs/4, compared in Q16: fc_q16 * 1000 >= fs * 2^16 */
    if ((uint64_t)cutoff_q16 * 1000u < (uint64_t)fs_hz * 65536u ||
        (uint64_t)cutoff_q16 * 4u > (uint64_t)fs_hz * 65536u) {
        return BUTTER_E_CUTOFF;
    }
    /* W = tan(pi fc / fs): fc / fs = cutoff_q16 / (fs * 2^16) */
    w = fx_w56_tan(fx_w56_mul(FX_W56_PI, fx_w56_ratio((int64_t)cutoff_q16, (int64_t)fs_hz * 65536)));
    w2 = fx_w56_mul(w, w);

    if ((order & 1u) != 0u) { /* real pole first: the most damped section */
        int64_t d = FX_W56_ONE + w;
        tmp[ns].a1 = fx_w56_to_q(fx_w56_div(w - FX_W56_ONE, d), BUTTER_Q);
        tmp[ns].a2 = 0;
        butter_set_b(&tmp[ns], true);
        ns++;
    }
    pairs = order / 2u;
    for (k = 1u; k <= pairs; k++) {
        /* theta from the negative real axis, increasing k = less damped */
        int64_t num = (order & 1u) != 0u ? (int64_t)(2u * k) : (int64_t)(2u * k - 1u);
        int64_t theta = fx_w56_mul(FX_W56_PI, fx_w56_ratio(num, (int64_t)(2u * order)));
        int64_t two_zw = 2 * fx_w56_mul(fx_w56_cos(theta), w);
        int64_t d = FX_W56_ONE + two_zw + w2;
        tmp[ns].a1 = fx_w56_to_q(fx_w56_div(2 * (w2 - FX_W56_ONE), d), BUTTER_Q);
        tmp[ns].a2 = fx_w56_to_q(fx_w56_div(FX_W56_ONE - two_zw + w2, d), BUTTER_Q);
        butter_set_b(&tmp[ns], false);
        ns++;
    }
    for (k = 0u; k < ns; k++) {
        sos[k] = tmp[k];
    }
    *n_sections = ns;
    return BUTTER_OK;
}

void butter_reset(butter_t *f, int32_t value)
{
    uint32_t i;
    for (i = 0u; i <= BUTTER_MAX_SECTIONS; i++) {
        f->h[i][0] = value;
        f->h[i][1] = value;
    }
    for (i = 0u; i < BUTTER_MAX_SECTIONS; i++) {
        f->e[i][0] = 0;
        f->e[i][1] = 0;
    }
    f->last_input = value;
}

void butter_init(butter_t *f, int32_t initial)
{
    f->order = 0u;
    f->n_sections = 0u;
    f->cutoff_q16 = 0u;
    f->fs_hz = 0u;
    butter_reset(f, initial);
}

butter_status_t butter_configure(butter_t *f, uint32_t order, uint32_t cutoff_q16, uint32_t fs_hz)
{
    butter_sos_t sos[BUTTER_MAX_SECTIONS];
    uint32_t ns;
    uint32_t i;
    butter_status_t st = butter_design(sos, &ns, order, cutoff_q16, fs_hz);

    if (st != BUTTER_OK) {
        return st;
    }
    for (i = 0u; i < ns; i++) {
        f->sos[i] = sos[i];
    }
    f->n_sections = ns;
    f->order = order;
    f->cutoff_q16 = cutoff_q16;
    f->fs_hz = fs_hz;
    butter_reset(f, f->last_input);
    return BUTTER_OK;
}

static int64_t butter_abs64(int64_t v) { return v < 0 ? -v : v; }

butter_status_t butter_install(butter_t *f, const butter_sos_t *sos, uint32_t n_sections)
{
    const int64_t one = (int64_t)1 << BUTTER_Q;
    uint32_t i;

    if (n_sections < 1u || n_sections > BUTTER_MAX_SECTIONS) {
        return BUTTER_E_SECTIONS;
    }
    for (i = 0u; i < n_sections; i++) {
        const butter_sos_t *s = &sos[i];
        int64_t mag = butter_abs64(s->b0) + butter_abs64(s->b1) + butter_abs64(s->b2) + butter_abs64(s->a1) +
                      butter_abs64(s->a2);
        if (butter_abs64(s->a2) >= one || butter_abs64(s->a1) >= one + s->a2) {
            return BUTTER_E_UNSTABLE;
        }
        if ((int64_t)s->b0 + s->b1 + s->b2 != one + s->a1 + s->a2 || mag > 3 * one) {
            return BUTTER_E_COEFS;
        }
    }
    for (i = 0u; i < n_sections; i++) {
        f->sos[i] = sos[i];
    }
    f->n_sections = n_sections;
    f->order = 2u * n_sections - ((sos[0].a2 == 0 && sos[0].b2 == 0) ? 1u : 0u);
    f->cutoff_q16 = 0u;
    butter_reset(f, f->last_input);
    return BUTTER_OK;
}

int32_t butter_step(butter_t *f, int32_t x)
{
    int32_t in = x;
    uint32_t i;

    f->last_input = x;
    for (i = 0u; i < f->n_sections; i++) {
        const butter_sos_t *s = &f->sos[i];
        int32_t *hx = f->h[i];
        int32_t *hy = f->h[i + 1u];
        int32_t *e = f->e[i];
        int64_t acc = (int64_t)s->b0 * in + (int64_t)s->b1 * hx[0] + (int64_t)s->b2 * hx[1] -
                      (int64_t)s->a1 * hy[0] - (int64_t)s->a2 * hy[1] + 2 * (int64_t)e[0] - (int64_t)e[1];
        int64_t yr = (acc + ((int64_t)1 << (BUTTER_Q - 1u))) >> BUTTER_Q; /* |acc| < 2^62.6: no overflow */
        int32_t y;
        int32_t res;

        if (yr > INT32_MAX || yr < INT32_MIN) {
            y = yr > INT32_MAX ? INT32_MAX : INT32_MIN;
            res = 0; /* saturated: the residual is meaningless, do not feed it back */
        } else {
            y = (int32_t)yr;
            res = (int32_t)(acc - yr * ((int64_t)1 << BUTTER_Q)); /* in [-2^29, 2^29) */
        }
        hx[1] = hx[0];
        hx[0] = in;
        e[1] = e[0];
        e[0] = res;
        in = y;
    }
    if (f->n_sections > 0u) { /* output history of the last section */
        int32_t *hy = f->h[f->n_sections];
        hy[1] = hy[0];
        hy[0] = in;
    } else {
        f->h[0][1] = f->h[0][0];
        f->h[0][0] = x;
    }
    return in;
}

void butter_run(butter_t *f, const int32_t *in, int32_t *out, size_t n)
{
    size_t k;
    for (k = 0u; k < n; k++) {
        out[k] = butter_step(f, in[k]);
    }
}
