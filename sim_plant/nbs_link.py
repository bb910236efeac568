"""Single flexible link in 3-D of Lee, Haynes, Wang and Tsai (NBS), the arm of Fig. 1.

The arm. A hub turns about the vertical z axis (theta) and about y' (phi, the polar
angle of the hub axis from +z: phi = 90 deg is horizontal, the home configuration) and
slides along its own axis by a constant d, chosen from the target. A hollow aluminium
tube of length l, radii r_o > r_i, is clamped to the hub's front end and divided into n
finite elements with lumped nodal masses (sim_plant.fem_beam); the payload m^a sits at a
chosen node (the end node n by default). Gravity is -g z. SI units throughout (the
paper's inches, lbf and kPa are converted once, in sim_plant.nbs_cases).

Equations (paper numbers):
  x = [X_i + d, U_y(i), U_z(i)] in the home configuration, x* = Q x               (1-2)
  Q = [[sin phi cos th, -sin th, -cos phi cos th],
       [sin phi sin th,  cos th, -cos phi sin th],
       [cos phi,         0,       sin phi       ]]                                    (2)
  f = Q^T f* = -m {P x + R v + a + g [cos phi, 0, sin phi]},
      P = Q^T Qdd, R = 2 Q^T Qd                                                      (9-11)
  m Udd + D Ud + K U = m F, F_y, F_z of eqs. 21-22 (no approximation)           (20, 89)
with K of eq. 19 (element eq. 14, condensed slopes eq. 17), D of eq. 92 (damping ratio
`damping` = beta; 0 = none, the paper's results). The beam is axially rigid (X_i fixed,
the axial row of eq. 9 is a constraint force); like the paper it has no axial-force
(geometric) stiffness, so a fast spin about z softens the lateral modes (the
theta_dot^2 U_y term of eq. 21) with nothing to offset it.

Static pose (section "Target", eqs. 23-29, with the section "Equations of the
system"): for a target (theta^t, phi^t, r^t), U_y^f = 0 (24), m^-1 K U_z^f = -g sin phi^f
(25), theta^f = theta^t (27), (l + d)^2 + Delta^2 = (r^t)^2 (28), cos phi^f (l + d) +
sin phi^f Delta = r^t cos phi^t (29, the target's z), Delta = U_z^f(n). With
Delta = -c sin phi^f (c = g times the tip deflection of K w = m 1) eqs. 28-29 become
phi^t = phi^f + asin(c sin phi^f / r^t), one root in [0, phi^t] when c < r^t (solved by
bisection), and d = sqrt((r^t)^2 - Delta^2) - l. Refused with one line: r^t < l, d
outside [slide_min_m, slide_max_m], r_i >= r_o, c >= r^t.

Drives. The paper's controls are the joint angular accelerations (eqs. 50-51,
u1 = theta_dd, u2 = phi_dd). The bench has two stiff velocity-loop amplifiers: the DAC
code (int16, +-32767 = +-10 V) sets the rate command w_ref = velocity_per_volt * V, and
the joint follows it as a first-order loop of bandwidth drive_bandwidth_hz,
theta_dd = w_c (w_ref - theta_d), w_c = 2 pi drive_bandwidth_hz, with no torque limit
(the torques the loop would have to deliver, eqs. 30-31, are reported). The joints are
not back-driven by the beam (the paper's joint motion is imposed); within a tick the
joint motion is the exact exponential response to the held command. The firmware
integrates its acceleration law into the rate command each tick:
w_ref(k) = w_ref(k-1) + u(k) dt. As w_c -> infinity and dt -> 0 this is the paper's ideal
joint motion (docs/plant-nbs.md: how close the default 200 Hz is).

Integration. Exact change of variables to the modes of (K, m): U = Z q, Z^T m Z = I.
Every coupling term of F is a scalar function of the joint motion times U, Ud, the
vector (X + d) or 1, so in modal coordinates each mode pair (q_y, q_z) is its own linear
time-varying 4-state system; all n modes are kept (nothing truncated). Each tick is
split into `substeps` ETDRK4 steps (Cox-Matthews exponential Runge-Kutta: the linear
part omega^2, 2 beta omega exact, the couplings and the forcing 4th order; exact for a
constant forcing, so the statically deflected arm at rest stays at rest to rounding,
and the 100 Hz-5.7 kHz top modes of n = 12 cost nothing), substeps = 0 picks
w_c h <= 0.25 (6 at 200 Hz; the error is 4th order in h, ~1e-7 m). Deterministic: the
same config and commands give bit-identical readings.

Sensors (what the bench puts on the bus; SensorReadings plus `tracker`):
  encoder  int32 counts per joint: [theta, phi], encoder_cpr counts/rev (default 2^20),
           counting from 0 at angle 0 (phi encoder: 0 = hub vertical; home = cpr / 4)
  accel    int16 ADC counts (+-32767 = +-5 g at 1 V/g): tip accelerometers along the
           deformed beam's normals at the end node, [0] the U_y direction, [1] the U_z
           direction; they measure specific force (acceleration minus gravity), so at rest
           [1] reads g sin(phi); all zero with accelerometers=0
  tacho    int16 counts of the joint rates; strain: int16 counts of the root bending
           moments (U_y plane, U_z plane) over +-strain_full_scale N m (SENSOR_AUX frames)
  tracker  (x, y, z) int16 counts of 2^-11 m of the end point (eq. 55), +-15.9995 m,
           0.1 mm rms noise, one measurement every tracker_period_ticks (10: 100 Hz)
           taken tracker_latency_ticks (1) before the SYNC it answers, or None on ticks
           without one; tracker_status bit0 = a coordinate clipped at the range
           (devices.Tracker3D; frame SENSOR_TRACKER, protocol/flexarm.dbc)

Interface for a controller (the paper's coarse/fine control on this plant):

  construction  p = sim_plant.make_plant("nbs_link", **nbs_cases.case_config("fig7"))
                (any SI key of PARAMS overrides; bad input: ValueError, one line)
  the tick      r = p.sample(): readings at t_k (NbsReadings, cached per tick);
                r = p.advance([code_theta, code_phi]): command(k) held over
                [t_k, t_k+1), returns the readings at t_k+1 (DESIGN.md, "The tick").
                On the bus: SENSOR_J1 = theta encoder + U_y accelerometer, SENSOR_J2 =
                phi encoder + U_z accelerometer, SENSOR_TRACKER on ticks k % 10 == 0,
                COMMAND Dac1 = theta drive, Dac2 = phi drive.
  readings      r.encoder  (theta, phi) int32 counts     rad = counts * 2 pi / encoder_cpr
                r.tracker  (x, y, z) int16 counts | None m = counts * 2**-11 (the
                           position at t_(k-1)); r.tracker_status bit0 = clipped
                r.accel    (U_y, U_z normal) int16       m/s^2 = counts * 5 / 32767 * 9.80665
  command       per joint a rate command w_cmd (rad/s), DAC code =
                round(w_cmd / velocity_per_volt * 32767 / 10), |code| <= 32767 (+-2 rad/s
                by default); the paper's u = theta_dd is integrated into w_cmd each tick
  state         p.state_vector() = [theta, phi, U_y(1..n), U_z(1..n), theta_dot, phi_dot,
                U_y_dot(1..n), U_z_dot(1..n)] (SI; set_state() takes the same) plus the
                drives' held commands; p.true_state(): joint angles, rates, accelerations,
                rate commands, nodal U, tip position, tip angles (eqs. 94-95), delta
                (eq. 58), joint torques (eqs. 30-31), accelerometer signals, root moments,
                energy, the final configuration
  trace         one row per tick: t, theta1 (= theta), theta2 (= phi), their rates,
                tip_x/y/z, tip_uy/uz, theta1_tip/theta2_tip (eqs. 94-95), delta_y/z,
                tau1/tau2 (eqs. 30-31), energy
  linear model  lm = sim_plant.nbs_link.linear_model(**case_config("fig7", elements=4))
                (the observer's n-hat = 4 elements; same target, same pose):
                lm["mass"], lm["stiffness"], lm["damping"]: m, K (eq. 19), D (eq. 92), n x n
                lm["b1"], lm["b2"]: eqs. 43, 45; lm["A1"], lm["B1"], lm["H1"],
                lm["A2"], lm["B2"], lm["H2"]: eqs. 42, 44, 52, 59, 60 ((2n+2) each), with
                alpha1 = [U_y'(1..n), theta', U_y_dot(1..n), theta_dot], alpha2 = [U_z'(1..n),
                phi', U_z_dot(1..n), phi_dot] (eqs. 37-39: primes are offsets from the final
                values), u1 = theta_dd, u2 = phi_dd; lm["A"], lm["B"], lm["H"] the
                block-diagonal eqs. 61-62; lm["theta_f"], lm["phi_f"] (rad), lm["d"],
                lm["l_plus_d"], lm["uz_f"] (m): the final configuration
  measurement   delta_from_position(xyz_m, lm): eq. 58, delta = (Q^f)^T x*_n -
                [l + d, 0, U_z^f(n)], the tracker's reading in the observer's terms
  also          p.static_pose() (flexarm-plant static), p.modes() (the modes of A1, A2:
                omega_i of eq. 90, each in both planes), p.set_joint_motion(f) (prescribed
                theta(t), phi(t): the paper's eq. 20 with the joints given as functions of
                time, drives ignored; None hands the joints back to the drives)
"""
import math

