/* cmocka tests of firmware/core/inversion (De Luca-Siciliano): model algebra,
 * Gamma(eta) and its refusal, u* against a double-precision evaluation of the
 * section-3/4 formulas, internal dynamics at rest, parameter refusals, the sampled
 * form's correction against its double formula. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <cmocka.h>

#include "ctl_status.h"
#include "inversion.h"

static int32_t q(double v, int n) { return (int32_t)llround(v * (double)(1LL << n)); }
static double dq(int64_t v, int n) { return (double)v / (double)(1LL << n); }

/* the two-mode arm of the tests (4 ft link) */
static inversion_params_t params(double eta, double pe1, double pe2)
{
    inversion_params_t p = {0};
    p.n_modes = 2;
    p.b11_0 = q(0.3357, 24);
    p.m_link = q(0.3472, 24);
    p.m_load = q(0.01892, 24);
    p.j_load = q(0.001, 24);
    p.length = q(1.2192, 24);
    p.phi_e[0] = q(2.0, 28);
    p.phi_e[1] = q(-2.0, 28);
    p.dphi_e[0] = q(2.2, 28);
    p.dphi_e[1] = q(-5.0, 28);
    p.sigma[0] = q(0.26, 24);
    p.sigma[1] = q(-0.05, 24);
    p.k[0] = q(80.85, 12);
    p.k[1] = q(2897.8, 12);
    p.f[0] = q(1.8, 16);
    p.f[1] = q(10.8, 16);
    p.use_damping = true;
    p.eta = q(eta, 24);
    p.phi_eta[0] = q(pe1, 28);
    p.phi_eta[1] = q(pe2, 28);
    p.gamma_margin = q(0.05, 30);
    p.kp = q(2500.0, 16);
    p.kv = q(100.0, 16);
    return p;
}

/* double evaluation of section 2-4 with the raw parameters */
typedef struct {
    double b12[2], b22[2][2], g[2], p[2], h[2], gamma, beta0;
} model_d;

static model_d model_of(const inversion_params_t *ip)
{
    model_d m;
    double ml = dq(ip->m_load, 24), jl = dq(ip->j_load, 24), mb = dq(ip->m_link, 24), L = dq(ip->length, 24);
    double pe[2] = {dq(ip->phi_e[0], 28), dq(ip->phi_e[1], 28)}, dpe[2] = {dq(ip->dphi_e[0], 28), dq(ip->dphi_e[1], 28)};
    for (int i = 0; i < 2; i++) {
        m.b12[i] = ml * L * pe[i] + jl * dpe[i] + dq(ip->sigma[i], 24);
        for (int j = 0; j < 2; j++) {
            m.b22[i][j] = ml * pe[i] * pe[j] + jl * dpe[i] * dpe[j] + (i == j ? mb : 0.0);
        }
    }
    double det = m.b22[0][0] * m.b22[1][1] - m.b22[0][1] * m.b22[1][0];
    double inv[2][2] = {{m.b22[1][1] / det, -m.b22[0][1] / det}, {-m.b22[1][0] / det, m.b22[0][0] / det}};
    double eta = dq(ip->eta, 24);
    for (int i = 0; i < 2; i++) {
        m.p[i] = eta > 0 ? dq(ip->phi_eta[i], 28) / eta : 0.0;
    }
    for (int i = 0; i < 2; i++) {
        m.g[i] = inv[i][0] * m.b12[0] + inv[i][1] * m.b12[1];
        m.h[i] = inv[i][0] * m.p[0] + inv[i][1] * m.p[1];
    }
    m.gamma = 1.0 - (m.p[0] * m.g[0] + m.p[1] * m.g[1]);
    m.beta0 = dq(ip->b11_0, 24) - (m.b12[0] * m.g[0] + m.b12[1] * m.g[1]);
    return m;
}

