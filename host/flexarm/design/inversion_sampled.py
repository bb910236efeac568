"""The De Luca-Siciliano closed-loop inversion on a sampled tick: analysis and design.

The paper (section 4) designs u*_eta in continuous time: under it the output obeys
y'' = a and the flexible coordinates the zero dynamics (sink, section 4)

    delta'' = -B22^-1 N - g (a + h^T N) / Gamma(eta),  N = K delta + F delta'   (at rest)

whose fastest pair grows as sqrt(1/Gamma): ~79 Hz at eta = 0.9 ft on the emulated arm
(Gamma = 0.019). The firmware holds the torque over each tick (zero-order hold), so the
loop it closes is a discrete one. This module builds that discrete loop for the arm
linearised about the move and says where it loses stability:

  arm       the section-2 model linearised about a joint rate theta_dot0 with delta = 0
            (n1 and the slope of b11 vanish there; n2 adds -ML theta_dot0^2 Phi_e Phi_e^T
            to K), plus the torque amplifier's current loop (first-order lag of the
            emulated amplifier, sim_plant one_link torque_bandwidth_hz): state
            [theta, delta_1..m, theta', delta'_1..m, tau], input the held command u_k.
  law       u*_eta + PD (sections 3.2, 4) linearised at the same point: u = Kx x + (reference)
                Kx = [-b kp,  b(-kp p + K h) - K g,  -b kv,  b(-kv p + F h) - F g],  b = beta0/Gamma
            (F = 0 when the law drops the damping, as the paper and the scenarios do).
  rate      "exact" (tachometer, or the state itself) or "filtered": the firmware's
            estimate omega_k = omega_k-1 + alpha ((theta_k - theta_k-1)/T - omega_k-1),
            alpha = 1 - exp(-2 pi f_v T) (ctl.c, ctl.vel_filter_hz).
  delay     0 (the node: command(k) from the samples of SYNC(k), held over [t_k, t_k+1))
            or 1 tick (a command that lands one tick late).

The sampled-data form (`design`, firmware inversion.h INV_FORM_SAMPLED) keeps the paper's
law and adds a linear correction on the deviation from the desired trajectory:

    u_k = u*_eta(a_k, x_k) + dK^T (x_k - x_d,k) + dk_tau (tau_hat_k - tau_d,k)

with x_d the inverse system's state along the desired output (theta_d = y_d - p^T delta_d,
delta_d from the internal dynamics the law integrates, section 3.1/4), tau_hat the
amplifier torque predicted from the commands sent (tau_hat_k+1 = c tau_hat_k + (1 - c) u_k,
c = exp(-T/tau_c), exact for the first-order current loop) and tau_d its value along the
desired trajectory. Kx + dK places the poles of the ZOH-sampled arm + amplifier at
z = exp(lambda T) for every eigenvalue lambda of the paper's continuous loop (the double
pole of the output PD at -50 and the zero dynamics), and the amplifier's own pole at c:
the discrete loop has exactly the continuous loop's modes. dK -> 0 as T -> 0, and on the
desired trajectory the correction is zero, so the law is the paper's there.
"""
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

FT = 0.3048


@dataclass
class LinearArm:
    """Continuous linear model of the one-link arm + amplifier about (theta_dot0, delta = 0).

    A: (2n+1)x(2n+1), B: (2n+1)x1 (input: the commanded torque), n = m + 1; states
    [theta, delta (m), theta', delta' (m), tau]; tau_c the amplifier's time constant (s),
    0 for an ideal torque source (then tau follows u at once and is not a state)."""
    A: np.ndarray
    B: np.ndarray
    m: int
    tau_c: float

    @property
    def n_mech(self):
        return 2 * (self.m + 1)