import numpy as np

from flexarm_protocol.generated import TICK_S

from . import devices
from .fem_beam import FemBeam
from .nbs_cases import CASES
from .plant import (ACCELEROMETER, ENCODER_BITS, SENSOR_NOISE, ConfigError, Param, Plant, SensorReadings,
                    encoder_cpr, in_range, non_negative, positive, strain_full_scale, tachometer_gain)

G_PAPER = 9.81          # m/s^2: the paper's g; payload_n is a weight at this g
_FIG7 = CASES["fig7"]["plant"]


def _phi_deg(v):
    return None if 0.0 <= v <= 180.0 else "must be in [0, 180] deg"


PARAMS = (
    Param("dt", TICK_S, "s", "float", "tick period (one advance())", positive),
    Param("substeps", 0, "1", "int",
          "ETDRK4 steps per tick (0 = auto: drive pole w_c h <= 0.25)", in_range(0, 1000)),
    # beam (paper's common parameters, Fig. 7 arm; sim_plant.nbs_cases)
    Param("length_m", _FIG7["length_m"], "m", "float", "beam length l (120 in)", positive),
    Param("r_outer_m", _FIG7["r_outer_m"], "m", "float", "outer radius r_o (1 in)", positive),
    Param("r_inner_m", _FIG7["r_inner_m"], "m", "float", "inner radius r_i (0.9 in)",
          non_negative),
    Param("youngs_pa", _FIG7["youngs_pa"], "Pa", "float",
          "Young's modulus E (aluminium, 6.895e7 kPa)", positive),
    Param("density_kg_m3", _FIG7["density_kg_m3"], "kg/m^3", "float",
          "density rho (0.2713e-2 kg/cm^3)", positive),
    Param("elements", _FIG7["elements"], "1", "int", "number of beam elements n",
          in_range(1, 200)),
    Param("payload_n", _FIG7["payload_n"], "N", "float",
          "payload weight m^a g at g = 9.81 m/s^2 (40 lbf)", non_negative),
    Param("payload_node", -1, "1", "int", "node carrying the payload, 1..n (-1 = the end node n)"),
    # target and pose
    Param("target_theta_deg", _FIG7["target_theta_deg"], "deg", "float", "target theta^t"),
    Param("target_phi_deg", _FIG7["target_phi_deg"], "deg", "float",
          "target phi^t (polar angle from +z)", _phi_deg),
    Param("target_r_m", _FIG7["target_r_m"], "m", "float", "target radius r^t (130 in)", positive),
    Param("slide_min_m", 0.0, "m", "float", "slide range: smallest d (beam root at the pivot)",
          non_negative),
    Param("slide_max_m", 1.0, "m", "float", "slide range: largest d (assumption, not in the paper)",
          positive),
    Param("gravity", G_PAPER, "m/s^2", "float", "gravity g along -z", non_negative),
    Param("damping", 0.0, "1", "float", "structural damping ratio beta of eq. 92 (0 = none)",
          lambda v: None if 0.0 <= v < 1.0 else "must be in [0, 1)"),
    Param("theta0_deg", _FIG7["theta0_deg"], "deg", "float", "initial theta(0)"),
    Param("phi0_deg", _FIG7["phi0_deg"], "deg", "float", "initial phi(0) (90 = horizontal)",
          _phi_deg),
    Param("initial_deflection", "static", "1", "str",
          "beam at t = 0: static (at rest, deflected under gravity at phi(0)) | none (straight)",
          choices=("static", "none")),
    # hub (only for the joint torques and the energy; not in the paper's results)
    Param("hub_mass_kg", 0.0, "kg", "float", "hub mass m_h (eqs. 30-31)", non_negative),
    Param("hub_inertia_kg_m2", 0.0, "kg m^2", "float", "hub inertia I_h about its centre",
          non_negative),
    Param("hub_length_m", 1.0, "m", "float", "hub length L_h (centre at L_h/2 - d behind the pivot)",
          positive),
    Param("joints", "locked", "1", "str",
          "boundary condition for modes(): locked | servo (the velocity loops are not "
          "back-driven: both give the clamped beam)", choices=("locked", "servo")),
    # drives
    Param("drive_bandwidth_hz", 200.0, "Hz", "float", "velocity-loop bandwidth of both drives",
          positive),
    Param("velocity_per_volt", 0.2, "rad/s/V", "float",
          "rate command per DAC volt (+-10 V = +-2 rad/s)", positive),
    # sensors
    encoder_cpr(1 << 20, "both joint encoders"),
    ENCODER_BITS,
    Param("accelerometers", True, "1", "bool", "tip accelerometers fitted (else accel counts 0)"),
    *ACCELEROMETER,
    Param("tracker_noise_m", 1e-4, "m", "float", "tracker white noise rms per axis", non_negative),
    Param("tracker_period_ticks", 10, "tick", "int",
          "ticks between tracker measurements (10 = 100 Hz, the 50 % bus budget)",
          in_range(1, 10000)),
    Param("tracker_latency_ticks", 1, "tick", "int",
          "age of a tracker measurement when its frame answers SYNC", in_range(0, 1000)),
    *SENSOR_NOISE,
    tachometer_gain(1.0),
    strain_full_scale(5000.0),
)


