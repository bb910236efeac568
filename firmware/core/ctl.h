/*
 * ctl.h - the per-joint controller of the flexarm core: one step per tick (FXS_TICK_HZ,
 * fx_signals.h: 1 kHz).
 *
 * The firmware app converts sensor device units to SI formats (fx_signals.h),
 * calls ctl_step(ctl, tick, inputs, outputs) once per tick and converts the
 * SI command of each joint to the amplifier's DAC code. Time arrives as the
 * tick index; the controller never reads a clock, allocates or does I/O.
 *
 * Up to CTL_MAX_JOINTS joints, each with its own mode, reference generator
 * (moves), limits and laws. Joint 0 may also run the one-link inversion law
 * and each joint may run an observer of its link.
 *
 * Modes and the command each produces (cmd_kind = the joint's amplifier):
 * | mode              | law                                                           | amplifier  |
 * |-------------------|---------------------------------------------------------------|------------|
 * | CTL_MODE_IDLE     | cmd = 0 exactly (no rate limit), references follow the joint  | any        |
 * | CTL_MODE_HOLD     | PD (pd.h, no acc. feed-forward) on the reference, which is    | any        |
 * |                   | frozen where it is on entry (a later move still moves it)     |            |
 * | CTL_MODE_PD       | PD on the move reference (kp, kv, kff_v)                      | any        |
 * | CTL_MODE_PD_FF    | PD + acceleration feed-forward (kff_a)                        | any        |
 * | CTL_MODE_FEEDBACK | eqs. 24-25 (accfb.h) on the unshaped move reference           | any        |
 * | CTL_MODE_SHAPED   | shaped slew: velocity amp: open-loop shaped velocity w_s;     | any        |
 * |                   | torque amp: PD on the shaped position reference theta_s       |            |
 * | CTL_MODE_COMPOSITE| SHAPED until t = T (end of the shaped profile), then FEEDBACK | any        |
 * |                   | on the target with a bumpless switch (sec. 5.2)               |            |
 * | CTL_MODE_SHAPED_FB| shaped reference + feedback together from the start:          | any        |
 * |                   | velocity amp: w_s + eq. 24 on theta_s;                        |            |
 * |                   | torque amp: PD(theta_s) - Ka alpha (accfb kp unused)          |            |
 * | CTL_MODE_INV_OL   | u_OL,PD (inversion.h), joint 0 only                           | torque     |
 * | CTL_MODE_INV_CL   | u_CL,PD from the modal state (inputs or observer), joint 0    | torque     |
 * | CTL_MODE_COARSE_FINE | the NBS link's coarse/fine control (cfine.h): joint 0 =    | velocity   |
 * |                   | theta, joint 1 = phi, one two-axis law from the tracker input |            |
 * Velocity amplifier commands are rad/s Q24; torque amplifier commands N m Q20.
 *
 * Reference generator (per joint): a move goes from the current reference
 * position to `target` in `duration` ticks with a profile (CTL_PROFILE_*); the
 * reference is (theta_r Q27, w_r Q24, a_r Q20). The reference runs in every
 * mode, so a mode change never restarts a move:
 * - a new move while moving starts at the current reference position (position
 *   continuous; the profile's velocity starts at 0, so the velocity reference
 *   may jump; shaped modes smooth it through the shaper);
 * - ctl_stop freezes the reference at its current position and puts the joint
 *   in HOLD; IDLE makes the reference follow the measured angle (so leaving
 *   IDLE starts from where the arm is);
 * - a change between two active modes is bumpless: the step of the command at
 *   the switch is taken up by an offset that decays with time constant
 *   bumpless_ticks (0: hard switch). The composite switch at t = T uses the
 *   same mechanism.
 * Output limits: |cmd| <= out_limit (saturation) and |cmd(k) - cmd(k-1)| <=
 * rate_limit (0 = none; from 0 when leaving IDLE), applied in that order after
 * the law (IDLE excepted: exactly 0). ctl_configure resets every joint to IDLE;
 * ctl_reconfigure changes the parameters of a running controller and holds every
 * joint where it is (see there).
 *
 * Memory: ctl_t holds two shaper histories (shaper.h, 16 kB each): ~41 kB,
 * allocate it statically. Cost per tick: `make bench-ctl`.
 *
 * Inputs without a valid flag are not used. Without a tachometer the joint
 * rate is the observer's estimate when one is configured, else the filtered
 * difference of the angle (first-order low-pass, vel_filter_hz). Without a
 * valid accelerometer the Butterworth is fed 0 (alpha decays to 0) and
 * CTL_OF_NO_ACC is set. The strain input (the link-root bending moment the
 * gauge bridge is calibrated in) is used by an observer only; the observer
 * skips its measurement update in a tick where one of its measurements is
 * invalid. Without a valid angle the joint commands 0 (CTL_OF_NO_THETA) and
 * restarts its estimates at the next valid angle. INV_CL takes the modal
 * state from the inputs when CTL_IN_MODAL is valid, else from the observer of
 * joint 0, else it uses the reference deflection (flag
 * CTL_OF_STATE_FALLBACK).
 */