static double ustar_d(const inversion_params_t *ip, const model_d *m, double a, double thd, const double *d,
                      const double *dd)
{
    double ml = dq(ip->m_load, 24);
    double pe[2] = {dq(ip->phi_e[0], 28), dq(ip->phi_e[1], 28)};
    double s = pe[0] * d[0] + pe[1] * d[1], sd = pe[0] * dd[0] + pe[1] * dd[1];
    double n[2];
    for (int i = 0; i < 2; i++) {
        n[i] = -ml * thd * thd * pe[i] * s + dq(ip->k[i], 12) * d[i] + dq(ip->f[i], 16) * dd[i];
    }
    double n1 = 2.0 * ml * thd * s * sd;
    double beta = m->beta0 + ml * s * s;
    return n1 + beta / m->gamma * (a + m->h[0] * n[0] + m->h[1] * n[1]) - (m->g[0] * n[0] + m->g[1] * n[1]);
}

static void test_gamma_and_refusal(void **state)
{
    (void)state;
    inversion_t inv;
    inversion_params_t p = params(0.0, 0, 0);
    assert_int_equal(inversion_configure(&inv, &p), CTL_OK);
    assert_int_equal(inversion_gamma_q30(&inv), 1 << 30); /* Gamma(0) = 1 exactly */
    p = params(0.3, 0.1, -0.15);
    model_d m = model_of(&p);
    assert_int_equal(inversion_configure(&inv, &p), CTL_OK);
    assert_true(fabs(dq(inversion_gamma_q30(&inv), 30) - m.gamma) < 1e-8);
    /* an out-of-phase point (Gamma < margin) is refused, *inv unchanged */
    inversion_params_t bad = params(0.6096, 1.6, 0.5);
    int32_t g = 0;
    assert_int_equal(inversion_gamma_of(&bad, &g), CTL_OK);
    assert_true(dq(g, 30) < 0.05);
    assert_true(fabs(dq(g, 30) - model_of(&bad).gamma) < 1e-8);
    assert_int_equal(inversion_configure(&inv, &bad), CTL_ERR_GAMMA);
    assert_true(fabs(dq(inversion_gamma_q30(&inv), 30) - m.gamma) < 1e-8);
    /* margin itself refused (<=) */
    inversion_params_t edge = p;
    edge.gamma_margin = q(m.gamma, 30) + 1000;
    assert_int_equal(inversion_configure(&inv, &edge), CTL_ERR_GAMMA);
}

static void test_refused_parameters(void **state)
{
    (void)state;
    inversion_t inv;
    inversion_params_t p;
    p = params(0, 0, 0);
    p.n_modes = 5;
    assert_int_equal(inversion_configure(&inv, &p), CTL_ERR_PARAM);
    p = params(0, 0, 0);
    p.n_modes = 0;
    assert_int_equal(inversion_configure(&inv, &p), CTL_ERR_PARAM);
    p = params(0, 0, 0);
    p.k[1] = 0;
    assert_int_equal(inversion_configure(&inv, &p), CTL_ERR_PARAM);
    p = params(1.3, 0.1, 0.1); /* eta >= L */
    assert_int_equal(inversion_configure(&inv, &p), CTL_ERR_PARAM);
    p = params(0, 0, 0);
    p.m_link = 0;
    assert_int_equal(inversion_configure(&inv, &p), CTL_ERR_PARAM);
    p = params(0, 0, 0);
    p.b11_0 = q(0.01, 24); /* b11 - B12^T B22^-1 B12 <= 0: not positive definite */
    assert_int_equal(inversion_configure(&inv, &p), CTL_ERR_SINGULAR);
    assert_int_equal(inversion_configure(NULL, &p), CTL_ERR_ARG);
}

static void test_ustar_against_double(void **state)
{
    (void)state;
    const double etas[2] = {0.0, 0.3};
    for (int e = 0; e < 2; e++) {
        inversion_t inv;
        inversion_params_t p = params(etas[e], 0.1, -0.15);
        model_d m = model_of(&p);
        assert_int_equal(inversion_configure(&inv, &p), CTL_OK);
        double worst = 0.0;
        for (int t = 0; t < 200; t++) {
            double a = -25.0 + 0.25 * t, thd = -2.0 + 0.02 * t;
            double d[2] = {0.01 * sin(0.1 * t), 0.0003 * cos(0.3 * t)};
            double dd[2] = {0.2 * cos(0.07 * t), 0.01 * sin(0.2 * t)};
            inversion_state_t st = {0, q(thd, 24), {q(d[0], 27), q(d[1], 27), 0, 0}, {q(dd[0], 24), q(dd[1], 24), 0, 0}};
            double dqd[2] = {dq(st.delta[0], 27), dq(st.delta[1], 27)}, dqdd[2] = {dq(st.delta_dot[0], 24), dq(st.delta_dot[1], 24)};
            double want = ustar_d(&p, &m, dq(q(a, 20), 20), dq(st.theta_dot, 24), dqd, dqdd);
            double got = dq(inversion_ustar(&inv, q(a, 20), &st), 20);
            worst = fmax(worst, fabs(got - want));
        }
        assert_true(worst < 2e-5); /* N m: a few LSB of Q20 */
    }
}

