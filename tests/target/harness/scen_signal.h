/*
 * Scenario 2, "two_link_signal": the signal core of the two-link composite move
 * (Hillsley-Yurkovich): per joint a velocity-pulse slew (traj.h, TRAJ_PULSE), input
 * shaping of its position and velocity (shaper.h, eqs. 16-23, designed on the target
 * at init) and the 8th-order Butterworth low-pass of the tip accelerometer (butter.h;
 * the paper uses 7 Hz), on tip accelerations recorded from the two-link plant.
 * Config: shaper type, N, n_modes, (freq Hz Q16, zeta Q30) x n_modes, Butterworth order,
 *   cutoff Hz Q16, then per joint (start tick, duration ticks, distance rad Q27).
 * Inputs per tick (2): tip acceleration of link 1 and 2, m/s^2 Q24.
 * Outputs per tick (12), per joint: theta_r Q27, w_r Q24, a_r Q20 (unshaped slew),
 *   theta_s Q27, w_s Q24 (shaped), filtered tip acceleration Q24.
 */
#ifndef FLEXARM_SCEN_SIGNAL_H
#define FLEXARM_SCEN_SIGNAL_H

#include "replay.h"

extern const replay_scenario_t scen_signal;

#endif
