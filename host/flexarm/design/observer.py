"""Host-side observer design (Lee, Haynes, Wang, Tsai, NBS): model, pole
placement by Bass-Gura (eqs. 71-81), discretisation and the raw parameters of
firmware/core/observer.h.

Model: the linearised assumed-modes link of flexarm.twins.inversion.InversionModel
at rest, with m_obs <= m modes (the paper's observer uses fewer elements than
the plant: 4 against 12):
    B(0) [theta_dd; delta_dd] + [0; K delta + F delta_d] = [u; 0]
state x = [theta, delta_1..m, theta_d, delta_d_1..m], input u = joint torque.
Measurements: joint angle theta; tip acceleration L theta_dd + Phi_e^T delta_dd
(it depends on u: row of C and D); optionally the link-root bending moment of a
strain gauge, sum_i r_i delta_i (r = EI phi_i''(0) / L^2, N m per m, given by the caller:
flexarm.design.ctl_model.strain_row(plant)).
Poles: the open-loop polynomial s^2 prod(s^2 + w_i^2) (eq. 72; with damping the
actual eigenvalues) is moved to (s + g0)^2 prod(s + g_i -+ j w_i) (eq. 74) with
g_i = g0 exp(-zeta w_i / w_max) (eq. 76); mapped to z = exp(s dt).
Bass-Gura for one output combination c = w^T C (eq. 78 with V = O^-1 of
eq. 81 and the Toeplitz W of eq. 79): L = (T O)^-1 (a_bar - a) places
eig(Phi - L c); the current-estimator gain of observer.h is M = Phi^-1 L w^T.
"""
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from flexarm_protocol.generated import TICK_S

MAX_MODES = 4
MAX_STATES = 2 * (MAX_MODES + 1)
MAX_OUTPUTS = 3
Y_THETA, Y_TIP_ACC, Y_STRAIN = 0, 1, 2
Y_Q = (27, 24, 20)  # raw formats of the measurements (observer.h): rad, m/s^2, N m


def default_state_q(m):
    """Fractional bits of each state: theta Q27 (+-16 rad), delta Q30 (+-2 m),
    theta_d Q24 (+-128 rad/s), delta_d Q27 (+-16 m/s)."""
    return [27] + [30] * m + [24] + [27] * m


def linear_model(model, m_obs=None, strain_row=None, velocity_loop_gain=None):
    """(A, B, C, D) continuous, outputs [theta, tip_acc] (+ root moment with strain_row).
    velocity_loop_gain (N m s/rad): the input is a velocity command u (rad/s) of a
    velocity-loop amplifier, joint torque = K (u - theta_d) (its input low-pass is
    neglected); None: the input is the joint torque."""
    m = model.m if m_obs is None else m_obs
    if not 0 <= m <= model.m:
        raise ValueError(f"m_obs must be in 0..{model.m}")
    pe = np.asarray(model.phi_e[:m], float)
    dpe = np.asarray(model.dphi_e[:m], float)
    b12 = model.m_load * model.length * pe + model.j_load * dpe + np.asarray(model.sigma[:m], float)
    b22 = model.m_link * np.eye(m) + model.m_load * np.outer(pe, pe) + model.j_load * np.outer(dpe, dpe)
    Mm = np.zeros((m + 1, m + 1))
    Mm[0, 0] = model.b11_0
    Mm[0, 1:] = Mm[1:, 0] = b12
    Mm[1:, 1:] = b22
    Kf = np.zeros((m + 1, m + 1))
    Ff = np.zeros((m + 1, m + 1))
    Kf[1:, 1:] = np.diag(np.asarray(model.k[:m], float))
    if model.use_damping:
        Ff[1:, 1:] = np.diag(np.asarray(model.f[:m], float))
    Mi = np.linalg.inv(Mm)
    n = 2 * (m + 1)
    A = np.zeros((n, n))
    A[:m + 1, m + 1:] = np.eye(m + 1)
    A[m + 1:, :m + 1] = -Mi @ Kf
    A[m + 1:, m + 1:] = -Mi @ Ff
    B = np.zeros(n)
    B[m + 1:] = Mi[:, 0]
    if velocity_loop_gain is not None:
        kvl = float(velocity_loop_gain)
        A[m + 1:, m + 1] -= Mi[:, 0] * kvl   # torque = K (u - theta_d)
        B = B * kvl
    r = np.concatenate([[model.length], pe])  # tip acceleration = r^T q_dd
    C = np.zeros((2, n))
    C[0, 0] = 1.0
    C[1, :] = r @ A[m + 1:, :]
    D = np.array([0.0, r @ B[m + 1:]])
    if strain_row is not None:
        srow = np.zeros(n)
        srow[1:m + 1] = np.asarray(strain_row, float)[:m]
        C = np.vstack([C, srow])
        D = np.concatenate([D, [0.0]])
    return A, B, C, D


