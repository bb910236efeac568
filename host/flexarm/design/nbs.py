"""Coarse/fine control of the NBS link (Lee, Haynes, Wang, Tsai): the host-side design, in
double, of what firmware/core/cfine.h is configured with.

Input: the observer's linear model about the final configuration, the dict of
sim_plant.nbs_link.linear_model(**config, elements=n_hat) (eqs. 37-62; this package does not
import sim_plant: the caller passes the dict). Per axis (eqs. 40-41: axis 0 = theta with
alpha1, axis 1 = phi with alpha2) A-hat, B-hat, H-hat (eqs. 52, 42/44, 59/60).

Poles (eqs. 71-76). The open-loop polynomial is s^2 prod (s^2 + omega_i^2) (eq. 72, omega_1
the largest frequency, as the text says: "omega_1 is the largest eigenvalue, omega_2 the
second largest"). The desired polynomials are
    A - B C:  (s + lambda_0)^2 prod_i (s + lambda_i - j omega_i)(s + lambda_i + j omega_i)   (73)
    A - L H:  (s + gamma_0)^2  prod_i (s + gamma_i - j omega_i)(s + gamma_i + j omega_i)     (74)
(eq. 74 is printed with "- j omega_i" in both factors, a typo: the poles are conjugate).
Eq. 75, lambda_2k = lambda_2k-1 = lambda_0 exp(-xi omega_k / omega_1), 2k <= n-hat, is
ambiguous; reading="literal" (default) takes it as printed: the displacement index is the
pole (pair) index i, so pairs 1 and 2 (the two highest modes) get lambda_0 exp(-xi) and pairs
3 and 4 get lambda_0 exp(-xi omega_2 / omega_1); reading="per_mode" gives pair i
lambda_0 exp(-xi omega_i / omega_1). The literal reading is used because it is what is
printed and because it is the one that reproduces the paper: per mode, the Fig. 8 arm's
fine loop (continuous time, no sampling) has an eigenvalue in the right half-plane against
the n = 12 plant (nbs_design_report(); docs/experiments-nbs.md), literally it converges.

Gains by Bass-Gura (eqs. 77-81) with flexarm.design.observer.bass_gura (the dual form gives
L; C^T is the same formula on (A^T, B^T)), on a time-scaled model (s -> s / sigma, sigma the
largest |pole|) for conditioning; the placed eigenvalues are checked.

Coarse observer (eq. 67): with N-hat (coarse="nhat", default) the nonlinear terms of eqs. 46-49
evaluated at the estimate (firmware/core/cfine.h), held over Delta t: Gam_n = int_0^Dt exp(A s)
ds E (E: the deflection-rate rows), the same for both axes; coarse="linear" omits them (the
paper: N-hat "may be omitted"; on the Fig. 8-10 arms that estimate fails, docs/experiments-nbs.md).
The initial estimate is the coarse observer at rest at the measured angles: with N-hat eq. 25 at
phi(0), U'(0) = -g (m^-1 K)^-1 1 (sin phi(0) - sin phi^f); linear, U'(0) = -g cos phi^f (m^-1 K)^-1 1 phi'(0).

Transmission time (eqs. 84-87): the observer is discretised exactly over Delta t with u and
delta held (zero-order hold): coarse (eq. 67) Phi_c = exp(A dt), Gam_c, Gam_n; fine
(eq. 85) Phi_f = exp((A - L H) dt), [Gam_fu, Gam_fd] for [B, L]. The raw parameters act on
the raw state (formats x_q, CF_STATE_Q), each matrix in the largest Q format that keeps its
entries below 2^28 (cfine.h).
"""
import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import expm

from flexarm.design.observer import bass_gura
from flexarm_protocol.generated import BLOCKS

