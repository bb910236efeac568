#include "scen_ctl.h"

#include "ctl.h"

#define SCEN_CTL_HEAD (2u + 2u * SCEN_CTL_JOINT_WORDS + SCEN_CTL_INV_WORDS)
#define SCEN_CTL_MAX_MOVES 16u

static ctl_t scen_ctl;
static int32_t scen_ctl_moves[SCEN_CTL_MAX_MOVES][5];
static uint32_t scen_ctl_nmoves;
static uint32_t scen_ctl_next;

static void scen_ctl_inv(inversion_params_t *p, const int32_t *c)
{
    p->n_modes = (uint8_t)c[0];
    p->b11_0 = c[1];
    p->m_link = c[2];
    p->m_load = c[3];
    p->j_load = c[4];
    p->length = c[5];
    for (uint32_t i = 0; i < INV_MAX_MODES; i++) {
        p->phi_e[i] = c[6u + i];
        p->dphi_e[i] = c[10u + i];
        p->sigma[i] = c[14u + i];
        p->k[i] = c[18u + i];
        p->f[i] = c[22u + i];
        p->phi_eta[i] = c[28u + i];
    }
    p->use_damping = c[26] != 0;
    p->eta = c[27];
    p->gamma_margin = c[32];
    p->kp = c[33];
    p->kv = c[34];
    p->form = (uint8_t)c[35];
    p->dk_theta = c[36];
    for (uint32_t i = 0; i < INV_MAX_MODES; i++) {
        p->dk_delta[i] = c[37u + i];
        p->dk_delta_dot[i] = c[42u + i];
    }
    p->dk_theta_dot = c[41];
    p->dk_tau = c[46];
    p->amp_pole = c[47];
}

static void scen_ctl_joint(ctl_joint_params_t *jp, const int32_t *c)
{
    jp->amp = (uint8_t)c[0];
    jp->out_limit = c[1];
    jp->rate_limit = c[2];
    jp->bumpless_ticks = (uint32_t)c[3];
    jp->vel_filter_hz_q16 = (uint32_t)c[4];
    jp->pd.kp = c[5];
    jp->pd.kv = c[6];
    jp->pd.kff_v = c[7];
    jp->pd.kff_a = c[8];
    jp->fb_enabled = c[9] != 0;
    jp->fb.kp = c[10];
    jp->fb.ka = c[11];
    jp->fb.filter_order = (uint8_t)c[12];
    jp->fb.filter_cutoff_q16 = (uint32_t)c[13];
    jp->slew_enabled = c[14] != 0;
    jp->slew.type = (uint8_t)c[15];
    jp->slew.n_impulses = (uint8_t)c[16];
    jp->slew.n_modes = (uint8_t)c[17];
    for (uint32_t i = 0; i < 2u && i < SLEW_MAX_MODES; i++) {
        jp->slew.modes[i].freq_q16 = (uint32_t)c[18u + 2u * i];
        jp->slew.modes[i].zeta_q30 = c[19u + 2u * i];
    }
    jp->obs_enabled = false;
}

static int scen_ctl_init(const int32_t *cfg, uint32_t n_cfg)
{
    static ctl_params_t p;
    if (n_cfg < SCEN_CTL_HEAD + 1u) {
        return -1;
    }
    uint32_t nm = (uint32_t)cfg[SCEN_CTL_HEAD];
    if (nm > SCEN_CTL_MAX_MOVES || n_cfg != SCEN_CTL_HEAD + 1u + 5u * nm) {
        return -1;
    }
    p = (ctl_params_t){ 0 };
    p.n_joints = (uint8_t)cfg[0];
    p.inv_enabled = cfg[1] != 0;
    for (uint32_t j = 0; j < CTL_MAX_JOINTS; j++) {
        scen_ctl_joint(&p.joint[j], &cfg[2u + SCEN_CTL_JOINT_WORDS * j]);
    }
    scen_ctl_inv(&p.inv, &cfg[2u + 2u * SCEN_CTL_JOINT_WORDS]);
    ctl_init(&scen_ctl);
    if (ctl_configure(&scen_ctl, &p) != CTL_OK) {
        return -1;
    }
    for (uint32_t j = 0; j < p.n_joints; j++) {
        if (ctl_set_mode(&scen_ctl, j, (ctl_mode_t)cfg[2u + SCEN_CTL_JOINT_WORDS * j + 22u], 0u) != CTL_OK) {
            return -1;
        }
    }
    for (uint32_t i = 0; i < nm; i++) {
        for (uint32_t w = 0; w < 5u; w++) {
            scen_ctl_moves[i][w] = cfg[SCEN_CTL_HEAD + 1u + 5u * i + w];
        }
    }
    scen_ctl_nmoves = nm;
    scen_ctl_next = 0u;
    return 0;
}

static void scen_ctl_prepare(uint32_t tick)
{
    while (scen_ctl_next < scen_ctl_nmoves && (uint32_t)scen_ctl_moves[scen_ctl_next][0] == tick) {
        const int32_t *m = scen_ctl_moves[scen_ctl_next++];
        (void)ctl_move(&scen_ctl, (unsigned)m[1], m[2], (uint32_t)m[3], (ctl_profile_t)m[4], tick);
    }
}

static void scen_ctl_step(uint32_t tick, const int32_t *in, int32_t *out)
{
    ctl_inputs_t ci;
    ctl_outputs_t co;
    for (uint32_t j = 0; j < CTL_MAX_JOINTS; j++) {
        ci.theta[j] = in[j];
        ci.omega[j] = in[2u + j];
        ci.tip_acc[j] = in[4u + j];
        ci.strain[j] = 0;
    }
    for (uint32_t i = 0; i < CTL_MAX_MODES; i++) {
        ci.delta[i] = in[6u + i];
        ci.delta_dot[i] = in[10u + i];
    }
    ci.valid = (uint32_t)in[14];
    (void)ctl_step(&scen_ctl, tick, &ci, &co);
    for (uint32_t j = 0; j < CTL_MAX_JOINTS; j++) {
        const ctl_joint_out_t *o = &co.j[j];
        int32_t *w = &out[8u * j];
        w[0] = o->cmd;
        w[1] = (int32_t)((uint32_t)o->flags | ((uint32_t)o->mode << 8) | ((uint32_t)o->cmd_kind << 16));
        w[2] = o->theta_ref;
        w[3] = o->theta_sref;
        w[4] = o->omega_sref;
        w[5] = o->acc_filt;
        w[6] = o->y_out;
        w[7] = o->raw_cmd;
    }
}

const replay_scenario_t scen_ctl_two_link = { 7u, "two_link_composite", 15u, 16u, scen_ctl_init, scen_ctl_prepare,
                                              scen_ctl_step };
const replay_scenario_t scen_ctl_one_link = { 8u, "one_link_inversion", 15u, 16u, scen_ctl_init, scen_ctl_prepare,
                                              scen_ctl_step };
const replay_scenario_t scen_ctl_one_link_sampled = { 10u, "one_link_inversion_sampled", 15u, 16u, scen_ctl_init,
                                                      scen_ctl_prepare, scen_ctl_step };
