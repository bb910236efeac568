/* accfb.c - joint-position + endpoint-acceleration feedback, eqs. 24-25; contract in accfb.h. */
#include "accfb.h"

#include "ctl_status.h"
#include "fx.h"
#include "fx_signals.h"

#include <stddef.h>

int accfb_configure(accfb_t *a, const accfb_params_t *p, unsigned out_q)
{
    if (a == NULL || p == NULL || (out_q != 20u && out_q != 24u)) {
        return CTL_ERR_ARG;
    }
    if (p->kp < 0 || p->filter_order > BUTTER_MAX_ORDER) {
        return CTL_ERR_PARAM;
    }
    butter_t f;
    butter_init(&f, 0);
    if (p->filter_order > 0u && butter_configure(&f, p->filter_order, p->filter_cutoff_q16, FXS_TICK_HZ) != BUTTER_OK) {
        return CTL_ERR_DEPENDENCY;
    }
    a->p = *p;
    a->out_q = out_q;
    a->filt = f;
    accfb_reset(a, 0);
    return CTL_OK;
}

int accfb_set_gains(accfb_t *a, const accfb_params_t *p, unsigned out_q)
{
    if (a == NULL || p == NULL || (out_q != 20u && out_q != 24u)) {
        return CTL_ERR_ARG;
    }
    if (p->kp < 0 || p->filter_order != a->p.filter_order || p->filter_cutoff_q16 != a->p.filter_cutoff_q16) {
        return CTL_ERR_PARAM;
    }
    a->p = *p;
    a->out_q = out_q;
    return CTL_OK;
}

void accfb_reset(accfb_t *a, int32_t acc)
{
    butter_reset(&a->filt, acc);
    a->acc_f = acc;
}

int32_t accfb_filter(accfb_t *a, int32_t acc)
{
    /* the paper filters the tip accelerometer with an 8th-order Butterworth, 7 Hz (sec. 3.1, 5.1) */
    a->acc_f = a->p.filter_order > 0u ? butter_step(&a->filt, acc) : acc;
    return a->acc_f;
}

int32_t accfb_law(const accfb_t *a, int32_t theta_d, int32_t theta)
{
    unsigned q = a->out_q;
    /* u(k) = Kp (theta^d - theta(k)) - Ka alpha(k)   (eqs. 24, 25) */
    int64_t u = fx_rshift_round64((int64_t)a->p.kp * fx_sub_sat(theta_d, theta), 43u - q); /* Q16*Q27 */
    u -= fx_rshift_round64((int64_t)a->p.ka * a->acc_f, 44u - q);                          /* Q20*Q24 */
    return fx_sat32(u);
}
