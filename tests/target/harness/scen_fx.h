/*
 * Scenario 1, "fx": the fixed-point primitives of firmware/core/fx.h on recorded
 * random operands (4 words per tick), 20 output words: run-time Q helpers, sqrt,
 * exp, sin, cos, atan2 and the W56 design-time arithmetic (64-bit results as two
 * words, low first). It pins down the arithmetic the controllers are built from:
 * 64-bit shifts, division and rounding must agree between x86-64 and Thumb-2.
 */
#ifndef FLEXARM_SCEN_FX_H
#define FLEXARM_SCEN_FX_H

#include "replay.h"

extern const replay_scenario_t scen_fx;

#endif