def _inertia(model):
    m = model.m
    pe = np.asarray(model.phi_e[:m], float)
    dpe = np.asarray(model.dphi_e[:m], float)
    b12 = model.m_load * model.length * pe + model.j_load * dpe + np.asarray(model.sigma[:m], float)
    b22 = model.m_link * np.eye(m) + model.m_load * np.outer(pe, pe) + model.j_load * np.outer(dpe, dpe)
    return pe, b12, b22


def stiffness(model, theta_dot0=0.0):
    """K - ML theta_dot0^2 Phi_e Phi_e^T: K plus the slope of n2 (section 2) at delta = 0."""
    pe, _, _ = _inertia(model)
    return np.diag(np.asarray(model.k[:model.m], float)) - model.m_load * theta_dot0 ** 2 * np.outer(pe, pe)


def linear_arm(model, f_plant=None, amp_bandwidth_hz=None, theta_dot0=0.0):
    """The arm of `model` (flexarm.twins.inversion.InversionModel, SI) linearised about
    (theta_dot0, delta = 0). f_plant: the arm's modal damping (default model.f, whether
    the law uses it or not); amp_bandwidth_hz: the current loop's bandwidth (None: ideal)."""
    m = model.m
    n = m + 1
    _, b12, b22 = _inertia(model)
    M = np.zeros((n, n))
    M[0, 0] = model.b11_0
    M[0, 1:] = M[1:, 0] = b12
    M[1:, 1:] = b22
    Kf = np.zeros((n, n))
    Kf[1:, 1:] = stiffness(model, theta_dot0)
    Ff = np.zeros((n, n))
    f = np.asarray(model.f[:m] if f_plant is None else f_plant[:m], float)
    Ff[1:, 1:] = np.diag(f)
    Mi = np.linalg.inv(M)
    N = 2 * n
    tau_c = 0.0 if not amp_bandwidth_hz else 1.0 / (2.0 * np.pi * amp_bandwidth_hz)
    size = N + (1 if tau_c > 0 else 0)
    A = np.zeros((size, size))
    A[:n, n:N] = np.eye(n)
    A[n:N, :n] = -Mi @ Kf
    A[n:N, n:N] = -Mi @ Ff
    B = np.zeros((size, 1))
    if tau_c > 0:
        A[n:N, N] = Mi[:, 0]
        A[N, N] = -1.0 / tau_c
        B[N, 0] = 1.0 / tau_c
    else:
        B[n:N, 0] = Mi[:, 0]
    return LinearArm(A, B, m, tau_c)


def law_terms(model):
    """(g, p, h, Gamma, beta0) of the law (inversion.h: g = B22^-1 B12, p = Phi(eta/L)/eta,
    h = B22^-1 p, Gamma(eta) = 1 - p^T g, beta0 = 1/d11(0) = b11_0 - B12^T g)."""
    m = model.m
    _, b12, b22 = _inertia(model)
    g = np.linalg.solve(b22, b12)
    p = np.asarray(model.phi_eta[:m], float) / model.eta if model.eta > 0 else np.zeros(m)
    h = np.linalg.solve(b22, p)
    return g, p, h, 1.0 - p @ g, model.b11_0 - b12 @ g


def law_gains(model, theta_dot0=0.0):
    """Kx: u*_eta + PD (sections 3.2, 4) linearised about (theta_dot0, delta = 0), on
    [theta, delta, theta', delta'] (the output error is -y, -y' for a zero reference)."""
    m = model.m
    g, p, h, gamma, beta0 = law_terms(model)
    Ke = stiffness(model, theta_dot0)
    F = np.diag(np.asarray(model.f[:m], float)) if model.use_damping else np.zeros((m, m))
    b = beta0 / gamma
    kp, kv = model.kp, model.kv
    kx = np.zeros(2 * (m + 1))
    kx[0] = -b * kp
    kx[1:m + 1] = b * (-kp * p + Ke @ h) - Ke @ g
    kx[m + 1] = -b * kv
    kx[m + 2:] = b * (-kv * p + F @ h) - F @ g
    return kx


