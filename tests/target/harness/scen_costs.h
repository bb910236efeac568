/*
 * Scenario 9, "core_costs": one core operation per tick, in rotation, so that the
 * per-tick cost measured under QEMU is the cost of that operation (make bench reports
 * it per operation; the outputs are compared bit for bit like every scenario).
 * Operation of tick k = k % SCEN_COSTS_OPS:
 *   0 traj_eval TRAJ_CYCLOID, 1 traj_eval TRAJ_PULSE, 2 shaper_step (two modes, ZV x ZV),
 *   3 butter_step (8th order, 7 Hz), 4 shaper_reset (history fill), 5 accfb_filter + law,
 *   6 one step of a shaper design job (shaper_job_run, every type in turn on the two-link
 *   modes), 7 shaper_step of the switched shaper (ZVD x ZVD sequences, parts kept).
 * Config: none. Inputs per tick (1): a sample (any Q). Outputs per tick (3).
 */
#ifndef FLEXARM_SCEN_COSTS_H
#define FLEXARM_SCEN_COSTS_H

#include "replay.h"

#define SCEN_COSTS_OPS 8u

extern const replay_scenario_t scen_costs;

#endif