#ifndef FLEXARM_CTL_H
#define FLEXARM_CTL_H

#include <stdint.h>
#include <stdbool.h>

#include "ctl_status.h"
#include "pd.h"
#include "accfb.h"
#include "slew.h"
#include "inversion.h"
#include "observer.h"
#include "traj.h"
#include "cfine.h"

#define CTL_MAX_JOINTS 2
#define CTL_MAX_MODES INV_MAX_MODES /* modal inputs (joint 0) */

typedef enum {
    CTL_MODE_IDLE = 0,
    CTL_MODE_HOLD = 1,
    CTL_MODE_PD = 2,
    CTL_MODE_PD_FF = 3,
    CTL_MODE_FEEDBACK = 4,
    CTL_MODE_SHAPED = 5,
    CTL_MODE_COMPOSITE = 6,
    CTL_MODE_SHAPED_FB = 7,
    CTL_MODE_INV_OL = 8,
    CTL_MODE_INV_CL = 9,
    CTL_MODE_COARSE_FINE = 10,
    CTL_MODE_COUNT = 11
} ctl_mode_t;

typedef enum {
    CTL_AMP_VELOCITY = 0, /* command: rad/s Q24 (velocity-loop amplifier) */
    CTL_AMP_TORQUE = 1    /* command: N m Q20 (current/torque amplifier) */
} ctl_amp_t;

typedef enum {
    CTL_PROFILE_STEP = 0,    /* reference jumps to the target (duration ignored) */
    CTL_PROFILE_CYCLOID = 1, /* cycloid, w = (D/T)(1 - cos(2 pi t/T)): De Luca-Siciliano sec. 5 (traj.h) */
    CTL_PROFILE_VPULSE = 2,  /* w = D/T for 0 <= t < T: the velocity pulse of Hillsley-Yurkovich */
    CTL_PROFILE_QUINTIC = 3, /* minimum jerk (traj.h TRAJ_QUINTIC) */
    CTL_PROFILE_COUNT = 4
} ctl_profile_t;

/* Input validity bits (ctl_inputs_t.valid). */
#define CTL_IN_THETA(j) (1u << (0 + 4 * (j)))
#define CTL_IN_OMEGA(j) (1u << (1 + 4 * (j)))
#define CTL_IN_ACC(j) (1u << (2 + 4 * (j)))
#define CTL_IN_STRAIN(j) (1u << (3 + 4 * (j)))
#define CTL_IN_MODAL (1u << 16)
#define CTL_IN_TRACKER (1u << 17) /* a fresh end-point tracker reading this tick */
/* The (valid) theta/omega/tip_acc/strain of joint j are a sample held from an earlier
 * tick (the app holds the last sample over a lost sensor frame): the laws run on them, but the angle-difference
 * rate estimate and the observer's measurement update skip them; the next fresh
 * angle's difference is divided by the ticks since the last fresh one. */