def zero_dynamics(model, theta_dot0=0.0):
    """Eigenvalues of the sink at rest (section 4), 1/s: delta'' = -Z delta - Zf delta'."""
    m = model.m
    _, _, b22 = _inertia(model)
    g, p, h, gamma, _ = law_terms(model)
    Zm = np.linalg.inv(b22) + np.outer(g, h) / gamma
    Ke = stiffness(model, theta_dot0)
    F = np.diag(np.asarray(model.f[:m], float)) if model.use_damping else np.zeros((m, m))
    a = np.zeros((2 * m, 2 * m))
    a[:m, m:] = np.eye(m)
    a[m:, :m] = -Zm @ Ke
    a[m:, m:] = -Zm @ F
    return np.linalg.eigvals(a), Zm @ Ke


def continuous_loop(arm, model, theta_dot0=0.0):
    """Eigenvalues of the paper's loop: the arm with an ideal torque input and u = Kx x."""
    N = arm.n_mech
    A = arm.A[:N, :N]
    if arm.tau_c > 0:
        B = arm.A[:N, N:N + 1]
    else:
        B = arm.B[:N]
    return np.linalg.eigvals(A + B @ law_gains(model, theta_dot0)[None, :])


def zoh(A, B, T):
    """(Phi, Gam) of x' = A x + B u with u held over T."""
    s = A.shape[0]
    E = expm(np.block([[A, B], [np.zeros((B.shape[1], s + B.shape[1]))]]) * T)
    return E[:s, :s], E[:s, s:]


def internal_integration(model, T, theta_dot0=0.0, scheme=None):
    """Eigenvalues of the reference-deflection integrator the firmware runs each tick
    (inversion_advance, on the sink of section 4 along the reference). scheme
    "semi_implicit" (the paper's form): v+ = v - T (Z d + Zf v), d+ = d + T v+;
    "implicit" (the sampled form): v+ = (I + T^2 Z + T Zf)^-1 (v - T Z d), d+ = d + T v+.
    Default: the model's form."""
    if scheme is None:
        scheme = "implicit" if getattr(model, "form", "paper") == "sampled" else "semi_implicit"
    m = model.m
    eig, Z = zero_dynamics(model, theta_dot0)
    _, _, b22 = _inertia(model)
    g, _, h, gamma, _ = law_terms(model)
    F = np.diag(np.asarray(model.f[:m], float)) if model.use_damping else np.zeros((m, m))
    Zf = (np.linalg.inv(b22) + np.outer(g, h) / gamma) @ F
    I = np.eye(m)
    if scheme == "implicit":
        Mi = np.linalg.inv(I + T * T * Z + T * Zf)
        Mv = np.hstack([-T * Mi @ Z, Mi])
    elif scheme == "semi_implicit":
        Mv = np.hstack([-T * Z, I - T * Zf])
    else:
        raise ValueError("scheme must be semi_implicit or implicit")
    Md = np.hstack([I, np.zeros((m, m))]) + T * Mv
    return np.linalg.eigvals(np.vstack([Md, Mv]))


@dataclass
class Correction:
    """The sampled-data form's constants: dk on [theta, delta, theta', delta'] deviations,
    dk_tau on the amplifier torque's, amp_pole c = exp(-T/tau_c) (0: ideal amplifier)."""
    dk: np.ndarray
    dk_tau: float
    amp_pole: float
    T: float


def _clusters(poles, rel=1e-5):
    """[(pole, multiplicity)]: poles closer than rel (relative) are one repeated pole (a
    defective double eigenvalue such as the output PD's comes out of eig split by ~1e-7);
    poles with |imag| below rel are real."""
    left = [complex(p) for p in poles]
    out = []
    while left:
        p = left.pop(0)
        grp = [p] + [q for q in left if abs(q - p) <= rel * max(1.0, abs(p))]
        left = [q for q in left if abs(q - p) > rel * max(1.0, abs(p))]
        mu = complex(np.mean(grp))
        if abs(mu.imag) <= rel * max(1.0, abs(mu)):
            mu = complex(mu.real, 0.0)
        out.append((mu, len(grp)))
    return out


