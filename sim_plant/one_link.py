"""One-link flexible arm of De Luca-Siciliano (1989), sections 2 and 5.

Model (section 2). Horizontal plane, Euler-Bernoulli link clamped to the hub,
m clamped-mass assumed modes (beam.ModeSet), w(eta, t) = Phi^T(eta/L) delta(t),
delta in metres. Lagrangian dynamics exactly as the paper writes them:

    B(delta) [thetadd; deltadd] + [n1; n2] + [0; K delta + F deltad] = [u; 0]

    b11(delta) = J0 + J_L + M_L L^2 + I0 + M_L (Phi_e^T delta)^2
    b1j        = M_L L phi_e + J_L phi'_e + sigma            (B12)
    B22        = m_b I + M_L Phi_e Phi_e^T + J_L Phi'_e Phi'_e^T
    n1 = 2 M_L thetad (Phi_e^T delta)(Phi_e^T deltad),  n2 = -M_L thetad^2 Phi_e Phi_e^T delta
    K = diag(k_i),  F = diag(f_i),  sigma_i = m_b L int_0^1 phi_i xi dxi,
    J0 = m_b L^2 / 3 (link about the joint), phi' = dphi/deta (1/m).

(n1, n2 follow from b11(delta), so the model is Lagrangian: with F = 0 and u = 0
the energy 1/2 qd^T B qd + 1/2 delta^T K delta is conserved; tests check it.)
B(delta) is inverted in closed form with the partition of section 2:
thetadd = (u - n1 - g^T r2) / (b11 - B12^T g), deltadd = B22^{-1} r2 - g thetadd,
g = B22^{-1} B12, r2 = -n2 - K delta - F deltad.

Reconstruction of the section-5 arm (Georgia Tech, Hastings and Book 1985).
The paper gives: L = 4 ft, f1 = 2.12 Hz, f2 = 14.3 Hz, k1 = 5.54 lbf/ft,
k2 = 198.56 lbf/ft (equivalent springs, used directly as K), two modes, and
(Fig. 14) the first zero of Gamma(eta) at eta* = 0.934 ft (second at ~3.650 ft).
Unknown: link mass m_b, payload ratios M = M_L/m_b, J = J_L/(m_b L^2).
`fit_section5()` chooses (M, J, m_b) by least squares on the relative errors of
the model's clamped (joint-locked) eigenfrequencies eig(B22^{-1} K) against 2.12
and 14.3 Hz and of eta* against 0.934 ft, with M, J >= 0. Result (constants
below, checked against a fresh fit by the tests):

    M = 0.05367 (M_L = 0.01866 kg, a 19 g tip payload), J = 0 (bound active),
    m_b = 0.023829 slug = 0.3478 kg, betas 1.7857, 4.5027.
    model: f = 2.199, 13.723 Hz (+3.7 %, -4.0 %), eta* = 0.927 ft (-0.8 %),
           second zero 3.510 ft (-3.8 % from 3.650).
    EI implied by k_i = EI/L^3 int phi_i''^2: 28.65 and 26.94 lbf ft^2 for the two
    modes (6 % apart: the paper's k are not exactly one EI); the root strain
    gauge uses their mean, 27.79 lbf ft^2 = 11.48 N m^2.

Why not exact: with J >= 0 no (M, J) gives the paper's frequency ratio 6.745 and
eta* = 0.934 together in the paper's B22 (a frequency-ratio/k-ratio fit gives
M = 0.115, J ~ 0 and eta* = 0.70; the physically orthogonal B22 of exact
clamped-mass modes would put eta* near 1.9 ft). The compromise keeps all three
within 4 %.

Not in the paper (assumptions, configurable): hub/actuator inertia I0 = 0.1
slug ft^2 (0.1356 kg m^2); the tip payload is the accelerometer's mass; encoder
1800 lines x4; torque amplifier 2 N m/V (+-20 N m), 1 kHz current-loop bandwidth.
Passive damping option (section 5): f_i = c * 0.2 sqrt(k_i) in lbf s/ft with
c = passive_damping (1 = the paper's). load_scale multiplies M_L and J_L (2 =
the paper's double-load case); the assumed mode shapes and K stay those of the
nominal arm (a Ritz model with mismatched tip conditions, as the paper allows).

Units inside: SI (m, kg, s, N m, rad). Paper units: 1 ft = 0.3048 m,
1 lbf = 4.4482216152605 N, 1 slug = 14.593902937 kg.
"""
import math