MAX_ELEMS = 4
MAX_STATES = 2 * (MAX_ELEMS + 1)
MAX_PERIOD = 20
# The node's design block: PARAM_REQ ids declared in protocol/params.toml [block.cf_design].
WORDS_BASE_ID = BLOCKS["cf_design"]["base"]
WORDS = BLOCKS["cf_design"]["words"]
ENTRY_BITS = 28
# the design block's layout (CfDesign.words): the head (the first word, theta_f, phi_f, l_plus_d,
# uz_f_tip, then head_words: grav, xd, uzf) and per axis axis_words (its Gam_n last)
HEAD_WORDS = 5 + 1 + 2 * MAX_ELEMS
AXIS_WORDS = MAX_STATES + 7 + 2 * MAX_STATES * MAX_STATES + 5 * MAX_STATES + 3 + MAX_STATES * MAX_ELEMS + MAX_STATES
U_Q, DELTA_Q, ANGLE_Q, RATE_Q, GAIN_Q = 20, 24, 27, 24, 16
READINGS = ("literal", "per_mode")
COARSE = ("nhat", "linear")


def state_q(n_hat, droop=None):
    """Fractional bits of alpha = [U'(1..n), theta', U_dot(1..n), theta_dot]: theta' Q27 (rad),
    U_dot Q24 (+-128 m/s), theta_dot Q24 (rad/s); U' in the largest format, Q27 (+-16 m) to
    Q30, that holds 8 times the arm's static tip droop at sin(phi) = 1 (droop, m): the
    stiff arms' high modes need the finer deflection LSB (a U' LSB is omega_max LSB in U_dot)."""
    qu = 27
    if droop is not None and droop > 0:
        while qu < 30 and 8.0 * droop * (1 << (qu + 1)) < (1 << 31):
            qu += 1
    return [qu] * n_hat + [27] + [24] * n_hat + [24]


def axis_model(lm, axis):
    """(A, B, H) of one axis (eqs. 52, 42/44, 59/60) from a linear_model() dict."""
    k = "1" if axis == 0 else "2"
    return (np.asarray(lm["A" + k], float), np.asarray(lm["B" + k], float), np.asarray(lm["H" + k], float))


def mode_frequencies(A):
    """omega_i (rad/s) of eq. 72, descending (omega_1 the largest)."""
    ev = np.linalg.eigvals(A)
    w = np.abs(ev.imag[ev.imag > 1e-9 * max(1.0, float(np.max(np.abs(ev))))])
    return np.sort(w)[::-1]


def displacements(omega, x0, xi, reading="literal"):
    """lambda_i (or gamma_i) of eqs. 75-76 for the pole pairs i = 1..n (omega descending)."""
    if reading not in READINGS:
        raise ValueError(f"reading must be one of {', '.join(READINGS)}, got {reading!r}")
    w1 = omega[0]
    out = []
    for i in range(1, len(omega) + 1):
        k = (i + 1) // 2 if reading == "literal" else i   # literal: lambda_2k = lambda_2k-1 use omega_k
        out.append(x0 * math.exp(-xi * omega[k - 1] / w1))
    return np.array(out)


def desired_poles(omega, x0, xi, reading="literal"):
    """Roots of eq. 73 (74): -x0 twice, -x_i +- j omega_i."""
    d = displacements(omega, x0, xi, reading)
    poles = [complex(-x0, 0.0), complex(-x0, 0.0)]
    for di, wi in zip(d, omega):
        poles += [complex(-di, wi), complex(-di, -wi)]
    return np.array(poles)


def pole_error(got, want):
    """max over the wanted poles of the distance to the nearest eigenvalue got (each used once)."""
    left = list(np.asarray(got, complex))
    worst = 0.0
    for p in np.asarray(want, complex):
        i = int(np.argmin([abs(p - g) for g in left]))
        worst = max(worst, abs(p - left.pop(i)))
    return float(worst)


def place(A, c, poles):
    """Gain g with eig(A - g c) = poles by Bass-Gura (flexarm.design.observer.bass_gura) on the
    time-scaled model A / sigma; checked."""
    sigma = float(max(np.max(np.abs(poles)), 1.0))
    g = bass_gura(A / sigma, np.asarray(c, float), poles / sigma) * sigma
    err = pole_error(np.linalg.eigvals(A - np.outer(g, c)), poles) / sigma
    if not np.isfinite(err) or err > 1e-5:
        raise ValueError(f"pole placement failed (relative eigenvalue error {err:.2e}): the model is "
                         f"not controllable/observable enough in double")
    return g


def zoh(F, G, dt):
    """exp(F dt) and int_0^dt exp(F s) ds G (G: n x m)."""
    n, m = G.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = F * dt
    aug[:n, n:] = G * dt
    e = expm(aug)
    return e[:n, :n], e[:n, n:]