def _place(Phi, Gam, poles):
    """Single-input state feedback K with eig(Phi + Gam K) = poles (real or conjugate pairs,
    repeated allowed). The characteristic polynomial of Phi + Gam K is affine in K:
    det(zI - Phi - Gam K) = det(zI - Phi) - K adj(zI - Phi) Gam. A simple pole mu gives
    K adj(M) Gam = det(M), M = mu I - Phi, written with M = U S V^H as
    K V diag(s_min / s_i) U^H Gam = s_min (well defined when mu is also a pole of Phi,
    as the amplifier's is); a pole of multiplicity r > 1 (not a pole of Phi) adds
    K M^-(j+1) Gam = 0 for 0 < j < r. Real and imaginary parts; solved with the columns
    normalised."""
    s = Phi.shape[0]
    rows, rhs = [], []
    for mu, mult in _clusters(poles):
        if mu.imag < 0:
            continue  # its conjugate gives the same equations
        Mm = mu * np.eye(s) - Phi
        U, sv, Vh = np.linalg.svd(Mm)
        d = np.ones_like(sv)
        d[:-1] = sv[-1] / sv[:-1]
        v = Vh.conj().T @ (d * (U.conj().T @ Gam[:, 0].astype(complex)))
        eqs = [(v, complex(sv[-1]))]
        if mult > 1:
            w = Gam[:, 0].astype(complex)
            Ri = np.linalg.inv(Mm)
            w = Ri @ w
            for _ in range(1, mult):
                w = Ri @ w
                eqs.append((w / np.abs(w).max(), 0.0))
        for vec, target in eqs:
            if mu.imag > 0:
                rows += [vec.real, vec.imag]
                rhs += [complex(target).real, complex(target).imag]
            else:
                rows.append(vec.real)
                rhs.append(complex(target).real)
    Mx = np.array(rows)
    if Mx.shape != (s, s):
        raise ValueError(f"pole placement: {Mx.shape[0]} conditions for {s} gains")
    scale = np.abs(Mx).max(axis=0)
    scale[scale == 0] = 1.0
    k = np.linalg.solve(Mx / scale, np.asarray(rhs)) / scale
    return k


def design(model, T, amp_bandwidth_hz=None, f_plant=None, theta_dot0=0.0, zeta_zd=0.0):
    """The sampled-data correction for tick T (s): see the module doc. The arm's damping
    f_plant (default the model's) enters the continuous loop whose poles are mapped.
    zeta_zd > 0 gives the loop's undamped pairs (the zero dynamics with F = 0) that damping
    ratio before they are mapped (0: the paper's loop exactly)."""
    arm = linear_arm(model, f_plant, amp_bandwidth_hz, theta_dot0)
    lam = continuous_loop(arm, model, theta_dot0)
    if zeta_zd > 0:
        und = np.abs(lam.real) <= 1e-9 * np.abs(lam)
        w = np.abs(lam[und])
        lam[und] = -zeta_zd * w + 1j * np.sign(lam[und].imag) * w * np.sqrt(1.0 - zeta_zd ** 2)
    Phi, Gam = zoh(arm.A, arm.B, T)
    kx = law_gains(model, theta_dot0)
    poles = list(np.exp(lam * T))
    c = 0.0
    if arm.tau_c > 0:
        c = float(np.exp(-T / arm.tau_c))
        poles.append(c)
        kx = np.concatenate([kx, [0.0]])
    k = _place(Phi, Gam, np.asarray(poles))
    dk = k - kx
    N = arm.n_mech
    return Correction(dk=dk[:N], dk_tau=float(dk[N]) if arm.tau_c > 0 else 0.0, amp_pole=c, T=T)