import numpy as np

from flexarm_protocol.generated import TICK_S

from . import beam, devices, modal
from .plant import (ACCELEROMETER, ENCODER_BITS, SENSOR_NOISE, ConfigError, Param, Plant, encoder_cpr,
                    in_range, non_negative, positive, strain_full_scale, tachometer_gain)

FT = 0.3048
LBF = 4.4482216152605
SLUG = LBF / FT  # kg
LBF_PER_FT = LBF / FT  # N/m per lbf/ft (also N s/m per lbf s/ft)
SLUG_FT2 = SLUG * FT * FT  # kg m^2

# Paper data (section 5).
PAPER_LENGTH_FT = 4.0
PAPER_FREQS_HZ = (2.12, 14.3)
PAPER_K_LBF_PER_FT = (5.54, 198.56)
PAPER_ETA_STAR_FT = 0.934
PAPER_ETA_ZERO2_FT = 3.650

# Fitted (fit_section5, see module doc).
FIT_MASS_RATIO = 0.05366504
FIT_INERTIA_RATIO = 0.0
FIT_LINK_MASS_SLUG = 0.02382912

HUB_INERTIA_SLUG_FT2 = 0.1


def _gamma_samples(mode_set, m_b, m_l, j_l, length, eta):
    pe = mode_set.tip(0)
    dpe = mode_set.tip(1) / length
    mom = mode_set.moments()
    sigma = m_b * length * mom["int_xi_phi"]
    b12 = m_l * length * pe + j_l * dpe + sigma
    b22 = m_b * np.eye(mode_set.count) + m_l * np.outer(pe, pe) + j_l * np.outer(dpe, dpe)
    return beam.gamma(eta, length, mode_set.phi, b12, b22)


def paper_model_numbers(mass_ratio, inertia_ratio, link_mass, length=PAPER_LENGTH_FT,
                        k=PAPER_K_LBF_PER_FT, modes=2):
    """Clamped frequencies (Hz), Gamma zeros and mode-wise EI of the paper's model.

    Any consistent unit system (the fit uses ft, slug, lbf). Returns dict with
    freqs_hz, zeros (first two sign changes of Gamma on (0, L]), ei (per mode), betas.
    """
    ms = beam.ModeSet(mass_ratio, inertia_ratio, modes)
    m_l = mass_ratio * link_mass
    j_l = inertia_ratio * link_mass * length ** 2
    pe = ms.tip(0)
    dpe = ms.tip(1) / length
    b22 = link_mass * np.eye(modes) + m_l * np.outer(pe, pe) + j_l * np.outer(dpe, dpe)
    kk = np.diag(np.asarray(k[:modes], dtype=float))
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(b22, kk)).real)
    eta = np.linspace(length / 4000.0, length, 4000)
    g = _gamma_samples(ms, link_mass, m_l, j_l, length, eta)
    zeros = []
    idx = np.nonzero(np.signbit(g[1:]) != np.signbit(g[:-1]))[0]
    for i in idx[:2]:
        zeros.append(float(eta[i] - g[i] * (eta[i + 1] - eta[i]) / (g[i + 1] - g[i])))
    i2 = np.diag(ms.moments()["int_ddphi_ddphi"])
    ei = np.asarray(k[:modes]) * length ** 3 / i2
    return {"freqs_hz": list(np.sqrt(w2) / (2 * np.pi)), "zeros": zeros,
            "ei": list(ei), "betas": list(ms.betas)}


