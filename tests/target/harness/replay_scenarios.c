#include "replay.h"
#include "scen_cfine.h"
#include "scen_costs.h"
#include "scen_ctl.h"
#include "scen_fx.h"
#include "scen_inversion.h"
#include "scen_node.h"
#include "scen_signal.h"

static const replay_scenario_t *const replay_table[] = {
    &scen_fx,
    &scen_signal,
    &scen_inversion_cl,
    &scen_inversion_ol,
    &scen_node_two_link,
    &scen_node_one_link,
    &scen_ctl_two_link,
    &scen_ctl_one_link,
    &scen_ctl_one_link_sampled,
    &scen_costs,
    &scen_cfine,
};

const replay_scenario_t *replay_find(uint32_t id)
{
    for (size_t i = 0; i < sizeof replay_table / sizeof replay_table[0]; i++) {
        if (replay_table[i]->id == id) {
            return replay_table[i];
        }
    }
    return 0;
}