# --- kinematics (eqs. 2, 10, 11) ------------------------------------------------------
def q_matrix(theta, phi):
    """Q of eq. 2 (home -> actual configuration)."""
    st, ct, sp, cp = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
    return np.array([[sp * ct, -st, -cp * ct],
                     [sp * st, ct, -cp * st],
                     [cp, 0.0, sp]])


def w_matrix(phi, th_d, ph_d):
    """Q^T Qdot = R/2 (eq. 11): the skew matrix of the frame's angular velocity
    (cos phi th_d, ph_d, sin phi th_d) in home components."""
    sp, cp = math.sin(phi), math.cos(phi)
    return np.array([[0.0, -sp * th_d, ph_d],
                     [sp * th_d, 0.0, -cp * th_d],
                     [-ph_d, cp * th_d, 0.0]])


def p_matrix(phi, th_d, ph_d, th_dd, ph_dd):
    """P = Q^T Qddot of eq. 10 (= d/dt(Q^T Qd) + (Q^T Qd)^2)."""
    sp, cp = math.sin(phi), math.cos(phi)
    t2, p2 = th_d * th_d, ph_d * ph_d
    return np.array([
        [-sp * sp * t2 - p2, -sp * th_dd, ph_dd + sp * cp * t2],
        [sp * th_dd + 2 * cp * ph_d * th_d, -t2, -cp * th_dd + 2 * sp * ph_d * th_d],
        [-ph_dd + sp * cp * t2, cp * th_dd, -cp * cp * t2 - p2]])


def forcing(phi, th_d, ph_d, th_dd, ph_dd, xd, uy, uz, uyd, uzd, g):
    """(F_x, F_y, F_z) per unit mass at nodes with home coordinates (xd = X + d, uy, uz)
    and rates (0, uyd, uzd): -(P x + R v) - g [cos phi, 0, sin phi] (eq. 9); F_y, F_z are
    eqs. 21-22, F_x is the axial row (a constraint force of the rigid axis)."""
    sp, cp = math.sin(phi), math.cos(phi)
    t2, p2 = th_d * th_d, ph_d * ph_d
    fx = (-(-sp * sp * t2 - p2) * xd + sp * th_dd * uy - (ph_dd + sp * cp * t2) * uz
          + 2.0 * sp * th_d * uyd - 2.0 * ph_d * uzd - g * cp)
    fy = (-(sp * th_dd + 2.0 * cp * ph_d * th_d) * xd + t2 * uy
          - (-cp * th_dd + 2.0 * sp * ph_d * th_d) * uz + 2.0 * cp * th_d * uzd)
    fz = (-(-ph_dd + sp * cp * t2) * xd - cp * th_dd * uy + (cp * cp * t2 + p2) * uz
          - 2.0 * cp * th_d * uyd - g * sp)
    return fx, fy, fz


# --- static pose (eqs. 24-29) ---------------------------------------------------------
def solve_static(beam, target_theta, target_phi, target_r, gravity, slide_min, slide_max):
    """Final pose for a target (angles rad, r m): dict theta_f, phi_f, d, delta (U_z^f(n)),
    uz_f (U_z^f, nodes 1..n), l_plus_d. ValueError with one line if unreachable."""
    l = beam.length
    if target_r < l:
        raise ConfigError(f"unreachable target: target_r_m = {target_r:g} m is shorter than the "
                         f"beam (length_m = {l:g} m)")
    w = beam.static_deflection(1.0)              # K w = m 1 (eq. 25 per unit normal g)
    c = gravity * float(w[-1])                   # tip droop at sin(phi^f) = 1
    if c >= target_r:
        raise ConfigError(f"unreachable target: the static tip deflection {c:.4g} m is not "
                         f"smaller than target_r_m = {target_r:g} m (beyond the linear beam)")
    phit = target_phi

    def resid(p):                                # eqs. 28-29 with Delta = -c sin(phi^f)
        return p + math.asin(c * math.sin(p) / target_r) - phit

    if c == 0.0 or resid(phit) <= 0.0:
        phif = phit
    else:
        lo, hi = 0.0, phit                       # resid(0) = -phi^t < 0 < resid(phi^t)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            if resid(mid) < 0.0:
                lo = mid
            else:
                hi = mid
        phif = lo if abs(resid(lo)) <= abs(resid(hi)) else hi
    delta = -c * math.sin(phif)
    lpd = math.sqrt(target_r * target_r - delta * delta)
    d = lpd - l
    if not slide_min <= d <= slide_max:
        raise ConfigError(f"unreachable target: it needs the slide at d = {d:.4f} m, outside the "
                         f"slide range [{slide_min:g}, {slide_max:g}] m (slide_min_m, slide_max_m)")
    return {"theta_f": target_theta, "phi_f": phif, "d": d, "delta": delta,
            "uz_f": -gravity * math.sin(phif) * w, "l_plus_d": lpd, "tip_droop_per_g": c}


def target_position(theta, phi, r):
    """(x^t, y^t, z^t) of a target in spherical coordinates (angles rad)."""
    return (r * math.sin(phi) * math.cos(theta), r * math.sin(phi) * math.sin(theta),
            r * math.cos(phi))


def delta_from_position(position, lm):
    """delta of eq. 58, (delta_x, delta_y, delta_z) in m, from a measured end-point
    position (x*, y*, z*) in m and a linear_model() / static_pose() dict."""
    qf = q_matrix(lm["theta_f"], lm["phi_f"])
    v = qf.T @ np.asarray(position, dtype=float)
    return (float(v[0] - lm["l_plus_d"]), float(v[1]), float(v[2] - lm["uz_f"][-1]))


# --- drives ---------------------------------------------------------------------------
class VelocityDrive:
    """Stiff velocity-loop amplifier of one joint: w_ref = velocity_per_volt * DAC volts,
    theta_dd = w_c (w_ref - theta_d) (module docstring). State: the latched w_ref."""

    mode = "velocity"

    def __init__(self, velocity_per_volt, bandwidth_hz):
        self.velocity_per_volt = float(velocity_per_volt)
        self.w_c = 2.0 * math.pi * float(bandwidth_hz)
        self.reset()

    def reset(self):
        self.w_ref = 0.0
        self.volts = 0.0

    def command(self, code):
        self.volts = devices.dac_volts(code)
        self.w_ref = self.velocity_per_volt * self.volts

    def motion(self, angle, rate, s):
        """(angle, rate, acceleration) s seconds after a state (angle, rate) under the held
        command (the exact response of the first-order loop; s may be an array)."""
        e = np.exp(-self.w_c * s)
        dw = rate - self.w_ref
        return (angle + self.w_ref * s + dw * (1.0 - e) / self.w_c,
                self.w_ref + dw * e, -self.w_c * dw * e)

    def accel(self, rate):
        return self.w_c * (self.w_ref - rate)


# --- exponential integrator coefficients ----------------------------------------------
def _phi_functions(z):
    """phi_1, phi_2, phi_3 of complex z (phi_k(z) = sum_j z^j / (j + k)!)."""
    z = np.asarray(z, dtype=complex)
    p1, p2, p3 = (np.empty_like(z) for _ in range(3))
    small = np.abs(z) < 0.5
    if np.any(small):
        zs = z[small]
        s1, s2, s3 = (np.zeros_like(zs) for _ in range(3))
        zj = np.ones_like(zs)
        for j in range(30):
            s1 += zj / math.factorial(j + 1)
            s2 += zj / math.factorial(j + 2)
            s3 += zj / math.factorial(j + 3)
            zj = zj * zs
        p1[small], p2[small], p3[small] = s1, s2, s3
    big = ~small
    if np.any(big):
        zb = z[big]
        a = (np.exp(zb) - 1.0) / zb
        b = (a - 1.0) / zb
        p1[big], p2[big], p3[big] = a, b, (b - 0.5) / zb
    return p1, p2, p3


