/* inversion.c - De Luca-Siciliano inversion law; contract and equations in inversion.h. */
#include "inversion.h"

#include "ctl_status.h"
#include "fx.h"
#include "fx_signals.h"

#include <stddef.h>

#define INV_Q40 40u

/* Solve A x = b for SPD A (m <= 4) by Gaussian elimination without pivoting.
 * Returns false when a pivot is not positive (A not positive definite). */
static bool inv_solve(unsigned m, xn_t a_in[INV_MAX_MODES][INV_MAX_MODES], const xn_t *b_in, xn_t *x)
{
    xn_t a[INV_MAX_MODES][INV_MAX_MODES];
    xn_t b[INV_MAX_MODES];
    for (unsigned i = 0; i < m; i++) {
        b[i] = b_in[i];
        for (unsigned j = 0; j < m; j++) {
            a[i][j] = a_in[i][j];
        }
    }
    for (unsigned c = 0; c < m; c++) {
        if (xn_sign(a[c][c]) <= 0) {
            return false;
        }
        for (unsigned r = c + 1; r < m; r++) {
            xn_t f = xn_div(a[r][c], a[c][c]);
            for (unsigned j = c; j < m; j++) {
                a[r][j] = xn_sub(a[r][j], xn_mul(f, a[c][j]));
            }
            b[r] = xn_sub(b[r], xn_mul(f, b[c]));
        }
    }
    for (unsigned ii = m; ii-- > 0;) {
        xn_t s = b[ii];
        for (unsigned j = ii + 1; j < m; j++) {
            s = xn_sub(s, xn_mul(a[ii][j], x[j]));
        }
        x[ii] = xn_div(s, a[ii][ii]);
    }
    return true;
}

static bool inv_params_ok(const inversion_params_t *p)
{
    if (p->n_modes < 1u || p->n_modes > INV_MAX_MODES) {
        return false;
    }
    if (p->b11_0 <= 0 || p->m_link <= 0 || p->m_load < 0 || p->j_load < 0 || p->length <= 0) {
        return false;
    }
    if (p->eta < 0 || p->eta >= p->length) {
        return false;
    }
    if (p->gamma_margin < 0 || p->gamma_margin >= (1 << 30) || p->kp < 0 || p->kv < 0) {
        return false;
    }
    for (unsigned i = 0; i < p->n_modes; i++) {
        if (p->k[i] <= 0 || p->f[i] < 0) {
            return false;
        }
    }
    return true;
}

