/*
 * inversion.h - input-output inversion control of a one-link flexible arm
 * (De Luca & Siciliano, "Trajectory control of a non-linear one-link flexible
 * arm", sections 2-4), m <= 4 assumed modes.
 *
 * Model (section 2): B(delta) [theta_dd; delta_dd] + [n1; n2] + [0; K delta + F delta_d] = [u; 0]
 *   b11(delta) = b11_0 + ML (Phi_e^T delta)^2,  b11_0 = J0 + JL + ML L^2 + I0
 *   B12_j      = ML L phi_je + JL phi'_je + sigma_j
 *   B22_ij     = m_b [i == j] + ML phi_ie phi_je + JL phi'_ie phi'_je
 *   n1 = 2 ML theta_d (Phi_e^T delta)(Phi_e^T delta_d),  n2 = -ML theta_d^2 Phi_e Phi_e^T delta
 * delta (modal amplitudes) is in metres: w(xi) = Phi(xi)^T delta with
 * dimensionless mode shapes.
 *
 * Output (section 4): y = theta + Phi(eta/L)^T delta / eta, 0 <= eta < eta*;
 * eta = 0 is the joint output of section 3.
 *
 * Control (derived from the sections' formulas with the block inverse of B):
 *   g = B22^-1 B12, p = Phi(eta/L)/eta (0 for eta = 0), h = B22^-1 p,
 *   Gamma(eta) = 1 - p^T g                       (section 4, Gamma(eta))
 *   1/d11(delta) = beta(delta) = b11(delta) - B12^T g
 *   N = n2 + K delta + F delta_d
 *   u*_eta = n1 + beta(delta)/Gamma (a + h^T N) - g^T N      (u*, u*_eta)
 * which for eta = 0 is u* = n1 + (1/d11)[a + D12^T/d11... ] of section 3
 * (D12^T/d11 = -g^T). All of g, h, 1/Gamma, beta0 are computed in
 * inversion_configure (integer arithmetic, xn.h); the step has no division.
 *
 * Closed loop (section 3.2 / 4):  u_CL,PD = u*_eta(a, theta_d, delta, delta_d),
 *   a = yd_dd + kv (yd_d - y_d) + kp (yd - y), state measured or estimated.
 * Open loop (section 3.1):  u_OL,PD = u*_eta(a, .) evaluated on the reference
 *   deflection (delta_d, delta_d_d) with theta_d = yd - p^T delta_d and
 *   a = yd_dd + kp (theta_d - theta) + kv (theta_d_d - theta_dot) (joint PD; for
 *   eta = 0 exactly the paper's u* + (1/d11(delta_d)) [kp e + kv e_d]).
 * The reference deflection integrates the internal dynamics along the desired
 * trajectory every tick (semi-implicit Euler, dt = 1 tick):
 *   delta_dd = -B22^-1 N - g (yd_dd + h^T N) / Gamma
 * (section 3.1 "delta_dd = -B22^-1 [B12 theta_d_dd + n2 + K delta + F delta_d]"
 *  for eta = 0; section 4's sink equation for eta > 0, exact for m > 1).
 * F may be dropped (use_damping = false), as the paper does when the
 * structural damping is unknown (sec. 3.2 end); then F is absent from both the
 * law and the internal dynamics.
 *
 * Two forms of the closed loop (inversion_cl_step):
 *   INV_FORM_PAPER    u_k = u_CL,PD(x_k) as the paper writes it (continuous time), the
 *                     torque held over the tick.
 *   INV_FORM_SAMPLED  the same law plus a sampled-data correction on the deviation from
 *                     the desired trajectory (not in the paper; see
 *                     flexarm.design.inversion_sampled and docs/control-laws-dls-eta.md):
 *       u_k   = u_CL,PD(x_k) + dK^T (x_k - x_d,k) + dk_tau e_k
 *       e_k+1 = c e_k + (1 - c) (Kd^T (x_k - x_d,k) + dk_tau e_k),   Kd = Kx + dK
 *     x = [theta, delta, theta_dot, delta_dot], x_d the reference state of
 *     inversion_ref_state (theta_d = y_d - p^T delta_d, delta_d from the internal
 *     dynamics), e the amplifier torque's deviation from its value on the desired
 *     trajectory, predicted through the current loop's pole c = exp(-T/tau_c); Kx the
 *     law linearised at rest (computed here from the model):
 *       Kx = [-b kp,  b (-kp p + K h) - K g,  -b kv,  b (-kv p + F h) - F g],  b = beta0/Gamma.
 *     The host designs dK, dk_tau so that the ZOH-sampled arm + amplifier under the law
 *     has the poles exp(lambda T) of the paper's continuous loop (the output PD's double
 *     pole and the zero dynamics of section 4). On the desired trajectory the correction
 *     is zero: the law is the paper's there. The sampled form integrates the internal
 *     dynamics implicitly (backward Euler, for INV_OL too):
 *       v+ = (I + dt^2 Zm K + dt Zm F)^-1 (v - dt^2 Zm K d + dt w),  d+ = d + dt v+,
 *       Zm = B22^-1 + g h^T / Gamma,  w = -Zm n2 - g yd'' / Gamma,
 *     which damps the reference's fast ringing (|z| = 1/sqrt(1 + (w T)^2) per tick): with
 *     F = 0 the loop's zero dynamics sit on |z| = 1, and a reference ringing at their
 *     frequency (the semi-implicit scheme's |z| = 1) keeps forcing them.
 *
 * Formats: theta rad Q27, theta_dot rad/s Q24, delta m Q27, delta_dot m/s Q24,
 * yd Q27, yd_d Q24, yd_dd rad/s^2 Q20, torque N m Q20.
 * Amplifier: the output is a joint torque; the joint must use a torque-mode
 * amplifier (ctl.h refuses inversion modes on a velocity-mode joint).
 */