def sampled_loop(model, T, form="paper", rate="exact", vel_filter_hz=200.0, delay=0, amp_bandwidth_hz=None,
                 f_plant=None, theta_dot0=0.0, correction=None):
    """The discrete closed loop (matrix) of the law as the firmware computes it on the
    ZOH-sampled arm. State: [arm (2n, + tau), theta_k-1, omega_k-1 (rate "filtered"),
    tau_hat (form "sampled"), u_k-1 .. u_k-delay]. f_plant: the arm's damping (default
    the model's); form "sampled" uses `correction` (default: design(model, T,
    amp_bandwidth_hz), i.e. for the model's own arm, as the scenarios design it)."""
    arm = linear_arm(model, f_plant, amp_bandwidth_hz, theta_dot0)
    Phi, Gam = zoh(arm.A, arm.B, T)
    na = Phi.shape[0]
    N = arm.n_mech
    m = model.m
    idx = {}
    size = na
    if rate == "filtered":
        idx["th_prev"], idx["om"] = size, size + 1
        size += 2
    elif rate != "exact":
        raise ValueError("rate must be exact or filtered")
    if form == "sampled":
        idx["tau_hat"] = size
        size += 1
    elif form != "paper":
        raise ValueError("form must be paper or sampled")
    idx["u"] = size
    size += delay
    Acl = np.zeros((size, size))
    # the rate the law uses, as a row over the loop state
    om = np.zeros(size)
    if rate == "exact":
        om[m + 1] = 1.0
    else:
        alpha = 1.0 - np.exp(-2.0 * np.pi * vel_filter_hz * T)
        om[0] += alpha / T
        om[idx["th_prev"]] -= alpha / T
        om[idx["om"]] += 1.0 - alpha
    kx = law_gains(model, theta_dot0)
    if form == "sampled":
        corr = correction if correction is not None else design(model, T, amp_bandwidth_hz, None, theta_dot0)
        kx = kx + corr.dk
    u = np.zeros(size)
    for i in range(N):
        if i == m + 1:
            u += kx[i] * om
        else:
            u[i] += kx[i]
    if form == "sampled" and arm.tau_c > 0:
        u[idx["tau_hat"]] += corr.dk_tau
    applied = u if delay == 0 else np.eye(size)[idx["u"] + delay - 1]
    Acl[:na, :na] = Phi
    Acl[:na, :] += np.outer(Gam[:, 0], applied)
    if rate == "filtered":
        Acl[idx["th_prev"], 0] = 1.0
        Acl[idx["om"], :] = om
    if form == "sampled":
        c = corr.amp_pole
        Acl[idx["tau_hat"], idx["tau_hat"]] = c
        Acl[idx["tau_hat"], :] += (1.0 - c) * applied
    for d in range(delay):
        Acl[idx["u"] + d, :] = u if d == 0 else np.eye(size)[idx["u"] + d - 1]
    return Acl


def growth_rate(Acl, T):
    """(sigma 1/s, frequency Hz) of the loop's fastest-growing (least-damped) eigenvalue."""
    z = np.linalg.eigvals(Acl)
    i = int(np.argmax(np.abs(z)))
    s = np.log(z[i].astype(complex)) / T
    return float(s.real), float(abs(s.imag) / (2 * np.pi))