static void test_pd_terms_and_rest(void **state)
{
    (void)state;
    inversion_t inv;
    inversion_params_t p = params(0.0, 0, 0);
    model_d m = model_of(&p);
    assert_int_equal(inversion_configure(&inv, &p), CTL_OK);
    /* at rest with no deflection, u_CL,PD = beta0 (kp e + kv e_dot): the PD of section 3.2 */
    inversion_ref_t r = {q(0.01, 27), q(0.1, 24), 0};
    inversion_state_t st = {0, 0, {0, 0, 0, 0}, {0, 0, 0, 0}};
    double want = m.beta0 * (2500.0 * 0.01 + 100.0 * 0.1);
    assert_true(fabs(dq(inversion_cl(&inv, &r, &st), 20) - want) < 1e-4);
    /* open loop at rest: the reference deflection stays zero and u_OL,PD is the same PD */
    inversion_ref_t r0 = {q(0.5, 27), 0, 0};
    for (int k = 0; k < 1000; k++) {
        inversion_advance(&inv, &r0);
    }
    inversion_state_t d;
    inversion_ref_state(&inv, &r0, &d);
    assert_int_equal(d.delta[0], 0);
    assert_int_equal(d.delta_dot[1], 0);
    assert_int_equal(d.theta, r0.y);
    assert_true(fabs(dq(inversion_ol(&inv, &r0, q(0.49, 27), 0), 20) - m.beta0 * 2500.0 * 0.01) < 1e-4);
    /* a constant acceleration reference deflects the link against it (delta_dd = -g a at t = 0) */
    inversion_reset(&inv);
    inversion_ref_t ra = {0, 0, q(10.0, 20)};
    inversion_advance(&inv, &ra);
    inversion_ref_state(&inv, &ra, &d);
    double dd0 = dq(d.delta_dot[0], 24);
    assert_true(fabs(dd0 - (-m.g[0] * 10.0 * 0.001)) < 1e-6);
}

/* the linearised law Kx of inversion.h, double (K diagonal, F as the law uses it) */
static void kx_d(const inversion_params_t *ip, const model_d *m, double kx[6])
{
    double b = m->beta0 / m->gamma, kp = dq(ip->kp, 16), kv = dq(ip->kv, 16);
    kx[0] = -b * kp;
    kx[3] = -b * kv;
    for (int i = 0; i < 2; i++) {
        double k = dq(ip->k[i], 12), f = ip->use_damping ? dq(ip->f[i], 16) : 0.0;
        kx[1 + i] = b * (-kp * m->p[i] + k * m->h[i]) - k * m->g[i];
        kx[4 + i] = b * (-kv * m->p[i] + f * m->h[i]) - f * m->g[i];
    }
}

