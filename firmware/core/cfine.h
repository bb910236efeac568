/*
 * cfine.h - coarse/fine control of the two-joint theta/phi arm of Lee, Haynes, Wang and
 * Tsai (NBS, "Control of flexible robot arm"): the single flexible link in 3-D.
 *
 * The paper's controls are the joint accelerations u1 = theta_dd, u2 = phi_dd (eqs.
 * 50-51). Each joint has a linear observer of its bending plane (eqs. 40-41 split into
 * two axes, the linear model eqs. 61-62): axis 0 = theta (alpha1 of eq. 37), axis 1 = phi
 * (alpha2 of eq. 38), each with the state
 *     alpha = [U'(1..n-hat), theta', U_dot(1..n-hat), theta_dot]      (eqs. 37-39)
 * (n = 2 n-hat + 2 states; primes are offsets from the final configuration).
 *
 *   coarse  (eqs. 67-69) alpha_hat' = A alpha_hat + B u + N-hat   (eq. 67; N-hat of eqs. 46-49
 *           at the estimate when nhat is set, omitted when not: the paper's "may be omitted")
 *           u = c (theta^f - theta_hat) - d theta_hat_dot = -c theta_hat' - d theta_hat_dot
 *   switch  (eq. 70) at the first update with |theta_hat'| <= theta^e on both axes, once
 *   fine    (eqs. 65-66) alpha_hat' = (A - L H) alpha_hat + B u + L delta,  u = -C alpha_hat
 *
 * Transmission time (eqs. 84-87): u and delta are computed once every period_ticks ticks
 * (Delta t), on the ticks that are multiples of period_ticks (the schedule the tracker
 * measures on) after the start tick (u = 0 until the first: the start tick carries the
 * start, within the tick's budget), and held in between; the observer is the exact solution of its equation over
 * Delta t with u and delta constant, i.e. the host's zero-order-hold discretisation at
 * Delta t of the continuous observer:
 *     coarse  x(k + N) = Phi_c x(k) + Gam_c u(k) [+ Gam_n N-hat(k)]
 *     fine    x(k + N) = Phi_f x(k) + Gam_fu u(k) + Gam_fd delta(k)
 * The host (flexarm.design.nbs) designs C and L by Bass-Gura (eqs. 71-81) in double and
 * gives Phi, Gam and C here as raw integers for the raw state, the diagonal scaling of
 * the state formats x_q applied (as observer.h): the firmware works on raw values only.
 *
 * N-hat (nhat set): eqs. 47 and 49 at the observer's nodes from the estimate the update uses
 * (phi = phi^f + phi_hat', the joint rates, U_y, U_z = U_z^f + U_z', their rates) and the
 * coarse law's u1 (theta_dd), held over Delta t like u (Gam_n = int_0^Dt exp(A s) ds on the
 * deflection-rate rows: N-hat reaches neither theta' nor theta_dot), in m/s^2 Q20; theta_dd
 * is clamped there at +-256 rad/s^2 and the joint-rate products at +-2^29 (Q20), far beyond
 * the coarse law's range. Gam_n and Gam_c (gamcn) are held in Phi_c's format and summed with
 * its row before the one rounding (10 + 5 products < 2^28 * 2^31 each: the int64 sum cannot
 * overflow). Fine control (eqs. 65-66) has no N-hat, as the paper's.
 * Initial estimate (cfine_start): the observer at rest at the measured angles; with nhat the
 * rest of eq. 67 with N-hat, i.e. eq. 25 at phi(0): U'(0) = rest * (sin phi(0) - sin phi^f)
 * (the gravity term of eq. 49 in full), without it the linear rest U'(0) = rest * phi'(0).
 *
 * The velocity-loop drives take a rate command: each tick the firmware integrates the
 * held acceleration into it, w(k) = w(k-1) + u dt (exact: the sum of u in Q20 is kept,
 * w = sum * 16 / FXS_TICK_HZ rounded, Q24 rad/s).
 *
 * The measurement delta (eq. 58) comes from the end-point tracker's reading x*_n (m Q24,
 * world axes): delta = (Q^f)^T x*_n - [l + d, 0, U_z^f(n)], Q^f = Q(theta^f, phi^f) of
 * eq. 2 (sin/cos in Q30 at configuration); axis 0 uses delta_y, axis 1 delta_z. The last
 * reading is held over ticks without one; fine control needs one reading at least (until
 * then the switch waits).
 *
 * Formats: angles rad Q27, rates rad/s Q24, u rad/s^2 Q20 (fx_signals.h), lengths and
 * delta m Q24, coarse gains c (1/s^2) and d (1/s) Q16, state i in Q x_q[i].
 *
 * Checks (cfine_configure): n_hat 1..CF_MAX_ELEMS, period_ticks 1..CF_MAX_PERIOD, every Q
 * format <= 30, nhat 0 or 1, every used matrix entry (and xd, uzf, grav) |raw| < 2^CF_ENTRY_BITS (so that the int64 sums of
 * a row never overflow: 10 products < 2^59 each), c, d, theta^e >= 0; and the fine
 * observer's integer error dynamics e <- Phi_f e (the homogeneous part of eq. 85, with
 * the firmware's own rounding) must decay: iterated from e = 2^20 in every state for
 * CF_CHECK_TICKS / period_ticks updates (16.4 s), refused (CTL_ERR_UNSTABLE) when a
 * component reaches 2^30 or the peak |e| over the last eighth of the run is not below half
 * the peak over the eighth before the midpoint, unless already 60 dB below the start (the
 * criterion of observer.c; it accepts error time constants below ~11.8 s).
 */