def etd_coefficients(omega, beta, h):
    """ETDRK4 (Cox-Matthews) coefficients of the modal oscillators
    [q, v]' = [[0, 1], [-w^2, -2 beta w]] [q, v] + [0, N] for step h.

    Returns a dict of arrays (one entry per mode): E = e^(Lh) and E2 = e^(Lh/2) as
    (11, 12, 21, 22) entries; Q, F1, F2, F3 as the second column (1, 2) of
    Q = L^-1 (e^(Lh/2) - I), F1 = h (phi1 - 3 phi2 + 4 phi3), F2 = h (phi2 - 2 phi3),
    F3 = h (4 phi3 - phi2) at Lh (evaluated through the eigenvalues of L)."""
    omega = np.asarray(omega, dtype=float)
    rt = math.sqrt(1.0 - beta * beta)
    lp = -beta * omega + 1j * omega * rt
    lm = np.conj(lp)
    den = lm - lp

    def col1(fp, fm):
        return ((lm * fp - lp * fm) / den).real, (lp * lm * (fp - fm) / den).real

    def col2(fp, fm):
        return ((fm - fp) / den).real, ((lm * fm - lp * fp) / den).real

    out = {}
    for name, tau in (("E", h), ("E2", 0.5 * h)):
        fp, fm = np.exp(lp * tau), np.exp(lm * tau)
        (a11, a21), (a12, a22) = col1(fp, fm), col2(fp, fm)
        out[name] = (a11, a12, a21, a22)
    q1p = _phi_functions(0.5 * h * lp)[0] * 0.5 * h
    q1m = _phi_functions(0.5 * h * lm)[0] * 0.5 * h
    out["Q"] = col2(q1p, q1m)
    fp1, fp2, fp3 = _phi_functions(h * lp)
    fm1, fm2, fm3 = _phi_functions(h * lm)
    out["F1"] = col2(h * (fp1 - 3 * fp2 + 4 * fp3), h * (fm1 - 3 * fm2 + 4 * fm3))
    out["F2"] = col2(h * (fp2 - 2 * fp3), h * (fm2 - 2 * fm3))
    out["F3"] = col2(h * (4 * fp3 - fp2), h * (4 * fm3 - fm2))
    return out


def etd_matrices(coeffs, n):
    """etd_coefficients() as matrices on the flat modal state u = [q_y, q_z, v_y, v_z] (4n)
    and forcing N = [N_y, N_z] (2n): ME, ME2 (4n x 4n), MQ (4n x 2n), MF = [F1, 2 F2, F3]
    (4n x 6n), both bending planes alike."""
    eye = np.eye(n)

    def on_state(m11, m12, m21, m22):
        blk = ((np.diag(m11), np.diag(m12)), (np.diag(m21), np.diag(m22)))
        out = np.zeros((4 * n, 4 * n))
        for i in range(2):
            for j in range(2):
                for pl in range(2):
                    out[(2 * i + pl) * n:(2 * i + pl + 1) * n, (2 * j + pl) * n:(2 * j + pl + 1) * n] = blk[i][j]
        return out

    def on_forcing(c1, c2):
        out = np.zeros((4 * n, 2 * n))
        for pl in range(2):
            out[pl * n:(pl + 1) * n, pl * n:(pl + 1) * n] = c1 * eye
            out[(2 + pl) * n:(3 + pl) * n, pl * n:(pl + 1) * n] = c2 * eye
        return out

    out = dict(coeffs)
    out["ME"], out["ME2"] = on_state(*coeffs["E"]), on_state(*coeffs["E2"])
    out["MQ"] = on_forcing(*coeffs["Q"])
    out["MF"] = np.hstack((on_forcing(*coeffs["F1"]), 2.0 * on_forcing(*coeffs["F2"]),
                           on_forcing(*coeffs["F3"])))
    return out


class NbsReadings(SensorReadings):
    """SensorReadings plus the end-point tracker: tracker = (x, y, z) int16 counts of
    2^-11 m or None (no measurement this tick), tracker_status (bit0 over range)."""

    __slots__ = ("tracker", "tracker_status")

    def __init__(self, tick, encoder, accel, tacho, strain, tracker=None, tracker_status=0):
        super().__init__(tick, encoder, accel, tacho, strain)
        self.tracker, self.tracker_status = tracker, tracker_status

    def as_dict(self):
        d = super().as_dict()
        d["tracker"] = None if self.tracker is None else list(self.tracker)
        d["tracker_status"] = self.tracker_status
        return d

    def __repr__(self):
        return (f"NbsReadings(tick={self.tick}, encoder={self.encoder}, accel={self.accel}, "
                f"tacho={self.tacho}, strain={self.strain}, tracker={self.tracker}, "
                f"tracker_status={self.tracker_status})")


