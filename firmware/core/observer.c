/* observer.c - discrete linear observer (Lee et al. eq. 65, current-estimator form); contract in observer.h. */
#include "observer.h"

#include "ctl_status.h"
#include "fx.h"

#include <stddef.h>

static unsigned obs_n(const observer_params_t *p) { return 2u * ((unsigned)p->n_modes + 1u); }


/* e <- Phi (I - M C) e with the observer's own integer arithmetic */
static void obs_error_step(const observer_params_t *p, unsigned n, int32_t *e)
{
    int32_t ce[OBS_MAX_OUTPUTS];
    int32_t t[OBS_MAX_STATES];
    for (unsigned k = 0; k < p->n_outputs; k++) {
        int64_t acc = 0;
        for (unsigned j = 0; j < n; j++) {
            acc = fx_mac(acc, p->c[k][j], e[j]);
        }
        ce[k] = fx_rshift_round_sat(acc, p->c_q);
    }
    for (unsigned i = 0; i < n; i++) {
        int64_t acc = 0;
        for (unsigned k = 0; k < p->n_outputs; k++) {
            acc = fx_mac(acc, p->m[i][k], ce[k]);
        }
        t[i] = fx_sat32((int64_t)e[i] - fx_rshift_round64(acc, p->m_q));
    }
    for (unsigned i = 0; i < n; i++) {
        int64_t acc = 0;
        for (unsigned j = 0; j < n; j++) {
            acc = fx_mac(acc, p->phi[i][j], t[j]);
        }
        e[i] = fx_rshift_round_sat(acc, p->phi_q);
    }
}

static bool obs_error_decays(const observer_params_t *p, unsigned n)
{
    const int32_t start = 1 << 20, limit = 1 << 30;
    const uint32_t half = OBS_CHECK_TICKS / 2u, win = OBS_CHECK_TICKS / 8u;
    int32_t e[OBS_MAX_STATES];
    int32_t peak1 = 0, peak2 = 0; /* max |e| over the last window of each half */
    for (unsigned i = 0; i < n; i++) {
        e[i] = start;
    }
    for (uint32_t k = 0; k < OBS_CHECK_TICKS; k++) {
        obs_error_step(p, n, e);
        for (unsigned i = 0; i < n; i++) {
            int32_t a = fx_abs_sat(e[i]);
            if (a >= limit) {
                return false;
            }
            if (k >= half - win && k < half && a > peak1) {
                peak1 = a;
            }
            if (k >= OBS_CHECK_TICKS - win && a > peak2) {
                peak2 = a;
            }
        }
    }
    /* decayed by 60 dB (rounding level), or by more than half over the second half */
    return peak2 <= (start >> 10) || peak2 < peak1 / 2;
}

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
    for (unsigned i = 0; i < obs_n(p); i++) {
        if (p->x_q[i] > 30u) {
            return CTL_ERR_PARAM;
        }
    }
    unsigned seen = 0;
    for (unsigned k = 0; k < p->n_outputs; k++) {
        if (p->out_kind[k] > OBS_Y_STRAIN || (seen & (1u << p->out_kind[k])) != 0u) {
            return CTL_ERR_PARAM;
        }
        seen |= 1u << p->out_kind[k];
    }
    if (!obs_error_decays(p, obs_n(p))) {
        return CTL_ERR_UNSTABLE;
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
    o->x[0] = fx_q_convert(theta0, 27u, o->p.x_q[0]);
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
        yhat += fx_rshift_round64((int64_t)p->d[k] * u_prev, p->d_q);
        o->innov[k] = fx_sat32((int64_t)y[p->out_kind[k]] - yhat);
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
        v += fx_rshift_round64((int64_t)p->gam[i] * u, p->gam_q);
        xn[i] = fx_sat32(v);
    }
    for (unsigned i = 0; i < n; i++) {
        o->x[i] = xn[i];
    }
}

static int32_t obs_get(const observer_t *o, unsigned idx, unsigned q) { return fx_q_convert(o->x[idx], o->p.x_q[idx], q); }

int32_t observer_theta(const observer_t *o) { return obs_get(o, 0u, 27u); }

int32_t observer_theta_dot(const observer_t *o) { return obs_get(o, o->p.n_modes + 1u, 24u); }

int32_t observer_delta(const observer_t *o, unsigned i) { return i < o->p.n_modes ? obs_get(o, 1u + i, 27u) : 0; }

int32_t observer_delta_dot(const observer_t *o, unsigned i)
{
    return i < o->p.n_modes ? obs_get(o, o->p.n_modes + 2u + i, 24u) : 0;
}