static void test_sampled_form(void **state)
{
    (void)state;
    inversion_t paper, smp;
    inversion_params_t p = params(0.3, 0.1, -0.15);
    model_d m = model_of(&p);
    assert_int_equal(inversion_configure(&paper, &p), CTL_OK);
    /* the paper's form: inversion_cl_step is inversion_cl */
    inversion_ref_t r = {q(0.2, 27), q(0.5, 24), q(3.0, 20)};
    inversion_state_t st = {q(0.19, 27), q(0.47, 24), {q(0.002, 27), q(-0.0001, 27), 0, 0}, {q(0.03, 24), q(-0.002, 24), 0, 0}};
    assert_int_equal(inversion_cl_step(&paper, &r, &st), inversion_cl(&paper, &r, &st));
    /* the sampled form with a zero correction is the paper's law too */
    inversion_params_t z = p;
    z.form = INV_FORM_SAMPLED;
    z.amp_pole = q(0.0019, 30);
    assert_int_equal(inversion_configure(&smp, &z), CTL_OK);
    for (int k = 0; k < 5; k++) {
        assert_int_equal(inversion_cl_step(&smp, &r, &st), inversion_cl(&paper, &r, &st));
    }
    /* with a correction: u = u_CL,PD + dK^T (x - x_d) + dk_tau e, e+ = c e + (1 - c) (Kd^T dx + dk_tau e) */
    inversion_params_t s = z;
    const double dk[6] = {1078.5, 608.8, -2045.6, 33.15, 19.71, -167.36}, dkt = -0.0332, c = 0.0019;
    s.dk_theta = q(dk[0], 8);
    s.dk_delta[0] = q(dk[1], 8);
    s.dk_delta[1] = q(dk[2], 8);
    s.dk_theta_dot = q(dk[3], 12);
    s.dk_delta_dot[0] = q(dk[4], 12);
    s.dk_delta_dot[1] = q(dk[5], 12);
    s.dk_tau = q(dkt, 24);
    s.amp_pole = q(c, 30);
    assert_int_equal(inversion_configure(&smp, &s), CTL_OK);
    double kx[6], e = 0.0, worst = 0.0;
    kx_d(&s, &m, kx);
    for (int k = 0; k < 50; k++) {
        inversion_ref_t rk = {q(0.2 + 0.001 * k, 27), q(0.5, 24), q(3.0 * cos(0.1 * k), 20)};
        inversion_state_t d;
        inversion_ref_state(&smp, &rk, &d);
        inversion_state_t sk = {d.theta + q(1e-4 * sin(0.3 * k), 27), d.theta_dot + q(0.01 * cos(0.2 * k), 24),
                                {d.delta[0] + q(2e-5 * k, 27), d.delta[1] - q(1e-6, 27), 0, 0},
                                {d.delta_dot[0] + q(1e-3, 24), d.delta_dot[1] + q(2e-4 * sin(0.5 * k), 24), 0, 0}};
        double dx[6] = {dq(sk.theta - d.theta, 27), dq(sk.delta[0] - d.delta[0], 27), dq(sk.delta[1] - d.delta[1], 27),
                        dq(sk.theta_dot - d.theta_dot, 24), dq(sk.delta_dot[0] - d.delta_dot[0], 24),
                        dq(sk.delta_dot[1] - d.delta_dot[1], 24)};
        double corr = dkt * e, lin = dkt * e;
        for (int i = 0; i < 6; i++) {
            double dki = i == 0 ? dq(s.dk_theta, 8) : (i < 3 ? dq(s.dk_delta[i - 1], 8)
                                                       : (i == 3 ? dq(s.dk_theta_dot, 12) : dq(s.dk_delta_dot[i - 4], 12)));
            corr += dki * dx[i];
            lin += (kx[i] + dki) * dx[i];
        }
        double want = dq(inversion_cl(&paper, &rk, &sk), 20) + corr;
        double got = dq(inversion_cl_step(&smp, &rk, &sk), 20);
        worst = fmax(worst, fabs(got - want));
        e = c * e + (1.0 - c) * lin;
        assert_true(fabs(dq(smp.e_tau, 20) - e) < 1e-4 + 1e-5 * fabs(e));
        inversion_advance(&smp, &rk);
        inversion_advance(&paper, &rk);
    }
    assert_true(worst < 1e-4); /* N m */
    /* reset clears the amplifier deviation */
    inversion_reset(&smp);
    assert_int_equal(smp.e_tau, 0);
    /* refused: an unknown form, a pole outside [0, 1) */
    inversion_params_t bad = s;
    bad.form = 2;
    assert_int_equal(inversion_configure(&smp, &bad), CTL_ERR_PARAM);
    bad = s;
    bad.amp_pole = 1 << 30;
    assert_int_equal(inversion_configure(&smp, &bad), CTL_ERR_PARAM);
    bad.amp_pole = -1;
    assert_int_equal(inversion_configure(&smp, &bad), CTL_ERR_PARAM);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gamma_and_refusal),
        cmocka_unit_test(test_refused_parameters),
        cmocka_unit_test(test_ustar_against_double),
        cmocka_unit_test(test_pd_terms_and_rest),
        cmocka_unit_test(test_sampled_form),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