def discretize(A, B, dt):
    """Zero-order hold: Phi = exp(A dt), Gam = int_0^dt exp(A s) ds B."""
    n = A.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = A * dt
    aug[:n, n] = B * dt
    e = expm(aug)
    return e[:n, :n], e[:n, n]


def desired_poles(A, gamma0, zeta):
    """Continuous observer poles from eqs. 72-76: the oscillatory pairs keep their
    frequency and get the displacement of eq. 76; the real eigenvalues (the rigid
    pair of eq. 73, a velocity loop's pole) go to -gamma0."""
    ev = np.linalg.eigvals(A)
    w = np.sort(np.unique(np.round(np.abs(ev.imag[ev.imag > 1e-9]), 9)))
    wmax = w.max() if len(w) else 1.0
    poles = [-gamma0] * (A.shape[0] - 2 * len(w))
    for wi in w:
        gi = gamma0 * np.exp(-zeta * wi / wmax)   # eq. 76
        poles += [complex(-gi, wi), complex(-gi, -wi)]
    return np.array(poles)


def bass_gura(Phi, c, poles):
    """Observer gain L (n) with eig(Phi - L c) = poles (eqs. 77-81, dual form)."""
    n = Phi.shape[0]
    a = np.real(np.poly(Phi))[1:]
    abar = np.real(np.poly(poles))[1:]
    O = np.vstack([c @ np.linalg.matrix_power(Phi, i) for i in range(n)])  # V^-T of eq. 81
    T = np.eye(n)
    for i in range(n):
        for j in range(i):
            T[i, j] = a[i - j - 1]                                         # W^-T of eq. 79
    return np.linalg.solve(T @ O, abar - a)


def _qfmt(mat):
    mx = float(np.max(np.abs(mat))) if np.size(mat) else 0.0
    q = 30
    while q > 0 and mx * (1 << q) >= (1 << 31) - 1:
        q -= 1
    return q


def _raw(mat, q):
    return np.clip(np.round(np.asarray(mat, float) * (1 << q)), -(1 << 31), (1 << 31) - 1).astype(np.int64)