#ifndef FLEXARM_INVERSION_H
#define FLEXARM_INVERSION_H

#include <stdint.h>
#include <stdbool.h>

#include "xn.h"

#define INV_MAX_MODES 4

typedef struct {
    uint8_t n_modes;                  /* m, 1..INV_MAX_MODES */
    int32_t b11_0;                    /* J0 + JL + ML L^2 + I0, kg m^2, Q24, > 0 */
    int32_t m_link;                   /* m_b, link mass, kg, Q24, > 0 */
    int32_t m_load;                   /* ML, tip load mass, kg, Q24, >= 0 */
    int32_t j_load;                   /* JL, tip load inertia, kg m^2, Q24, >= 0 */
    int32_t length;                   /* L, m, Q24, > 0 */
    int32_t phi_e[INV_MAX_MODES];     /* phi_i(1), 1, Q28 */
    int32_t dphi_e[INV_MAX_MODES];    /* dphi_i/deta at the tip, 1/m, Q28 (JL phi'_e has kg m) */
    int32_t sigma[INV_MAX_MODES];     /* rho A L^2 int phi_i xi dxi, kg m, Q24 */
    int32_t k[INV_MAX_MODES];         /* k_i, N/m, Q12, > 0 */
    int32_t f[INV_MAX_MODES];         /* f_i, N s/m, Q16, >= 0 */
    bool use_damping;                 /* false: F dropped from law and internal dynamics */
    int32_t eta;                      /* output point, m, Q24, 0 <= eta < L */
    int32_t phi_eta[INV_MAX_MODES];   /* phi_i(eta/L), 1, Q28 (ignored for eta = 0) */
    int32_t gamma_margin;             /* refuse when Gamma(eta) <= margin, 1, Q30, in [0, 1) */
    int32_t kp;                       /* PD on the output acceleration, 1/s^2, Q16, >= 0 */
    int32_t kv;                       /* 1/s, Q16, >= 0 */
    /* closed-loop form (zero: INV_FORM_PAPER, the rest ignored) */
    uint8_t form;                     /* INV_FORM_PAPER or INV_FORM_SAMPLED */
    int32_t dk_theta;                 /* dK on theta - theta_d, N m/rad, Q8 */
    int32_t dk_delta[INV_MAX_MODES];  /* dK on delta_i - delta_d,i, N m/m, Q8 */
    int32_t dk_theta_dot;             /* dK on theta_dot - theta_d_dot, N m s/rad, Q12 */
    int32_t dk_delta_dot[INV_MAX_MODES]; /* dK on delta_dot_i - ..., N m s/m, Q12 */
    int32_t dk_tau;                   /* dk_tau on the amplifier torque deviation, 1, Q24 */
    int32_t amp_pole;                 /* c = exp(-T/tau_c) of the current loop, 1, Q30, [0, 1) */
} inversion_params_t;

#define INV_FORM_PAPER 0u
#define INV_FORM_SAMPLED 1u

/* Full state of the arm (measured, estimated or reference). */
typedef struct {
    int32_t theta;                    /* rad, Q27 */
    int32_t theta_dot;                /* rad/s, Q24 */
    int32_t delta[INV_MAX_MODES];     /* m, Q27 */
    int32_t delta_dot[INV_MAX_MODES]; /* m/s, Q24 */
} inversion_state_t;

/* Desired output trajectory at one tick. */
typedef struct {
    int32_t y;     /* rad, Q27 */
    int32_t y_d;   /* rad/s, Q24 */
    int32_t y_dd;  /* rad/s^2, Q20 */
} inversion_ref_t;

