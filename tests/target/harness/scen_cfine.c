#include "scen_cfine.h"

#include "ctl.h"

static ctl_t scen_cf_ctl;

static const int32_t *scen_cf_take(int32_t *dst, const int32_t *src, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++) {
        dst[i] = src[i];
    }
    return src + n;
}

static void scen_cf_axis(cfine_axis_params_t *a, const int32_t *c)
{
    for (uint32_t i = 0; i < CF_MAX_STATES; i++) {
        a->x_q[i] = (uint8_t)c[i];
    }
    c += CF_MAX_STATES;
    a->phic_q = (uint8_t)c[0];
    a->gamc_q = (uint8_t)c[1];
    a->phif_q = (uint8_t)c[2];
    a->gamfu_q = (uint8_t)c[3];
    a->gamfd_q = (uint8_t)c[4];
    a->k_q = (uint8_t)c[5];
    a->rest_q = (uint8_t)c[6];
    c += 7;
    for (uint32_t i = 0; i < CF_MAX_STATES; i++) {
        c = scen_cf_take(a->phic[i], c, CF_MAX_STATES);
    }
    c = scen_cf_take(a->gamc, c, CF_MAX_STATES);
    for (uint32_t i = 0; i < CF_MAX_STATES; i++) {
        c = scen_cf_take(a->phif[i], c, CF_MAX_STATES);
    }
    c = scen_cf_take(a->gamfu, c, CF_MAX_STATES);
    c = scen_cf_take(a->gamfd, c, CF_MAX_STATES);
    c = scen_cf_take(a->k, c, CF_MAX_STATES);
    c = scen_cf_take(a->rest, c, CF_MAX_STATES);
    a->c_pd = c[0];
    a->d_pd = c[1];
    a->sw = c[2];
    c += 3;
    for (uint32_t i = 0; i < CF_MAX_STATES; i++) {
        c = scen_cf_take(a->gamn[i], c, CF_MAX_ELEMS);
    }
    (void)scen_cf_take(a->gamcn, c, CF_MAX_STATES);
}

static int scen_cf_init(const int32_t *cfg, uint32_t n_cfg)
{
    static ctl_params_t p;
    if (n_cfg != SCEN_CFINE_HEAD + CF_AXES * SCEN_CFINE_AXIS_WORDS) {
        return -1;
    }
    p = (ctl_params_t){ 0 };
    p.n_joints = 2;
    for (uint32_t j = 0; j < 2u; j++) {
        ctl_joint_params_t *jp = &p.joint[j];
        jp->amp = CTL_AMP_VELOCITY;
        jp->out_limit = cfg[0];
        jp->vel_filter_hz_q16 = 50u << 16;
    }
    p.cf_enabled = true;
    p.cf.n_hat = (uint8_t)cfg[1];
    p.cf.period_ticks = (uint8_t)cfg[2];
    p.cf.theta_f = cfg[3];
    p.cf.phi_f = cfg[4];
    p.cf.l_plus_d = cfg[5];
    p.cf.uz_f_tip = cfg[6];
    p.cf.nhat = (uint8_t)cfg[7];
    p.cf.grav = cfg[8];
    (void)scen_cf_take(p.cf.uzf, scen_cf_take(p.cf.xd, &cfg[9], CF_MAX_ELEMS), CF_MAX_ELEMS);
    for (uint32_t a = 0; a < CF_AXES; a++) {
        scen_cf_axis(&p.cf.ax[a], &cfg[SCEN_CFINE_HEAD + SCEN_CFINE_AXIS_WORDS * a]);
    }
    ctl_init(&scen_cf_ctl);
    if (ctl_configure(&scen_cf_ctl, &p) != CTL_OK) {
        return -1;
    }
    for (uint32_t j = 0; j < 2u; j++) {
        if (ctl_set_mode(&scen_cf_ctl, j, CTL_MODE_COARSE_FINE, 0u) != CTL_OK) {
            return -1;
        }
    }
    return 0;
}

static void scen_cf_prepare(uint32_t tick) { (void)tick; }

static void scen_cf_step(uint32_t tick, const int32_t *in, int32_t *out)
{
    ctl_inputs_t ci = { 0 };
    ctl_outputs_t co;
    ci.theta[0] = in[0];
    ci.theta[1] = in[1];
    for (uint32_t i = 0; i < 3u; i++) {
        ci.tracker[i] = in[2u + i];
    }
    ci.valid = (uint32_t)in[5];
    (void)ctl_step(&scen_cf_ctl, tick, &ci, &co);
    out[0] = co.j[0].cmd;
    out[1] = co.j[1].cmd;
    out[2] = (int32_t)((uint32_t)co.cf.phase | ((uint32_t)co.cf.update << 8));
    out[3] = co.cf.u[0];
    out[4] = co.cf.u[1];
    out[5] = co.cf.delta[0];
    out[6] = co.cf.delta[1];
    out[7] = co.cf.delta[2];
    out[8] = co.j[0].est_theta;
    out[9] = co.j[1].est_theta;
    out[10] = co.j[0].raw_cmd;
}

const replay_scenario_t scen_cfine = { 11u, "nbs_coarse_fine", 6u, 11u, scen_cf_init, scen_cf_prepare, scen_cf_step };
