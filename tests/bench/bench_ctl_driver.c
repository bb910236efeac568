/* bench_ctl_driver: runs ctl_step for N ticks in one scenario (for callgrind).
 * usage: bench_ctl_driver composite|shaped_fb|inv_ol|inv_cl_obs|pd N */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>

#include "ctl.h"

static int32_t q(double v, int n) { return (int32_t)llround(v * (double)(1LL << n)); }

static ctl_t ctl;
static ctl_params_t p;

static void two_link(void)
{
    memset(&p, 0, sizeof p);
    p.n_joints = 2;
    for (unsigned j = 0; j < 2; j++) {
        ctl_joint_params_t *jp = &p.joint[j];
        jp->amp = CTL_AMP_VELOCITY;
        jp->out_limit = q(10.0, 24);
        jp->bumpless_ticks = 20;
        jp->vel_filter_hz_q16 = 50u << 16;
        jp->pd.kp = q(3.0, 16);
        jp->pd.kff_v = q(1.0, 16);
        jp->fb_enabled = true;
        jp->fb.kp = q(2.86, 16);
        jp->fb.ka = q(-0.004, 20);
        jp->fb.filter_order = 8;
        jp->fb.filter_cutoff_q16 = 7u << 16;
        jp->slew_enabled = true;
        jp->slew.n_impulses = 2;
        jp->slew.n_modes = 2;
        jp->slew.modes[0].freq_q16 = (uint32_t)llround(1.07 * 65536);
        jp->slew.modes[0].zeta_q30 = q(0.11, 30);
        jp->slew.modes[1].freq_q16 = (uint32_t)llround(2.33 * 65536);
        jp->slew.modes[1].zeta_q30 = q(0.065, 30);
    }
}

static void one_link(bool obs)
{
    memset(&p, 0, sizeof p);
    p.n_joints = 1;
    ctl_joint_params_t *jp = &p.joint[0];
    jp->amp = CTL_AMP_TORQUE;
    jp->out_limit = q(20.0, 20);
    jp->vel_filter_hz_q16 = 100u << 16;
    jp->pd.kp = q(840.0, 16);
    jp->pd.kv = q(33.6, 16);
    p.inv_enabled = true;
    inversion_params_t *ip = &p.inv;
    ip->n_modes = 2;
    ip->b11_0 = q(0.3357, 24);
    ip->m_link = q(0.3472, 24);
    ip->m_load = q(0.01892, 24);
    ip->length = q(1.2192, 24);
    ip->phi_e[0] = q(2.0, 28);
    ip->phi_e[1] = q(1.66, 28);
    ip->dphi_e[0] = q(2.3, 28);
    ip->dphi_e[1] = q(7.8, 28);
    ip->sigma[0] = q(0.24, 24);
    ip->sigma[1] = q(-0.08, 24);
    ip->k[0] = q(80.85, 12);
    ip->k[1] = q(2897.8, 12);
    ip->gamma_margin = q(0.05, 30);
    ip->kp = q(2500.0, 16);
    ip->kv = q(100.0, 16);
    if (obs) {
        /* a 2-mode observer with dense matrices (cost is what matters here):
         * a contraction 0.99 I so the configure-time check accepts it */
        jp->obs_enabled = true;
        observer_params_t *o = &jp->obs;
        o->n_modes = 2;
        o->n_outputs = 2;
        o->out_kind[0] = OBS_Y_THETA;
        o->out_kind[1] = OBS_Y_TIP_ACC;
        o->u_q = 20;
        o->phi_q = 30;
        o->gam_q = 30;
        o->c_q = 30;
        o->d_q = 30;
        o->m_q = 30;
        for (unsigned i = 0; i < 6; i++) {
            o->x_q[i] = 24;
            for (unsigned k = 0; k < 6; k++) {
                o->phi[i][k] = i == k ? q(0.99, 30) : 1000;
            }
            o->gam[i] = 1000;
            o->m[i][0] = 1000;
            o->m[i][1] = 1000;
        }
        o->c[0][0] = q(1.0, 30);
        o->c[1][3] = q(0.5, 30);
    }
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: %s composite|shaped_fb|inv_ol|inv_cl_obs|pd N\n", argv[0]);
        return 2;
    }
    const char *s = argv[1];
    long n = atol(argv[2]);
    bool two = strcmp(s, "composite") == 0 || strcmp(s, "shaped_fb") == 0;
    if (two) {
        two_link();
    } else {
        one_link(strcmp(s, "inv_cl_obs") == 0);
    }
    ctl_init(&ctl);
    if (ctl_configure(&ctl, &p) != CTL_OK) {
        fprintf(stderr, "configure failed\n");
        return 1;
    }
    ctl_inputs_t in;
    memset(&in, 0, sizeof in);
    in.valid = CTL_IN_THETA(0) | CTL_IN_THETA(1) | CTL_IN_ACC(0) | CTL_IN_ACC(1);
    ctl_outputs_t out;
    (void)ctl_step(&ctl, 0, &in, &out);
    ctl_mode_t m = CTL_MODE_PD;
    if (two) {
        m = strcmp(s, "composite") == 0 ? CTL_MODE_COMPOSITE : CTL_MODE_SHAPED_FB;
    } else if (strcmp(s, "inv_ol") == 0) {
        m = CTL_MODE_INV_OL;
    } else if (strcmp(s, "inv_cl_obs") == 0) {
        m = CTL_MODE_INV_CL;
    }
    for (unsigned j = 0; j < p.n_joints; j++) {
        (void)ctl_set_mode(&ctl, j, m, 1);
        (void)ctl_move(&ctl, j, q(1.0, 27), (uint32_t)(n + 10), CTL_PROFILE_CYCLOID, 1);
    }
    int64_t sum = 0;
    for (long k = 1; k <= n; k++) {
        in.theta[0] = out.j[0].theta_ref;
        in.theta[1] = out.j[1].theta_ref;
        in.tip_acc[0] = (int32_t)(k & 0xff) << 12;
        (void)ctl_step(&ctl, (uint32_t)k, &in, &out);
        sum += out.j[0].cmd;
    }
    printf("%lld\n", (long long)sum);
    return 0;
}