typedef struct {
    uint8_t m;
    bool use_damping;
    int32_t kp, kv;                         /* Q16 */
    xn_t beta0;                             /* b11_0 - B12^T g, kg m^2 */
    xn_t ml, ml2;                           /* ML, 2 ML */
    xn_t inv_gamma;                         /* 1/Gamma(eta) */
    xn_t gamma;                             /* Gamma(eta) */
    xn_t phie[INV_MAX_MODES];
    xn_t ml_phie[INV_MAX_MODES];            /* ML phi_ie */
    xn_t k[INV_MAX_MODES], f[INV_MAX_MODES];
    xn_t g[INV_MAX_MODES];                  /* B22^-1 B12, m */
    xn_t p[INV_MAX_MODES];                  /* Phi(eta/L)/eta, 1/m */
    xn_t h[INV_MAX_MODES];                  /* B22^-1 p, 1/(kg m) */
    xn_t gdt_gamma[INV_MAX_MODES];          /* g dt / Gamma, m s */
    xn_t zk_dt[INV_MAX_MODES][INV_MAX_MODES]; /* dt Zm K, Zm = B22^-1 + g h^T / Gamma, 1/s */
    xn_t zf_dt[INV_MAX_MODES][INV_MAX_MODES]; /* dt Zm F (zero when F is dropped), 1 */
    xn_t zphi_dt[INV_MAX_MODES];            /* dt Zm ML Phi_e, s */
    int64_t beta0_q20;                      /* beta0, kg m^2, Q20 */
    /* the sampled form's implicit integration of the sink: Mi - I, Mi dt Zm K, Mi dt Zm ML Phi_e, Mi dt g/Gamma */
    xn_t bi_a1[INV_MAX_MODES][INV_MAX_MODES], bi_zk[INV_MAX_MODES][INV_MAX_MODES];
    xn_t bi_zphi[INV_MAX_MODES], bi_gdt[INV_MAX_MODES];
    xn_t dt;                                /* 1 tick in s */
    /* reference deflection (internal dynamics), m and m/s in Q40 */
    int64_t dref[INV_MAX_MODES];
    int64_t dref_dot[INV_MAX_MODES];
    /* sampled-data form: correction dK, Kd = Kx + dK, on [theta, delta, theta_dot, delta_dot] */
    uint8_t form;
    xn_t dk_th, dk_thd, dk_d[INV_MAX_MODES], dk_dd[INV_MAX_MODES];
    xn_t kd_th, kd_thd, kd_d[INV_MAX_MODES], kd_dd[INV_MAX_MODES];
    xn_t dk_tau, amp_c;                     /* dk_tau, c */
    int32_t e_tau;                          /* amplifier torque deviation e_k, N m, Q20 */
    bool configured;
} inversion_t;

/* Check the parameters, build B12/B22 (section 2), precompute g, h,
 * Gamma(eta) (section 4), the sampled form's Kx + dK and everything constant. Returns CTL_OK,
 * CTL_ERR_ARG, CTL_ERR_PARAM (range), CTL_ERR_SINGULAR (B22 not positive
 * definite) or CTL_ERR_GAMMA (Gamma(eta) <= gamma_margin: the sink is
 * unstable, e.g. the paper's eta = 2.0 ft). On error *inv is unchanged.
 * Resets the reference deflection to rest. */
int inversion_configure(inversion_t *inv, const inversion_params_t *p);

/* Gamma(eta) of the configured law, Q30. */
int32_t inversion_gamma_q30(const inversion_t *inv);

/* Gamma(eta) for given parameters without configuring (same checks except the
 * margin): CTL_OK and *gamma_q30, or an error code. For the host's eta scan. */
int inversion_gamma_of(const inversion_params_t *p, int32_t *gamma_q30);

/* Output y = theta + p^T delta (Q27) and its rate (Q24) of a state. */
int32_t inversion_output(const inversion_t *inv, const inversion_state_t *s);
int32_t inversion_output_rate(const inversion_t *inv, const inversion_state_t *s);

/* u*_eta(a, state): torque N m Q20 for an output acceleration a (Q20). */
int32_t inversion_ustar(const inversion_t *inv, int32_t a, const inversion_state_t *s);

/* u_CL,PD from the (measured or estimated) state and the reference. Q20. */
int32_t inversion_cl(const inversion_t *inv, const inversion_ref_t *r, const inversion_state_t *s);

/* The closed loop of the configured form, one tick: INV_FORM_PAPER is inversion_cl;
 * INV_FORM_SAMPLED adds the sampled-data correction against the reference state of
 * this tick (call before inversion_advance) and advances its amplifier-deviation
 * state. Q20. */
int32_t inversion_cl_step(inversion_t *inv, const inversion_ref_t *r, const inversion_state_t *s);

/* u_OL,PD from the reference deflection and the measured joint angle/rate
 * (no deflection measurement). Q20. Does not advance the internal dynamics. */
int32_t inversion_ol(const inversion_t *inv, const inversion_ref_t *r, int32_t theta, int32_t theta_dot);

/* The reference state (theta_d = y - p^T delta_d, theta_d_dot, delta_d, delta_d_dot). */
void inversion_ref_state(const inversion_t *inv, const inversion_ref_t *r, inversion_state_t *out);

/* Advance the reference deflection by one tick along the reference r. */
void inversion_advance(inversion_t *inv, const inversion_ref_t *r);

/* Reset the reference deflection to rest (delta_d = delta_d_dot = 0) and the
 * sampled form's amplifier deviation to 0. */
void inversion_reset(inversion_t *inv);

#endif /* FLEXARM_INVERSION_H */
