/* cfine.c - coarse/fine control of the NBS link (Lee et al. eqs. 58, 65-70, 84-87); contract in cfine.h. */
#include "cfine.h"

#include "ctl_status.h"
#include "fx.h"
#include "fx_signals.h"

#include <stddef.h>

#define CF_ENTRY_MAX ((int32_t)1 << CF_ENTRY_BITS)
/* w (rad/s Q24) = w_acc (Q20 rad/s^2 summed per tick) * 16 / FXS_TICK_HZ
 *               = w_acc * CF_W_MUL / 2^30, CF_W_MUL = round(2^34 / FXS_TICK_HZ) */
#define CF_W_MUL ((int64_t)((((int64_t)1 << 35) / FXS_TICK_HZ + 1) / 2))
#define CF_WACC_MAX ((int64_t)INT32_MAX * FXS_TICK_HZ / 16)

static bool cf_entries_ok(const int32_t *v, unsigned n)
{
    for (unsigned i = 0; i < n; i++) {
        if (v[i] >= CF_ENTRY_MAX || v[i] <= -CF_ENTRY_MAX) {
            return false;
        }
    }
    return true;
}

static bool cf_axis_ok(const cfine_axis_params_t *a, unsigned n)
{
    if (a->phic_q > 30u || a->gamc_q > 30u || a->phif_q > 30u || a->gamfu_q > 30u || a->gamfd_q > 30u ||
        a->k_q > 30u || a->rest_q > 30u) {
        return false;
    }
    for (unsigned i = 0; i < n; i++) {
        if (a->x_q[i] > 30u || !cf_entries_ok(a->phic[i], n) || !cf_entries_ok(a->phif[i], n)) {
            return false;
        }
    }
    if (!cf_entries_ok(a->gamc, n) || !cf_entries_ok(a->gamfu, n) || !cf_entries_ok(a->gamfd, n) ||
        !cf_entries_ok(a->k, n) || !cf_entries_ok(a->rest, n)) {
        return false;
    }
    for (unsigned i = 0; i < n; i++) {
        if (!cf_entries_ok(a->gamn[i], CF_MAX_ELEMS)) {
            return false;
        }
    }
    if (!cf_entries_ok(a->gamcn, n)) {
        return false;
    }
    return a->c_pd >= 0 && a->c_pd < CF_ENTRY_MAX && a->d_pd >= 0 && a->d_pd < CF_ENTRY_MAX && a->sw >= 0;
}

/* round(x / 2^s), ties toward +inf, as fx_rshift_round64 (s in 1..30, |x| < 2^62 here:
 * the sums below cannot come near the int64 limit), in one 64-bit shift */
static inline int64_t cf_round(int64_t x, unsigned s)
{
    return s == 0u ? x : (x + ((int64_t)1 << (s - 1u))) >> s;
}

/* m . x over all CF_MAX_STATES entries (the unused ones are zero, cfine_configure),
 * straight-line: the tick's inner product (entries < 2^28: each product < 2^59) */
static inline int64_t cf_dot(const int32_t *m, const int32_t *x)
{
    return (int64_t)m[0] * x[0] + (int64_t)m[1] * x[1] + (int64_t)m[2] * x[2] + (int64_t)m[3] * x[3] +
           (int64_t)m[4] * x[4] + (int64_t)m[5] * x[5] + (int64_t)m[6] * x[6] + (int64_t)m[7] * x[7] +
           (int64_t)m[8] * x[8] + (int64_t)m[9] * x[9];
}

/* a state in Q q (0..30) in Q24, rounded (inline: the N-hat loop converts 20 of them) */
static inline int32_t cf_to_q24(int32_t v, unsigned q)
{
    if (q > 24u) { /* round(v / 2^s) = floor((floor(v / 2^(s-1)) + 1) / 2), in 32 bits */
        return ((v >> (q - 25u)) + 1) >> 1;
    }
    return q == 24u ? v : fx_q_convert(v, q, 24u);
}

