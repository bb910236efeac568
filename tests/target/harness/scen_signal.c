#include "scen_signal.h"

#include "butter.h"
#include "shaper.h"
#include "traj.h"

typedef struct {
    traj_t move;
    shaper_t shape_pos;
    shaper_t shape_vel;
    butter_t acc;
} scen_signal_joint_t;

static scen_signal_joint_t scen_signal_j[2];

static int scen_signal_init(const int32_t *cfg, uint32_t n_cfg)
{
    shaper_mode_t modes[SHAPER_MAX_MODES];
    if (n_cfg < 3u) {
        return -1;
    }
    uint32_t n_modes = (uint32_t)cfg[2];
    if (n_modes == 0u || n_modes > SHAPER_MAX_MODES || n_cfg != 3u + 2u * n_modes + 2u + 6u) {
        return -1;
    }
    for (uint32_t i = 0; i < n_modes; i++) {
        modes[i].freq_q16 = (uint32_t)cfg[3u + 2u * i];
        modes[i].zeta_q30 = cfg[4u + 2u * i];
    }
    const int32_t *fcfg = &cfg[3u + 2u * n_modes];
    for (uint32_t j = 0; j < 2u; j++) {
        scen_signal_joint_t *s = &scen_signal_j[j];
        const int32_t *mv = &fcfg[2u + 3u * j];
        shaper_init(&s->shape_pos, 0);
        shaper_init(&s->shape_vel, 0);
        butter_init(&s->acc, 0);
        if (shaper_configure(&s->shape_pos, (shaper_type_t)cfg[0], modes, n_modes, (uint32_t)cfg[1], 1000u) != SHAPER_OK
            || shaper_configure(&s->shape_vel, (shaper_type_t)cfg[0], modes, n_modes, (uint32_t)cfg[1], 1000u) != SHAPER_OK
            || butter_configure(&s->acc, (uint32_t)fcfg[0], (uint32_t)fcfg[1], 1000u) != BUTTER_OK
            || traj_init(&s->move, TRAJ_PULSE, (uint32_t)mv[0], (uint32_t)mv[1], 1000u, 0, mv[2]) != TRAJ_OK) {
            return -1;
        }
    }
    return 0;
}

static void scen_signal_step(uint32_t tick, const int32_t *in, int32_t *out)
{
    for (uint32_t j = 0; j < 2u; j++) {
        scen_signal_joint_t *s = &scen_signal_j[j];
        traj_point_t p;
        traj_eval(&s->move, tick, &p);
        int32_t *o = &out[6u * j];
        o[0] = p.pos_q27;
        o[1] = p.vel_q24;
        o[2] = p.acc_q20;
        o[3] = shaper_step(&s->shape_pos, p.pos_q27);
        o[4] = shaper_step(&s->shape_vel, p.vel_q24);
        o[5] = butter_step(&s->acc, in[j]);
    }
}

const replay_scenario_t scen_signal = { 2u, "two_link_signal", 2u, 12u, scen_signal_init, 0, scen_signal_step };
