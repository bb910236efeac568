/*
 * Scenarios 3 and 4, "one_link_inversion_cl" and "one_link_inversion_ol": the De Luca-
 * Siciliano inversion law (inversion.h) on a recorded closed-loop run of the one-link arm,
 * closed loop (u_CL,PD, sec. 3.2/4) and open loop (u_OL,PD with the internal dynamics, 3.1).
 * Config (35 words, inversion_params_t in declaration order): n_modes, b11_0, m_link,
 *   m_load, j_load, length, phi_e[4], dphi_e[4], sigma[4], k[4], f[4], use_damping,
 *   eta, phi_eta[4], gamma_margin, kp, kv.
 * Inputs per tick (13): y_d Q27, y_d_dot Q24, y_d_ddot Q20, theta Q27, theta_dot Q24,
 *   delta[4] m Q27, delta_dot[4] m/s Q24 (measured state).
 * Outputs per tick, closed loop (3): u_CL,PD N m Q20, y Q27, y_dot Q24.
 * Outputs per tick, open loop (11): u_OL,PD Q20, reference state (theta_d Q27,
 *   theta_d_dot Q24, delta_d[4] Q27, delta_d_dot[4] Q24); then the reference deflection
 *   advances one tick.
 */
#ifndef FLEXARM_SCEN_INVERSION_H
#define FLEXARM_SCEN_INVERSION_H

#include "replay.h"

extern const replay_scenario_t scen_inversion_cl;
extern const replay_scenario_t scen_inversion_ol;

#endif