#define CTL_IN_HELD(j) (1u << (20 + (j)))

typedef struct {
    int32_t theta[CTL_MAX_JOINTS];          /* joint angle, rad Q27 */
    int32_t omega[CTL_MAX_JOINTS];          /* joint rate (tachometer), rad/s Q24 */
    int32_t tip_acc[CTL_MAX_JOINTS];        /* link-tip acceleration, m/s^2 Q24 */
    int32_t strain[CTL_MAX_JOINTS];         /* link-root bending moment (strain-gauge bridge), N m Q20 */
    int32_t delta[CTL_MAX_MODES];           /* joint 0 modal amplitudes, m Q27 (simulation/estimator) */
    int32_t delta_dot[CTL_MAX_MODES];       /* m/s Q24 */
    uint32_t valid;                         /* CTL_IN_* bits */
    int32_t tracker[3];                     /* end-point position (x*, y*, z*), m Q24 (cfine.h) */
} ctl_inputs_t;

/* Output flags (ctl_joint_out_t.flags). */
#define CTL_OF_SAT 0x01u            /* command clipped at out_limit */
#define CTL_OF_RATE 0x02u           /* command rate-limited */
#define CTL_OF_MOVING 0x04u         /* move reference not yet at its end */
#define CTL_OF_SHAPING 0x08u        /* shaped reference not yet at rest */
#define CTL_OF_FB_PHASE 0x10u       /* composite: feedback phase (t >= T) */
#define CTL_OF_NO_ACC 0x20u         /* tip acceleration invalid, alpha = 0 used */
#define CTL_OF_STATE_FALLBACK 0x40u /* INV_CL without state: reference deflection used */
#define CTL_OF_NO_THETA 0x80u       /* joint angle invalid: command 0 */

typedef struct {
    int32_t cmd;                        /* amplifier command: Q24 rad/s or Q20 N m (cmd_kind) */
    uint8_t cmd_kind;                   /* ctl_amp_t */
    uint8_t mode;                       /* ctl_mode_t in effect */
    uint8_t flags;                      /* CTL_OF_* */
    int32_t theta_ref;                  /* unshaped reference, rad Q27 */
    int32_t omega_ref;                  /* rad/s Q24 */
    int32_t acc_ref;                    /* rad/s^2 Q20 */
    int32_t theta_sref;                 /* shaped reference, rad Q27 */
    int32_t omega_sref;                 /* rad/s Q24 */
    int32_t acc_filt;                   /* filtered tip acceleration, m/s^2 Q24 */
    int32_t omega_used;                 /* joint rate used by the laws, rad/s Q24 */
    int32_t y_out;                      /* inversion output y (joint 0), rad Q27 */
    int32_t est_theta;                  /* observer estimate used this tick (after the
                                           measurement update), rad Q27 (theta if none) */
    int32_t est_omega;                  /* rad/s Q24 */
    int32_t est_delta[CTL_MAX_MODES];   /* observer (or reference, INV_OL) deflection, m Q27
                                           (COARSE_FINE: 0, its estimate is ctl_cf_out_t.x) */
    int32_t raw_cmd;                    /* law output before offset and limits */
} ctl_joint_out_t;

/* What the coarse/fine law did this tick (zero unless a joint is in COARSE_FINE). */
typedef struct {
    uint8_t phase;                      /* CF_PHASE_* */
    uint8_t update;                     /* 1 on the ticks u and delta were computed */
    uint32_t switch_tick;               /* coarse -> fine (valid when phase is fine) */
    int32_t u[CF_AXES];                 /* held acceleration law, rad/s^2 Q20 */
    int32_t delta[3];                   /* eq. 58 of the last update, m Q24 */
    int32_t x[CF_AXES][CF_MAX_STATES];  /* estimate the last update used, raw (Q x_q) */
} ctl_cf_out_t;