def fit_section5():
    """Least-squares reconstruction of the section-5 arm (paper units); see module doc.

    Returns dict mass_ratio, inertia_ratio, link_mass_slug and the model numbers.
    """
    from scipy.optimize import least_squares

    def residuals(p):
        n = paper_model_numbers(p[0], p[1], p[2])
        z = n["zeros"][0] if n["zeros"] else PAPER_LENGTH_FT
        return [n["freqs_hz"][0] / PAPER_FREQS_HZ[0] - 1.0,
                n["freqs_hz"][1] / PAPER_FREQS_HZ[1] - 1.0,
                z / PAPER_ETA_STAR_FT - 1.0]

    best = None
    for m0 in (0.03, 0.06, 0.1):
        for j0 in (0.0, 0.003):
            r = least_squares(residuals, [m0, j0, 0.03], bounds=([0, 0, 1e-4], [5, 0.5, 10]),
                              xtol=1e-12, ftol=1e-12)
            if best is None or r.cost < best.cost:
                best = r
    m, j, mb = (float(v) for v in best.x)
    out = {"mass_ratio": m, "inertia_ratio": j, "link_mass_slug": mb}
    out.update(paper_model_numbers(m, j, mb))
    return out


PARAMS = (
    Param("dt", TICK_S, "s", "float", "tick period (one advance())", positive),
    Param("substeps", 0, "1", "int", "RK4 steps per tick (0 = auto: fastest pole * h <= 0.05)",
          in_range(0, 1000)),
    Param("modes", 2, "1", "int", "number of assumed clamped-mass modes m", in_range(1, 6)),
    Param("length", PAPER_LENGTH_FT * FT, "m", "float", "link length L (4 ft)", positive),
    Param("link_mass", FIT_LINK_MASS_SLUG * SLUG, "kg", "float",
          "link mass m_b (fit, module doc)", positive),
    Param("payload_mass", FIT_MASS_RATIO * FIT_LINK_MASS_SLUG * SLUG, "kg", "float",
          "nominal tip payload mass M_L (fit)", non_negative),
    Param("payload_inertia", FIT_INERTIA_RATIO * FIT_LINK_MASS_SLUG * SLUG * (PAPER_LENGTH_FT * FT) ** 2,
          "kg m^2", "float", "nominal tip payload inertia J_L (fit)", non_negative),
    Param("load_scale", 1.0, "1", "float", "multiplies M_L and J_L (2 = double load, Figs 8-12)",
          non_negative),
    Param("stiffness", tuple(k * LBF_PER_FT for k in PAPER_K_LBF_PER_FT), "N/m", "floats",
          "modal springs k_i (paper: 5.54, 198.56 lbf/ft); further modes use the EI of the last",
          lambda v: None if v and all(x > 0 for x in v) else "must be positive numbers"),
    Param("passive_damping", 0.0, "1", "float",
          "c in f_i = c * 0.2 sqrt(k_i) lbf s/ft (1 = section 5's passive damping)", non_negative),
    Param("hub_inertia", HUB_INERTIA_SLUG_FT2 * SLUG_FT2, "kg m^2", "float",
          "actuator/hub inertia I0 (assumption, not in the paper)", non_negative),
    Param("joint_friction", 0.0, "N m s/rad", "float", "viscous friction at the joint",
          non_negative),
    Param("theta1_deg", 0.0, "deg", "float", "initial joint angle"),
    Param("q0", (), "rad", "floats", "initial joint angle(s) in rad (alternative to theta1_deg)"),
    Param("joints", "locked", "1", "str", "boundary condition for modes(): locked|free|servo",
          choices=("locked", "free", "servo")),
    Param("amplifier", "torque", "1", "str", "amplifier mode: torque|velocity",
          choices=("torque", "velocity")),
    Param("torque_per_volt", 2.0, "N m/V", "float", "torque-mode gain", positive),
    Param("torque_limit", 20.0, "N m", "float", "amplifier torque (current) limit", positive),
    Param("torque_bandwidth_hz", 1000.0, "Hz", "float", "current-loop bandwidth", positive),
    Param("velocity_per_volt", 1.0, "rad/s/V", "float", "velocity-mode gain", positive),
    Param("velocity_loop_gain", 5.0, "N m s/rad", "float", "analog velocity-loop gain", positive),
    Param("velocity_input_bandwidth_hz", 50.0, "Hz", "float", "velocity-mode input low-pass",
          positive),
    Param("no_load_speed", 30.0, "rad/s", "float", "motor no-load speed at full supply (back-EMF)",
          positive),
    encoder_cpr(7200, "encoder counts per rev after x4 (1800 lines)"),
    ENCODER_BITS,
    *ACCELEROMETER,
    *SENSOR_NOISE,
    tachometer_gain(0.5),
    strain_full_scale(20.0, "root strain gauge full scale (bending moment)"),
    Param("aux_frames", False, "1", "bool",
          "the plant node sends SENSOR_AUX (tachometer, strain) every tick, as flexarm-plant run "
          "--aux does (the sampled inversion form takes the joint rate from the tachometer)"),
    Param("modal_sensor", False, "1", "bool",
          "the bench measures the link's modal state: the plant node sends SENSOR_MODAL_M<i> "
          "(devices.ModalSensor; section 5 assumes it measured)"),
)


