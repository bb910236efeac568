/*
 * Scenario 2, "two_link_shaper": the input shaper (shaper.h, Hillsley-Yurkovich
 * eqs. 16-23) of both joints of the two-link arm, designed on the target at init
 * from the configured modes and stepped on recorded joint references.
 * Config: type, N, n_modes, then (freq Hz Q16, zeta Q30) per mode (<= 4 modes).
 * Inputs per tick: unshaped reference of joint 0 and 1 (rad Q27).
 * Outputs per tick: shaped reference of joint 0 and 1 (rad Q27).
 */
#ifndef FLEXARM_SCEN_SHAPER_H
#define FLEXARM_SCEN_SHAPER_H

#include "replay.h"

extern const replay_scenario_t scen_shaper;

#endif