/* sin and cos (Q30) of an angle (rad Q27, |a| < 16): quarter-turn reduction to |r| <= pi/4 and
 * the Taylor series to r^9 / r^10 in Q30 (|error| < 1.1e-8, tests/unit/test_cfine.c). Why not fx_sin_q30: its W56 series
 * costs thousands of instructions on the M4, and N-hat needs sin and cos of phi_hat every tick. */
static void cf_sincos(int32_t a, int32_t *s, int32_t *c)
{
    const int32_t half_pi = 210828714; /* pi/2, Q27 */
    int32_t k = (a >= 0 ? a + half_pi / 2 : a - half_pi / 2) / half_pi;
    /* Q27 to Q30 as a product: a left shift of a negative value is undefined in C99 */
    int32_t r = fx_sat32(((int64_t)a - (int64_t)k * half_pi) * 8); /* |r| <= pi/4 */
    int32_t r2 = (int32_t)cf_round((int64_t)r * r, 30u);
    /* Horner in Q30 on the coefficients 1/k! (Q30): sin r = r (1 + r^2 (-1/6 + r^2 (1/120 + ...))) */
    int32_t t = 2959;                                                      /* 1/9! */
    t = -213043 + (int32_t)cf_round((int64_t)r2 * t, 30u);                 /* -1/7! */
    t = 8947849 + (int32_t)cf_round((int64_t)r2 * t, 30u);                 /* 1/5! */
    t = -178956971 + (int32_t)cf_round((int64_t)r2 * t, 30u);              /* -1/3! */
    int32_t sn = (int32_t)cf_round((int64_t)r * ((1 << 30) + (int32_t)cf_round((int64_t)r2 * t, 30u)), 30u);
    t = -296;                                                              /* -1/10! */
    t = 26631 + (int32_t)cf_round((int64_t)r2 * t, 30u);                   /* 1/8! */
    t = -1491308 + (int32_t)cf_round((int64_t)r2 * t, 30u);                /* -1/6! */
    t = 44739243 + (int32_t)cf_round((int64_t)r2 * t, 30u);                /* 1/4! */
    t = -536870912 + (int32_t)cf_round((int64_t)r2 * t, 30u);              /* -1/2! */
    int32_t cs = (1 << 30) + (int32_t)cf_round((int64_t)r2 * t, 30u);
    switch (((unsigned)k) & 3u) {
    case 0u: *s = sn; *c = cs; break;
    case 1u: *s = cs; *c = -sn; break;
    case 2u: *s = -sn; *c = -cs; break;
    default: *s = -cs; *c = sn; break;
    }
}

/* y = (M x) >> q per row, rounded */
static void cf_matvec(const int32_t m[CF_MAX_STATES][CF_MAX_STATES], unsigned q, const int32_t *x, int64_t *y)
{
    for (unsigned i = 0; i < CF_MAX_STATES; i++) {
        y[i] = cf_round(cf_dot(m[i], x), q);
    }
}

static void cf_axis_pad(cfine_axis_params_t *a, unsigned n)
{
    for (unsigned i = 0; i < CF_MAX_STATES; i++) {
        for (unsigned j = 0; j < CF_MAX_STATES; j++) {
            if (i >= n || j >= n) {
                a->phic[i][j] = 0;
                a->phif[i][j] = 0;
            }
        }
        for (unsigned j = 0; j < CF_MAX_ELEMS; j++) {
            if (i >= n || 2u * j + 2u > n) { /* node j < n-hat = n / 2 - 1 */
                a->gamn[i][j] = 0;
            }
        }
        if (i >= n) {
            a->gamc[i] = a->gamfu[i] = a->gamfd[i] = a->k[i] = a->rest[i] = a->gamcn[i] = 0;
            a->x_q[i] = 0;
        }
    }
}

/* the padded Phi_f a check iterates: module static (the checks are not reentrant, as the
 * shaper's design workspace); the parameters themselves are checked in place (no copy: the
 * STM32's RAM) */
static int32_t cf_phif_scratch[CF_MAX_STATES][CF_MAX_STATES];