class OneLinkArm(Plant):
    """De Luca-Siciliano one-link arm; see the module docstring."""

    name = "one_link"
    joint_count = 1
    PARAMS = PARAMS

    def _build(self):
        c = self.config
        m = c["modes"]
        L = c["length"]
        mb = c["link_mass"]
        self.length = L
        ml0, jl0 = c["payload_mass"], c["payload_inertia"]
        # assumed shapes: clamped-mass modes of the nominal arm
        self.mode_set = beam.ModeSet(ml0 / mb, jl0 / (mb * L * L), m)
        scale = c["load_scale"]
        ml, jl = ml0 * scale, jl0 * scale
        self.payload = (ml, jl)
        pe = self.mode_set.tip(0)
        dpe = self.mode_set.tip(1) / L
        mom = self.mode_set.moments()
        sigma = mb * L * mom["int_xi_phi"]
        self.b11_0 = mb * L * L / 3.0 + jl + ml * L * L + c["hub_inertia"]
        self.b12 = ml * L * pe + jl * dpe + sigma
        self.b22 = mb * np.eye(m) + ml * np.outer(pe, pe) + jl * np.outer(dpe, dpe)
        i2 = np.diag(mom["int_ddphi_ddphi"])
        given = list(c["stiffness"])[:m]
        k = np.empty(m)
        k[:len(given)] = given
        if len(given) < m:  # further modes: the EI implied by the last given spring
            ei_last = given[-1] * L ** 3 / i2[len(given) - 1]
            k[len(given):] = ei_last * i2[len(given):] / L ** 3
        self.k = k
        self.ei = float(np.mean(k * L ** 3 / i2))
        k_paper = k / LBF_PER_FT
        self.f = c["passive_damping"] * 0.2 * np.sqrt(k_paper) * LBF_PER_FT
        self.phi_e = pe
        self.dphi_e = dpe
        self.ddphi_0 = self.mode_set.phi(0.0, 2)[:, 0] / (L * L)
        # closed-form partition of B (section 2)
        self.b22_inv = np.linalg.inv(self.b22)
        self.g = self.b22_inv @ self.b12
        self.s = float(self.b12 @ self.g)
        # pure-Python copies for the per-step code
        self._m = m
        self._pe = [float(v) for v in pe]
        self._dpe = [float(v) for v in dpe]
        self._k = [float(v) for v in k]
        self._f = [float(v) for v in self.f]
        self._g = [float(v) for v in self.g]
        self._binv = [[float(v) for v in row] for row in self.b22_inv]
        self._ml = float(ml)
        self._b11s = float(self.b11_0 - self.s)
        self._bj = float(c["joint_friction"])
        self._b22l = [[float(v) for v in row] for row in self.b22]
        self._b12l = [float(v) for v in self.b12]
        amp = devices.Amplifier(
            c["amplifier"], self.dt, c["torque_per_volt"], c["torque_limit"],
            c["torque_bandwidth_hz"], c["velocity_per_volt"], c["velocity_loop_gain"],
            c["velocity_input_bandwidth_hz"], c["no_load_speed"])
        self.amplifiers = [amp]
        self._amp = amp
        self.encoders = [devices.Encoder(c["encoder_cpr"], c["encoder_bits"])]
        self.tachos = [devices.Tachometer(c["tacho_v_per_rad_s"])]
        self.strains = [devices.StrainGauge(c["strain_full_scale"])]
        self._accel_args = dict(range_g=c["accel_range_g"], sensitivity_v_per_g=c["accel_sensitivity"],
                                highpass_hz=c["accel_highpass_hz"],
                                noise_density_g_rthz=c["accel_noise_density"] if c["noise"] else 0.0)
        self.accels = [devices.Accelerometer(self.dt, rng=None, **self._accel_args)]
        q0 = c["q0"]
        if q0 and "theta1_deg" in self._given:
            raise ConfigError("config: give theta1_deg or q0, not both")
        if q0 and len(q0) != 1:
            raise ConfigError("config q0: one_link has one joint angle")
        self.theta0 = q0[0] if q0 else math.radians(c["theta1_deg"])
        cols = ["t", "theta", "theta_dot"]
        cols += [f"delta{i+1}" for i in range(m)] + [f"delta{i+1}_dot" for i in range(m)]
        cols += ["torque", "tip_x", "tip_y", "tip_deflection", "energy"]
        self.TRACE_COLUMNS = tuple(cols)

    def _rng_reset(self):
        c = self.config
        rng = devices.make_rng(c["seed"]) if c["noise"] else None
        for a in self.accels:
            a.rng = rng if a.noise_rms_g > 0 else None
            a.reset()

    def _initial_state(self):
        return [self.theta0] + [0.0] * self._m + [0.0] * (self._m + 1)

    # --- dynamics ----------------------------------------------------------------
    def _accel(self, x, tau):
        """(thetadd, deltadd list) for state x and joint torque tau (closed-form B^-1)."""
        m = self._m
        pe = self._pe
        thd = x[m + 1]
        w = 0.0
        wd = 0.0
        for i in range(m):
            w += pe[i] * x[1 + i]
            wd += pe[i] * x[m + 2 + i]
        ml = self._ml
        c2 = ml * thd * thd * w  # -n2 = c2 * Phi_e
        k, f, g = self._k, self._f, self._g
        r2 = [c2 * pe[i] - k[i] * x[1 + i] - f[i] * x[m + 2 + i] for i in range(m)]
        gr = 0.0
        for i in range(m):
            gr += g[i] * r2[i]
        # b11(delta) - B12^T B22^-1 B12, n1 = 2 M_L thetad w wd
        thdd = ((tau - self._bj * thd - 2.0 * ml * thd * w * wd - gr)
                / (self._b11s + ml * w * w))
        dd = []
        for i in range(m):
            row = self._binv[i]
            acc = -g[i] * thdd
            for j in range(m):
                acc += row[j] * r2[j]
            dd.append(acc)
        return thdd, dd

    def _torque(self, x):
        """Joint torque at the tick instant (amplifier state at t_k)."""
        a = self.amplifiers[0]
        return a.torque(a.state, x[self._m + 1])

    def _deriv(self, x, u):
        m = self._m
        thdd, dd = self._accel(x, self._amp.torque(u[0], x[m + 1]))
        return x[m + 1:] + [thdd] + dd

    # --- outputs -----------------------------------------------------------------
    def _kinematics(self, x, tau):
        m = self._m
        L = self.length
        th = x[0]
        thd = x[m + 1]
        d = x[1:m + 1]
        dd_ = x[m + 2:]
        thdd, ddd = self._accel(x, tau)
        w = sum(p * v for p, v in zip(self._pe, d))
        wd = sum(p * v for p, v in zip(self._pe, dd_))
        wdd = sum(p * v for p, v in zip(self._pe, ddd))
        slope = sum(p * v for p, v in zip(self._dpe, d))
        # tip acceleration in the link frame (x along the undeformed link)
        ax = -thdd * w - thd * thd * L - 2.0 * thd * wd
        ay = wdd + thdd * L - thd * thd * w
        # sensitive axis: normal to the deformed link at the tip
        a_sensor = -math.sin(slope) * ax + math.cos(slope) * ay
        c, s_ = math.cos(th), math.sin(th)
        tip = (L * c - w * s_, L * s_ + w * c)
        return {"thdd": thdd, "deltadd": ddd, "w": w, "slope": slope, "ax": ax, "ay": ay,
                "a_sensor": a_sensor, "tip": tip}

    def _sensors(self, x):
        tau = self._torque(x)
        kin = self._kinematics(x, tau)
        m = self._m
        enc = (self.encoders[0].counts(x[0]),)
        acc = (self.accels[0].counts(kin["a_sensor"]),)
        tac = (self.tachos[0].counts(x[m + 1]),)
        moment = self.ei * sum(c * v for c, v in zip(self.ddphi_0, x[1:m + 1]))
        stn = (self.strains[0].counts(moment),)
        return enc, acc, tac, stn

    def energy(self, x=None):
        """Kinetic + elastic energy (J) of the paper's model at state x (default: current)."""
        x = self._x if x is None else x
        m = self._m
        d = x[1:m + 1]
        v = x[m + 2:]
        thd = x[m + 1]
        w = 0.0
        for i in range(m):
            w += self._pe[i] * d[i]
        t = (self.b11_0 + self._ml * w * w) * thd * thd
        b12, b22 = self._b12l, self._b22l
        for i in range(m):
            t += 2.0 * b12[i] * thd * v[i]
            row = b22[i]
            for j in range(m):
                t += row[j] * v[i] * v[j]
            t += self._k[i] * d[i] * d[i]
        return 0.5 * t

    def _trace_row(self, x):
        m = self._m
        tau = self._torque(x)
        L = self.length
        th = x[0]
        w = sum(p * v for p, v in zip(self._pe, x[1:m + 1]))
        c, s_ = math.cos(th), math.sin(th)
        return tuple([self.tick * self.dt] + list(x[:1]) + [x[m + 1]] + list(x[1:m + 1])
                     + list(x[m + 2:]) + [tau, L * c - w * s_, L * s_ + w * c, w,
                                          self.energy(x)])

    def link_point_angles(self, eta, x=None):
        """y(eta) = theta + w(eta)/eta (section 4) for link points eta (m, > 0)."""
        x = self._x if x is None else x
        m = self._m
        eta = np.atleast_1d(np.asarray(eta, dtype=float))
        if np.any(eta <= 0) or np.any(eta > self.length * (1 + 1e-12)):
            raise ValueError("link points must be in (0, L]")
        w = np.asarray(x[1:m + 1]) @ self.mode_set.phi(eta / self.length)
        return x[0] + w / eta

    def true_state(self):
        """Physical state at t_k (SI): see sim_plant docstring."""
        x = self._x
        m = self._m
        tau = self._torque(x)
        kin = self._kinematics(x, tau)
        th = x[0]
        L = self.length
        etas = np.linspace(L / 8, L, 8)
        return {
            "tick": self.tick, "t": self.time,
            "theta": [x[0]], "theta_dot": [x[m + 1]], "theta_ddot": [kin["thdd"]],
            "delta": list(x[1:m + 1]), "delta_dot": list(x[m + 2:]),
            "joint_torque": [tau],
            "tip_position": list(kin["tip"]),
            "tip_deflection": kin["w"],
            "tip_slope": kin["slope"],
            # x-component of the end-point error w.r.t. the rigid arm at the joint angle
            "endpoint_x_error": kin["tip"][0] - L * math.cos(th),
            "tip_accel_link_frame": [kin["ax"], kin["ay"]],
            "tip_accel_sensor": kin["a_sensor"],
            "link_points": list(etas),
            "link_point_angles": list(self.link_point_angles(etas)),
            "energy": self.energy(x),
        }

    def endpoint_error(self, theta_ref_rad):
        """End-point error (x, y) in m w.r.t. the rigid arm at theta_ref (Figs 4, 9: x part)."""
        tip = self.true_state()["tip_position"]
        L = self.length
        return (tip[0] - L * math.cos(theta_ref_rad), tip[1] - L * math.sin(theta_ref_rad))

    # --- linear analysis ---------------------------------------------------------
    def linear_matrices(self, joints=None):
        """(M, C, K) of the model linearised at rest, for joints locked|free|servo."""
        joints = joints or self.config["joints"]
        m = self._m
        mass = np.zeros((m + 1, m + 1))
        mass[0, 0] = self.b11_0
        mass[0, 1:] = mass[1:, 0] = self.b12
        mass[1:, 1:] = self.b22
        damp = np.zeros_like(mass)
        damp[1:, 1:] = np.diag(self.f)
        damp[0, 0] = self._bj
        stiff = np.zeros_like(mass)
        stiff[1:, 1:] = np.diag(self.k)
        if joints == "locked":
            return mass[1:, 1:], damp[1:, 1:], stiff[1:, 1:]
        if joints == "servo":
            damp[0, 0] += self.config["velocity_loop_gain"]
        elif joints != "free":
            raise ValueError(f"joints must be locked|free|servo, got {joints!r}")
        return mass, damp, stiff

    def modes(self, joints=None):
        """(frequencies_hz ascending, damping_ratios) of the oscillatory modes."""
        return modal.oscillatory_modes(*self.linear_matrices(joints))

    def modal_state(self):
        """(delta_1..m [m], delta_dot_1..m [m/s]) from the state [theta, delta, theta_dot, delta_dot]."""
        x = self.state_vector()
        m = (len(x) - 2) // 2
        return x[1:1 + m], x[m + 2:2 + 2 * m]

    def paper_model(self):
        """The section-2 model as numbers (SI; delta in m): the double-precision reference
        for the firmware's inversion law. Keys: length, link_mass, payload_mass,
        payload_inertia, b11_0 (b11 at delta = 0), b12 (m,), b22 (m, m), k (m,), f (m,),
        phi_e (m,) tip values, dphi_e (m,) tip slopes (1/m), betas, and mode_shape(eta)."""
        return {
            "length": self.length, "link_mass": self.config["link_mass"],
            "payload_mass": self.payload[0], "payload_inertia": self.payload[1],
            "hub_inertia": self.config["hub_inertia"],
            "b11_0": float(self.b11_0), "b12": [float(v) for v in self.b12],
            "b22": [[float(v) for v in r] for r in self.b22],
            "k": [float(v) for v in self.k], "f": [float(v) for v in self.f],
            "phi_e": [float(v) for v in self.phi_e], "dphi_e": [float(v) for v in self.dphi_e],
            "betas": [float(v) for v in self.mode_set.betas],
            "mode_shape": lambda eta: self.mode_set.phi(np.asarray(eta, dtype=float) / self.length),
        }

    def gamma(self, eta):
        """Gamma(eta) of section 4 for link points eta (m) of this arm (load as configured)."""
        return beam.gamma(eta, self.length, self.mode_set.phi, self.b12, self.b22)

    def gamma_zero(self):
        """First zero eta* of Gamma (m), or None."""
        eta = np.linspace(self.length / 4000, self.length, 4000)
        return beam.first_zero(eta, self.gamma(eta))
