/* pd.c - joint PD (+ feed-forward); contract in pd.h. */
#include "pd.h"

#include "ctl_status.h"
#include "fx.h"

#include <stddef.h>

int pd_configure(pd_t *pd, const pd_params_t *p, unsigned out_q)
{
    if (pd == NULL || p == NULL || (out_q != 20u && out_q != 24u)) {
        return CTL_ERR_ARG;
    }
    if (p->kp < 0 || p->kv < 0) {
        return CTL_ERR_PARAM;
    }
    pd->p = *p;
    pd->out_q = out_q;
    return CTL_OK;
}

int32_t pd_step(const pd_t *pd, int32_t theta_d, int32_t theta, int32_t w_d, int32_t w, int32_t a_d, bool use_ff_acc)
{
    unsigned q = pd->out_q;
    int32_t e_pos = fx_sub_sat(theta_d, theta); /* Q27 */
    int32_t e_vel = fx_sub_sat(w_d, w);         /* Q24 */
    int64_t acc = 0;
    acc += fx_rshift_round64((int64_t)pd->p.kp * e_pos, 43u - q);  /* Q16*Q27 */
    acc += fx_rshift_round64((int64_t)pd->p.kv * e_vel, 40u - q);  /* Q16*Q24 */
    acc += fx_rshift_round64((int64_t)pd->p.kff_v * w_d, 40u - q); /* Q16*Q24 */
    if (use_ff_acc) {
        acc += fx_rshift_round64((int64_t)pd->p.kff_a * a_d, 36u - q); /* Q16*Q20 */
    }
    return fx_sat32(acc);
}
