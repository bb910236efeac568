/* observer.c - discrete linear observer (Lee et al. eq. 65, current-estimator form); contract in observer.h. */
#include "observer.h"

#include "ctl_status.h"
#include "fx.h"

#include <stddef.h>

static unsigned obs_n(const observer_params_t *p) { return 2u * ((unsigned)p->n_modes + 1u); }

/* measurement kind -> Q of its input format */
static unsigned obs_y_q(uint8_t kind) { return kind == OBS_Y_THETA ? 27u : (kind == OBS_Y_TIP_ACC ? 24u : 16u); }

int observer_configure(observer_t *o, const observer_params_t *p, int32_t theta0)
{
    if (o == NULL || p == NULL) {
        return CTL_ERR_ARG;
    }
    if (p->n_modes > OBS_MAX_MODES || p->n_outputs < 1u || p->n_outputs > OBS_MAX_OUTPUTS) {
        return CTL_ERR_PARAM;
    }
    if ((p->u_q != 20u && p->u_q != 24u) || p->phi_q > 30u || p->gam_q > 30u || p->c_q > 30u || p->d_q > 30u ||
        p->m_q > 30u) {
        return CTL_ERR_PARAM;
    }
    unsigned seen = 0;
    for (unsigned k = 0; k < p->n_outputs; k++) {
        if (p->out_kind[k] > OBS_Y_STRAIN || (seen & (1u << p->out_kind[k])) != 0u) {
            return CTL_ERR_PARAM;
        }
        seen |= 1u << p->out_kind[k];
    }
    o->p = *p;
    o->n = (uint8_t)obs_n(p);
    o->configured = true;
    observer_reset(o, theta0);
    return CTL_OK;
}

void observer_reset(observer_t *o, int32_t theta0)
{
    for (unsigned i = 0; i < OBS_MAX_STATES; i++) {
        o->x[i] = 0;
    }
    for (unsigned k = 0; k < OBS_MAX_OUTPUTS; k++) {
        o->innov[k] = 0;
    }
    o->x[0] = fx_rshift_round_sat(theta0, 27u - OBS_STATE_Q);
}

/* round(v / 2^s) for a signed shift s (negative: left shift, saturating) */
static int64_t obs_shift(int64_t v, int s)
{
    if (s >= 0) {
        return fx_rshift_round64(v, (unsigned)s);
    }
    unsigned sh = (unsigned)(-s);
    if (sh > 62u || v > (INT64_MAX >> sh) || v < (INT64_MIN >> sh)) {
        return v > 0 ? INT64_MAX : (v < 0 ? INT64_MIN : 0);
    }
    return v * ((int64_t)1 << sh);
}

void observer_correct(observer_t *o, const int32_t y[OBS_MAX_OUTPUTS], int32_t u_prev)
{
    const observer_params_t *p = &o->p;
    unsigned n = o->n;
    for (unsigned k = 0; k < p->n_outputs; k++) {
        int64_t yh = 0;
        for (unsigned j = 0; j < n; j++) {
            yh = fx_mac(yh, p->c[k][j], o->x[j]);
        }
        int64_t yhat = fx_rshift_round64(yh, p->c_q);
        yhat += obs_shift((int64_t)p->d[k] * u_prev, (int)p->d_q + (int)p->u_q - OBS_STATE_Q);
        uint8_t kind = p->out_kind[k];
        int64_t ymeas = obs_shift(y[kind], (int)obs_y_q(kind) - OBS_STATE_Q);
        o->innov[k] = fx_sat32(ymeas - yhat);
    }
    for (unsigned i = 0; i < n; i++) {
        int64_t acc = 0;
        for (unsigned k = 0; k < p->n_outputs; k++) {
            acc = fx_mac(acc, p->m[i][k], o->innov[k]);
        }
        o->x[i] = fx_sat32((int64_t)o->x[i] + fx_rshift_round64(acc, p->m_q));
    }
}

void observer_predict(observer_t *o, int32_t u)
{
    const observer_params_t *p = &o->p;
    unsigned n = o->n;
    int32_t xn[OBS_MAX_STATES];
    for (unsigned i = 0; i < n; i++) {
        int64_t acc = 0;
        for (unsigned j = 0; j < n; j++) {
            acc = fx_mac(acc, p->phi[i][j], o->x[j]);
        }
        int64_t v = fx_rshift_round64(acc, p->phi_q);
        v += obs_shift((int64_t)p->gam[i] * u, (int)p->gam_q + (int)p->u_q - OBS_STATE_Q);
        xn[i] = fx_sat32(v);
    }
    for (unsigned i = 0; i < n; i++) {
        o->x[i] = xn[i];
    }
}

int32_t observer_theta(const observer_t *o) { return fx_lshift_sat(o->x[0], 27u - OBS_STATE_Q); }

int32_t observer_theta_dot(const observer_t *o) { return o->x[o->p.n_modes + 1u]; }

int32_t observer_delta(const observer_t *o, unsigned i)
{
    return i < o->p.n_modes ? fx_lshift_sat(o->x[1u + i], 27u - OBS_STATE_Q) : 0;
}

int32_t observer_delta_dot(const observer_t *o, unsigned i)
{
    return i < o->p.n_modes ? o->x[o->p.n_modes + 2u + i] : 0;
}
