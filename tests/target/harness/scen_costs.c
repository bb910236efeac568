#include "scen_costs.h"

#include "accfb.h"
#include "butter.h"
#include "shaper.h"
#include "traj.h"

static traj_t scen_costs_cycloid;
static traj_t scen_costs_pulse;
static shaper_t scen_costs_sh;
static butter_t scen_costs_bf;
static accfb_t scen_costs_fb;

static int scen_costs_init(const int32_t *cfg, uint32_t n_cfg)
{
    /* the two-link modes of Hillsley-Yurkovich 5.2: 1.07 Hz / 0.11, 2.33 Hz / 0.065 */
    const shaper_mode_t modes[2] = { { 70124u, 118111248 }, { 152699u, 69793218 } };
    const accfb_params_t fb = { 93847, -2139, 8u, 458752u };
    (void)cfg;
    if (n_cfg != 0u) {
        return -1;
    }
    shaper_init(&scen_costs_sh, 0);
    butter_init(&scen_costs_bf, 0);
    if (traj_init(&scen_costs_cycloid, TRAJ_CYCLOID, 0u, 2000u, 1000u, 0, 210828714) != TRAJ_OK
        || traj_init(&scen_costs_pulse, TRAJ_PULSE, 0u, 2000u, 1000u, 0, 210828714) != TRAJ_OK
        || shaper_configure(&scen_costs_sh, SHAPER_NIMPULSE, modes, 2u, 2u, 1000u) != SHAPER_OK
        || butter_configure(&scen_costs_bf, 8u, 458752u, 1000u) != BUTTER_OK
        || accfb_configure(&scen_costs_fb, &fb, 24u) != 0) {
        return -1;
    }
    return 0;
}

static void scen_costs_step(uint32_t tick, const int32_t *in, int32_t *out)
{
    traj_point_t p = { 0, 0, 0 };
    uint32_t k = (tick / SCEN_COSTS_OPS) % 2000u;
    out[0] = out[1] = out[2] = 0;
    switch (tick % SCEN_COSTS_OPS) {
    case 0:
        traj_eval(&scen_costs_cycloid, k, &p);
        out[0] = p.pos_q27;
        out[1] = p.vel_q24;
        out[2] = p.acc_q20;
        break;
    case 1:
        traj_eval(&scen_costs_pulse, k, &p);
        out[0] = p.pos_q27;
        out[1] = p.vel_q24;
        out[2] = p.acc_q20;
        break;
    case 2:
        out[0] = shaper_step(&scen_costs_sh, in[0]);
        break;
    case 3:
        out[0] = butter_step(&scen_costs_bf, in[0]);
        break;
    case 4:
        shaper_reset(&scen_costs_sh, in[0]);
        out[0] = shaper_step(&scen_costs_sh, in[0]);
        break;
    default:
        out[0] = accfb_filter(&scen_costs_fb, in[0]);
        out[1] = accfb_law(&scen_costs_fb, in[0], 0);
        break;
    }
}

const replay_scenario_t scen_costs = { 9u, "core_costs", 1u, 3u, scen_costs_init, 0, scen_costs_step };