@dataclass
class ObserverDesign:
    m_obs: int
    Phi: np.ndarray
    Gam: np.ndarray
    C: np.ndarray
    D: np.ndarray
    M: np.ndarray
    poles_z: np.ndarray
    out_kind: tuple
    u_q: int = 20
    x_q: tuple = ()

    def _scales(self):
        n = self.Phi.shape[0]
        xq = list(self.x_q) if self.x_q else default_state_q(self.m_obs)
        S = np.diag([2.0 ** q for q in xq[:n]])
        Y = np.diag([2.0 ** Y_Q[k] for k in self.out_kind])
        return xq, S, Y, 2.0 ** self.u_q

    def scaled(self):
        """Matrices acting on the raw integers (observer.h)."""
        xq, S, Y, U = self._scales()
        Si, Yi = np.linalg.inv(S), np.linalg.inv(Y)
        return (S @ self.Phi @ Si, S @ self.Gam / U, Y @ self.C @ Si, Y @ self.D / U, S @ self.M @ Yi)

    def raw(self):
        """dict for observer_params_t (padded)."""
        n = self.Phi.shape[0]
        p = len(self.out_kind)
        xq = self._scales()[0]
        Phs, Gs, Cs, Ds, Ms = self.scaled()
        qs = {"phi_q": _qfmt(Phs), "gam_q": _qfmt(Gs), "c_q": _qfmt(Cs), "d_q": _qfmt(Ds), "m_q": _qfmt(Ms)}
        phi = np.zeros((MAX_STATES, MAX_STATES), np.int64)
        phi[:n, :n] = _raw(Phs, qs["phi_q"])
        gam = np.zeros(MAX_STATES, np.int64)
        gam[:n] = _raw(Gs, qs["gam_q"])
        c = np.zeros((MAX_OUTPUTS, MAX_STATES), np.int64)
        c[:p, :n] = _raw(Cs, qs["c_q"])
        d = np.zeros(MAX_OUTPUTS, np.int64)
        d[:p] = _raw(Ds, qs["d_q"])
        mm = np.zeros((MAX_STATES, MAX_OUTPUTS), np.int64)
        mm[:n, :p] = _raw(Ms, qs["m_q"])
        kinds = list(self.out_kind) + [0] * (MAX_OUTPUTS - p)
        xqs = list(xq[:n]) + [0] * (MAX_STATES - n)
        return dict(n_modes=self.m_obs, n_outputs=p, out_kind=kinds, u_q=self.u_q, phi=phi.tolist(),
                    gam=gam.tolist(), c=c.tolist(), d=d.tolist(), m=mm.tolist(), x_q=xqs, **qs)

    def quantized(self):
        """The design the firmware holds, back in SI (for the double twin)."""
        r = self.raw()
        n = self.Phi.shape[0]
        p = len(self.out_kind)
        xq, S, Y, U = self._scales()
        Si, Yi = np.linalg.inv(S), np.linalg.inv(Y)
        f = lambda k: 1.0 / (1 << r[k])  # noqa: E731
        Phs = np.array(r["phi"], float)[:n, :n] * f("phi_q")
        Gs = np.array(r["gam"], float)[:n] * f("gam_q")
        Cs = np.array(r["c"], float)[:p, :n] * f("c_q")
        Ds = np.array(r["d"], float)[:p] * f("d_q")
        Ms = np.array(r["m"], float)[:n, :p] * f("m_q")
        return ObserverDesign(self.m_obs, Si @ Phs @ S, Si @ Gs * U, Yi @ Cs @ S, Yi @ Ds * U, Si @ Ms @ Y,
                              self.poles_z, self.out_kind, self.u_q, tuple(xq))

    def error_poles(self):
        """eig(Phi - Phi M C): the estimation error dynamics."""
        return np.linalg.eigvals(self.Phi - self.Phi @ self.M @ self.C)


def design(model, m_obs=None, gamma0=26.25, zeta=4.0, dt=TICK_S, weights=(1.0, 1e-3), strain_row=None,
           velocity_loop_gain=None):
    """Observer for the link of `model` with m_obs modes; paper defaults
    gamma0 = 26.25 /s, zeta = 4 (Numerical results (h)). weights: the output
    combination c = w^T C used by Bass-Gura (theta, tip acceleration[, root moment])."""
    A, B, C, D = linear_model(model, m_obs, strain_row, velocity_loop_gain)
    if strain_row is not None and len(weights) < 3:
        weights = tuple(weights) + (1e-3,)
    Phi, Gam = discretize(A, B, dt)
    poles_s = desired_poles(A, gamma0, zeta)
    poles_z = np.exp(poles_s * dt)
    w = np.asarray(weights, float)
    Lp = bass_gura(Phi, w @ C, poles_z)
    M = np.linalg.solve(Phi, np.outer(Lp, w))
    m = model.m if m_obs is None else m_obs
    kinds = (Y_THETA, Y_TIP_ACC) + ((Y_STRAIN,) if strain_row is not None else ())
    return ObserverDesign(m, Phi, Gam, C, D, M, poles_z, kinds, u_q=20 if velocity_loop_gain is None else 24)