def _qfmt(mat):
    mx = float(np.max(np.abs(mat))) if np.size(mat) else 0.0
    q = 30
    while q > 0 and mx * (1 << q) >= (1 << ENTRY_BITS) - 0.5:
        q -= 1
    return q


def _raw(mat, q):
    return np.round(np.asarray(mat, float) * (1 << q)).astype(np.int64)


def _r(v, q):
    return int(max(-(1 << 31), min((1 << 31) - 1, round(float(v) * (1 << q)))))


def head_words(r):
    """The shared N-hat part of a raw design (CfDesign.raw()) as raw words in cfine_params_t's
    order after uz_f_tip: grav, xd[4], uzf[4] (the nhat flag travels in the first word of the
    design block, bits 16..23)."""
    return [r["grav"]] + list(r["xd"]) + list(r["uzf"])


def axis_words(ax):
    """One axis of a raw design (CfDesign.raw()["ax"][i]) as raw words in cfine_axis_params_t's
    order (firmware/core/cfine.h, the per-axis part of the design): x_q, the formats, phic, gamc, phif, gamfu, gamfd, k, rest,
    c_pd, d_pd, sw, gamn, gamcn."""
    w = list(ax["x_q"]) + [ax[k] for k in ("phic_q", "gamc_q", "phif_q", "gamfu_q", "gamfd_q", "k_q", "rest_q")]
    for row in ax["phic"]:
        w += list(row)
    w += list(ax["gamc"])
    for row in ax["phif"]:
        w += list(row)
    for k in ("gamfu", "gamfd", "k", "rest"):
        w += list(ax[k])
    w += [ax["c_pd"], ax["d_pd"], ax["sw"]]
    for row in ax["gamn"]:
        w += list(row)
    return w + list(ax["gamcn"])


