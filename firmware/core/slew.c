/* slew.c - input-shaped slew reference; contract in slew.h. */
#include "slew.h"

#include "ctl_status.h"
#include "fx.h"
#include "fx_signals.h"

#include <stddef.h>

int slew_configure(slew_t *s, const slew_params_t *p, int32_t theta)
{
    if (s == NULL || p == NULL || p->n_modes > SLEW_MAX_MODES) {
        return CTL_ERR_ARG;
    }
    shaper_init(&s->sh, theta);
    /* eqs. 21-23: one sequence per mode, convolved (shaper.h) */
    if (p->n_modes > 0u &&
        shaper_configure(&s->sh, (shaper_type_t)p->type, p->modes, p->n_modes, p->n_impulses, FXS_TICK_HZ) != SHAPER_OK) {
        return CTL_ERR_DEPENDENCY;
    }
    slew_reset(s, theta);
    return CTL_OK;
}

void slew_reset(slew_t *s, int32_t theta)
{
    shaper_reset(&s->sh, theta);
    s->s_now = theta;
    s->s_next = theta;
}

void slew_step(slew_t *s, int32_t theta_r_next)
{
    s->s_now = s->s_next;
    s->s_next = shaper_step(&s->sh, theta_r_next);
}

int32_t slew_pos(const slew_t *s) { return s->s_now; }

/* w_s(k) = (theta_s(k+1) - theta_s(k)) / dt: a Q27 difference per tick to Q24, exactly */
int32_t slew_vel(const slew_t *s)
{
    return fx_sat32(((int64_t)s->s_next - s->s_now) * FXS_ANGLE_DIFF_TO_ANG_VEL);
}

uint32_t slew_duration_ticks(const slew_t *s) { return shaper_duration_ticks(&s->sh); }
