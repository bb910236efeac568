/*
 * observer.h - discrete linear observer of the flexible dynamics (Lee, Haynes,
 * Wang, Tsai, NBS: eq. 65 "alpha_hat' = A alpha_hat + B u + L (delta - H alpha_hat)",
 * here in discrete "current estimator" form at the tick rate, FXS_TICK_HZ):
 *
 *   correct:  x(k|k)   = x(k|k-1) + M (y(k) - C x(k|k-1) - D u(k-1))
 *   predict:  x(k+1|k) = Phi x(k|k) + Gam u(k)
 *
 * Phi = exp(A dt), Gam = ZOH input matrix, C, D the measurement model, M the
 * gain; the host (flexarm.observer_design) builds them from the plant's
 * model with possibly fewer modes than the plant (the paper: 4 elements
 * against 12), places the error poles eig(Phi - Phi M C) with Bass-Gura
 * (eqs. 71-81, pole displacements eqs. 75-76) and writes them here as
 * parameters. The firmware only checks formats and dimensions.
 *
 * State layout (one link, m modes): x = [theta, delta_1..delta_m,
 * theta_dot, delta_dot_1..delta_dot_m], n = 2 (m + 1), SI units (rad, m,
 * rad/s, m/s). State i is held as an int32 with x_q[i] fractional bits
 * chosen by the host for its range (e.g. theta Q27, delta Q30, rates Q24/Q27);
 * the matrices are given for these raw integers (the host applies the diagonal
 * scaling), so the firmware works on raw values only:
 *   innov_k = y_k - (C x >> c_q) - (D_k u >> d_q)
 *   x      += (M innov) >> m_q
 *   x       = (Phi x >> phi_q) + (Gam u >> gam_q)
 * Measurements are taken raw in their signal formats:
 *   OBS_Y_THETA   joint angle, rad Q27
 *   OBS_Y_TIP_ACC tip acceleration, m/s^2 Q24
 *   OBS_Y_STRAIN  link-root bending moment (strain gauge), N m Q20
 * Input u: the command actually applied (after saturation), raw in Q u_q (20:
 * torque N m, 24: velocity command rad/s).
 * Each matrix has one Q format (entries int32 with *_q fractional bits), chosen
 * by the host as the largest that holds its biggest entry.
 *
 * Stability check (observer_configure): the estimation error of these exact
 * integer matrices, e(k+1) = Phi (I - M C) e(k), is iterated from e = 2^20 in
 * every state for OBS_CHECK_TICKS ticks; the design is refused
 * (CTL_ERR_UNSTABLE) when a component reaches 2^30, or when the peak |e| over
 * the last eighth of the run is not below half the peak over the eighth before
 * the midpoint, unless it is already 60 dB below the start (rounding level). That accepts error poles with
 * |z|^(OBS_CHECK_TICKS/2) < 1/2, i.e. |z| < 0.99983 (time constant < ~5.9 s).
 */
#ifndef FLEXARM_OBSERVER_H
#define FLEXARM_OBSERVER_H

#include <stdint.h>
#include <stdbool.h>

#define OBS_MAX_MODES 4
#define OBS_MAX_STATES (2 * (OBS_MAX_MODES + 1))
#define OBS_MAX_OUTPUTS 3
#define OBS_CHECK_TICKS 8192u

enum { OBS_Y_THETA = 0, OBS_Y_TIP_ACC = 1, OBS_Y_STRAIN = 2 };

typedef struct {
    uint8_t n_modes;                      /* m, 0..OBS_MAX_MODES; n = 2 (m + 1) */
    uint8_t n_outputs;                    /* 1..OBS_MAX_OUTPUTS */
    uint8_t out_kind[OBS_MAX_OUTPUTS];    /* OBS_Y_* of each measurement row, distinct */
    uint8_t u_q;                          /* 20 or 24 */
    uint8_t phi_q, gam_q, c_q, d_q, m_q;  /* fractional bits of each matrix, 0..30 */
    uint8_t x_q[OBS_MAX_STATES];          /* fractional bits of each state, 0..30 */
    int32_t phi[OBS_MAX_STATES][OBS_MAX_STATES];
    int32_t gam[OBS_MAX_STATES];
    int32_t c[OBS_MAX_OUTPUTS][OBS_MAX_STATES];
    int32_t d[OBS_MAX_OUTPUTS];
    int32_t m[OBS_MAX_STATES][OBS_MAX_OUTPUTS];
} observer_params_t;

typedef struct {
    observer_params_t p;
    uint8_t n;
    int32_t x[OBS_MAX_STATES];            /* estimate, state i in Q x_q[i] */
    int32_t innov[OBS_MAX_OUTPUTS];       /* last innovation, raw in the measurement's format */
    bool configured;
} observer_t;

/* Check and store the matrices, state reset to x0 = 0 except theta = theta0
 * (rad Q27). CTL_OK, CTL_ERR_ARG, CTL_ERR_PARAM or CTL_ERR_UNSTABLE (see the
 * stability check above). On error *o is unchanged. */
int observer_configure(observer_t *o, const observer_params_t *p, int32_t theta0);

/* Reset the estimate to rest at theta0 (rad Q27). */
void observer_reset(observer_t *o, int32_t theta0);

/* Measurement update with the sensor values (indexed by OBS_Y_*: y[OBS_Y_THETA]
 * Q27, y[OBS_Y_TIP_ACC] Q24, y[OBS_Y_STRAIN] Q20) and the previous command. */
void observer_correct(observer_t *o, const int32_t y[OBS_MAX_OUTPUTS], int32_t u_prev);

/* Time update with the command applied over the coming tick. */
void observer_predict(observer_t *o, int32_t u);

/* Estimates in the signal formats: theta Q27, theta_dot Q24, delta_i m Q27,
 * delta_dot_i m/s Q24 (i < n_modes; 0 beyond). */
int32_t observer_theta(const observer_t *o);
int32_t observer_theta_dot(const observer_t *o);
int32_t observer_delta(const observer_t *o, unsigned i);
int32_t observer_delta_dot(const observer_t *o, unsigned i);

#endif /* FLEXARM_OBSERVER_H */