def sampled_model(model, T, amp_bandwidth_hz=None, f_plant=None, zeta_zd=0.0):
    """`model` (flexarm.twins.inversion.InversionModel) with the sampled form for tick T:
    form "sampled" and the correction of `design` for the constants the firmware holds
    (model.quantized()). ValueError (one line) when a gain does not fit its Q format
    (inversion.h) or the design fails."""
    from dataclasses import replace

    from flexarm.twins.inversion import Q

    base = replace(model, form="paper").quantized()
    try:
        corr = design(base, T, amp_bandwidth_hz, f_plant, zeta_zd=zeta_zd)
    except (ValueError, np.linalg.LinAlgError) as e:
        raise ValueError(f"sampled-form design at {1.0 / T:g} Hz failed: {e}") from None
    m = model.m
    vals = {"dk_theta": float(corr.dk[0]), "dk_delta": [float(v) for v in corr.dk[1:m + 1]],
            "dk_theta_dot": float(corr.dk[m + 1]), "dk_delta_dot": [float(v) for v in corr.dk[m + 2:]],
            "dk_tau": corr.dk_tau, "amp_pole": corr.amp_pole}
    for name, v in vals.items():
        for x in (v if isinstance(v, list) else [v]):
            if not np.isfinite(x) or abs(x) * (1 << Q[name]) >= (1 << 31) - 1:
                raise ValueError(f"sampled-form gain inv.{name} = {x:.6g} does not fit its format "
                                 f"(Q{Q[name]}, |v| < {2.0 ** (31 - Q[name]):g}) at eta = {model.eta:.4f} m, "
                                 f"{1.0 / T:g} Hz")
    return replace(model, form="sampled", **vals)


# --- where it fails: the largest stable eta against the sample rate ---------------------
SIGMA_TOL = float(np.log(1.1) / 10.0)   # 1/s: an eigenvalue grows by <= 10 % over a 10 s run

# the loops of the map: (label, form, rate); "paper/estimate" is the law as the scenarios run
# it today (firmware rate estimate), "paper/tacho" with the rate measured, "sampled/tacho"
# the sampled-data form (which assumes the rate measured)
LOOPS = (("paper_estimate", "paper", "filtered"), ("paper_tacho", "paper", "exact"),
         ("sampled_tacho", "sampled", "exact"))


def loop_growth(model, fs, form, rate, amp_bandwidth_hz, vel_filter_hz=200.0, f_plant=None, delay=0):
    """sigma (1/s) of the least stable eigenvalue of the sampled loop; for the sampled form
    also of the reference-deflection integrator it relies on (x_d). inf when the design
    fails (a gain out of any range)."""
    T = 1.0 / fs
    try:
        Acl = sampled_loop(model, T, form, rate, vel_filter_hz, delay, amp_bandwidth_hz, f_plant)
    except (ValueError, np.linalg.LinAlgError):
        return float("inf")
    sigma, _ = growth_rate(Acl, T)
    if form == "sampled":
        z = np.abs(internal_integration(model, T, scheme="implicit")).max()
        sigma = max(sigma, float(np.log(z) / T))
    return sigma


def largest_stable_eta(model_at, eta_star, fs, form, rate, amp_bandwidth_hz, vel_filter_hz=200.0, f_plant=None,
                       tol=SIGMA_TOL, grid=60, iters=18):
    """The largest eta in [0, eta*) up to which the sampled loop is stable (sigma <= tol at
    every eta of a grid below it), refined by bisection at the first grid point that is
    not. model_at(eta) -> InversionModel. Returns (eta_max, limited): limited is False
    when the loop is stable at every grid point up to eta* (1 - 1e-4) (eta_max = eta*)."""
    def ok(eta):
        return loop_growth(model_at(eta), fs, form, rate, amp_bandwidth_hz, vel_filter_hz, f_plant) <= tol
    # a linear grid to 0.9 eta*, then points closing in on eta* geometrically (Gamma -> 0:
    # the fast zero dynamics and the internal integration's limit live there)
    etas = np.concatenate([np.linspace(0.0, 0.9 * eta_star, grid + 1)[:-1],
                           eta_star * (1.0 - np.geomspace(0.1, 1e-4, max(4, grid // 3)))])
    lo = None
    for i, e in enumerate(etas):
        if not ok(e):
            if i == 0:
                return 0.0, True
            lo, hi = etas[i - 1], e
            break
    else:
        return float(eta_star), False
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return float(lo), True