@dataclass
class AxisDesign:
    """One axis in SI: the continuous design and its discretisation at dt."""
    A: np.ndarray
    B: np.ndarray
    H: np.ndarray
    C: np.ndarray            # eq. 66 gain (row)
    L: np.ndarray            # eq. 65 gain (column)
    Phi_c: np.ndarray
    Gam_c: np.ndarray
    Phi_f: np.ndarray
    Gam_fu: np.ndarray
    Gam_fd: np.ndarray
    rest: np.ndarray         # U' at rest per unit of s (cfine.h: theta'_0, or sin phi0 - sin phi^f)
    c_pd: float
    d_pd: float
    sw: float                # rad
    x_q: tuple
    poles_c: np.ndarray      # eq. 73
    poles_l: np.ndarray      # eq. 74
    Gam_n: np.ndarray = None  # quantized(): the axis' Gam_n as the firmware holds it (n x n-hat)

    def _mats(self):
        S = np.diag([2.0 ** q for q in self.x_q])
        Si = np.linalg.inv(S)
        return {"phic": S @ self.Phi_c @ Si, "gamc": S @ self.Gam_c / 2.0 ** U_Q,
                "phif": S @ self.Phi_f @ Si, "gamfu": S @ self.Gam_fu / 2.0 ** U_Q,
                "gamfd": S @ self.Gam_fd / 2.0 ** DELTA_Q, "k": self.C @ Si * 2.0 ** U_Q,
                "rest": S @ self.rest / 2.0 ** ANGLE_Q}

    def raw(self, gam_n=None):
        """Raw parameters; gam_n (n x n-hat, state per m/s^2, the design's Gam_n) is held in
        Phi_c's format (cfine.h), per axis."""
        n = len(self.x_q)
        out = {"x_q": list(self.x_q) + [0] * (MAX_STATES - n)}
        for name, m in self._mats().items():
            q = _qfmt(m)
            out[name + "_q"] = q
            r = _raw(m, q)
            if r.ndim == 2:
                full = np.zeros((MAX_STATES, MAX_STATES), np.int64)
                full[:n, :n] = r
            else:
                full = np.zeros(MAX_STATES, np.int64)
                full[:n] = r
            out[name] = full.tolist()
        out.update(c_pd=_r(self.c_pd, GAIN_Q), d_pd=_r(self.d_pd, GAIN_Q), sw=_r(self.sw, ANGLE_Q))
        gamn = np.zeros((MAX_STATES, MAX_ELEMS), np.int64)
        gamcn = np.zeros(MAX_STATES, np.int64)
        if gam_n is not None:   # with N-hat: Gam_n and Gam_c in Phi_c's format (one sum, cfine.h)
            S = np.diag([2.0 ** q for q in self.x_q])
            gs = S @ np.asarray(gam_n, float) / 2.0 ** U_Q
            gc = S @ self.Gam_c / 2.0 ** U_Q
            if max(np.max(np.abs(gs)), np.max(np.abs(gc))) * 2.0 ** out["phic_q"] >= 2.0 ** ENTRY_BITS:
                raise ValueError("Gam_n, Gam_c do not fit Phi_c's format (entries below 2^28)")
            gamn[:n, :gs.shape[1]] = _raw(gs, out["phic_q"])
            gamcn[:n] = _raw(gc, out["phic_q"])
        out["gamn"] = gamn.tolist()
        out["gamcn"] = gamcn.tolist()
        return out

    def quantized(self, gam_n=None):
        """The axis as the firmware holds it, back in SI (for the double twin)."""
        r = self.raw(gam_n)
        n = len(self.x_q)
        S = np.diag([2.0 ** q for q in self.x_q])
        Si = np.linalg.inv(S)
        g = lambda k: np.array(r[k], float) / 2.0 ** r[k + "_q"]  # noqa: E731
        q = replace(self, Phi_c=Si @ g("phic")[:n, :n] @ S, Gam_c=Si @ g("gamc")[:n] * 2.0 ** U_Q,
                       Phi_f=Si @ g("phif")[:n, :n] @ S, Gam_fu=Si @ g("gamfu")[:n] * 2.0 ** U_Q,
                       Gam_fd=Si @ g("gamfd")[:n] * 2.0 ** DELTA_Q, C=g("k")[:n] @ S / 2.0 ** U_Q,
                       rest=Si @ g("rest")[:n] * 2.0 ** ANGLE_Q, c_pd=r["c_pd"] / 2.0 ** GAIN_Q,
                       d_pd=r["d_pd"] / 2.0 ** GAIN_Q, sw=r["sw"] / 2.0 ** ANGLE_Q,
                       Gam_n=None if gam_n is None else
                       Si @ (np.array(r["gamn"], float)[:n, :np.shape(gam_n)[1]] / 2.0 ** r["phic_q"]) * 2.0 ** U_Q)
        if gam_n is not None:   # the firmware's Gam_c with N-hat is gamcn
            q = replace(q, Gam_c=Si @ (np.array(r["gamcn"], float)[:n] / 2.0 ** r["phic_q"]) * 2.0 ** U_Q)
        return q


