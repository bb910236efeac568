/*
 * node_ctl.h - the one seam between the node and the controller of the core (ctl.h).
 *
 * The node converts raw sensor values to SI (angle Q27 rad, tip acceleration Q24 m/s^2)
 * and hands them here once per tick; the commands come back in SI: Q24 rad/s for a
 * velocity-loop amplifier, Q20 N m for a torque amplifier (amp.type.jN). The parameter
 * table is mapped onto ctl_params_t in nctl_configure():
 *   amp.type.jN -> amp;  ctl.out_limit/rate_limit (SI, Q16) -> command format;
 *   ctl.bumpless_ms -> bumpless_ticks; ctl.vel_filter_hz; ctl.kp/kv/kff_v/kff_a -> pd;
 *   ctl.fb_kp, ctl.ka, filter.order, filter.cutoff_hz -> accfb (eqs. 24-25), always on;
 *   shaper.type/impulses/f1..f3_hz/z1..z3 -> slew of every joint (on when f1_hz > 0);
 *   inv.* (enable, model, eta, gamma_margin, kp, kv) -> the inversion law of joint 0.
 * Not mapped (yet): the observer (inversion_cl then runs on the reference deflection,
 * CTL_OF_STATE_FALLBACK).
 */
#ifndef NODE_CTL_H
#define NODE_CTL_H

#include <stdbool.h>
#include <stdint.h>

#include "ctl.h"
#include "params.h"

#define NCTL_JOINTS CTL_MAX_JOINTS
/* The coarse/fine design block (cfine.h): NCTL_CF_WORDS raw words written with PARAM_REQ set
 * at ids NCTL_CF_BASE_ID.. (outside the parameter table: 654 words would not fit the saved
 * record; RAM only, read by nctl_configure when cf.enable is set). Layout (flexarm.design.nbs,
 * CfDesign.words): [0] period_ticks | n_hat << 8 | nhat << 16 (period and n-hat the design is
 * for: must equal ctl.period_ticks, ctl.n_hat; nhat: the coarse observer with N-hat), theta_f,
 * phi_f (rad Q27), l_plus_d, uz_f_tip (m Q24), grav (m/s^2 Q24), xd[4], uzf[4] (m Q24), then
 * per axis x_q[10],
 * phic_q, gamc_q, phif_q, gamfu_q, gamfd_q, k_q, rest_q, phic[10][10], gamc[10], phif[10][10],
 * gamfu[10], gamfd[10], k[10], rest[10], c_pd, d_pd, sw, gamn[10][4], gamcn[10]. */
#define NCTL_CF_BASE_ID PRM_BLOCK_CF_DESIGN_BASE
#define NCTL_CF_WORDS                                                                                            \
    (6u + 2u * CF_MAX_ELEMS +                                                                                    \
     CF_AXES * (CF_MAX_STATES + 7u + 2u * CF_MAX_STATES * CF_MAX_STATES + 5u * CF_MAX_STATES + 3u + CF_MAX_STATES * CF_MAX_ELEMS + CF_MAX_STATES))
/* The layout above and the block declared in params.toml ([block.cf_design]) agree in size. */
typedef char nctl_cf_words_match_block[(NCTL_CF_WORDS == PRM_BLOCK_CF_DESIGN_WORDS) ? 1 : -1];

typedef struct {
    ctl_t ctl;
    ctl_params_t cp;     /* the configuration in effect */
    int32_t cf_words[NCTL_CF_WORDS]; /* the coarse/fine design block (RAM only) */
    ctl_outputs_t out;   /* outputs of the last step */
    uint32_t joints;     /* joints configured */
    bool configured;
} nctl_t;

/* Design block word `index` (< NCTL_CF_WORDS): set or read. false for a bad index. It takes
 * effect at the next nctl_configure (cf.enable). */
bool nctl_cf_word_set(nctl_t *c, unsigned index, int32_t value);
bool nctl_cf_word_get(const nctl_t *c, unsigned index, int32_t *value);

/* Unconfigured controller: nctl_step commands 0. */
void nctl_init(nctl_t *c);

/* Map the parameters onto the controller and configure it at `tick`; then every
 * joint enters its ctl.mode.jN (unless already in it). The first call configures
 * (joints IDLE, then their mode at the measured angle); later calls reconfigure the
 * running controller, which holds every joint at its last commanded target with a
 * bumpless command (ctl_reconfigure in ctl.h). Returns PAR_OK, or PAR_ERANGE when the controller
 * refuses the configuration or a joint's mode is not available with it (then the
 * controller is exactly as before). node.joints above NCTL_JOINTS is refused. */
int nctl_configure(nctl_t *c, const par_t *p, uint32_t tick);

/* One tick: angle_q27[j], tip_acc_q24[j], rate_q24[j] (tachometer, rad/s Q24) for
 * j < joints; valid bit j = joint j's sensor frame usable, held bit j = joint j's values
 * are the last good sample held for a lost frame (valid too; ctl.h CTL_IN_HELD: the
 * laws run on it, the rate estimate skips it), rate_valid bit j = its tachometer value
 * usable (else the controller differentiates the angle); delta_q27[i] / delta_dot_q24[i]
 * (i < CTL_MAX_MODES, m Q27 and m/s Q24) joint 0's modal state, or both NULL when there
 * is none (ctl.h CTL_IN_MODAL); tracker_q24 the end-point tracker's reading of this tick
 * (x*, y*, z*, m Q24) or NULL (ctl.h CTL_IN_TRACKER); writes cmd[j] (Q24 rad/s or Q20 N m; 0
 * for j >= joints). */
void nctl_step(nctl_t *c, uint32_t tick, const int32_t *angle_q27, const int32_t *tip_acc_q24,
               const int32_t *rate_q24, uint32_t valid, uint32_t held, uint32_t rate_valid,
               const int32_t *delta_q27, const int32_t *delta_dot_q24, const int32_t *tracker_q24, int32_t *cmd,
               unsigned n_cmd);

/* Move joint to target (Q27 rad) over duration ticks with profile (CTL_PROFILE_*),
 * starting at tick. PAR_OK or PAR_ERANGE (controller refused). */
int nctl_move(nctl_t *c, unsigned joint, uint32_t tick, int32_t target_q27, uint32_t duration,
              unsigned profile);

/* Mode of a joint (ctl_mode_t) from tick: PAR_OK or PAR_ERANGE (not available). */
int nctl_set_mode(nctl_t *c, unsigned joint, unsigned mode, uint32_t tick);

/* Stop the joint: reference frozen, mode HOLD. */
void nctl_stop(nctl_t *c, unsigned joint, uint32_t tick);

/* Safe state: every joint IDLE (command 0, references follow the measured angles). */
void nctl_idle_all(nctl_t *c, uint32_t tick);

/* Moving: reference not yet at its end, or (shaped modes) shaped reference not at rest. */
bool nctl_moving(const nctl_t *c, unsigned joint);

/* Mode in effect (ctl_mode_t), and the outputs of the last step for traces. */
unsigned nctl_mode(const nctl_t *c, unsigned joint);
const ctl_joint_out_t *nctl_out(const nctl_t *c, unsigned joint);

#endif /* NODE_CTL_H */