/* the fine observer's error dynamics e <- Phi_f e decay (cfine.h) */
static bool cf_error_decays(const cfine_axis_params_t *a, unsigned n, unsigned period)
{
    const int32_t start = 1 << 20, limit = 1 << 30;
    const uint32_t steps = CF_CHECK_TICKS / period;
    const uint32_t half = steps / 2u, win = steps / 8u;
    int32_t e[CF_MAX_STATES] = {0};
    int64_t t[CF_MAX_STATES];
    int32_t peak1 = 0, peak2 = 0;
    for (unsigned i = 0; i < CF_MAX_STATES; i++) { /* entries beyond the n states: zero */
        for (unsigned j = 0; j < CF_MAX_STATES; j++) {
            cf_phif_scratch[i][j] = (i < n && j < n) ? a->phif[i][j] : 0;
        }
    }
    for (unsigned i = 0; i < n; i++) {
        e[i] = start;
    }
    for (uint32_t k = 0; k < steps; k++) {
        cf_matvec((const int32_t(*)[CF_MAX_STATES])cf_phif_scratch, a->phif_q, e, t);
        for (unsigned i = 0; i < n; i++) {
            e[i] = fx_sat32(t[i]);
            int32_t m = fx_abs_sat(e[i]);
            if (m >= limit) {
                return false;
            }
            if (k >= half - win && k < half && m > peak1) {
                peak1 = m;
            }
            if (k >= steps - win && m > peak2) {
                peak2 = m;
            }
        }
    }
    return peak2 <= (start >> 10) || peak2 < peak1 / 2;
}

/* every check of cfine_configure, on the parameters as given */
static int cf_check(const cfine_params_t *p)
{
    if (p->n_hat < 1u || p->n_hat > CF_MAX_ELEMS || p->period_ticks < 1u || p->period_ticks > CF_MAX_PERIOD) {
        return CTL_ERR_PARAM;
    }
    unsigned n = 2u * ((unsigned)p->n_hat + 1u);
    for (unsigned a = 0; a < CF_AXES; a++) {
        if (!cf_axis_ok(&p->ax[a], n)) {
            return CTL_ERR_PARAM;
        }
    }
    if (p->nhat > 1u || !cf_entries_ok(p->xd, p->n_hat) || !cf_entries_ok(p->uzf, p->n_hat) ||
        !cf_entries_ok(&p->grav, 1u)) {
        return CTL_ERR_PARAM;
    }
    for (unsigned a = 0; a < CF_AXES; a++) {
        if (!cf_error_decays(&p->ax[a], n, p->period_ticks)) {
            return CTL_ERR_UNSTABLE;
        }
    }
    return CTL_OK;
}

int cfine_check(const cfine_params_t *p)
{
    return p == NULL ? CTL_ERR_ARG : cf_check(p);
}

int cfine_configure(cfine_t *c, const cfine_params_t *p)
{
    if (c == NULL || p == NULL) {
        return CTL_ERR_ARG;
    }
    int rc = cf_check(p);
    if (rc != CTL_OK) {
        return rc;
    }
    unsigned n = 2u * ((unsigned)p->n_hat + 1u);
    c->p = *p;
    for (unsigned i = p->n_hat; i < CF_MAX_ELEMS; i++) { /* beyond the n-hat nodes: zero */
        c->p.xd[i] = c->p.uzf[i] = 0;
    }
    for (unsigned a = 0; a < CF_AXES; a++) {
        cf_axis_pad(&c->p.ax[a], n); /* entries beyond the n states: zero (cf_dot runs over all) */
    }
    c->n = (uint8_t)n;
    /* (Q^f)^T of eq. 2 at (theta^f, phi^f): rows = columns of Q^f */
    int32_t st = fx_sin_q30(p->theta_f), ct = fx_cos_q30(p->theta_f);
    int32_t sp = fx_sin_q30(p->phi_f), cp = fx_cos_q30(p->phi_f);
    c->qf[0][0] = fx_mul_q(sp, ct, 30u);
    c->qf[0][1] = fx_mul_q(sp, st, 30u);
    c->qf[0][2] = cp;
    c->qf[1][0] = fx_neg_sat(st);
    c->qf[1][1] = ct;
    c->qf[1][2] = 0;
    c->qf[2][0] = fx_neg_sat(fx_mul_q(cp, ct, 30u));
    c->qf[2][1] = fx_neg_sat(fx_mul_q(cp, st, 30u));
    c->qf[2][2] = sp;
    c->sin_phi_f = sp;
    c->cos_phi_f = cp;
    c->configured = true;
    cfine_stop(c);
    return CTL_OK;
}

