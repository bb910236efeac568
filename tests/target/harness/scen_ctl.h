/*
 * Scenarios 7, 8 and 10, "two_link_composite", "one_link_inversion" and
 * "one_link_inversion_sampled": the per-joint
 * controller of the core (ctl.h: reference generator, laws, mode logic, limits), one
 * ctl_step per tick, on sensor values recorded from a closed-loop run of the host
 * build of the same controller against the plant.
 *   7: two joints, velocity amplifiers, CTL_MODE_COMPOSITE (shaped slew, then eqs. 24-25
 *      feedback, Hillsley-Yurkovich 5.2) on the two-link plant (sim_plant).
 *   8: one joint, torque amplifier, CTL_MODE_INV_CL (De Luca-Siciliano 3.2) with the
 *      modal state as input, on the assumed-modes model of the one-link arm.
 * Config: n_joints, inv_enabled, 2 x 24 joint words (amp, out_limit, rate_limit,
 *   bumpless_ticks, vel_filter_hz_q16, pd kp kv kff_v kff_a, fb_enabled, fb kp ka
 *   filter_order cutoff_q16, slew_enabled, slew type n_impulses n_modes, (freq_q16,
 *   zeta_q30) x 2, mode, 0), 48 inversion words (the 35 of scenario 3, then form,
 *   dk_theta, dk_delta[4], dk_theta_dot, dk_delta_dot[4], dk_tau, amp_pole), n_moves,
 *   then moves (tick, joint, target rad Q27, duration ticks, profile).
 *   10: scenario 8 with the sampled-data form of INV_CL (inversion.h INV_FORM_SAMPLED) at
 *      the output point eta = 0.9 ft of the emulated section-5 arm.
 * Inputs per tick (15): theta[2] Q27, omega[2] Q24, tip_acc[2] Q24, delta[4] Q27,
 *   delta_dot[4] Q24, valid (CTL_IN_* bits).
 * Outputs per tick, per joint (8): cmd, flags | mode << 8 | cmd_kind << 16, theta_ref,
 *   theta_sref, omega_sref, acc_filt, y_out, raw_cmd.
 */
#ifndef FLEXARM_SCEN_CTL_H
#define FLEXARM_SCEN_CTL_H

#include "replay.h"

#define SCEN_CTL_JOINT_WORDS 24u
#define SCEN_CTL_INV_WORDS 48u

extern const replay_scenario_t scen_ctl_two_link;
extern const replay_scenario_t scen_ctl_one_link;
extern const replay_scenario_t scen_ctl_one_link_sampled;

#endif