@dataclass
class CfDesign:
    """The whole coarse/fine controller (cfine_params_t) in SI."""
    n_hat: int
    period_ticks: int
    dt: float                # tick, s
    theta_f: float
    phi_f: float
    l_plus_d: float
    uz_f_tip: float
    axes: tuple              # (AxisDesign theta, AxisDesign phi)
    reading: str = "literal"
    nhat: bool = True        # coarse observer eq. 67 with N-hat (eqs. 46-49)
    grav: float = 9.81       # g, m/s^2 (eq. 49)
    xd: np.ndarray = None    # X_i + d of the observer's nodes, m
    uzf: np.ndarray = None   # U_z^f(i), m
    Gam_n: np.ndarray = None  # n x n-hat: state per N-hat(i) (m/s^2) over Delta t

    def raw(self):
        nh = self.n_hat
        pad = lambda v: [_r(x, DELTA_Q) for x in v] + [0] * (MAX_ELEMS - nh)  # noqa: E731
        return {"n_hat": self.n_hat, "period_ticks": self.period_ticks, "theta_f": _r(self.theta_f, ANGLE_Q),
                "phi_f": _r(self.phi_f, ANGLE_Q), "l_plus_d": _r(self.l_plus_d, DELTA_Q),
                "uz_f_tip": _r(self.uz_f_tip, DELTA_Q), "nhat": int(bool(self.nhat)),
                "grav": _r(self.grav, DELTA_Q), "xd": pad(self.xd), "uzf": pad(self.uzf),
                "ax": [a.raw(self.Gam_n) for a in self.axes]}

    def words(self):
        """The design block of the node (layout: firmware/app/node_ctl.h NCTL_CF_*): WORDS raw
        words, written with PARAM_REQ set at ids WORDS_BASE_ID.. before cf.enable."""
        r = self.raw()
        w = [self.period_ticks | (self.n_hat << 8) | (r["nhat"] << 16), r["theta_f"], r["phi_f"], r["l_plus_d"],
             r["uz_f_tip"]] + head_words(r)
        for ax in r["ax"]:
            w += axis_words(ax)
        if len(w) != WORDS:
            raise AssertionError(f"design block of {len(w)} words, the node's has {WORDS} (params.toml block.cf_design)")
        return [int(v) for v in w]

    def quantized(self):
        r = self.raw()
        nh = self.n_hat
        axes = tuple(a.quantized(self.Gam_n) for a in self.axes)
        return replace(self, theta_f=r["theta_f"] / 2.0 ** ANGLE_Q, phi_f=r["phi_f"] / 2.0 ** ANGLE_Q,
                       l_plus_d=r["l_plus_d"] / 2.0 ** DELTA_Q, uz_f_tip=r["uz_f_tip"] / 2.0 ** DELTA_Q,
                       grav=r["grav"] / 2.0 ** DELTA_Q, xd=np.array(r["xd"][:nh], float) / 2.0 ** DELTA_Q,
                       uzf=np.array(r["uzf"][:nh], float) / 2.0 ** DELTA_Q, axes=axes)


def design(lm, c=(40.0, 40.0), d=(40.0, 40.0), lambda0=25.0, gamma0=26.25, xi=4.0, zeta=4.0,
           switch_deg=(5.0, 5.0), period_ticks=1, dt=0.001, reading="literal", plant_elements=None,
           coarse="nhat"):
    """CfDesign for the linear model `lm` (linear_model(), n-hat elements). ValueError with one
    line on bad input: n-hat >= plant_elements (the observer must be smaller than the plant),
    n-hat outside 1..4, period_ticks outside 1..20, negative gains, coarse not nhat|linear."""
    if coarse not in COARSE:
        raise ValueError(f"coarse must be one of {', '.join(COARSE)}, got {coarse!r}")
    n_hat = int(lm["elements"])
    if plant_elements is not None and n_hat >= int(plant_elements):
        raise ValueError(f"n-hat = {n_hat} must be smaller than the plant's n = {plant_elements} elements")
    if not 1 <= n_hat <= MAX_ELEMS:
        raise ValueError(f"n-hat = {n_hat}: the firmware observer holds 1..{MAX_ELEMS} elements")
    if not (isinstance(period_ticks, int) and 1 <= period_ticks <= MAX_PERIOD):
        raise ValueError(f"ctl.period_ticks = {period_ticks}: the transmission time must be 1..{MAX_PERIOD} ticks")
    for name, v in (("c", c), ("d", d)):
        if min(v) <= 0:
            raise ValueError(f"coarse gains {name}1, {name}2 must be positive (eqs. 68-69), got {v}")
    if min(switch_deg) < 0:
        raise ValueError(f"switching bands theta^e, phi^e must be >= 0 deg, got {switch_deg}")
    if lambda0 <= 0 or gamma0 <= 0:
        raise ValueError(f"lambda_0 = {lambda0}, gamma_0 = {gamma0}: the pole displacements must be positive")
    h = period_ticks * dt
    grav = float(lm.get("gravity", 9.81))
    axes = []
    A1 = axis_model(lm, 1)[0]
    mk1 = -A1[n_hat + 1:2 * n_hat + 1, :n_hat]
    droop = float(lm.get("gravity", 9.81)) * float(np.linalg.solve(mk1, np.ones(n_hat))[-1])
    xq = tuple(state_q(n_hat, droop))
    for ax in (0, 1):
        A, B, H = axis_model(lm, ax)
        omega = mode_frequencies(A)
        if len(omega) != n_hat:
            raise ValueError(f"axis {ax}: expected {n_hat} oscillatory modes in A-hat, found {len(omega)}")
        pc = desired_poles(omega, lambda0, xi, reading)
        pl = desired_poles(omega, gamma0, zeta, reading)
        C = place(A.T, B, pc)              # eig(A - B C) = eq. 73 (dual of eqs. 77, 80)
        L = place(A, H, pl)                # eig(A - L H) = eq. 74 (eqs. 78, 81)
        Phi_c, G = zoh(A, B[:, None], h)
        Gam_c = G[:, 0]
        Phi_f, G = zoh(A - np.outer(L, H), np.column_stack([B, L]), h)
        n = n_hat
        rest = np.zeros(2 * n + 2)         # rest[n] unused: theta'(0) is the measured offset
        mk = -A[n + 1:2 * n + 1, :n]       # m^-1 K
        if coarse == "nhat" and ax == 1:   # eq. 25 at phi(0): 0 = -m^-1 K U' - g (sin phi - sin phi^f)
            rest[:n] = np.linalg.solve(mk, -grav * np.ones(n))
        else:                              # 0 = -m^-1 K U' + A[:, n] theta' (theta axis: 0)
            rest[:n] = np.linalg.solve(mk, A[n + 1:2 * n + 1, n])
        axes.append(AxisDesign(A, B, H, C, L, Phi_c, Gam_c, Phi_f, G[:, 0], G[:, 1], rest, float(c[ax]),
                               float(d[ax]), math.radians(switch_deg[ax]), xq, pc, pl))
    # Gam_n: N-hat enters the deflection-rate rows (eqs. 46, 48); the same for both axes (A1 and A2
    # differ only in the phi' column, which N-hat does not reach)
    E = np.zeros((2 * n_hat + 2, n_hat))
    E[n_hat + 1:2 * n_hat + 1, :] = np.eye(n_hat)
    gn = [zoh(axes[a].A, E, h)[1] for a in (0, 1)]
    if not np.allclose(gn[0], gn[1], rtol=1e-9, atol=1e-15):
        raise AssertionError("Gam_n differs between the axes")
    return CfDesign(n_hat, period_ticks, dt, float(lm["theta_f"]), float(lm["phi_f"]), float(lm["l_plus_d"]),
                    float(np.asarray(lm["uz_f"])[-1]), tuple(axes), reading, nhat=coarse == "nhat", grav=grav,
                    xd=np.asarray(lm["X"], float) + float(lm["d"]), uzf=np.asarray(lm["uz_f"], float), Gam_n=gn[1])


