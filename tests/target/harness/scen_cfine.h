/*
 * Scenario 10, "nbs_coarse_fine": the coarse/fine control of the NBS link (cfine.h) inside
 * the controller (ctl.h, both joints in CTL_MODE_COARSE_FINE), one ctl_step per tick, on the
 * encoder angles and tracker readings recorded from a closed-loop run of the host build of
 * the same controller against sim_plant's nbs_link (the paper's Fig. 6 arm, Delta t = 1 ms).
 * Config: out_limit (rad/s Q24), then cfine_params_t as words: n_hat, period_ticks,
 *   theta_f, phi_f, l_plus_d, uz_f_tip, nhat, grav, xd[4], uzf[4], and per axis (SCEN_CFINE_AXIS_WORDS): x_q[10],
 *   phic_q, gamc_q, phif_q, gamfu_q, gamfd_q, k_q, rest_q, phic[10][10], gamc[10],
 *   phif[10][10], gamfu[10], gamfd[10], k[10], rest[10], c_pd, d_pd, sw, gamn[10][4], gamcn[10].
 * Inputs per tick (6): theta[2] rad Q27, tracker[3] m Q24, valid (CTL_IN_* bits).
 * Outputs per tick (11): cmd[2] (rad/s Q24), phase | update << 8, u[2] (Q20), delta[3]
 *   (m Q24), est_theta[2] (rad Q27), raw_cmd of joint 0.
 */
#ifndef FLEXARM_SCEN_CFINE_H
#define FLEXARM_SCEN_CFINE_H

#include "cfine.h"
#include "replay.h"

#define SCEN_CFINE_AXIS_WORDS (270u + CF_MAX_STATES * CF_MAX_ELEMS + CF_MAX_STATES)
#define SCEN_CFINE_HEAD (9u + 2u * CF_MAX_ELEMS)

extern const replay_scenario_t scen_cfine;

#endif
