#include "scen_costs.h"

#include "accfb.h"
#include "butter.h"
#include "shaper.h"
#include "traj.h"

static traj_t scen_costs_cycloid;
static shaper_job_t scen_costs_job;
static shaper_seq_t scen_costs_seq[2];
/* the two-link modes of Hillsley-Yurkovich 5.2 */
static const shaper_mode_t scen_costs_modes[2] = { { 70124u, 118111248 }, { 152699u, 69793218 } };
static unsigned scen_costs_design;
static shaper_t scen_costs_sw;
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
    shaper_init(&scen_costs_sw, 0);
    scen_costs_design = 0u;
    shaper_job_start(&scen_costs_job, SHAPER_NIMPULSE, modes, 2u, 3u, 1000u);
    if (shaper_design(&scen_costs_seq[0], SHAPER_ZVD, scen_costs_modes, 2u, 0u, 1000u) != SHAPER_OK
        || shaper_design(&scen_costs_seq[1], SHAPER_ZVD, &scen_costs_modes[1], 1u, 0u, 1000u) != SHAPER_OK) {
        return -1;
    }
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
    case 5:
        out[0] = accfb_filter(&scen_costs_fb, in[0]);
        out[1] = accfb_law(&scen_costs_fb, in[0], 0);
        break;
    case 6:
        /* one step of a design job, cycling through the types on the two-link modes */
        if (shaper_job_run(&scen_costs_job, 1u) != SHAPER_BUSY) {
            const shaper_seq_t *q = shaper_job_seq(&scen_costs_job);
            out[0] = q != 0 ? q->amp_q30[0] : -1;
            out[1] = (int32_t)shaper_job_steps(&scen_costs_job);
            scen_costs_design = (scen_costs_design + 1u) % (unsigned)SHAPER_TYPE_COUNT;
            shaper_job_start(&scen_costs_job, (shaper_type_t)scen_costs_design, scen_costs_modes, 2u,
                             scen_costs_design == 0u ? 3u : 0u, 1000u);
        }
        break;
    default:
        /* the switched shaper: a new ZVD x ZVD sequence every 40 ticks of this operation
         * while the reference ramps (parts accumulate up to SHAPER_MAX_PARTS) */
        if (k % 40u == 0u) {
            out[2] = (int32_t)shaper_switch(&scen_costs_sw, &scen_costs_seq[(k / 40u) % 2u]);
            out[1] = (int32_t)scen_costs_sw.n_parts;
        }
        out[0] = shaper_step(&scen_costs_sw, (int32_t)(k * 1000u));
        break;
    }
}

const replay_scenario_t scen_costs = { 9u, "core_costs", 1u, 3u, scen_costs_init, 0, scen_costs_step };