void cfine_stop(cfine_t *c)
{
    c->phase = CF_PHASE_OFF;
    c->have_tracker = false;
    for (unsigned a = 0; a < CF_AXES; a++) {
        c->u[a] = 0;
        c->w_acc[a] = 0;
        for (unsigned i = 0; i < CF_MAX_STATES; i++) {
            c->x[a][i] = 0;
            c->x_used[a][i] = 0;
        }
    }
    for (unsigned i = 0; i < 3u; i++) {
        c->tracker[i] = 0;
        c->delta[i] = 0;
    }
}

void cfine_start(cfine_t *c, uint32_t tick, const int32_t theta[CF_AXES], const int32_t w0[CF_AXES])
{
    if (c == NULL || !c->configured) {
        return;
    }
    const int32_t fin[CF_AXES] = {c->p.theta_f, c->p.phi_f};
    unsigned nh = c->p.n_hat;
    for (unsigned a = 0; a < CF_AXES; a++) {
        const cfine_axis_params_t *ap = &c->p.ax[a];
        int32_t off = fx_sub_sat(theta[a], fin[a]); /* theta'_0 of eq. 39, Q27 */
        int32_t s = off;
        if (c->p.nhat != 0u && a == 1u) { /* eq. 25 at phi(0): the gravity term of eq. 49 in full */
            int32_t sn, cs;
            cf_sincos(theta[a], &sn, &cs);
            s = fx_rshift_round_sat((int64_t)sn - c->sin_phi_f, 3u);
        }
        for (unsigned i = 0; i < CF_MAX_STATES; i++) {
            c->x[a][i] = fx_sat32(cf_round((int64_t)ap->rest[i] * s, ap->rest_q));
            c->x_used[a][i] = 0; /* the first update (this tick) sets it */
        }
        c->x[a][nh] = fx_q_convert(off, FXS_ANGLE_Q, ap->x_q[nh]);
        c->x[a][2u * nh + 1u] = fx_q_convert(w0[a], FXS_ANG_VEL_Q, ap->x_q[2u * nh + 1u]);
        /* w = w_acc * 16 / FXS_TICK_HZ: w_acc = w0 * FXS_TICK_HZ / 16 */
        c->w_acc[a] = ((int64_t)w0[a] * FXS_TICK_HZ + 8) >> 4;
        c->u[a] = 0;
    }
    for (unsigned i = 0; i < 3u; i++) {
        c->tracker[i] = 0;
        c->delta[i] = 0;
    }
    c->have_tracker = false;
    c->start_tick = tick;
    c->phase = CF_PHASE_COARSE;
}

/* eq. 58 from the held tracker reading: delta = (Q^f)^T x* - [l + d, 0, U_z^f(n)] */
static void cf_delta(cfine_t *c)
{
    const int32_t off[3] = {c->p.l_plus_d, 0, c->p.uz_f_tip};
    for (unsigned i = 0; i < 3u; i++) {
        int64_t acc = 0;
        for (unsigned j = 0; j < 3u; j++) {
            acc += (int64_t)c->qf[i][j] * c->tracker[j];
        }
        c->delta[i] = fx_sat32(fx_rshift_round64(acc, 30u) - off[i]);
    }
}

/* eq. 70: |theta_hat - theta^f| <= theta^e and |phi_hat - phi^f| <= phi^e */
static bool cf_switch_ready(const cfine_t *c)
{
    unsigned idx = c->p.n_hat;
    for (unsigned a = 0; a < CF_AXES; a++) {
        int32_t off = fx_q_convert(c->x[a][idx], c->p.ax[a].x_q[idx], FXS_ANGLE_Q);
        if (fx_abs_sat(off) > c->p.ax[a].sw) {
            return false;
        }
    }
    return c->have_tracker;
}