#ifndef FLEXARM_CFINE_H
#define FLEXARM_CFINE_H

#include <stdint.h>
#include <stdbool.h>

#define CF_MAX_ELEMS 4
#define CF_MAX_STATES (2 * (CF_MAX_ELEMS + 1))
#define CF_AXES 2
#define CF_MAX_PERIOD 20u
#define CF_ENTRY_BITS 28
#define CF_CHECK_TICKS 16384u
#define CF_LEN_Q 24 /* lengths, tracker position, delta: m Q24 (+-128 m) */

enum { CF_PHASE_OFF = 0, CF_PHASE_COARSE = 1, CF_PHASE_FINE = 2 };

/* One axis (joint and its bending plane). Matrices act on the raw state (Q x_q[i]). */
typedef struct {
    uint8_t x_q[CF_MAX_STATES];             /* fractional bits of each state, 0..30 */
    uint8_t phic_q, gamc_q;                 /* coarse: Phi_c, Gam_c */
    uint8_t phif_q, gamfu_q, gamfd_q;       /* fine: Phi_f, Gam_fu (u), Gam_fd (delta) */
    uint8_t k_q;                            /* fine gain C of eq. 66 */
    uint8_t rest_q;                         /* initial estimate per joint offset */
    int32_t phic[CF_MAX_STATES][CF_MAX_STATES];
    int32_t gamc[CF_MAX_STATES];            /* raw state per u raw (Q20) */
    int32_t phif[CF_MAX_STATES][CF_MAX_STATES];
    int32_t gamfu[CF_MAX_STATES];
    int32_t gamfd[CF_MAX_STATES];           /* raw state per delta raw (m Q24) */
    int32_t k[CF_MAX_STATES];               /* u raw (Q20) = -(k . x) >> k_q */
    int32_t rest[CF_MAX_STATES];            /* U'(0) = (rest * s raw Q27) >> rest_q, s = theta'_0,
                                               or sin phi(0) - sin phi^f (phi axis with nhat): the
                                               observer at rest at the start angle (rest[n-hat]
                                               unused: theta'(0) is the measured offset) */
    int32_t c_pd;                           /* c_i of eqs. 68-69, 1/s^2 Q16, >= 0 */
    int32_t d_pd;                           /* d_i, 1/s Q16, >= 0 */
    int32_t sw;                             /* theta^e / phi^e of eq. 70, rad Q27, >= 0 */
    int32_t gamn[CF_MAX_STATES][CF_MAX_ELEMS]; /* Gam_n in phic_q: raw state per N-hat(i) raw
                                               (m/s^2 Q20) over Delta t (used when nhat; summed
                                               with Phi_c's row before its rounding) */
    int32_t gamcn[CF_MAX_STATES];           /* Gam_c in phic_q (used instead of gamc when nhat) */
} cfine_axis_params_t;