typedef struct {
    ctl_joint_out_t j[CTL_MAX_JOINTS];
    uint32_t tick;                      /* the tick this output belongs to */
    ctl_cf_out_t cf;
} ctl_outputs_t;

typedef struct {
    uint8_t amp;                        /* ctl_amp_t */
    int32_t out_limit;                  /* > 0, in the command format */
    int32_t rate_limit;                 /* >= 0 per tick, command format; 0 = none */
    uint32_t bumpless_ticks;            /* decay time constant of the switch offset; 0 = hard */
    uint32_t vel_filter_hz_q16;         /* cutoff of the angle-difference rate filter, Hz Q16,
                                           (0, FXS_TICK_HZ / 2] = (0, 500] */
    pd_params_t pd;
    bool fb_enabled;                    /* accfb configured (FEEDBACK, COMPOSITE, SHAPED_FB) */
    accfb_params_t fb;
    bool slew_enabled;                  /* shaper configured (SHAPED, COMPOSITE, SHAPED_FB) */
    slew_params_t slew;
    bool obs_enabled;                   /* observer of this joint's link */
    observer_params_t obs;
} ctl_joint_params_t;

typedef struct {
    uint8_t n_joints;                   /* 1..CTL_MAX_JOINTS */
    ctl_joint_params_t joint[CTL_MAX_JOINTS];
    bool inv_enabled;                   /* inversion law on joint 0 (torque amplifier) */
    inversion_params_t inv;
    bool cf_enabled;                    /* coarse/fine law (two joints, velocity amplifiers) */
    cfine_params_t cf;
} ctl_params_t;

typedef struct {
    /* reference generator */
    traj_t traj;                        /* the active move (when ref_moving) */
    bool ref_moving;
    int32_t ref_target;                 /* final reference of the move / frozen reference, rad Q27 */
    int32_t theta_r, omega_r, acc_r;    /* reference at the current tick */
    traj_point_t next_pt;               /* traj_eval of the move at next_tick (cache) */
    uint32_t next_tick;
    bool next_valid;
    /* state */
    uint8_t mode;
    bool comp_fb;                       /* composite in feedback phase */
    uint32_t comp_switch_tick;          /* t = T */
    bool active_prev;                   /* last step ran a law (not IDLE) */
    bool need_bump;                     /* bumpless switch pending for the next step */
    bool leaving_idle;                  /* reset shaper/observer references at the next step */
    bool ref_unset;                     /* no reference yet: the first valid angle sets it */
    int64_t bump_off;                   /* switch offset, command Q + 16 */
    int32_t cmd_prev;
    int32_t theta_prev;                 /* for the rate estimate */
    int32_t omega_f;                    /* filtered angle-difference rate, Q24 */
    bool have_prev;
    uint32_t prev_gap;                  /* ticks from theta_prev's sample to this one (held samples) */
    /* laws */
    pd_t pd;
    accfb_t fb;
    slew_t slew;
    observer_t obs;
    unsigned out_q;
    int32_t bump_decay_q30;
    int32_t vel_alpha_q30;
} ctl_joint_t;

typedef struct {
    ctl_params_t p;
    ctl_joint_t j[CTL_MAX_JOINTS];
    inversion_t inv;
    bool configured;
    bool started;                       /* first step done */
    uint32_t tick;
    cfine_t cf;
    int32_t cf_w[CTL_MAX_JOINTS];       /* this tick's coarse/fine rate commands, Q24 */
} ctl_t;

/* Zero everything; the controller is IDLE and unconfigured (ctl_step gives 0). */
void ctl_init(ctl_t *ctl);

/* Check all parameters and precompute (filters, shapers, inversion model,
 * observer, decay factors). On success every joint is IDLE with its reference
 * following the measured angle. On error nothing changes. Returns CTL_OK or a
 * CTL_ERR_* code (CTL_ERR_GAMMA: inversion output point refused). */
int ctl_configure(ctl_t *ctl, const ctl_params_t *p);

