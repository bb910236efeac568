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
    if (p->form != INV_FORM_PAPER && p->form != INV_FORM_SAMPLED) {
        return false;
    }
    if (p->form == INV_FORM_SAMPLED && (p->amp_pole < 0 || p->amp_pole >= (1 << 30))) {
        return false;
    }
    for (unsigned i = 0; i < p->n_modes; i++) {
        if (p->k[i] <= 0 || p->f[i] < 0) {
            return false;
        }
    }
    return true;
}

/* The sampled form's constants: Kx, the law linearised at rest (inversion.h),
 * Kd = Kx + dK, and the current loop's pole c and 1 - c. Zero for INV_FORM_PAPER. */
static void inv_build_sampled(inversion_t *o, const inversion_params_t *p)
{
    bool on = p->form == INV_FORM_SAMPLED;
    o->form = on ? (uint8_t)INV_FORM_SAMPLED : (uint8_t)INV_FORM_PAPER;
    xn_t b = xn_mul(o->beta0, o->inv_gamma); /* beta0 / Gamma */
    xn_t kp = xn_from_q(p->kp, 16u), kv = xn_from_q(p->kv, 16u);
    o->dk_th = on ? xn_from_q(p->dk_theta, 8u) : xn_zero();
    o->dk_thd = on ? xn_from_q(p->dk_theta_dot, 12u) : xn_zero();
    o->kd_th = on ? xn_add(xn_neg(xn_mul(b, kp)), o->dk_th) : xn_zero();
    o->kd_thd = on ? xn_add(xn_neg(xn_mul(b, kv)), o->dk_thd) : xn_zero();
    for (unsigned i = 0; i < INV_MAX_MODES; i++) {
        bool mode = on && i < o->m;
        o->dk_d[i] = mode ? xn_from_q(p->dk_delta[i], 8u) : xn_zero();
        o->dk_dd[i] = mode ? xn_from_q(p->dk_delta_dot[i], 12u) : xn_zero();
        /* b (-kp p + K h) - K g and b (-kv p + F h) - F g (F zero when dropped) */
        xn_t kx_d = xn_sub(xn_mul(b, xn_sub(xn_mul(o->k[i], o->h[i]), xn_mul(kp, o->p[i]))), xn_mul(o->k[i], o->g[i]));
        xn_t kx_dd = xn_sub(xn_mul(b, xn_sub(xn_mul(o->f[i], o->h[i]), xn_mul(kv, o->p[i]))), xn_mul(o->f[i], o->g[i]));
        o->kd_d[i] = mode ? xn_add(kx_d, o->dk_d[i]) : xn_zero();
        o->kd_dd[i] = mode ? xn_add(kx_dd, o->dk_dd[i]) : xn_zero();
    }
    o->dk_tau = on ? xn_from_q(p->dk_tau, 24u) : xn_zero();
    o->amp_c = on ? xn_from_q(p->amp_pole, 30u) : xn_zero();
    o->e_tau = 0;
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
    inv_build_sampled(o, p);
    /* dt Zm = dt (B22^-1 + g h^T / Gamma), column by column; then dt Zm K, dt Zm F and
     * dt Zm ML Phi_e for the internal dynamics (inversion_advance) */
    xn_t zm[INV_MAX_MODES][INV_MAX_MODES];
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
            zm[r][c] = (r < m && c < m) ? xn_add(xn_mul(col[r], o->dt), xn_mul(o->gdt_gamma[r], o->h[c])) : xn_zero();
        }
    }
    for (unsigned r = 0; r < INV_MAX_MODES; r++) {
        xn_t zp = xn_zero();
        for (unsigned c = 0; c < INV_MAX_MODES; c++) {
            o->zk_dt[r][c] = xn_mul(zm[r][c], o->k[c]);
            o->zf_dt[r][c] = xn_mul(zm[r][c], o->f[c]);
            zp = xn_add(zp, xn_mul(zm[r][c], o->ml_phie[c]));
        }
        o->zphi_dt[r] = zp;
    }
    o->beta0_q20 = xn_apply64(o->beta0, 1 << 20, 20u, 20u);
    /* the sampled form integrates the sink implicitly (backward Euler, inversion.h):
     * v+ = Mi (v - dt^2 Zm K d + dt w), Mi = (I + dt^2 Zm K + dt Zm F)^-1, d+ = d + dt v+;
     * as increments: dv = (Mi - I) v - Mi (dt Zm K) d + Mi (dt w) */
    for (unsigned i = 0; i < INV_MAX_MODES; i++) {
        o->bi_zphi[i] = xn_zero();
        o->bi_gdt[i] = xn_zero();
        for (unsigned j = 0; j < INV_MAX_MODES; j++) {
            o->bi_a1[i][j] = xn_zero();
            o->bi_zk[i][j] = xn_zero();
        }
    }
    if (p->form == INV_FORM_SAMPLED) {
        /* zm and b22 are no longer needed: their storage holds I + dt^2 Zm K + dt Zm F and
         * its inverse Mi (the configure path's stack is bounded, tests/target) */
        xn_t (*a)[INV_MAX_MODES] = zm, (*mi)[INV_MAX_MODES] = b22;
        for (unsigned i = 0; i < m; i++) {
            for (unsigned j = 0; j < m; j++) {
                xn_t v = xn_add(xn_mul(o->dt, o->zk_dt[i][j]), o->zf_dt[i][j]);
                a[i][j] = (i == j) ? xn_add(xn_one(), v) : v;
            }
        }
        for (unsigned c = 0; c < m; c++) {
            xn_t e[INV_MAX_MODES], col[INV_MAX_MODES];
            for (unsigned i = 0; i < INV_MAX_MODES; i++) {
                e[i] = (i == c) ? xn_one() : xn_zero();
                col[i] = xn_zero();
            }
            if (!inv_solve(m, a, e, col)) {
                return CTL_ERR_SINGULAR;
            }
            for (unsigned r = 0; r < m; r++) {
                mi[r][c] = col[r];
            }
        }
        for (unsigned i = 0; i < m; i++) {
            for (unsigned j = 0; j < m; j++) {
                xn_t zk = xn_zero();
                for (unsigned l = 0; l < m; l++) {
                    zk = xn_add(zk, xn_mul(mi[i][l], o->zk_dt[l][j]));
                }
                o->bi_zk[i][j] = zk;
                o->bi_a1[i][j] = (i == j) ? xn_sub(mi[i][j], xn_one()) : mi[i][j];
                o->bi_zphi[i] = xn_add(o->bi_zphi[i], xn_mul(mi[i][j], o->zphi_dt[j]));
                o->bi_gdt[i] = xn_add(o->bi_gdt[i], xn_mul(mi[i][j], o->gdt_gamma[j]));
            }
        }
    }
    return CTL_OK;
}