typedef struct {
    uint8_t n_hat;                          /* observer elements, 1..CF_MAX_ELEMS */
    uint8_t period_ticks;                   /* Delta t in ticks, 1..CF_MAX_PERIOD */
    int32_t theta_f, phi_f;                 /* final joint angles (eqs. 27-29), rad Q27 */
    int32_t l_plus_d;                       /* l + d, m Q24 */
    int32_t uz_f_tip;                       /* U_z^f(n), m Q24 */
    uint8_t nhat;                           /* 1: coarse observer eq. 67 with N-hat, 0: without */
    int32_t grav;                           /* g, m/s^2 Q24 (eq. 49) */
    int32_t xd[CF_MAX_ELEMS];               /* X_i + d of the observer's nodes, m Q24 */
    int32_t uzf[CF_MAX_ELEMS];              /* U_z^f(i) of the observer's nodes, m Q24 */
    cfine_axis_params_t ax[CF_AXES];
} cfine_params_t;

typedef struct {
    cfine_params_t p;
    uint8_t n;                              /* states per axis, 2 n_hat + 2 */
    int32_t qf[3][3];                       /* (Q^f)^T, Q30: row i = column i of Q^f */
    int32_t sin_phi_f, cos_phi_f;           /* Q30 */
    /* run state */
    uint8_t phase;                          /* CF_PHASE_* */
    uint32_t start_tick;
    uint32_t switch_tick;                   /* first fine update (valid when fine) */
    int32_t x[CF_AXES][CF_MAX_STATES];      /* alpha_hat(k) of the next update, raw */
    int32_t x_used[CF_AXES][CF_MAX_STATES]; /* alpha_hat the last update used, raw */
    int32_t u[CF_AXES];                     /* held acceleration, rad/s^2 Q20 */
    int64_t w_acc[CF_AXES];                 /* sum of u per tick: w = w_acc dt, Q20 */
    int32_t tracker[3];                     /* last tracker reading, m Q24 */
    bool have_tracker;
    int32_t delta[3];                       /* delta of the last update, m Q24 */
    bool configured;
} cfine_t;

/* Check and store the parameters (see the checks above); the controller is stopped
 * (CF_PHASE_OFF). CTL_OK, CTL_ERR_ARG, CTL_ERR_PARAM or CTL_ERR_UNSTABLE; on error *c is
 * unchanged. */
int cfine_configure(cfine_t *c, const cfine_params_t *p);

/* The checks of cfine_configure without configuring anything (CTL_OK, CTL_ERR_ARG,
 * CTL_ERR_PARAM or CTL_ERR_UNSTABLE). */
int cfine_check(const cfine_params_t *p);

/* Start coarse control at `tick` from the measured joint angles theta[axis] (rad Q27)
 * and the rate commands in effect w0[axis] (rad/s Q24, the integrators start there: the
 * command is continuous). The estimate starts at rest in the coarse observer at the
 * measured angles (rest vectors; with nhat the gravity balance of eq. 25 at phi(0)), its
 * joint rates at w0. */
void cfine_start(cfine_t *c, uint32_t tick, const int32_t theta[CF_AXES], const int32_t w0[CF_AXES]);

/* Stop (CF_PHASE_OFF); cfine_start restarts. */
void cfine_stop(cfine_t *c);

/* One tick: `tracker` (m Q24, x*, y*, z*) when tracker_valid is true. On update ticks
 * (tick % period_ticks == 0, after the start tick) computes delta, checks eq. 70, the law and the
 * observer's step to the next update; every tick integrates u into the rate commands
 * w_out[axis] (rad/s Q24). Returns the phase (CF_PHASE_OFF: w_out untouched). */
int cfine_step(cfine_t *c, uint32_t tick, const int32_t tracker[3], bool tracker_valid, int32_t w_out[CF_AXES]);

/* The estimate the last update used, in signal formats: joint angle (absolute,
 * theta^f + theta_hat', rad Q27), joint rate (rad/s Q24). */
int32_t cfine_est_angle(const cfine_t *c, unsigned axis);
int32_t cfine_est_rate(const cfine_t *c, unsigned axis);

/* Estimated deflection offset U'(i) (i < n_hat) the last update used, m Q27 (0 beyond). */
int32_t cfine_est_deflection(const cfine_t *c, unsigned axis, unsigned i);

#endif /* FLEXARM_CFINE_H */