#define CF_COEF_MAX (((int64_t)1 << 29) - 1)

static inline int32_t cf_coef(int64_t v)
{
    return (int32_t)(v > CF_COEF_MAX ? CF_COEF_MAX : (v < -CF_COEF_MAX ? -CF_COEF_MAX : v));
}

/* N-hat of eqs. 47 (theta axis) and 49 (phi axis) per observer node, m/s^2 Q20, at the
 * estimate the update uses and the held theta_dd = u1 (cfine.h). Each N(i) is a sum of
 * node vectors (X_i + d, U_z^f, U', U_dot) times scalars of the joint motion (Q20, < 2^31);
 * every product is 32 x 32 bits, the node sums < 5 * 2^60. */
static void cf_nhat(const cfine_t *c, int32_t nn[CF_AXES][CF_MAX_ELEMS])
{
    const cfine_params_t *p = &c->p;
    unsigned nh = p->n_hat, r = 2u * nh + 1u;
    const int32_t *x1 = c->x_used[0], *x2 = c->x_used[1];
    const uint8_t *q1 = p->ax[0].x_q, *q2 = p->ax[1].x_q;
    int32_t phio = fx_q_convert(x2[nh], q2[nh], FXS_ANGLE_Q); /* phi' */
    int32_t sp, cp;
    cf_sincos(fx_add_sat(p->phi_f, phio), &sp, &cp);
    int32_t spf = c->sin_phi_f, cpf = c->cos_phi_f;
    int32_t thd = cf_to_q24(x1[r], q1[r]), phd = cf_to_q24(x2[r], q2[r]); /* rad/s Q24 */
    /* theta_dd clamped at +-256 rad/s^2 (far beyond the coarse law's) and the rate products at
     * +-2^29 (Q20): then every coefficient below is < 2^31 by construction */
    int32_t u1 = c->u[0] > (1 << 28) ? (1 << 28) : (c->u[0] < -(1 << 28) ? -(1 << 28) : c->u[0]);
    int32_t tt = cf_coef(cf_round((int64_t)thd * thd, 28u)); /* theta_dot^2, 1/s^2 Q20 */
    int32_t pp = cf_coef(cf_round((int64_t)phd * phd, 28u)); /* phi_dot^2 */
    int32_t pt = cf_coef(cf_round((int64_t)phd * thd, 28u)); /* phi_dot theta_dot */
    int32_t cth = (int32_t)(2 * cf_round((int64_t)cp * thd, 34u)); /* 2 cos(phi) theta_dot, 1/s Q20, < 2^28 */
    int64_t sp_pt = 2 * cf_round((int64_t)sp * pt, 30u);
    /* eq. 47: N1 = [(sin phi^f - sin phi)(X+d) + cos phi U_z - cos phi^f U_z^f] theta_dd + theta_dot^2 U_y
     *              + 2 cos phi theta_dot U_z_dot - 2 [cos phi (X+d) + sin phi U_z] phi_dot theta_dot,
     * U_z = U_z^f + U_z' */
    int32_t a_x = (int32_t)(cf_round((int64_t)spf * u1 - (int64_t)sp * u1, 30u) - 2 * cf_round((int64_t)cp * pt, 30u));
    int32_t a_f = (int32_t)(cf_round((int64_t)cp * u1 - (int64_t)cpf * u1, 30u) - sp_pt);
    int32_t a_u = (int32_t)(cf_round((int64_t)cp * u1, 30u) - sp_pt);
    /* eq. 49: N2 = -cos phi U_y theta_dd + [cos^2 phi U_z - sin phi cos phi (X+d)] theta_dot^2
     *              + U_z phi_dot^2 - 2 cos phi theta_dot U_y_dot - g [sin phi - sin phi^f - cos phi^f phi'] */
    int32_t b_x = (int32_t)(-cf_round((int64_t)(int32_t)cf_round((int64_t)sp * cp, 30u) * tt, 30u));
    int32_t b_z = (int32_t)(cf_round((int64_t)(int32_t)cf_round((int64_t)cp * cp, 30u) * tt, 30u) + pp);
    int32_t b_y = (int32_t)(-cf_round((int64_t)cp * u1, 30u));
    int32_t gb = fx_rshift_round_sat((int64_t)sp - spf - cf_round((int64_t)cpf * phio, 27u), 2u); /* Q28 */
    int32_t grav = (int32_t)(-cf_round((int64_t)p->grav * gb, 32u));                          /* Q20 */
    for (unsigned i = 0; i < nh; i++) {
        int32_t xd = p->xd[i], uzf = p->uzf[i];
        int32_t uy = cf_to_q24(x1[i], q1[i]), uz = cf_to_q24(x2[i], q2[i]);
        int32_t uyd = cf_to_q24(x1[nh + 1u + i], q1[nh + 1u + i]);
        int32_t uzd = cf_to_q24(x2[nh + 1u + i], q2[nh + 1u + i]);
        nn[0][i] = fx_sat32(cf_round((int64_t)xd * a_x + (int64_t)uzf * a_f + (int64_t)uz * a_u + (int64_t)uy * tt +
                                         (int64_t)uzd * cth, 24u));
        nn[1][i] = fx_sat32(cf_round((int64_t)xd * b_x + (int64_t)uzf * b_z + (int64_t)uz * b_z + (int64_t)uy * b_y -
                                         (int64_t)uyd * cth, 24u) + grav);
    }
}