class NbsLink(Plant):
    """The NBS single flexible link in 3-D; see the module docstring."""

    name = "nbs_link"
    joint_count = 2
    PARAMS = PARAMS
    TRACE_COLUMNS = ("t", "theta1", "theta2", "theta1_dot", "theta2_dot",
                     "tip_x", "tip_y", "tip_z", "tip_uy", "tip_uz",
                     "theta1_tip", "theta2_tip", "delta_y", "delta_z", "tau1", "tau2", "energy")

    # --- build ---------------------------------------------------------------------
    def _build(self):
        c = self.config
        if c["r_inner_m"] >= c["r_outer_m"]:
            raise ConfigError(f"non-physical geometry: r_inner_m = {c['r_inner_m']:g} m must be "
                             f"smaller than r_outer_m = {c['r_outer_m']:g} m")
        if c["slide_min_m"] > c["slide_max_m"]:
            raise ConfigError(f"slide range: slide_min_m = {c['slide_min_m']:g} m is above "
                             f"slide_max_m = {c['slide_max_m']:g} m")
        n = c["elements"]
        node = n if c["payload_node"] == -1 else c["payload_node"]
        if not 1 <= node <= n:
            raise ConfigError(f"config payload_node={c['payload_node']}: must be -1 (end) or 1..{n}")
        self.payload_node = node
        self.payload_mass = c["payload_n"] / G_PAPER
        self.beam = beam = FemBeam(c["length_m"], c["r_outer_m"], c["r_inner_m"], c["youngs_pa"],
                                   c["density_kg_m3"], n, {node: self.payload_mass})
        self.n = n
        self._motion = None                        # set_joint_motion()
        self.g = c["gravity"]
        self.beta = c["damping"]
        self.pose = solve_static(beam, math.radians(c["target_theta_deg"]),
                                 math.radians(c["target_phi_deg"]), c["target_r_m"], self.g,
                                 c["slide_min_m"], c["slide_max_m"])
        self.d = self.pose["d"]
        self.xd_all = beam.X + self.d              # X_i + d, nodes 0..n
        self.xd = self.xd_all[1:]
        self.mass_all = beam.node_mass             # nodes 0..n
        mdiag = beam.node_mass[1:]
        z = beam.Z
        self.Z = z
        self.Zt_m = z.T * mdiag                     # q = Z^T m U
        self.omega = beam.omega
        self.px = self.Zt_m @ self.xd               # Z^T m (X + d)
        self.p1 = self.Zt_m @ np.ones(n)            # Z^T m 1
        self.z_tip = z[-1].copy()                   # U(n) = z_tip . q
        self.slope_tip = (beam.slope_map @ z)[-1]   # S(n) = slope_tip . q
        self.slope_root = (beam.slope_map @ z)[0]
        self.z_root = z[0].copy()
        self.D = beam.damping_matrix(self.beta)
        self.wsq = self.omega ** 2
        self.c2 = 2.0 * self.beta * self.omega
        e = c["hub_length_m"] / 2.0 - self.d
        self.hub_offset = e
        self.hub_ip = c["hub_inertia_kg_m2"] + c["hub_mass_kg"] * e * e
        # drives
        self.amplifiers = [VelocityDrive(c["velocity_per_volt"], c["drive_bandwidth_hz"])
                           for _ in range(2)]
        self.w_c = self.amplifiers[0].w_c
        self._substeps = c["substeps"] or max(1, int(math.ceil(self.w_c * self.dt / 0.25 - 1e-9)))
        self._etd = etd_matrices(etd_coefficients(self.omega, self.beta, self.dt / self._substeps), n)
        self.mdiag = mdiag
        self.first_moment = float(beam.node_mass @ self.xd_all)   # sum m_i (X_i + d)
        self.wsq2 = np.concatenate((self.wsq, self.wsq))
        self.hub_weight_moment = c["hub_mass_kg"] * self.g * self.hub_offset
        # sensors
        self.encoders = [devices.Encoder(c["encoder_cpr"], c["encoder_bits"]) for _ in range(2)]
        self.tachos = [devices.Tachometer(c["tacho_v_per_rad_s"]) for _ in range(2)]
        self.strains = [devices.StrainGauge(c["strain_full_scale"]) for _ in range(2)]
        nd = c["accel_noise_density"] if c["noise"] else 0.0
        self.accels = [devices.Accelerometer(self.dt, range_g=c["accel_range_g"],
                                             sensitivity_v_per_g=c["accel_sensitivity"],
                                             noise_density_g_rthz=nd, mass_kg=0.0,
                                             highpass_hz=c["accel_highpass_hz"])
                       for _ in range(2)]
        self.tracker = devices.Tracker3D(c["tracker_noise_m"] if c["noise"] else 0.0,
                                         c["tracker_period_ticks"], c["tracker_latency_ticks"])
        self.qf = q_matrix(self.pose["theta_f"], self.pose["phi_f"])

    def auto_substeps(self):
        return self._substeps

    def _rng_reset(self):
        c = self.config
        rng = devices.make_rng(c["seed"]) if c["noise"] else None
        for a in self.accels:
            a.rng = rng if a.noise_rms_g > 0 else None
            a.reset()
        # the tracker has its own stream, so enabling it does not move the accelerometer noise
        self.tracker.rng = (np.random.Generator(np.random.PCG64([int(c["seed"]), 0x7472]))
                            if c["noise"] and self.tracker.noise_m > 0 else None)
        self.tracker.reset()
        self.tracker.record(self._tip_position(self._x))

    def _initial_state(self):
        c = self.config
        n = self.n
        self._rest_tick = 0          # the initial rest lasts while ticks keep it (_at_static_rest)
        x = np.zeros(4 + 4 * n)
        x[0] = math.radians(c["theta0_deg"])
        x[1] = math.radians(c["phi0_deg"])
        if c["initial_deflection"] == "static":
            uz = self.beam.static_deflection(-self.g * math.sin(x[1]))
            x[4 + n:4 + 2 * n] = self.Zt_m @ uz
        return x

    # --- state conversions ---------------------------------------------------------
    # internal state x = [theta, phi, theta_dot, phi_dot, q_y, q_z, v_y, v_z] (modal,
    # q = Z^T m U, v = Z^T m U_dot); x[4:].reshape(2, 2, n) = [[q_y, q_z], [v_y, v_z]]
    def _split(self, x):
        n = self.n
        return x[4:4 + n], x[4 + n:4 + 2 * n], x[4 + 2 * n:4 + 3 * n], x[4 + 3 * n:]

    def _nodal(self, x):
        """(4, n) array of U_y, U_z, U_y_dot, U_z_dot (nodes 1..n)."""
        return x[4:].reshape(4, self.n) @ self.Z.T

    def nodal_state(self, x=None):
        """dict of the state in the paper's variables: theta, phi, theta_dot, phi_dot (rad,
        rad/s) and arrays uy, uz, uy_dot, uz_dot (m, m/s; nodes 1..n)."""
        x = self._x if x is None else x
        u = self._nodal(x)
        return {"theta": float(x[0]), "phi": float(x[1]), "theta_dot": float(x[2]),
                "phi_dot": float(x[3]), "uy": u[0], "uz": u[1], "uy_dot": u[2], "uz_dot": u[3]}

    def state_vector(self):
        """[theta, phi, U_y(1..n), U_z(1..n), theta_dot, phi_dot, U_y_dot, U_z_dot] (SI)."""
        x = self._x
        u = self._nodal(x)
        return ([float(x[0]), float(x[1])] + [float(v) for v in u[0]] + [float(v) for v in u[1]]
                + [float(x[2]), float(x[3])] + [float(v) for v in u[2]] + [float(v) for v in u[3]])

    def internal_state(self, v):
        """The internal (modal) state array of a state given as state_vector() lays it out
        (for energy(), joint_torques(), beam_accel() at states other than the current)."""
        n = self.n
        a = np.asarray(v, dtype=float)
        new = np.empty(4 + 4 * n)
        new[0], new[1] = a[0], a[1]
        new[2], new[3] = a[2 + 2 * n], a[3 + 2 * n]
        nodal = np.vstack((a[2:2 + n], a[2 + n:2 + 2 * n], a[4 + 2 * n:4 + 3 * n], a[4 + 3 * n:]))
        new[4:] = (nodal @ self.Zt_m.T).ravel()
        return new

    def set_state(self, x):
        """Overwrite the state, given as state_vector() lays it out."""
        n = self.n
        x = [float(v) for v in x]
        if len(x) != 4 + 4 * n:
            raise ValueError(f"{self.name}: state has {4 + 4 * n} entries, got {len(x)}")
        new = self.internal_state(x)
        self._x = new
        self._rest_tick = -1         # a given state is integrated, never held
        self._last = None
        self.tracker.reset()
        self.tracker.record(self._tip_position(new))
        self.trace.rows[-1] = self._trace_row(new)

    # --- dynamics --------------------------------------------------------------------
    def joint_accels(self, x=None):
        """(theta_dd, phi_dd) the drives produce at state x under the held commands (or the
        prescribed motion's at the current tick)."""
        x = self._x if x is None else x
        if self._motion is not None:
            j = self._motion(np.array(self.tick * self.dt))
            return float(j[2]), float(j[5])
        a, b = self.amplifiers
        return a.accel(float(x[2])), b.accel(float(x[3]))

    def beam_accel(self, x, th_dd, ph_dd):
        """Nodal accelerations (U_y_dd, U_z_dd) of eq. 89 at state x for joint accelerations
        th_dd, ph_dd, in the paper's nodal form (advance() integrates its modal form)."""
        s = self.nodal_state(x)
        _, fy, fz = forcing(s["phi"], s["theta_dot"], s["phi_dot"], th_dd, ph_dd, self.xd,
                            s["uy"], s["uz"], s["uy_dot"], s["uz_dot"], self.g)
        minv = 1.0 / np.diag(self.beam.m)
        k, dm = self.beam.K, self.D
        return (-minv * (k @ s["uy"] + dm @ s["uy_dot"]) + fy,
                -minv * (k @ s["uz"] + dm @ s["uz_dot"]) + fz)

    def advance(self, commands):
        """Apply command(k) (int16 DAC codes [theta, phi]) over one tick; readings at t_k+1."""
        if len(commands) != self.joint_count:
            raise ValueError(f"{self.name}: expected {self.joint_count} command codes, "
                             f"got {len(commands)}")
        if self._last is None or self._last.tick != self.tick:
            self.sample()
        for a, code in zip(self.amplifiers, commands):
            a.command(devices.check_dac_code(code))
        if not self._at_static_rest(commands):
            self._x = self._step(self._x)
        self.tick += 1
        row = self._trace_row(self._x)
        self.tracker.record(row[5:8])
        self.trace.rows.append(row)
        return self.sample()

    def _at_static_rest(self, commands):
        """Whether the arm is still in its initial static rest (initial_deflection=static,
        joints at rest, no command other than 0 so far) and this tick's commands are 0: the
        exact solution is then the state itself, kept exactly (the integration would drift by
        rounding, ~1e-15 m per 300 ticks), so the rest before a start is the same however long
        it lasts -- SIL's two ticks and a node's bring-up over CAN give the same trace."""
        x = self._x
        if (self._motion is None and self.config["initial_deflection"] == "static" and self.tick == self._rest_tick
                and x[2] == 0.0 and x[3] == 0.0 and not any(commands)):
            self._rest_tick += 1
            return True
        return False

    def set_joint_motion(self, motion):
        """Prescribe the joint motion (the paper's eq. 20 "with theta and phi given as
        functions of time"): motion(t) -> (theta, theta_d, theta_dd, phi, phi_d, phi_dd) at
        the absolute times t (s, an array); the drives and the commands are then ignored.
        None returns the joints to the drives (from the state they are in)."""
        self._motion = motion
        self._last = None

    def _joints_at(self, x, s):
        """(theta, theta_d, theta_dd, phi, phi_d, phi_dd) at s seconds into the tick from
        state x: the drives' exact response to the held command, or the prescribed motion."""
        if self._motion is not None:
            return tuple(np.asarray(v, dtype=float) for v in self._motion(self.tick * self.dt + s))
        dt_, dp_ = self.amplifiers
        th, thd, thdd = dt_.motion(float(x[0]), float(x[2]), s)
        ph, phd, phdd = dp_.motion(float(x[1]), float(x[3]), s)
        return th, thd, thdd, ph, phd, phdd

    def _coupling(self, x, s):
        """N = C[k] @ [q_y; q_z; v_y; v_z] + F[k] at the instants s into the tick: the modal
        form of eqs. 21-22 (F without -m^-1 K U) along the joint motion (_joints_at)."""
        _, thd, thdd, ph, phd, phdd = self._joints_at(x, s)
        sp, cp = np.sin(ph), np.cos(ph)
        t2 = thd * thd
        k = len(s)
        c = np.zeros((k, 2, 4))
        c[:, 0, 0] = t2                                  # F_y: theta_d^2 U_y
        c[:, 0, 1] = cp * thdd - 2.0 * sp * phd * thd    #      -(-cos th_dd + 2 sin ph_d th_d) U_z
        c[:, 0, 3] = 2.0 * cp * thd                      #      2 cos th_d U_z_dot
        c[:, 1, 0] = -cp * thdd                          # F_z: -cos th_dd U_y
        c[:, 1, 1] = cp * cp * t2 + phd * phd            #      (cos^2 th_d^2 + ph_d^2) U_z
        c[:, 1, 2] = -2.0 * cp * thd                     #      -2 cos th_d U_y_dot
        f = np.empty((k, 2, self.n))
        f[:, 0] = (-(sp * thdd + 2.0 * cp * phd * thd))[:, None] * self.px      # (X + d) terms
        f[:, 1] = (phdd - sp * cp * t2)[:, None] * self.px - (self.g * sp)[:, None] * self.p1
        return c, f

    def _step(self, x):
        """One tick: joints exactly (VelocityDrive.motion), beam by ETDRK4 substeps."""
        n = self.n
        S = self._substeps
        h = self.dt / S
        c, f = self._coupling(x, np.arange(2 * S + 1) * (0.5 * h))
        e = self._etd
        me, me2, mq, mf = e["ME"], e["ME2"], e["MQ"], e["MF"]
        u = x[4:].copy()
        for j in range(S):
            k0 = 2 * j
            c0, c1, c2 = c[k0], c[k0 + 1], c[k0 + 2]
            n0 = (c0 @ u.reshape(4, n) + f[k0]).ravel()
            e2u = me2 @ u
            a = e2u + mq @ n0
            na = (c1 @ a.reshape(4, n) + f[k0 + 1]).ravel()
            nb = (c1 @ (e2u + mq @ na).reshape(4, n) + f[k0 + 1]).ravel()
            cc = me2 @ a + mq @ (2.0 * nb - n0)
            nc = (c2 @ cc.reshape(4, n) + f[k0 + 2]).ravel()
            u = me @ u + mf @ np.concatenate((n0, na + nb, nc))
        th_end, thd_end, _, ph_end, phd_end, _ = (float(v) for v in self._joints_at(x, np.array(self.dt)))
        out = np.empty(4 + 4 * n)
        out[0], out[1], out[2], out[3] = th_end, ph_end, thd_end, phd_end
        out[4:] = u
        return out

    # --- outputs ---------------------------------------------------------------------
    def _tip_position(self, x):
        zt = self.z_tip
        u = x[4:4 + 2 * self.n].reshape(2, self.n) @ zt
        return tuple(float(v) for v in q_matrix(float(x[0]), float(x[1])) @ np.array(
            [self.xd_all[-1], u[0], u[1]]))

    def _specific_force_tip(self, x, th_dd, ph_dd):
        """Specific force (acceleration minus gravity) at the end node, home components:
        the y, z components are the elastic (+ damping) force per mass (eq. 89)."""
        n = self.n
        u = x[4:].reshape(4, n)
        zt = self.z_tip
        sy = -float(zt @ (self.wsq * u[0] + self.c2 * u[2]))
        sz = -float(zt @ (self.wsq * u[1] + self.c2 * u[3]))
        uy, uz, uyd, uzd = (float(v) for v in u @ zt)
        fx, _, _ = forcing(float(x[1]), float(x[2]), float(x[3]), th_dd, ph_dd,
                           float(self.xd_all[-1]), uy, uz, uyd, uzd, self.g)
        return -fx, sy, sz

    def _accel_sensor(self, x):
        th_dd, ph_dd = self.joint_accels(x)
        sx, sy, sz = self._specific_force_tip(x, th_dd, ph_dd)
        ey, ez = (float(v) for v in x[4:4 + 2 * self.n].reshape(2, self.n) @ self.slope_tip)
        # along the normals of the deformed beam at the tip (tangent [1, S_y, S_z])
        return ((sy - ey * sx) / math.sqrt(1.0 + ey * ey), (sz - ez * sx) / math.sqrt(1.0 + ez * ez))

    def root_moments(self, x=None):
        """Root bending moments (N m) in the U_y and U_z planes (element 1, eq. 13)."""
        x = self._x if x is None else x
        q = x[4:4 + 2 * self.n].reshape(2, self.n)
        b = self.beam
        k = b.ei / b.le ** 3
        u1, s1 = q @ self.z_root, q @ self.slope_root
        return tuple(float(k * (-6.0 * b.le * u1[i] + 2.0 * b.le ** 2 * s1[i])) for i in (0, 1))

    def _sensors(self, x):
        enc = (self.encoders[0].counts(float(x[0])), self.encoders[1].counts(float(x[1])))
        if self.config["accelerometers"]:
            ay, az = self._accel_sensor(x)
            acc = (self.accels[0].counts(ay), self.accels[1].counts(az))
        else:
            acc = (0, 0)
        tac = (self.tachos[0].counts(float(x[2])), self.tachos[1].counts(float(x[3])))
        my, mz = self.root_moments(x)
        stn = (self.strains[0].counts(my), self.strains[1].counts(mz))
        return enc, acc, tac, stn

    def sample(self):
        """Sensor readings at the current tick instant t_k (NbsReadings; cached, noise drawn
        once per tick)."""
        if self._last is None or self._last.tick != self.tick:
            enc, acc, tac, stn = self._sensors(self._x)
            trk, status = self.tracker.reading(self.tick)
            self._last = NbsReadings(self.tick, enc, acc, tac, stn, trk, status)
        return self._last

    def joint_torques(self, x=None, th_dd=None, ph_dd=None, nodal=None):
        """(T_theta, T_phi) in N m of eqs. 30-31 (deformation included; hub terms with
        hub_mass_kg, hub_inertia_kg_m2, hub_length_m) at state x for the joint accelerations
        (default: what the drives produce). Eqs. 30-31 are -z.sum(x* x f*) and
        -y'.sum(x* x f*) with f* = Q f, x* = Q x, evaluated in home components:
        T_theta = -cos(phi) sum(U_y f_z - U_z f_y) - sin(phi) sum((X + d) f_y - U_y f_x),
        T_phi = sum((X + d) f_z - U_z f_x), f = m (F - a) per node (eq. 9)."""
        x = self._x if x is None else x
        if th_dd is None or ph_dd is None:
            th_dd, ph_dd = self.joint_accels(x)
        u = self._nodal(x) if nodal is None else nodal
        uy, uz, uyd, uzd = u
        phi, thd, phd = float(x[1]), float(x[2]), float(x[3])
        sp, cp = math.sin(phi), math.cos(phi)
        g = self.g
        m = self.mass_all
        d = float(self.xd_all[0])
        fx, _, _ = forcing(phi, thd, phd, th_dd, ph_dd, self.xd, uy, uz, uyd, uzd, g)
        fx = m[1:] * fx
        el = u[:2] @ self.beam.K                      # nodes 1..n: f_y, f_z = K U + D U_dot
        if self.beta > 0.0:
            el = el + u[2:] @ self.D
        fy, fz = el
        # node 0 (clamped, moves with the hub): U = 0
        fx0, fy0, fz0 = forcing(phi, thd, phd, th_dd, ph_dd, d, 0.0, 0.0, 0.0, 0.0, g)
        xd = self.xd
        t_th = (-cp * float(uy @ fz - uz @ fy)
                - sp * (float(xd @ fy - uy @ fx) + d * m[0] * fy0))           # eq. 30
        t_ph = float(xd @ fz - uz @ fx) + d * m[0] * fz0                      # eq. 31
        ip = self.hub_ip
        t_th += ip * (sp * sp * th_dd + 2.0 * sp * cp * phd * thd)
        t_ph += ip * (ph_dd - sp * cp * thd * thd) + self.hub_weight_moment * sp
        return t_th, t_ph

    def energy(self, x=None, nodal=None):
        """Kinetic + elastic + gravitational energy (J) of beam, payload and hub (potential
        zero at the pivot height)."""
        x = self._x if x is None else x
        u = self._nodal(x) if nodal is None else nodal
        uy, uz, uyd, uzd = u
        phi, thd, phd = float(x[1]), float(x[2]), float(x[3])
        sp, cp = math.sin(phi), math.cos(phi)
        w1, w2, w3 = cp * thd, phd, sp * thd
        xd = self.xd
        vx = -w3 * uy + w2 * uz                        # Q^T v* = W x + v (eqs. 4, 11)
        vy = w3 * xd - w1 * uz + uyd
        vz = -w2 * xd + w1 * uy + uzd
        m = self.mass_all
        d = float(self.xd_all[0])
        kin = 0.5 * (float(self.mdiag @ (vx * vx + vy * vy + vz * vz))
                     + m[0] * d * d * (w2 * w2 + w3 * w3))
        q = x[4:4 + 2 * self.n]
        elastic = 0.5 * float(self.wsq2 @ (q * q))
        grav = self.g * (cp * self.first_moment + sp * float(self.mdiag @ uz))
        hub = (0.5 * self.hub_ip * (sp * sp * thd * thd + phd * phd)
               - self.hub_weight_moment * cp)
        return kin + elastic + grav + hub

    def tip_angles(self, x=None):
        """(theta_tip, phi_tip) of eqs. 94-95 (rad)."""
        x = self._x if x is None else x
        return self._tip_angles(self._tip_position(x))

    @staticmethod
    def _tip_angles(p):
        r = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
        return math.atan2(p[1], p[0]), math.acos(max(-1.0, min(1.0, p[2] / r)))

    def delta(self, x=None):
        """delta of eq. 58 (m): the end point's offset from the target in the final frame."""
        x = self._x if x is None else x
        return delta_from_position(self._tip_position(x), self.pose)

    def _trace_row(self, x):
        u = self._nodal(x)
        tip = self._tip_position(x)
        tt, tp = self._tip_angles(tip)
        dl = delta_from_position(tip, self.pose)
        tau = self.joint_torques(x, nodal=u)
        return (self.tick * self.dt, float(x[0]), float(x[1]), float(x[2]), float(x[3]),
                tip[0], tip[1], tip[2], float(u[0, -1]), float(u[1, -1]), tt, tp, dl[1], dl[2],
                tau[0], tau[1], self.energy(x, nodal=u))

    def true_state(self):
        """Physical state at t_k (SI): see the module docstring."""
        x = self._x
        s = self.nodal_state(x)
        th_dd, ph_dd = self.joint_accels(x)
        ay, az = self._accel_sensor(x)
        return {
            "tick": self.tick, "t": self.time,
            "theta": [s["theta"], s["phi"]], "theta_dot": [s["theta_dot"], s["phi_dot"]],
            "theta_ddot": [th_dd, ph_dd],
            "velocity_command": [a.w_ref for a in self.amplifiers],
            "uy": [float(v) for v in s["uy"]], "uz": [float(v) for v in s["uz"]],
            "uy_dot": [float(v) for v in s["uy_dot"]], "uz_dot": [float(v) for v in s["uz_dot"]],
            "tip_position": list(self._tip_position(x)),
            "tip_deflection": [float(s["uy"][-1]), float(s["uz"][-1])],
            "tip_angles": list(self.tip_angles(x)),
            "delta": list(self.delta(x)),
            "joint_torque": list(self.joint_torques(x)),
            "tip_accel_sensor": [ay, az],
            "root_moment": list(self.root_moments(x)),
            "energy": self.energy(x),
            "final": {"theta_f": self.pose["theta_f"], "phi_f": self.pose["phi_f"], "d": self.d},
        }

    # --- static pose, linear model, modes ----------------------------------------------
    def static_pose(self):
        """The static solution for the configured target (SI and degrees)."""
        p = self.pose
        c = self.config
        b = self.beam
        tgt = target_position(math.radians(c["target_theta_deg"]), math.radians(c["target_phi_deg"]),
                              c["target_r_m"])
        tip = self.qf @ np.array([p["l_plus_d"], 0.0, p["delta"]])
        return {
            "d_m": p["d"], "theta_f_deg": math.degrees(p["theta_f"]),
            "phi_f_deg": math.degrees(p["phi_f"]),
            "payload_ratio": self.payload_mass / b.beam_mass,
            "tip_deflection_m": -p["delta"],
            "tip_uz_m": p["delta"], "l_plus_d_m": p["l_plus_d"],
            "static_deflection_m": [float(v) for v in p["uz_f"]],
            "target_xyz_m": list(tgt), "tip_xyz_m": [float(v) for v in tip],
            "beam_mass_kg": b.beam_mass, "payload_mass_kg": self.payload_mass,
            "payload_node": self.payload_node, "elements": self.n,
            "tip_droop_per_g_m": p["tip_droop_per_g"] / self.g if self.g > 0 else 0.0,
            "frequencies_hz": [float(v) for v in b.frequencies_hz],
        }

    def linear_model(self):
        """The linear model about the final configuration (eqs. 37-45, 52, 59-62), SI.

        Returns a dict: elements n; X (node coordinates 1..n, m); d, l_plus_d (m); theta_f,
        phi_f (rad); uz_f (U_z^f, m); mass m, stiffness K, damping D (n x n; D = 0 when
        damping = 0); b1, b2 (eqs. 43, 45); A1, A2 ((2n+2)^2, eq. 52, with the -m^-1 D block
        when damped), B1, B2 (2n+2, eqs. 42, 44), H1, H2 (2n+2, eqs. 59, 60); A, B, H
        block-diagonal (eqs. 54, 61-62; B columns u1, u2; H rows delta_y, delta_z);
        frequencies_hz (n, eq. 90); target_xyz (m); Qf (Q at the final configuration);
        state_order (names of the alpha entries)."""
        n = self.n
        p = self.pose
        b = self.beam
        phif = p["phi_f"]
        sp, cp = math.sin(phif), math.cos(phif)
        mass = b.m.copy()
        minv = np.diag(1.0 / np.diag(mass))
        mk = minv @ b.K
        md = minv @ self.D
        uzf = np.asarray(p["uz_f"], dtype=float)
        b1 = -sp * self.xd + cp * uzf                             # eq. 43
        b2 = self.xd.copy()                                       # eq. 45
        N = 2 * n + 2

        def a_matrix(extra_col):
            a = np.zeros((N, N))
            for i in range(n + 1):                                # eq. 52
                a[i, i + n + 1] = 1.0
            a[n + 1:2 * n + 1, 0:n] = -mk
            a[n + 1:2 * n + 1, n + 1:2 * n + 1] = -md
            if extra_col:
                a[n + 1:2 * n + 1, n] = -self.g * cp
            return a

        a1, a2 = a_matrix(False), a_matrix(True)
        bb1 = np.zeros(N)
        bb1[n + 1:2 * n + 1] = b1
        bb1[-1] = 1.0                                             # eq. 42
        bb2 = np.zeros(N)
        bb2[n + 1:2 * n + 1] = b2
        bb2[-1] = 1.0                                             # eq. 44
        h1 = np.zeros(N)
        h1[n - 1] = 1.0
        h1[n] = sp * p["l_plus_d"] - cp * uzf[-1]                 # eq. 59
        h2 = np.zeros(N)
        h2[n - 1] = 1.0
        h2[n] = -p["l_plus_d"]                                    # eq. 60
        A = np.zeros((2 * N, 2 * N))
        A[:N, :N], A[N:, N:] = a1, a2
        B = np.zeros((2 * N, 2))
        B[:N, 0], B[N:, 1] = bb1, bb2
        H = np.zeros((2, 2 * N))
        H[0, :N], H[1, N:] = h1, h2
        c = self.config
        order = ([f"uy{i}" for i in range(1, n + 1)] + ["theta"]
                 + [f"uy{i}_dot" for i in range(1, n + 1)] + ["theta_dot"]
                 + [f"uz{i}" for i in range(1, n + 1)] + ["phi"]
                 + [f"uz{i}_dot" for i in range(1, n + 1)] + ["phi_dot"])
        return {"elements": n, "X": b.X[1:].copy(), "d": self.d, "l_plus_d": p["l_plus_d"],
                "theta_f": p["theta_f"], "phi_f": phif, "uz_f": uzf,
                "mass": mass, "stiffness": b.K.copy(), "damping": self.D.copy(),
                "b1": b1, "b2": b2, "A1": a1, "A2": a2, "B1": bb1, "B2": bb2, "H1": h1, "H2": h2,
                "A": A, "B": B, "H": H, "frequencies_hz": b.frequencies_hz.copy(),
                "target_xyz": target_position(p["theta_f"], math.radians(c["target_phi_deg"]),
                                              c["target_r_m"]),
                "Qf": self.qf.copy(), "gravity": self.g, "state_order": order}

    def linear_matrices(self, joints=None):
        """(M, C, K) of the beam in both planes (2n x 2n: [U_y, U_z]) about the final
        configuration; the joints are held by their velocity loops (not back-driven)."""
        joints = joints or self.config["joints"]
        if joints not in ("locked", "servo"):
            raise ValueError(f"nbs_link: joints must be locked|servo (velocity loops, not "
                             f"back-driven), got {joints!r}")
        n = self.n
        z = np.zeros((n, n))
        blk = lambda a: np.block([[a, z], [z, a]])   # noqa: E731
        return blk(self.beam.m), blk(self.D), blk(self.beam.K)

    def modes(self, joints=None):
        """(frequencies_hz ascending, damping_ratios) of the oscillatory modes of the linear
        model about the final configuration: the eigenvalues of A1 and A2 (eq. 52), i.e. the
        n modes of eq. 90 in each bending plane (pairs of equal frequencies)."""
        self.linear_matrices(joints)                  # validates `joints`
        lm = self.linear_model()
        out = []
        for a in (lm["A1"], lm["A2"]):
            lam = np.linalg.eigvals(a)
            scale = max(1.0, float(np.max(np.abs(lam))))
            for v in lam:
                if v.imag > 1e-9 * scale:
                    w = abs(v)
                    zeta = float(-v.real / w)
                    out.append((float(w / (2.0 * math.pi)), 0.0 if abs(zeta) < 1e-9 else zeta))
        out.sort()
        return [f for f, _ in out], [z for _, z in out]


def linear_model(**config):
    """NbsLink(**config).linear_model(): the observer's matrices (eqs. 40-62) for an arm of
    `elements` elements (e.g. the paper's n-hat = 4) about its final configuration."""
    config.setdefault("noise", False)
    return NbsLink(**config).linear_model()


def static_pose(**config):
    """NbsLink(**config).static_pose(): d, theta^f, phi^f, R, tip deflection, ..."""
    config.setdefault("noise", False)
    return NbsLink(**config).static_pose()