/* Everything of inversion_configure except the margin check and the state. */
static int inv_build(inversion_t *o, const inversion_params_t *p)
{
    if (!inv_params_ok(p)) {
        return CTL_ERR_PARAM;
    }
    unsigned m = p->n_modes;
    xn_t ml = xn_from_q(p->m_load, 24u), jl = xn_from_q(p->j_load, 24u);
    xn_t mb = xn_from_q(p->m_link, 24u), len = xn_from_q(p->length, 24u);
    xn_t phie[INV_MAX_MODES], dphie[INV_MAX_MODES], b12[INV_MAX_MODES];
    xn_t b22[INV_MAX_MODES][INV_MAX_MODES];
    for (unsigned i = 0; i < m; i++) {
        phie[i] = xn_from_q(p->phi_e[i], 28u);
        dphie[i] = xn_from_q(p->dphi_e[i], 28u);
    }
    for (unsigned i = 0; i < m; i++) {
        /* b_1j = ML L phi_e + JL phi'_e + sigma (section 2) */
        b12[i] = xn_add(xn_add(xn_mul(xn_mul(ml, len), phie[i]), xn_mul(jl, dphie[i])), xn_from_q(p->sigma[i], 24u));
        for (unsigned j = 0; j < m; j++) {
            /* b_ij = ML phi_ie phi_je + JL phi'_ie phi'_je (+ m_b on the diagonal) */
            xn_t v = xn_add(xn_mul(ml, xn_mul(phie[i], phie[j])), xn_mul(jl, xn_mul(dphie[i], dphie[j])));
            b22[i][j] = (i == j) ? xn_add(v, mb) : v;
        }
    }
    xn_t g[INV_MAX_MODES], pv[INV_MAX_MODES], h[INV_MAX_MODES];
    if (!inv_solve(m, b22, b12, g)) {
        return CTL_ERR_SINGULAR;
    }
    xn_t eta = xn_from_q(p->eta, 24u);
    for (unsigned i = 0; i < m; i++) {
        pv[i] = xn_is_zero(eta) ? xn_zero() : xn_div(xn_from_q(p->phi_eta[i], 28u), eta);
    }
    if (!inv_solve(m, b22, pv, h)) {
        return CTL_ERR_SINGULAR;
    }
    /* Gamma(eta) = 1 - Phi^T(eta/L)/eta B22^-1 B12 (section 4) */
    xn_t pg = xn_zero(), btg = xn_zero();
    for (unsigned i = 0; i < m; i++) {
        pg = xn_add(pg, xn_mul(pv[i], g[i]));
        btg = xn_add(btg, xn_mul(b12[i], g[i]));
    }
    xn_t gamma = xn_sub(xn_one(), pg);
    xn_t beta0 = xn_sub(xn_from_q(p->b11_0, 24u), btg); /* 1/d11(0) */
    if (xn_sign(beta0) <= 0) {
        return CTL_ERR_SINGULAR;
    }
    o->m = (uint8_t)m;
    o->use_damping = p->use_damping;
    o->kp = p->kp;
    o->kv = p->kv;
    o->beta0 = beta0;
    o->ml = ml;
    o->ml2 = xn_add(ml, ml);
    o->gamma = gamma;
    o->inv_gamma = xn_sign(gamma) > 0 ? xn_div(xn_one(), gamma) : xn_zero();
    o->dt = xn_ratio(1, (int64_t)FXS_TICK_HZ); /* one tick, s */
    for (unsigned i = 0; i < INV_MAX_MODES; i++) {
        bool on = i < m;
        o->phie[i] = on ? phie[i] : xn_zero();
        o->ml_phie[i] = on ? xn_mul(ml, phie[i]) : xn_zero();
        o->k[i] = on ? xn_from_q(p->k[i], 12u) : xn_zero();
        o->f[i] = (on && p->use_damping) ? xn_from_q(p->f[i], 16u) : xn_zero();
        o->g[i] = on ? g[i] : xn_zero();
        o->p[i] = on ? pv[i] : xn_zero();
        o->h[i] = on ? h[i] : xn_zero();
        o->gdt_gamma[i] = on ? xn_mul(xn_mul(g[i], o->dt), o->inv_gamma) : xn_zero();
    }
    /* B22^-1 dt, column by column */
    for (unsigned c = 0; c < INV_MAX_MODES; c++) {
        xn_t e[INV_MAX_MODES], col[INV_MAX_MODES];
        for (unsigned i = 0; i < INV_MAX_MODES; i++) {
            e[i] = (i == c) ? xn_one() : xn_zero();
            col[i] = xn_zero();
        }
        if (c < m && !inv_solve(m, b22, e, col)) {
            return CTL_ERR_SINGULAR;
        }
        for (unsigned r = 0; r < INV_MAX_MODES; r++) {
            o->binv_dt[r][c] = (r < m && c < m) ? xn_mul(col[r], o->dt) : xn_zero();
        }
    }
    return CTL_OK;
}

int inversion_gamma_of(const inversion_params_t *p, int32_t *gamma_q30)
{
    if (p == NULL || gamma_q30 == NULL) {
        return CTL_ERR_ARG;
    }
    inversion_t tmp;
    int rc = inv_build(&tmp, p);
    if (rc == CTL_OK) {
        *gamma_q30 = xn_to_q(tmp.gamma, 30u, NULL);
    }
    return rc;
}

int inversion_configure(inversion_t *inv, const inversion_params_t *p)
{
    if (inv == NULL || p == NULL) {
        return CTL_ERR_ARG;
    }
    inversion_t tmp;
    int rc = inv_build(&tmp, p);
    if (rc != CTL_OK) {
        return rc;
    }
    if (xn_cmp(tmp.gamma, xn_from_q(p->gamma_margin, 30u)) <= 0) {
        return CTL_ERR_GAMMA;
    }
    tmp.configured = true;
    *inv = tmp;
    inversion_reset(inv);
    return CTL_OK;
}