/* one axis at an update tick, the law: the estimate used is kept in x_used (double buffer)
 * and u of the phase computed (held to the next update) */
static void cf_axis_law(cfine_t *c, unsigned a)
{
    const cfine_axis_params_t *ap = &c->p.ax[a];
    unsigned nh = c->p.n_hat;
    int32_t *xu = c->x_used[a];
    for (unsigned i = 0; i < CF_MAX_STATES; i++) {
        xu[i] = c->x[a][i];
    }
    if (c->phase == CF_PHASE_FINE) {
        c->u[a] = fx_sat32(-cf_round(cf_dot(ap->k, xu), ap->k_q)); /* eq. 66: u = -C alpha_hat */
    } else {
        /* eqs. 68-69: u = c (theta^f - theta_hat) - d theta_hat_dot, c, d Q16 */
        int32_t th = fx_q_convert(xu[nh], ap->x_q[nh], FXS_ANGLE_Q);
        int32_t thd = fx_q_convert(xu[2u * nh + 1u], ap->x_q[2u * nh + 1u], FXS_ANG_VEL_Q);
        int64_t s = (int64_t)ap->c_pd * th + (int64_t)ap->d_pd * thd * 8; /* Q43 */
        c->u[a] = fx_sat32(-fx_rshift_round64(s, 23u));
    }
}

/* one axis at an update tick, the observer's step over Delta t (nn: N-hat per node, or NULL) */
static void cf_axis_propagate(cfine_t *c, unsigned a, int32_t delta, const int32_t *nn)
{
    const cfine_axis_params_t *ap = &c->p.ax[a];
    int32_t *x = c->x[a];
    const int32_t *xu = c->x_used[a];
    int32_t u = c->u[a];
    int64_t y[CF_MAX_STATES];
    if (c->phase == CF_PHASE_FINE) {
        cf_matvec(ap->phif, ap->phif_q, xu, y);                /* eq. 85 over Delta t, u and delta held (86-87) */
        for (unsigned i = 0; i < CF_MAX_STATES; i++) {
            int64_t v = y[i] + cf_round((int64_t)ap->gamfu[i] * u, ap->gamfu_q) +
                        cf_round((int64_t)ap->gamfd[i] * delta, ap->gamfd_q);
            x[i] = fx_sat32(v);
        }
    } else if (nn != NULL) {
        /* eq. 67 with N-hat over Delta t: Phi_c x + Gam_c u + Gam_n N-hat in one sum (phic_q) */
        for (unsigned i = 0; i < CF_MAX_STATES; i++) {
            const int32_t *g = ap->gamn[i];
            int64_t acc = cf_dot(ap->phic[i], xu) + (int64_t)ap->gamcn[i] * u + (int64_t)g[0] * nn[0] +
                          (int64_t)g[1] * nn[1] + (int64_t)g[2] * nn[2] + (int64_t)g[3] * nn[3];
            x[i] = fx_sat32(cf_round(acc, ap->phic_q));
        }
    } else {
        cf_matvec(ap->phic, ap->phic_q, xu, y);                /* eq. 67 without N-hat over Delta t */
        for (unsigned i = 0; i < CF_MAX_STATES; i++) {
            x[i] = fx_sat32(y[i] + cf_round((int64_t)ap->gamc[i] * u, ap->gamc_q));
        }
    }
}