def closed_loop_growth(lm_plant, cf, periods=(1,)):
    """The linear evidence for a design: the largest real part (1/s) of the closed loop of the
    linearised plant `lm_plant` (linear_model() of the plant's own n elements, eqs. 61-62)
    with the observer-based fine control of `cf` (designed for n-hat elements):
        unified (continuous, eqs. 82-83):  [A, -B C; L H, A-hat - B-hat C - L H-hat]
        sampled at Delta t (eqs. 84-87):   plant ZOH in u over Delta t, observer as the firmware
                                           runs it; growth = ln max|z| / Delta t.
    Returns {"unified": g, "sampled": {period_ticks: g}} (max over both axes). The plant's
    modes the observer does not model have no damping, so the unified value is >= 0."""
    out = {"unified": -math.inf, "sampled": {}}
    for ax_i, ax in enumerate(cf.axes):
        A, B, H = axis_model(lm_plant, ax_i)
        acl = np.block([[A, -np.outer(B, ax.C)], [np.outer(ax.L, H), ax.A - np.outer(ax.B, ax.C) - np.outer(ax.L, ax.H)]])
        out["unified"] = max(out["unified"], float(np.max(np.linalg.eigvals(acl).real)))
        for per in periods:
            h = per * cf.dt
            Pa, Ga = zoh(A, B[:, None], h)
            F = ax.A - np.outer(ax.L, ax.H)
            Pf, G = zoh(F, np.column_stack([ax.B, ax.L]), h)
            m = np.block([[Pa, -Ga @ ax.C[None, :]], [np.outer(G[:, 1], H), Pf - np.outer(G[:, 0], ax.C)]])
            g = float(np.log(np.max(np.abs(np.linalg.eigvals(m)))) / h)
            out["sampled"][per] = max(out["sampled"].get(per, -math.inf), g)
    return out