int32_t inversion_gamma_q30(const inversion_t *inv) { return xn_to_q(inv->gamma, 30u, NULL); }

void inversion_reset(inversion_t *inv)
{
    for (unsigned i = 0; i < INV_MAX_MODES; i++) {
        inv->dref[i] = 0;
        inv->dref_dot[i] = 0;
    }
}

int32_t inversion_output(const inversion_t *inv, const inversion_state_t *s)
{
    int64_t y = s->theta;
    for (unsigned i = 0; i < inv->m; i++) {
        y += xn_apply64(inv->p[i], s->delta[i], 27u, 27u);
    }
    return fx_sat32(y);
}

int32_t inversion_output_rate(const inversion_t *inv, const inversion_state_t *s)
{
    int64_t y = s->theta_dot;
    for (unsigned i = 0; i < inv->m; i++) {
        y += xn_apply64(inv->p[i], s->delta_dot[i], 24u, 24u);
    }
    return fx_sat32(y);
}

/* N = n2 + K delta + F delta_dot (N, Q20) and s = Phi_e^T delta (m, Q27), sd = Phi_e^T delta_dot (Q24). */
static void inv_forces(const inversion_t *inv, const inversion_state_t *st, int32_t n[INV_MAX_MODES], int32_t *s_out,
                       int32_t *sd_out)
{
    int64_t s = 0, sd = 0;
    for (unsigned i = 0; i < inv->m; i++) {
        s += xn_apply64(inv->phie[i], st->delta[i], 27u, 27u);
        sd += xn_apply64(inv->phie[i], st->delta_dot[i], 24u, 24u);
    }
    int32_t s32 = fx_sat32(s), sd32 = fx_sat32(sd);
    int32_t w2 = fx_mul_q(st->theta_dot, st->theta_dot, 24u); /* rad^2/s^2, Q24 */
    int32_t w2s = fx_mul_q(w2, s32, 27u);                     /* theta_dot^2 Phi_e^T delta, m/s^2, Q24 */
    for (unsigned i = 0; i < inv->m; i++) {
        int64_t v = -xn_apply64(inv->ml_phie[i], w2s, 24u, 20u); /* n2 = -ML theta_dot^2 Phi_e Phi_e^T delta */
        v += xn_apply64(inv->k[i], st->delta[i], 27u, 20u);
        if (inv->use_damping) {
            v += xn_apply64(inv->f[i], st->delta_dot[i], 24u, 20u);
        }
        n[i] = fx_sat32(v);
    }
    *s_out = s32;
    *sd_out = sd32;
}

int32_t inversion_ustar(const inversion_t *inv, int32_t a, const inversion_state_t *st)
{
    int32_t n[INV_MAX_MODES], s, sd;
    inv_forces(inv, st, n, &s, &sd);
    /* n1 = 2 ML theta_dot (Phi_e^T delta)(Phi_e^T delta_dot) */
    int32_t t1 = fx_mul_q(st->theta_dot, s, 27u); /* rad m/s, Q24 */
    int32_t t2 = fx_mul_q(t1, sd, 24u);           /* rad m^2/s^2, Q24 */
    int64_t u = xn_apply64(inv->ml2, t2, 24u, 20u);
    /* beta(delta) = 1/d11(delta) = beta0 + ML (Phi_e^T delta)^2, kg m^2 Q20 */
    int32_t s2 = fx_mul_q(s, s, 27u);
    int32_t beta = fx_sat32(xn_apply64(inv->beta0, 1 << 20, 20u, 20u) + xn_apply64(inv->ml, s2, 27u, 20u));
    int32_t beta_g = xn_apply(inv->inv_gamma, beta, 20u, 20u);
    int64_t acc = a; /* a + h^T N, rad/s^2 Q20 */
    int64_t gn = 0;  /* g^T N, N m Q20 */
    for (unsigned i = 0; i < inv->m; i++) {
        acc += xn_apply64(inv->h[i], n[i], 20u, 20u);
        gn += xn_apply64(inv->g[i], n[i], 20u, 20u);
    }
    /* u*_eta = n1 + beta/Gamma (a + h^T N) - g^T N */
    u += fx_rshift_round64((int64_t)beta_g * fx_sat32(acc), 20u);
    u -= gn;
    return fx_sat32(u);
}