int cfine_step(cfine_t *c, uint32_t tick, const int32_t tracker[3], bool tracker_valid, int32_t w_out[CF_AXES])
{
    if (c == NULL || c->phase == CF_PHASE_OFF) {
        return CF_PHASE_OFF;
    }
    if (tracker_valid && tracker != NULL) {
        for (unsigned i = 0; i < 3u; i++) {
            c->tracker[i] = tracker[i];
        }
        c->have_tracker = true;
    }
    /* the update ticks: multiples of Delta t (the tracker's schedule), from the first after the
     * start tick (the start's tick carries the start: it stays within the tick budget) */
    if (tick % c->p.period_ticks == 0u && tick != c->start_tick) {
        if (c->have_tracker) {
            cf_delta(c);
        }
        if (c->phase == CF_PHASE_COARSE && cf_switch_ready(c)) {
            c->phase = CF_PHASE_FINE; /* eq. 70 */
            c->switch_tick = tick;
        }
        cf_axis_law(c, 0u);
        cf_axis_law(c, 1u);
        int32_t nn[CF_AXES][CF_MAX_ELEMS] = {{0}};
        bool with_n = c->phase == CF_PHASE_COARSE && c->p.nhat != 0u;
        if (with_n) {
            cf_nhat(c, nn); /* from both axes' estimates: before either moves on */
        }
        cf_axis_propagate(c, 0u, c->delta[1], with_n ? nn[0] : NULL); /* theta axis: delta_y (eq. 59) */
        cf_axis_propagate(c, 1u, c->delta[2], with_n ? nn[1] : NULL); /* phi axis: delta_z (eq. 60) */
    }
    for (unsigned a = 0; a < CF_AXES; a++) {
        int64_t s = c->w_acc[a] + c->u[a]; /* w(k) = w(k-1) + u dt */
        s = s > CF_WACC_MAX ? CF_WACC_MAX : (s < -CF_WACC_MAX ? -CF_WACC_MAX : s);
        c->w_acc[a] = s;
        w_out[a] = fx_sat32(fx_rshift_round64(s * CF_W_MUL, 30u));
    }
    return c->phase;
}

int32_t cfine_est_angle(const cfine_t *c, unsigned axis)
{
    if (axis >= CF_AXES) {
        return 0;
    }
    unsigned idx = c->p.n_hat;
    int32_t off = fx_q_convert(c->x_used[axis][idx], c->p.ax[axis].x_q[idx], FXS_ANGLE_Q);
    return fx_add_sat(axis == 0u ? c->p.theta_f : c->p.phi_f, off);
}

int32_t cfine_est_rate(const cfine_t *c, unsigned axis)
{
    if (axis >= CF_AXES) {
        return 0;
    }
    unsigned idx = 2u * c->p.n_hat + 1u;
    return fx_q_convert(c->x_used[axis][idx], c->p.ax[axis].x_q[idx], FXS_ANG_VEL_Q);
}

int32_t cfine_est_deflection(const cfine_t *c, unsigned axis, unsigned i)
{
    if (axis >= CF_AXES || i >= c->p.n_hat) {
        return 0;
    }
    return fx_q_convert(c->x_used[axis][i], c->p.ax[axis].x_q[i], 27u);
}