int inversion_gamma_of(const inversion_params_t *p, int32_t *gamma_q30)
{
    if (p == NULL || gamma_q30 == NULL) {
        return CTL_ERR_ARG;
    }
    static inversion_t tmp; /* static: ~1.3 kB off the stack (not reentrant) */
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
    static inversion_t tmp; /* static: ~1.3 kB off the stack (configuration is not reentrant) */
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
    inv->e_tau = 0;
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
    int32_t beta = fx_sat32(inv->beta0_q20 + xn_apply64(inv->ml, s2, 27u, 20u));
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

int32_t inversion_cl_step(inversion_t *inv, const inversion_ref_t *r, const inversion_state_t *s)
{
    int32_t u = inversion_cl(inv, r, s); /* u_CL,PD (sections 3.2, 4) */
    if (inv->form != INV_FORM_SAMPLED) {
        return u;
    }
    /* sampled-data correction (inversion.h): dK^T (x - x_d) + dk_tau e, and
     * e+ = c e + (1 - c) (Kd^T (x - x_d) + dk_tau e); torques N m Q20 */
    inversion_state_t d;
    inversion_ref_state(inv, r, &d);
    int32_t e_th = fx_sub_sat(s->theta, d.theta), e_thd = fx_sub_sat(s->theta_dot, d.theta_dot);
    int64_t te = xn_apply64(inv->dk_tau, inv->e_tau, 20u, 20u);
    int64_t corr = te + xn_apply64(inv->dk_th, e_th, 27u, 20u) + xn_apply64(inv->dk_thd, e_thd, 24u, 20u);
    int64_t lin = te + xn_apply64(inv->kd_th, e_th, 27u, 20u) + xn_apply64(inv->kd_thd, e_thd, 24u, 20u);
    for (unsigned i = 0; i < inv->m; i++) {
        int32_t e_d = fx_sub_sat(s->delta[i], d.delta[i]), e_dd = fx_sub_sat(s->delta_dot[i], d.delta_dot[i]);
        corr += xn_apply64(inv->dk_d[i], e_d, 27u, 20u) + xn_apply64(inv->dk_dd[i], e_dd, 24u, 20u);
        lin += xn_apply64(inv->kd_d[i], e_d, 27u, 20u) + xn_apply64(inv->kd_dd[i], e_dd, 24u, 20u);
    }
    int32_t lin32 = fx_sat32(lin); /* e+ = c e + (1 - c) lin = lin + c (e - lin) */
    inv->e_tau = fx_sat32((int64_t)lin32 + xn_apply64(inv->amp_c, fx_sub_sat(inv->e_tau, lin32), 20u, 20u));
    return fx_sat32((int64_t)u + fx_sat32(corr));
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
    /* delta'' = -B22^-1 N - g (yd'' + h^T N) / Gamma = -Zm N - g yd'' / Gamma,
     * Zm = B22^-1 + g h^T / Gamma, N = n2 + K delta + F delta_dot (section 3.1
     * "delta_dd = -B22^-1 [B12 theta_d_dd + n2 + K delta + F delta_d]" for eta = 0, the
     * sink of section 4 for eta > 0); semi-implicit Euler (the sampled form: backward
     * Euler, inversion_configure) with dt Zm K, dt Zm F,
     * dt Zm ML Phi_e (n2 = -ML theta_d_dot^2 Phi_e Phi_e^T delta) and dt g / Gamma
     * precomputed. The reference deflection enters at delta Q30, delta_dot Q27 from its
     * Q40 state: finer than the law's state formats, because the integration's own
     * rounding is what makes delta_d drift from its double twin (near eta* the sink
     * amplifies it by ~1/Gamma). theta_d_dot (Q24) = y_d' - p^T delta_d_dot. */
    int32_t d30[INV_MAX_MODES], v27[INV_MAX_MODES];
    int64_t s = 0, thd = r->y_d;
    unsigned m = inv->m;
    for (unsigned i = 0; i < m; i++) {
        d30[i] = fx_rshift_round_sat(inv->dref[i], INV_Q40 - 30u);
        v27[i] = fx_rshift_round_sat(inv->dref_dot[i], INV_Q40 - 27u);
        s += xn_apply64(inv->phie[i], d30[i], 30u, 30u);
        thd -= xn_apply64(inv->p[i], v27[i], 27u, 24u);
    }
    int32_t thd32 = fx_sat32(thd);
    int32_t w2 = fx_mul_q(thd32, thd32, 24u);     /* rad^2/s^2, Q24 */
    int32_t w2s = fx_mul_q(w2, fx_sat32(s), 30u);  /* theta_d_dot^2 Phi_e^T delta_d, m/s^2, Q24 */
    int64_t dv[INV_MAX_MODES];
    if (inv->form == INV_FORM_SAMPLED) { /* backward Euler (see inversion_configure) */
        for (unsigned i = 0; i < m; i++) {
            dv[i] = xn_apply64(inv->bi_zphi[i], w2s, 24u, INV_Q40) - xn_apply64(inv->bi_gdt[i], r->y_dd, 20u, INV_Q40);
            for (unsigned j = 0; j < m; j++) {
                dv[i] += xn_apply64(inv->bi_a1[i][j], v27[j], 27u, INV_Q40) - xn_apply64(inv->bi_zk[i][j], d30[j], 30u, INV_Q40);
            }
        }
    } else {
        for (unsigned i = 0; i < m; i++) {
            dv[i] = xn_apply64(inv->zphi_dt[i], w2s, 24u, INV_Q40) - xn_apply64(inv->gdt_gamma[i], r->y_dd, 20u, INV_Q40);
            for (unsigned j = 0; j < m; j++) {
                dv[i] -= xn_apply64(inv->zk_dt[i][j], d30[j], 30u, INV_Q40);
            }
            if (inv->use_damping) {
                for (unsigned j = 0; j < m; j++) {
                    dv[i] -= xn_apply64(inv->zf_dt[i][j], v27[j], 27u, INV_Q40);
                }
            }
        }
    }
    for (unsigned i = 0; i < m; i++) {
        inv->dref_dot[i] = fx_add_sat64(inv->dref_dot[i], dv[i]);
    }
    for (unsigned i = 0; i < m; i++) {
        int32_t v28 = fx_rshift_round_sat(inv->dref_dot[i], INV_Q40 - 28u);
        inv->dref[i] = fx_add_sat64(inv->dref[i], xn_apply64(inv->dt, v28, 28u, INV_Q40));
    }
}