int32_t inversion_cl(const inversion_t *inv, const inversion_ref_t *r, const inversion_state_t *s)
{
    int32_t y = inversion_output(inv, s), yd = inversion_output_rate(inv, s);
    /* a = y_d'' + kv (y_d' - y') + kp (y_d - y) */
    int64_t a = r->y_dd;
    a += fx_rshift_round64((int64_t)inv->kp * fx_sub_sat(r->y, y), 23u);  /* Q16*Q27 -> Q20 */
    a += fx_rshift_round64((int64_t)inv->kv * fx_sub_sat(r->y_d, yd), 20u); /* Q16*Q24 -> Q20 */
    return inversion_ustar(inv, fx_sat32(a), s);
}

void inversion_ref_state(const inversion_t *inv, const inversion_ref_t *r, inversion_state_t *out)
{
    int64_t th = r->y, thd = r->y_d;
    for (unsigned i = 0; i < INV_MAX_MODES; i++) {
        out->delta[i] = fx_rshift_round_sat(inv->dref[i], INV_Q40 - 27u);
        out->delta_dot[i] = fx_rshift_round_sat(inv->dref_dot[i], INV_Q40 - 24u);
    }
    for (unsigned i = 0; i < inv->m; i++) {
        th -= xn_apply64(inv->p[i], out->delta[i], 27u, 27u);
        thd -= xn_apply64(inv->p[i], out->delta_dot[i], 24u, 24u);
    }
    out->theta = fx_sat32(th);
    out->theta_dot = fx_sat32(thd);
}

int32_t inversion_ol(const inversion_t *inv, const inversion_ref_t *r, int32_t theta, int32_t theta_dot)
{
    inversion_state_t d;
    inversion_ref_state(inv, r, &d);
    /* a = yd'' + kp (theta_d - theta) + kv (theta_d' - theta') */
    int64_t a = r->y_dd;
    a += fx_rshift_round64((int64_t)inv->kp * fx_sub_sat(d.theta, theta), 23u);
    a += fx_rshift_round64((int64_t)inv->kv * fx_sub_sat(d.theta_dot, theta_dot), 20u);
    return inversion_ustar(inv, fx_sat32(a), &d);
}

void inversion_advance(inversion_t *inv, const inversion_ref_t *r)
{
    inversion_state_t d;
    int32_t n[INV_MAX_MODES], s, sd;
    inversion_ref_state(inv, r, &d);
    inv_forces(inv, &d, n, &s, &sd);
    int64_t hn = r->y_dd; /* yd'' + h^T N, Q20 */
    for (unsigned i = 0; i < inv->m; i++) {
        hn += xn_apply64(inv->h[i], n[i], 20u, 20u);
    }
    int32_t hn32 = fx_sat32(hn);
    /* delta'' = -B22^-1 N - g (yd'' + h^T N) / Gamma; semi-implicit Euler */
    for (unsigned i = 0; i < inv->m; i++) {
        int64_t dv = -xn_apply64(inv->gdt_gamma[i], hn32, 20u, INV_Q40);
        for (unsigned j = 0; j < inv->m; j++) {
            dv -= xn_apply64(inv->binv_dt[i][j], n[j], 20u, INV_Q40);
        }
        inv->dref_dot[i] = fx_add_sat64(inv->dref_dot[i], dv);
    }
    for (unsigned i = 0; i < inv->m; i++) {
        int32_t v28 = fx_rshift_round_sat(inv->dref_dot[i], INV_Q40 - 28u);
        inv->dref[i] = fx_add_sat64(inv->dref[i], xn_apply64(inv->dt, v28, 28u, INV_Q40));
    }
}
