"""Double-precision twin of firmware/core/cfine.c: coarse/fine control of the NBS link
(Lee et al. eqs. 58, 65-70, 84-87), SI throughout, on a flexarm.design.nbs.CfDesign
(use design.quantized() to compare with the firmware: the same constants).

Per axis (0 = theta, 1 = phi) the estimate alpha_hat = [U'(1..n), theta', U_dot(1..n),
theta_dot]; once every period_ticks ticks (Delta t):
    delta = (Q^f)^T x*_n - [l + d, 0, U_z^f(n)]                            (eq. 58)
    fine from the first update with |theta_hat'| <= theta^e on both axes   (eq. 70)
    coarse: u = -c theta_hat' - d theta_hat_dot                           (eqs. 68-69)
            alpha_hat <- Phi_c alpha_hat + Gam_c u [+ Gam_n N-hat]          (eq. 67; N-hat of eqs.
            47, 49 at the estimate used and u1 when design.nhat, else omitted)
    fine:   u = -C alpha_hat                                              (eq. 66)
            alpha_hat <- Phi_f alpha_hat + Gam_fu u + Gam_fd delta          (eqs. 85-87)
(the update ticks are the multiples of period_ticks; u = 0 before the first) and every
tick w <- w + u dt (the velocity-loop drive's rate command).
"""
import math

import numpy as np

PHASE_OFF, PHASE_COARSE, PHASE_FINE = 0, 1, 2


def qf_matrix(theta, phi):
    """Q of eq. 2."""
    st, ct, sp, cp = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
    return np.array([[sp * ct, -st, -cp * ct], [sp * st, ct, -cp * st], [cp, 0.0, sp]])


class CoarseFine:
    def __init__(self, design):
        self.d = design
        self.qft = qf_matrix(design.theta_f, design.phi_f).T
        self.stop()

    def stop(self):
        self.phase = PHASE_OFF
        n = 2 * self.d.n_hat + 2
        self.x = [np.zeros(n), np.zeros(n)]
        self.x_used = [np.zeros(n), np.zeros(n)]
        self.u = [0.0, 0.0]
        self.w = [0.0, 0.0]
        self.tracker = np.zeros(3)
        self.have_tracker = False
        self.delta = np.zeros(3)
        self.start_tick = 0
        self.switch_tick = None

    def start(self, tick, theta, w0=(0.0, 0.0)):
        """Coarse control from the measured joint angles (rad) and rate commands (rad/s)."""
        self.stop()
        fin = (self.d.theta_f, self.d.phi_f)
        nh = self.d.n_hat
        for a in (0, 1):
            ax = self.d.axes[a]
            s = theta[a] - fin[a]
            if self.d.nhat and a == 1:                # eq. 25 at phi(0)
                s = math.sin(theta[a]) - math.sin(self.d.phi_f)
            x = ax.rest * s
            x[nh] = theta[a] - fin[a]
            x[2 * nh + 1] = w0[a]
            self.x[a] = x
            self.x_used[a] = np.zeros(len(x))     # as the firmware: set by the first update
            self.w[a] = float(w0[a])
        self.start_tick = tick
        self.phase = PHASE_COARSE

    def _switch_ready(self):
        nh = self.d.n_hat
        return self.have_tracker and all(abs(self.x[a][nh]) <= self.d.axes[a].sw for a in (0, 1))

    def step(self, tick, tracker=None, applied=None):
        """tracker: (x*, y*, z*) m or None. Returns the rate commands [w_theta, w_phi] rad/s.
        applied: the accelerations another controller applied at this update (a replay of the
        firmware's run): the estimate is propagated with them, the law's own u is still
        computed (self.u) and integrated into the returned rates."""
        if self.phase == PHASE_OFF:
            return None
        if tracker is not None:
            self.tracker = np.asarray(tracker, float)
            self.have_tracker = True
        if tick % self.d.period_ticks == 0 and tick != self.start_tick:   # multiples of Delta t after the start tick
            if self.have_tracker:
                v = self.qft @ self.tracker
                self.delta = np.array([v[0] - self.d.l_plus_d, v[1], v[2] - self.d.uz_f_tip])
            if self.phase == PHASE_COARSE and self._switch_ready():
                self.phase = PHASE_FINE
                self.switch_tick = tick
            nh = self.d.n_hat
            ua = [0.0, 0.0]
            for a in (0, 1):
                ax = self.d.axes[a]
                x = self.x[a]
                self.x_used[a] = x.copy()
                if self.phase == PHASE_FINE:
                    u = -float(ax.C @ x)
                else:
                    u = -ax.c_pd * x[nh] - ax.d_pd * x[2 * nh + 1]
                ua[a] = u if applied is None else float(applied[a])
                self.u[a] = u
            nn = self.nhat(ua[0]) if self.phase == PHASE_COARSE and self.d.nhat else None
            for a, dl in ((0, self.delta[1]), (1, self.delta[2])):
                ax = self.d.axes[a]
                x = self.x_used[a]
                if self.phase == PHASE_FINE:
                    self.x[a] = ax.Phi_f @ x + ax.Gam_fu * ua[a] + ax.Gam_fd * dl
                else:
                    self.x[a] = ax.Phi_c @ x + ax.Gam_c * ua[a]
                    if nn is not None:   # the axis' Gam_n as the firmware holds it (quantized()), else the design's
                        g = ax.Gam_n if ax.Gam_n is not None else self.d.Gam_n
                        self.x[a] = self.x[a] + g @ nn[a]
        for a in (0, 1):
            self.w[a] += self.u[a] * self.d.dt
        return list(self.w)

    def nhat(self, u1):
        """N-hat of eqs. 47 (theta axis) and 49 (phi axis) at the observer's nodes, m/s^2, from
        the estimate the update uses (x_used) and theta_dd = u1."""
        d, nh = self.d, self.d.n_hat
        x1, x2 = self.x_used
        phi = d.phi_f + x2[nh]
        sp, cp, spf, cpf = math.sin(phi), math.cos(phi), math.sin(d.phi_f), math.cos(d.phi_f)
        thd, phd = x1[2 * nh + 1], x2[2 * nh + 1]
        xd, uzf = np.asarray(d.xd), np.asarray(d.uzf)
        uy, uz = x1[:nh], uzf + x2[:nh]
        uyd, uzd = x1[nh + 1:2 * nh + 1], x2[nh + 1:2 * nh + 1]
        n1 = (((spf - sp) * xd + cp * uz - cpf * uzf) * u1 + thd ** 2 * uy + 2 * cp * thd * uzd
              - 2 * (cp * xd + sp * uz) * phd * thd)
        n2 = (-cp * uy * u1 + (cp ** 2 * uz - sp * cp * xd) * thd ** 2 + uz * phd ** 2 - 2 * cp * thd * uyd
              - d.grav * (sp - spf - cpf * x2[nh]))
        return n1, n2

    def est_angle(self, a):
        return (self.d.theta_f, self.d.phi_f)[a] + self.x_used[a][self.d.n_hat]

    def est_rate(self, a):
        return self.x_used[a][2 * self.d.n_hat + 1]