/* Change the parameters of a configured controller at `tick` without moving the arm
 * (the node calls it for every parameter write, load, defaults). Same checks as
 * ctl_configure; on error nothing changes. On success, per joint kept:
 * - the reference generator is untouched: a joint at rest keeps holding its last
 *   commanded target (ref_target), a move in progress continues. The target, not the
 *   measured angle, is what is held: the measured angle carries the limit cycle, the
 *   ring-down and any steady error of the moment, so re-taking it would shift the set
 *   point at every write (a dump restore writes dozens) and a move requested in the same
 *   tick would start from a stale reference. Only a joint without a reference (IDLE, or
 *   no valid angle since configuration) takes the measured angle, at its next valid step;
 * - the mode is kept (HOLD, reference frozen, when the new parameters no longer offer it);
 * - the command is bumpless: the step from the last command to the new law's output is
 *   taken up by the switch offset decaying with the new bumpless_ticks (0: hard switch);
 *   the rate limit continues from the last command. A change of amplifier type restarts
 *   the command from 0 (the old command is in another unit);
 * - filter, shaper, observer and inversion states continue where their own parameters
 *   are unchanged; a block whose parameters changed restarts: the Butterworth from the
 *   last filtered value, the shaper at rest at the reference (a composite in its slew
 *   phase re-times t = T), the observer at the last angle, the inversion's reference
 *   deflection at rest.
 * Joints added by n_joints start IDLE, as after ctl_configure. Unconfigured: same as
 * ctl_configure. Returns CTL_OK or a CTL_ERR_* code. */
int ctl_reconfigure(ctl_t *ctl, const ctl_params_t *p, uint32_t tick);

/* Select a joint's mode at `tick` (effective at the next ctl_step). Returns
 * CTL_ERR_MODE when the mode needs a law that is not configured or another
 * amplifier (inversion: torque amplifier, joint 0, inv_enabled). Setting the
 * same mode again is a no-op except for COMPOSITE (restarts the phase logic:
 * back to the slew phase). HOLD freezes the reference. */
int ctl_set_mode(ctl_t *ctl, unsigned joint, ctl_mode_t mode, uint32_t tick);

/* Start a move of `joint` at `tick` to target (rad Q27, |target| <= 4 pi)
 * over duration ticks (1..600 FXS_TICK_HZ, ten minutes; ignored by STEP) with a profile, in any
 * active mode; in IDLE (where the reference follows the arm) it is refused with
 * CTL_ERR_MODE: select the mode first. A move while moving starts from the
 * current reference (see top). Returns CTL_ERR_MOVE for an out-of-range target,
 * duration or profile. */
int ctl_move(ctl_t *ctl, unsigned joint, int32_t target, uint32_t duration, ctl_profile_t profile, uint32_t tick);

/* Abort: freeze the reference where it is and switch to HOLD. */
int ctl_stop(ctl_t *ctl, unsigned joint, uint32_t tick);

/* One control tick. inputs: sensors sampled at `tick`; outputs: the commands
 * to apply over [tick, tick + 1) and the traced signals. Returns CTL_OK, or
 * CTL_ERR_STATE before ctl_configure (outputs then hold zero commands). */
int ctl_step(ctl_t *ctl, uint32_t tick, const ctl_inputs_t *in, ctl_outputs_t *out);

/* Current mode of a joint (CTL_MODE_IDLE for a bad index). */
ctl_mode_t ctl_mode(const ctl_t *ctl, unsigned joint);

/* sizeof of the public structs, for bindings that mirror them:
 * [ctl_t, ctl_params_t, ctl_inputs_t, ctl_outputs_t, inversion_params_t,
 *  observer_params_t, slew_params_t, accfb_params_t, inversion_t, observer_t, cfine_params_t,
 *  cfine_t]. Returns the count written. */
unsigned ctl_abi_sizes(uint32_t *out, unsigned n);

#endif /* FLEXARM_CTL_H */
