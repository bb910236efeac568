#include "node_ctl.h"

#include "fx.h"
#include "fx_signals.h"

void nctl_init(nctl_t *c, unsigned joint)
{
    c->joint = joint;
    c->mode = 0;
    c->amp_type = 0;
    c->kp_q16 = 0;
    c->kv_q16 = 0;
    c->have_angle = false;
    c->angle_q27 = 0;
    c->prev_angle_q27 = 0;
    c->start_q27 = 0;
    c->target_q27 = 0;
    c->ref_q27 = 0;
    c->t0 = 0;
    c->len = 1;
    c->moving = false;
}

int nctl_configure(nctl_t *c, const par_t *p)
{
    unsigned j = c->joint;
    c->mode = par_get(p, PRM_CTL_MODE_J0 + j);
    c->amp_type = par_get(p, PRM_AMP_TYPE_J0 + j);
    c->kp_q16 = par_get(p, PRM_CTL_KP_J0 + j);
    c->kv_q16 = par_get(p, PRM_CTL_KV_J0 + j);
    return PAR_OK;
}

/* smoothstep 3 s^2 - 2 s^3 for s in [0, 1], Q30 in and out */
static int32_t nctl_blend_q30(int64_t s)
{
    int64_t s2 = (s * s) >> 30;
    int64_t s3 = (s2 * s) >> 30;
    return (int32_t)(3 * s2 - 2 * s3);
}

int32_t nctl_step(nctl_t *c, uint32_t tick, int32_t angle_q27, int32_t tip_acc_q24)
{
    (void)tip_acc_q24;
    c->prev_angle_q27 = c->have_angle ? c->angle_q27 : angle_q27;
    c->angle_q27 = angle_q27;
    if (!c->have_angle) {
        c->have_angle = true;
        c->target_q27 = angle_q27;
        c->ref_q27 = angle_q27;
    }
    int32_t ref_vel_q24 = 0;
    if (c->moving && (int32_t)(tick - c->t0) < 0) {
        c->ref_q27 = c->start_q27;  /* requested during this tick: starts with the next */
    } else if (c->moving) {
        uint32_t el = tick - c->t0;
        if (el >= c->len) {
            c->moving = false;
            c->ref_q27 = c->target_q27;
        } else {
            int64_t s = ((int64_t)el << 30) / (int64_t)c->len;
            int64_t span = (int64_t)c->target_q27 - c->start_q27;
            c->ref_q27 = fx_sat32(c->start_q27 + ((span * nctl_blend_q30(s)) >> 30));
            /* d/dt smoothstep = 6 s (1 - s) / T; span Q27 -> Q24 rad/s with T in ticks */
            int64_t ds = (6 * ((s * (((int64_t)1 << 30) - s)) >> 30)) >> 6;  /* Q24 */
            ref_vel_q24 = fx_sat32(((span * ds) >> 27) * (int64_t)FXS_TICK_HZ / (int64_t)c->len);
        }
    } else {
        c->ref_q27 = c->target_q27;
    }
    if (c->mode == 0) {
        return 0;
    }
    int64_t err_q27 = (int64_t)c->ref_q27 - angle_q27;
    if (c->amp_type == 0) {
        /* Q27 * Q16 -> Q24: shift 19 */
        int64_t u = fx_rshift_round64(err_q27 * c->kp_q16, 19) + ref_vel_q24;
        return fx_sat32(u);
    }
    int64_t rate_q27 = ((int64_t)angle_q27 - c->prev_angle_q27) * (int64_t)FXS_TICK_HZ;
    int64_t u = fx_rshift_round64(err_q27 * c->kp_q16, 23) - fx_rshift_round64(rate_q27 * c->kv_q16, 23);
    return fx_sat32(u);
}

int nctl_move(nctl_t *c, uint32_t tick, int32_t target_q27, uint32_t duration_ticks)
{
    c->start_q27 = c->have_angle ? c->ref_q27 : target_q27;
    c->target_q27 = target_q27;
    c->t0 = tick;
    c->len = duration_ticks == 0u ? 1u : duration_ticks;
    c->moving = true;
    return PAR_OK;
}

void nctl_stop(nctl_t *c)
{
    c->moving = false;
    c->target_q27 = c->angle_q27;
    c->ref_q27 = c->angle_q27;
}

void nctl_resync(nctl_t *c)
{
    c->moving = false;
    c->have_angle = false;
}

bool nctl_moving(const nctl_t *c)
{
    return c->moving;
}

int32_t nctl_reference(const nctl_t *c)
{
    return c->ref_q27;
}
