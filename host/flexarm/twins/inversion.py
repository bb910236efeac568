"""Double-precision twin of firmware/core/inversion.c (De Luca & Siciliano).

`InversionModel` holds the model constants in SI floats. `quantized()` rounds
them to the raw integers the C struct inversion_params_t takes (Q formats of
inversion.h) and back, so the twin and the C law run on identical constants;
the remaining difference is the C law's per-tick rounding.

Equations (sections 2-4 of the paper, block inverse of B worked out in
inversion.h):
    g = B22^-1 B12, p = Phi(eta/L)/eta, h = B22^-1 p, Gamma = 1 - p^T g
    beta(delta) = b11_0 + ML (Phi_e^T delta)^2 - B12^T g          (= 1/d11)
    N = n2 + K delta + F delta_dot,  n1 = 2 ML th_d (Phi_e^T d)(Phi_e^T d_dot)
    u* = n1 + beta/Gamma (a + h^T N) - g^T N
    internal dynamics: delta_dd = -B22^-1 N - g (yd_dd + h^T N) / Gamma
The sampled-data form (form = "sampled", inversion.h INV_FORM_SAMPLED; designed by
flexarm.design.inversion_sampled):
    u_k = u_CL,PD(x_k) + dK^T (x_k - x_d,k) + dk_tau e_k
    e_k+1 = c e_k + (1 - c) (Kd^T (x_k - x_d,k) + dk_tau e_k),  Kd = Kx + dK
    Kx = [-b kp, b (-kp p + K h) - K g, -b kv, b (-kv p + F h) - F g],  b = beta0 / Gamma
and its internal dynamics integrated by backward Euler (n2 explicit):
    v+ = (I + T^2 Zm K + T Zm F)^-1 (v - T^2 Zm K d + T w),  d+ = d + T v+,
    Zm = B22^-1 + g h^T / Gamma,  w = -Zm n2 - g yd_dd / Gamma
"""
from dataclasses import dataclass, field, replace

import numpy as np

from flexarm_protocol.generated import TICK_S

MAX_MODES = 4

# raw Q formats of inversion_params_t (inversion.h)
Q = {"b11_0": 24, "m_link": 24, "m_load": 24, "j_load": 24, "length": 24, "phi_e": 28, "dphi_e": 28,
     "sigma": 24, "k": 12, "f": 16, "eta": 24, "phi_eta": 28, "gamma_margin": 30, "kp": 16, "kv": 16,
     "dk_theta": 8, "dk_delta": 8, "dk_theta_dot": 12, "dk_delta_dot": 12, "dk_tau": 24, "amp_pole": 30}
FORMS = ("paper", "sampled")   # inversion.h INV_FORM_PAPER, INV_FORM_SAMPLED


def _raw(v, q):
    return int(np.clip(np.round(float(v) * (1 << q)), -(1 << 31), (1 << 31) - 1))


@dataclass
class InversionModel:
    """Model of one flexible link, SI units (see inversion.h for each field)."""
    b11_0: float
    m_link: float
    m_load: float
    j_load: float
    length: float
    phi_e: list
    dphi_e: list
    sigma: list
    k: list
    f: list
    use_damping: bool = False
    eta: float = 0.0
    phi_eta: list = field(default_factory=list)
    gamma_margin: float = 0.05
    kp: float = 2500.0
    kv: float = 100.0
    # closed-loop form and the sampled form's correction (inversion.h)
    form: str = "paper"
    dk_theta: float = 0.0
    dk_delta: list = field(default_factory=list)
    dk_theta_dot: float = 0.0
    dk_delta_dot: list = field(default_factory=list)
    dk_tau: float = 0.0
    amp_pole: float = 0.0

    @property
    def m(self):
        return len(self.k)

    def raw(self):
        """dict of raw integers (lists padded to MAX_MODES) for inversion_params_t."""
        if self.form not in FORMS:
            raise ValueError(f"inversion form must be one of {', '.join(FORMS)}, got {self.form!r}")
        out = {"n_modes": self.m, "use_damping": bool(self.use_damping), "form": FORMS.index(self.form)}
        for name, q in Q.items():
            v = getattr(self, name)
            if isinstance(v, (list, tuple, np.ndarray)):
                vals = [_raw(x, q) for x in v] + [0] * (MAX_MODES - len(v))
                out[name] = vals[:MAX_MODES]
            else:
                out[name] = _raw(v, q)
        if not self.phi_eta:
            out["phi_eta"] = [0] * MAX_MODES
        return out

    def quantized(self):
        """The model after rounding to the C formats (what the firmware holds)."""
        r = self.raw()
        kw = {}
        for name, q in Q.items():
            v = getattr(self, name)
            if isinstance(v, (list, tuple, np.ndarray)):
                kw[name] = [x / (1 << q) for x in r[name][:len(v)]]
            else:
                kw[name] = r[name] / (1 << q)
        return replace(self, **kw)


