#include "scen_shaper.h"

#include "shaper.h"

static shaper_t scen_shaper_joint[2];

static int scen_shaper_init(const int32_t *cfg, uint32_t n_cfg)
{
    shaper_mode_t modes[SHAPER_MAX_MODES];
    if (n_cfg < 3u) {
        return -1;
    }
    uint32_t n_modes = (uint32_t)cfg[2];
    if (n_modes == 0u || n_modes > SHAPER_MAX_MODES || n_cfg != 3u + 2u * n_modes) {
        return -1;
    }
    for (uint32_t i = 0; i < n_modes; i++) {
        modes[i].freq_q16 = (uint32_t)cfg[3u + 2u * i];
        modes[i].zeta_q30 = cfg[4u + 2u * i];
    }
    for (uint32_t j = 0; j < 2u; j++) {
        shaper_init(&scen_shaper_joint[j], 0);
        if (shaper_configure(&scen_shaper_joint[j], (shaper_type_t)cfg[0], modes, n_modes,
                             (uint32_t)cfg[1], 1000u) != SHAPER_OK) {
            return -1;
        }
    }
    return 0;
}

static void scen_shaper_step(uint32_t tick, const int32_t *in, int32_t *out)
{
    (void)tick;
    out[0] = shaper_step(&scen_shaper_joint[0], in[0]);
    out[1] = shaper_step(&scen_shaper_joint[1], in[1]);
}

const replay_scenario_t scen_shaper = { 2u, "two_link_shaper", 2u, 2u, scen_shaper_init, scen_shaper_step };
