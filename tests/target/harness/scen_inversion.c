#include "scen_inversion.h"

#include "ctl_status.h"
#include "inversion.h"

static inversion_t scen_inversion_law;

static void scen_inversion_take4(int32_t dst[INV_MAX_MODES], const int32_t *src)
{
    for (uint32_t i = 0; i < INV_MAX_MODES; i++) {
        dst[i] = src[i];
    }
}

static int scen_inversion_init(const int32_t *cfg, uint32_t n_cfg)
{
    inversion_params_t p = { 0 }; /* the paper's form (scenarios 3, 4 give its 35 words) */
    if (n_cfg != 35u) {
        return -1;
    }
    p.n_modes = (uint8_t)cfg[0];
    p.b11_0 = cfg[1];
    p.m_link = cfg[2];
    p.m_load = cfg[3];
    p.j_load = cfg[4];
    p.length = cfg[5];
    scen_inversion_take4(p.phi_e, &cfg[6]);
    scen_inversion_take4(p.dphi_e, &cfg[10]);
    scen_inversion_take4(p.sigma, &cfg[14]);
    scen_inversion_take4(p.k, &cfg[18]);
    scen_inversion_take4(p.f, &cfg[22]);
    p.use_damping = cfg[26] != 0;
    p.eta = cfg[27];
    scen_inversion_take4(p.phi_eta, &cfg[28]);
    p.gamma_margin = cfg[32];
    p.kp = cfg[33];
    p.kv = cfg[34];
    return inversion_configure(&scen_inversion_law, &p) == CTL_OK ? 0 : -1;
}

static void scen_inversion_state(const int32_t *in, inversion_ref_t *r, inversion_state_t *s)
{
    r->y = in[0];
    r->y_d = in[1];
    r->y_dd = in[2];
    s->theta = in[3];
    s->theta_dot = in[4];
    scen_inversion_take4(s->delta, &in[5]);
    scen_inversion_take4(s->delta_dot, &in[9]);
}

/* What the closed-loop controller computes each tick: u_CL,PD and the output y. */
static void scen_inversion_cl_step(uint32_t tick, const int32_t *in, int32_t *out)
{
    inversion_ref_t r;
    inversion_state_t s;
    (void)tick;
    scen_inversion_state(in, &r, &s);
    out[0] = inversion_cl(&scen_inversion_law, &r, &s);
    out[1] = inversion_output(&scen_inversion_law, &s);
    out[2] = inversion_output_rate(&scen_inversion_law, &s);
}

/* What the open-loop controller computes each tick: the reference state from the
 * internal dynamics, u_OL,PD on the measured joint, then one step of the dynamics. */
static void scen_inversion_ol_step(uint32_t tick, const int32_t *in, int32_t *out)
{
    inversion_ref_t r;
    inversion_state_t s;
    inversion_state_t ref;
    (void)tick;
    scen_inversion_state(in, &r, &s);
    out[0] = inversion_ol(&scen_inversion_law, &r, s.theta, s.theta_dot);
    inversion_ref_state(&scen_inversion_law, &r, &ref);
    out[1] = ref.theta;
    out[2] = ref.theta_dot;
    scen_inversion_take4(&out[3], ref.delta);
    scen_inversion_take4(&out[7], ref.delta_dot);
    inversion_advance(&scen_inversion_law, &r);
}

const replay_scenario_t scen_inversion_cl = { 3u, "one_link_inversion_cl", 13u, 3u, scen_inversion_init, 0, scen_inversion_cl_step };
const replay_scenario_t scen_inversion_ol = { 4u, "one_link_inversion_ol", 13u, 11u, scen_inversion_init, 0, scen_inversion_ol_step };