class InversionLaw:
    """The law on float64; same interface as the C module (SI floats)."""

    DT = TICK_S

    def __init__(self, model: InversionModel):
        md = model
        m = md.m
        self.md = md
        pe = np.asarray(md.phi_e[:m], float)
        dpe = np.asarray(md.dphi_e[:m], float)
        self.pe = pe
        self.b12 = md.m_load * md.length * pe + md.j_load * dpe + np.asarray(md.sigma[:m], float)
        self.b22 = md.m_link * np.eye(m) + md.m_load * np.outer(pe, pe) + md.j_load * np.outer(dpe, dpe)
        self.binv = np.linalg.inv(self.b22)
        self.g = self.binv @ self.b12
        if md.eta > 0:
            self.p = np.asarray(md.phi_eta[:m], float) / md.eta
        else:
            self.p = np.zeros(m)
        self.h = self.binv @ self.p
        self.gamma = 1.0 - self.p @ self.g
        self.beta0 = md.b11_0 - self.b12 @ self.g
        self.K = np.asarray(md.k[:m], float)
        self.F = np.asarray(md.f[:m], float) if md.use_damping else np.zeros(m)
        b = self.beta0 / self.gamma
        # Kx on [theta, delta, theta_dot, delta_dot] and Kd = Kx + dK (sampled form)
        self.kx = np.concatenate([[-b * md.kp], b * (-md.kp * self.p + self.K * self.h) - self.K * self.g,
                                  [-b * md.kv], b * (-md.kv * self.p + self.F * self.h) - self.F * self.g])
        pad = lambda v: np.asarray((list(v) + [0.0] * m)[:m], float)  # noqa: E731
        self.dk = np.concatenate([[md.dk_theta], pad(md.dk_delta), [md.dk_theta_dot], pad(md.dk_delta_dot)])
        self.kd = self.kx + self.dk
        self.reset()

    def reset(self):
        self.dref = np.zeros(self.md.m)
        self.dref_dot = np.zeros(self.md.m)
        self.e_tau = 0.0

    # state: (theta, theta_dot, delta[m], delta_dot[m])
    def output(self, theta, delta):
        return theta + self.p @ np.asarray(delta)

    def forces(self, theta_dot, delta, delta_dot):
        delta = np.asarray(delta, float)
        delta_dot = np.asarray(delta_dot, float)
        s = self.pe @ delta
        n2 = -self.md.m_load * theta_dot ** 2 * self.pe * s
        return n2 + self.K * delta + self.F * delta_dot, s, self.pe @ delta_dot

    def ustar(self, a, theta_dot, delta, delta_dot):
        n, s, sd = self.forces(theta_dot, delta, delta_dot)
        n1 = 2.0 * self.md.m_load * theta_dot * s * sd
        beta = self.beta0 + self.md.m_load * s * s
        return n1 + beta / self.gamma * (a + self.h @ n) - self.g @ n

    def cl(self, yd, yd_d, yd_dd, theta, theta_dot, delta, delta_dot):
        y = theta + self.p @ np.asarray(delta)
        y_d = theta_dot + self.p @ np.asarray(delta_dot)
        a = yd_dd + self.md.kv * (yd_d - y_d) + self.md.kp * (yd - y)
        return self.ustar(a, theta_dot, delta, delta_dot)

    def cl_step(self, yd, yd_d, yd_dd, theta, theta_dot, delta, delta_dot):
        """inversion_cl_step: the configured form, one tick (before advance())."""
        u = self.cl(yd, yd_d, yd_dd, theta, theta_dot, delta, delta_dot)
        if self.md.form != "sampled":
            return u
        th_d, thd_d, d, dd = self.ref_state(yd, yd_d)
        dx = np.concatenate([[theta - th_d], np.asarray(delta, float) - d, [theta_dot - thd_d],
                             np.asarray(delta_dot, float) - dd])
        te = self.md.dk_tau * self.e_tau
        corr = te + self.dk @ dx
        lin = te + self.kd @ dx
        c = self.md.amp_pole
        self.e_tau = c * self.e_tau + (1.0 - c) * lin
        return u + corr

    def ref_state(self, yd, yd_d):
        th = yd - self.p @ self.dref
        thd = yd_d - self.p @ self.dref_dot
        return th, thd, self.dref.copy(), self.dref_dot.copy()

    def ol(self, yd, yd_d, yd_dd, theta, theta_dot):
        th_d, thd_d, d, dd = self.ref_state(yd, yd_d)
        a = yd_dd + self.md.kp * (th_d - theta) + self.md.kv * (thd_d - theta_dot)
        return self.ustar(a, thd_d, d, dd)

    def advance(self, yd, yd_d, yd_dd):
        """One tick of the internal dynamics along the reference: semi-implicit Euler, or
        for the sampled form backward Euler (n2 explicit), as inversion_advance."""
        _, thd_d, d, dd = self.ref_state(yd, yd_d)
        T = self.DT
        if self.md.form == "sampled":
            zm = self.binv + np.outer(self.g, self.h) / self.gamma
            z, zf = zm * self.K[None, :], zm * self.F[None, :]
            n2 = -self.md.m_load * thd_d ** 2 * self.pe * (self.pe @ d)
            w = -zm @ n2 - self.g * yd_dd / self.gamma
            v = np.linalg.solve(np.eye(self.md.m) + T * T * z + T * zf, dd - T * z @ d + T * w)
            self.dref_dot = v
            self.dref = self.dref + T * v
            return
        n, _, _ = self.forces(thd_d, d, dd)
        acc = -self.binv @ n - self.g * (yd_dd + self.h @ n) / self.gamma
        self.dref_dot = self.dref_dot + T * acc
        self.dref = self.dref + T * self.dref_dot


def gamma_of(model: InversionModel):
    """Gamma(eta) of a model (section 4)."""
    return InversionLaw(model).gamma
