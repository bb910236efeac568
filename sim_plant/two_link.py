"""Two-link very flexible arm of Hillsley-Yurkovich (1993), sections 2-3.

Apparatus (section 2): two aluminium links in the horizontal plane,
upper arm 0.75 m x 0.127 m x 2.3 mm, forearm 0.5 m x 0.038 m x 1 mm, bending
in the plane of motion (about the thin direction). A direct-drive servomotor
(4.802 N m stall) at the shoulder with an 1800-line quadrature encoder; at the
end of the upper arm the elbow joint: an Electro-Craft gearmotor (30:1, 250 rpm,
1.5 lb-in = 0.169 N m), an external 500 pulse/rev encoder, bearings and hub,
"less than 1.5 lb" in total; 6.7 g accelerometers at both tips; both motors
driven by analog amplifiers that close a velocity loop.

Model. Generalised coordinates q = [theta1, theta2, delta1 (n1), delta2 (n2)]:
theta1 the shoulder angle, theta2 the elbow joint angle (forearm relative to the
housing at the deformed upper-arm tip; 0 = fully extended; the angle between the
links of Table 1 is 180 deg - theta2), delta_b the amplitudes (m) of n clamped-mass
assumed modes of link b (beam.ModeSet; link 1 with the elbow plus the rigid
forearm as tip load, link 2 with its accelerometer). Each link is a floating
frame; link 2's frame is carried by link 1's deformed tip (position and slope),
which is the rigid-flexible coupling that makes the modes move with the elbow
angle. Equations by Kane's method (exact for this kinematics, hence Lagrangian
and energy-conserving with zero damping and torque):

    M(q) qdd + h(q, qd) + D deltad + K delta = [tau1, tau2, 0...]

with M = sum_b P_b^T Mb_b P_b (+ shoulder hub, elbow rotor N^2 J_r terms),
h = sum_b P_b^T (Mb_b c_b + v_b), where for body b with frame velocity
u_b = [V_x, V_y, Omega, deltad_b] (frame components) = P_b(q) qd:

    Mb = [[m, 0, -s.delta, 0], [0, m, S, s^T],
          [-s.delta, S, I + delta^T Mphi delta + J_t, sigma^T + J_t phi'_t^T],
          [0, s, sigma + J_t phi'_t, Mphi + J_t phi'_t phi'_t^T]]
    v  = [-Omega^2 S - 2 Omega s.deltad, -Omega^2 s.delta,
          2 Omega delta^T Mphi deltad, -Omega^2 Mphi delta]

(m, S, I: mass, first and second moment of the link with its lumped bodies;
s = int rho phi, sigma = int rho x phi, Mphi = int rho phi phi^T; J_t, phi'_t: tip
rotary inertia and slope shape.) K_b = EI_b/L_b^3 int phi''phi''^T.
Centrifugal stiffening (geometric_stiffening, default on): the foreshortening
u(x) = -1/2 int_0^x w'^2 adds -1/2 Omega^2 delta^T G delta to the kinetic energy,
G = int n(x) phi' phi'^T dx, n(x) = int_x^L rho x' dx' (+ tip loads x L; for the
upper arm the elbow and the forearm's mass at the elbow): in Mb and v above the
Omega terms use Mphi - G (the deltad block keeps Mphi). Without it the model
softens by -Omega^2 Mphi and a fast slew (~8 rad/s) diverges; the first-mode
Southwell coefficient of a uniform cantilever comes out 1.193 (tested). Structural
damping: Lee (NBS) eq. 92, D = Mff [sum_i 2 zeta_i omega_i Z_i Z_i^T] Mff from the
joint-locked flexible modes at elbow `damping_reference_elbow_deg`.

Boundary conditions for modes() (`joints`): locked = the Table 1 experiment (elbow
held by a bracket at `elbow_deg`, shoulder in its analog velocity loop with zero
command, i.e. a joint damper velocity_loop_gain_1); servo = both joints in their
velocity loops; free = torque mode with zero torque (pinned joints, rigid-body
modes not listed).

Fit to Table 1 and to the damping ratios of section 5.2 (`fit_table1()`, FIT):
least squares on the eight damped frequencies of Table 1 (relative errors) and on
zeta = 0.11 / 0.065 of the two locked modes at 90 deg (weight 0.3), over
  elbow stator mass (bounded by the paper's "less than 1.5 lb" joint, with the
    0.08 kg forearm hub):                           0.398 kg
  bending-stiffness factors (root clamp compliance, thickness tolerance):
    upper arm 0.5755 (EI 5.11 N m^2), forearm 0.7931 (EI 0.173 N m^2)
  shoulder velocity-loop gain:                      14.66 N m s/rad
  forearm structural zeta (eq. 92; upper arm fixed at 0.01): 0.0622.
Result (one mode per link, the default):
  elbow   180     135     90      45   deg
  upper   1.064   1.082   1.127   1.170 Hz  (Table 1: 1.074 1.074 1.123 1.172; <= 1.0 %)
  forearm 2.596   2.521   2.398   2.349 Hz  (Table 1: 2.588 2.539 2.393 2.344; <= 0.7 %)
  zeta    0.108/0.073  0.109/0.070  0.110/0.065  0.111/0.061
With modes_per_link=2 the same parameters give 1.127 / 2.341 Hz at 90 deg (Ritz
convergence lowers the forearm mode), within 3.3 % of Table 1 at all four angles. The upper-arm damping comes mostly from
the shoulder's velocity loop (with eq. 92 damping off it alone gives ~0.10), the
forearm's from the structure.

Assumed, not in the paper (PARAMS docs): aluminium E = 69 GPa, rho = 2700 kg/m^3;
forearm hub 0.08 kg; stator and hub inertias; elbow rotor 1.5e-6 kg m^2 (x 30^2
reflected); shoulder hub + counterweight 0.02 kg m^2; amplifier gains 1 rad/s per
volt, elbow loop gain 0.5 N m s/rad, 50 Hz input low-pass, no-load speeds 12 rad/s
(shoulder) and 250 rpm (elbow); torque-mode gains 10 V = the torque limits.
Check of the 1 rad/s per volt assumption: with the paper's shaft-position gains
(eqs. 24-25, K_p1 = 0.0025 and K_p2 = 0.01 V per encoder count, i.e. 2.86 and
3.18 V/rad) the position loops get time constants of ~0.35 s and ~0.31 s, which
fits the 2.25-2.5 s settling of Figs 8 and 10.

One mode per link is the default because the paper finds a single dominant mode
per link ("neither link exhibits significant spectrum amplitudes corresponding to
higher frequency modes"); modes_per_link=2 adds the second bending modes
(~12 and ~17 Hz) at a higher cost per step (generic pure-float path, _ListDynamics).
"""
import math

import numpy as np

from flexarm_protocol.generated import TICK_S

from . import beam, devices, fixedmath as fm, modal
from .plant import (ACCELEROMETER, ENCODER_BITS, SENSOR_NOISE, ConfigError, Param, Plant, encoder_cpr,
                    in_range, non_negative, positive, strain_full_scale, tachometer_gain)

RHO_AL = 2700.0      # kg/m^3, aluminium
E_AL = 69.0e9        # Pa, aluminium 6061
G_ACC = 0.0067       # kg, accelerometer (section 2)
LB = 0.45359237      # kg
OZ = LB / 16.0
LBIN = 4.4482216152605 * 0.0254  # N m


# Least-squares fit to Table 1 and the section-5.2 damping ratios (fit_table1()).
FIT = {
    "elbow_mass": 0.3983,
    "stiffness_factor_1": 0.5755,
    "stiffness_factor_2": 0.7931,
    "velocity_loop_gain_1": 14.66,
    "zeta_2": 0.0622,
}
TABLE1_ELBOW_DEG = (180.0, 135.0, 90.0, 45.0)
TABLE1_UPPER_HZ = (1.074, 1.074, 1.123, 1.172)
TABLE1_FOREARM_HZ = (2.588, 2.539, 2.393, 2.344)
PAPER_ZETAS = (0.11, 0.065)


def table1(**config):
    """Damped frequencies (Hz) and damping ratios of the two lowest locked modes at the
    four Table 1 elbow angles: list of (elbow_deg, (f1, f2), (zeta1, zeta2))."""
    cfg = dict(noise=False, substeps=1, joints="locked")
    cfg.update(config)
    p = TwoLinkArm(**cfg)
    out = []
    for e in TABLE1_ELBOW_DEG:
        f, z = p.modes(elbow_deg=e)
        fd = modal.damped_hz(f, z)
        out.append((e, (fd[0], fd[1]), (z[0], z[1])))
    return out


def fit_table1():
    """Re-run the fit behind FIT: elbow stator mass, the two stiffness factors, the
    shoulder velocity-loop gain and the forearm's structural zeta (eq. 92; the upper
    arm's is fixed at 0.01, aluminium) by least squares on the eight Table 1 damped
    frequencies (relative errors) and the damping ratios 0.11 / 0.065 at 90 deg
    (weight 0.3). Returns dict of the fitted values and the residuals (relative)."""
    from scipy.optimize import least_squares

    def residuals(x):
        rows = table1(elbow_mass=x[0], stiffness_factor_1=x[1], stiffness_factor_2=x[2],
                      velocity_loop_gain_1=x[3], damping_ratios=(0.01, x[4]))
        r = [row[1][0] / f - 1.0 for row, f in zip(rows, TABLE1_UPPER_HZ)]
        r += [row[1][1] / f - 1.0 for row, f in zip(rows, TABLE1_FOREARM_HZ)]
        z = rows[2][2]
        r += [0.3 * (z[0] / PAPER_ZETAS[0] - 1.0), 0.3 * (z[1] / PAPER_ZETAS[1] - 1.0)]
        return r

    x0 = [FIT["elbow_mass"], FIT["stiffness_factor_1"], FIT["stiffness_factor_2"],
          FIT["velocity_loop_gain_1"], FIT["zeta_2"]]
    r = least_squares(residuals, x0, bounds=([0.0, 0.2, 0.2, 3.0, 0.0], [0.6, 2.0, 2.0, 300.0, 0.5]))
    keys = ("elbow_mass", "stiffness_factor_1", "stiffness_factor_2", "velocity_loop_gain_1",
            "zeta_2")
    out = {k: float(v) for k, v in zip(keys, r.x)}
    out["residuals"] = [float(v) for v in r.fun]
    return out


def _floats_positive(v):
    return None if v and all(x > 0 for x in v) else "must be positive numbers"


PARAMS = (
    Param("dt", TICK_S, "s", "float", "tick period (one advance())", positive),
    Param("substeps", 0, "1", "int", "RK4 steps per tick (0 = auto: fastest pole * h <= 0.05)",
          in_range(0, 1000)),
    Param("modes_per_link", 1, "1", "int", "assumed modes per link", in_range(1, 4)),
    # geometry and material (section 2)
    Param("length_1", 0.75, "m", "float", "upper-arm length", positive),
    Param("height_1", 0.127, "m", "float", "upper-arm height", positive),
    Param("thickness_1", 2.3e-3, "m", "float", "upper-arm thickness", positive),
    Param("length_2", 0.5, "m", "float", "forearm length", positive),
    Param("height_2", 0.038, "m", "float", "forearm height", positive),
    Param("thickness_2", 1.0e-3, "m", "float", "forearm thickness", positive),
    Param("density", RHO_AL, "kg/m^3", "float", "link material density (aluminium)", positive),
    Param("modulus", E_AL, "Pa", "float", "Young's modulus (aluminium 6061)", positive),
    Param("stiffness_factor_1", FIT["stiffness_factor_1"], "1", "float",
          "effective bending-stiffness factor of the upper arm (Table 1 fit: root clamp "
          "compliance, thickness tolerance)", positive),
    Param("stiffness_factor_2", FIT["stiffness_factor_2"], "1", "float",
          "effective bending-stiffness factor of the forearm (Table 1 fit)", positive),
    # lumped bodies
    Param("elbow_mass", FIT["elbow_mass"], "kg", "float",
          "elbow stator on the upper-arm tip: gearmotor (12 oz), encoder, housing, bearings",
          non_negative),
    Param("elbow_inertia", 6.0e-4, "kg m^2", "float", "elbow stator inertia about its axis",
          non_negative),
    Param("forearm_hub_mass", 0.08, "kg", "float", "forearm hub/clamp (rotates with link 2)",
          non_negative),
    Param("forearm_hub_inertia", 2.0e-5, "kg m^2", "float", "forearm hub inertia", non_negative),
    Param("elbow_rotor_inertia", 1.5e-6, "kg m^2", "float", "elbow motor rotor inertia",
          non_negative),
    Param("elbow_gear_ratio", 30.0, "1", "float", "elbow gearhead ratio", positive),
    Param("shoulder_hub_inertia", 0.02, "kg m^2", "float",
          "shoulder rotor + hub + counterweight inertia", non_negative),
    Param("accel_mass", G_ACC, "kg", "float", "mass of each tip accelerometer", non_negative),
    Param("joint_friction_1", 0.0, "N m s/rad", "float", "viscous friction at the shoulder",
          non_negative),
    Param("joint_friction_2", 0.0, "N m s/rad", "float", "viscous friction at the elbow joint",
          non_negative),
    # damping
    Param("damping_ratios", (0.01, FIT["zeta_2"]), "1", "floats",
          "zeta_i of eq. 92 (structural); calibrated, see module doc",
          lambda v: None if v and all(0 <= x < 1 for x in v) else "must be in [0, 1)"),
    Param("damping_reference_elbow_deg", 90.0, "deg", "float",
          "elbow angle where eq. 92's modes are taken", in_range(0.0, 360.0)),
    # configuration
    Param("theta1_deg", 0.0, "deg", "float", "initial shoulder angle"),
    Param("theta2_deg", 0.0, "deg", "float", "initial elbow joint angle (0 = extended)"),
    Param("elbow_deg", 180.0, "deg", "float",
          "initial angle between the links (180 = extended; = 180 - theta2_deg)",
          in_range(-360.0, 360.0)),
    Param("q0", (), "rad", "floats", "initial joint angles [theta1, theta2] in rad"),
    Param("geometric_stiffening", True, "1", "bool",
          "centrifugal stiffening of the spinning links (foreshortening term, module doc)"),
    Param("elbow_locked", False, "1", "bool",
          "simulate the forearm bracketed to the upper arm at its initial angle (the Table 1 "
          "experiment): theta2 stays fixed, the elbow amplifier's torque goes into the bracket"),
    Param("joints", "locked", "1", "str",
          "boundary condition for modes(): locked (elbow bracketed, shoulder in its velocity "
          "loop: Table 1) | free (torque mode, zero torque) | servo (both velocity loops)",
          choices=("locked", "free", "servo")),
    # amplifiers (per joint, at the joint)
    Param("amplifier", "velocity", "1", "str", "amplifier mode of both joints: velocity|torque",
          choices=("torque", "velocity")),
    Param("amplifier_1", "", "1", "str", "override for the shoulder (velocity|torque)",
          choices=("", "torque", "velocity")),
    Param("amplifier_2", "", "1", "str", "override for the elbow (velocity|torque)",
          choices=("", "torque", "velocity")),
    Param("torque_limit_1", 4.802, "N m", "float", "shoulder stall torque (section 2)", positive),
    Param("torque_limit_2", 1.5 * LBIN, "N m", "float", "elbow gearmotor max torque (1.5 lb-in)",
          positive),
    Param("torque_per_volt_1", 0.4802, "N m/V", "float", "shoulder torque-mode gain", positive),
    Param("torque_per_volt_2", 0.01695, "N m/V", "float", "elbow torque-mode gain", positive),
    Param("torque_bandwidth_hz", 1000.0, "Hz", "float", "current-loop bandwidth", positive),
    Param("velocity_per_volt_1", 1.0, "rad/s/V", "float", "shoulder velocity-mode gain", positive),
    Param("velocity_per_volt_2", 1.0, "rad/s/V", "float", "elbow velocity-mode gain", positive),
    Param("velocity_loop_gain_1", FIT["velocity_loop_gain_1"], "N m s/rad", "float",
          "shoulder analog velocity-loop gain (Table 1 / damping fit)",
          positive),
    Param("velocity_loop_gain_2", 0.5, "N m s/rad", "float",
          "elbow analog velocity-loop gain (assumption: ~60 Hz loop on the reflected rotor)",
          positive),
    Param("velocity_input_bandwidth_hz", 50.0, "Hz", "float", "velocity-mode input low-pass",
          positive),
    Param("no_load_speed_1", 12.0, "rad/s", "float", "shoulder motor no-load speed", positive),
    Param("no_load_speed_2", 250.0 * 2 * math.pi / 60, "rad/s", "float",
          "elbow gearmotor no-load speed (250 rpm)", positive),
    # sensors
    encoder_cpr(7200, "shoulder encoder (1800 lines x4)", "encoder_cpr_1"),
    encoder_cpr(2000, "elbow encoder (500 pulses/rev x4)", "encoder_cpr_2"),
    encoder_cpr(0, "if > 0: both encoders (e.g. 1048576)", check=non_negative),
    ENCODER_BITS,
    *ACCELEROMETER,
    *SENSOR_NOISE,
    tachometer_gain(1.0),
    strain_full_scale(5.0),
)


class _Link:
    """Integrals of one link with its lumped bodies (see module doc)."""

    def __init__(self, length, rho_a, ei, tip_load_mass, tip_load_inertia, n,
                 points, tip_inertia, extra_tip_pull=0.0):
        # points: list of (x, mass, rotary inertia at x) lumped on the link; tip_inertia
        # is the part of the rotary inertia that turns with the tip slope.
        self.length = L = length
        self.rho_a = rho_a
        mb = rho_a * L
        self.modes = beam.ModeSet(tip_load_mass / mb, tip_load_inertia / (mb * L * L), n)
        mom = self.modes.moments()
        self.n = n
        m = mb
        S = mb * L / 2.0
        I = mb * L * L / 3.0
        s = mb * mom["int_phi"]
        sig = mb * L * mom["int_xi_phi"]
        mphi = mb * mom["int_phi_phi"]
        for x, pm, pj in points:
            ph = self.modes.phi(x / L, 0)[:, 0]
            m += pm
            S += pm * x
            I += pm * x * x + pj
            s = s + pm * ph
            sig = sig + pm * x * ph
            mphi = mphi + pm * np.outer(ph, ph)
        self.mass, self.S, self.I = m, S, I
        self.s, self.sigma, self.mphi = s, sig, mphi
        self.tip_inertia = tip_inertia
        self.phi_e = self.modes.tip(0)
        self.dphi_e = self.modes.tip(1) / L
        self.ddphi_0 = self.modes.phi(0.0, 2)[:, 0] / (L * L)
        self.ei = ei
        self.K = ei / (L * L * L) * mom["int_ddphi_ddphi"]
        # centrifugal (geometric) stiffness: axial force n(x) = Omega^2 int_x^L rho x' dx'
        # from the foreshortening u = -1/2 int_0^x w'^2 (module doc); tip loads at L
        tip_pull = sum(pm * x for x, pm, _ in points if x >= L) + extra_tip_pull
        self.G = (rho_a * L / 2.0 * self.modes.slope_integral(lambda xi: 1.0 - xi * xi)
                  + tip_pull / L * self.modes.slope_integral(lambda xi: np.ones_like(xi)))

    def body_matrix(self):
        """Mb at delta = 0 in u = [Vx, Vy, Omega, deltad]."""
        n = self.n
        jt, dp = self.tip_inertia, self.dphi_e
        mb = np.zeros((3 + n, 3 + n))
        mb[0, 0] = mb[1, 1] = self.mass
        mb[1, 2] = mb[2, 1] = self.S
        mb[1, 3:] = mb[3:, 1] = self.s
        mb[2, 2] = self.I + jt
        mb[2, 3:] = mb[3:, 2] = self.sigma + jt * dp
        mb[3:, 3:] = self.mphi + jt * np.outer(dp, dp)
        return mb


class TwoLinkArm(Plant):
    """Hillsley-Yurkovich two-link arm; see the module docstring."""

    name = "two_link"
    joint_count = 2
    PARAMS = PARAMS
    _generic_only = False  # tests set it to run one mode per link on the generic path too

    def _build(self):
        c = self.config
        n = c["modes_per_link"]
        self.n1 = self.n2 = n
        E = c["modulus"]
        L1, L2 = c["length_1"], c["length_2"]
        rho_a1 = c["density"] * c["height_1"] * c["thickness_1"]
        rho_a2 = c["density"] * c["height_2"] * c["thickness_2"]
        t1, t2 = c["thickness_1"], c["thickness_2"]
        ei1 = c["stiffness_factor_1"] * E * c["height_1"] * (t1 * t1 * t1) / 12.0
        ei2 = c["stiffness_factor_2"] * E * c["height_2"] * (t2 * t2 * t2) / 12.0
        ma = c["accel_mass"]
        mh2, jh2 = c["forearm_hub_mass"], c["forearm_hub_inertia"]
        # link 2: hub at the root, accelerometer at the tip
        link2 = _Link(L2, rho_a2, ei2, ma, 0.0, n, [(0.0, mh2, jh2), (L2, ma, 0.0)], 0.0)
        fore_mass = link2.mass
        fore_inertia = link2.I  # rigid forearm about the elbow axis
        me, je = c["elbow_mass"], c["elbow_inertia"]
        N = c["elbow_gear_ratio"]
        jr = c["elbow_rotor_inertia"]
        # link 1: elbow stator + accelerometer at the tip; assumed shapes with the whole
        # forearm as tip load (mass at the joint, inertia about it)
        link1 = _Link(L1, rho_a1, ei1, me + ma + fore_mass, je + jr + fore_inertia, n,
                      [(L1, me + ma, 0.0)], je, extra_tip_pull=fore_mass * L1)
        self.links = (link1, link2)
        self.gear, self.rotor = N, jr
        nd = 2 + 2 * n
        self.ndof = nd
        self.i_d1 = np.arange(2, 2 + n)
        self.i_d2 = np.arange(2 + n, 2 + 2 * n)
        # constant part of M: shoulder hub, elbow rotor (angle theta1 + slope1 + N theta2)
        m_const = np.zeros((nd, nd))
        m_const[0, 0] += c["shoulder_hub_inertia"]
        p = np.zeros(nd)
        p[0], p[1] = 1.0, N
        p[self.i_d1] = link1.dphi_e
        m_const += jr * np.outer(p, p)
        # body 1 (Omega, delta1) block embedded at [0, d1]
        mb1 = link1.body_matrix()[2:, 2:]
        idx1 = np.concatenate(([0], self.i_d1))
        m_const[np.ix_(idx1, idx1)] += mb1
        self.m_const = m_const
        self.k_full = np.zeros((nd, nd))
        self.k_full[np.ix_(self.i_d1, self.i_d1)] = link1.K
        self.k_full[np.ix_(self.i_d2, self.i_d2)] = link2.K
        # initial configuration
        given = self._given
        if "elbow_deg" in given and "theta2_deg" in given:
            raise ConfigError("config: give elbow_deg or theta2_deg, not both")
        q0 = c["q0"]
        if q0 and (given & {"elbow_deg", "theta2_deg", "theta1_deg"}):
            raise ConfigError("config: give q0 or theta1_deg/theta2_deg/elbow_deg, not both")
        if q0 and len(q0) != 2:
            raise ConfigError("config q0: two_link has two joint angles")
        if q0:
            self.q0 = (q0[0], q0[1])
        else:
            th2 = 180.0 - c["elbow_deg"] if "elbow_deg" in given else c["theta2_deg"]
            self.q0 = (math.radians(c["theta1_deg"]), math.radians(th2))
        self.d_full = np.zeros((nd, nd))
        self.d_full = self._structural_damping(math.radians(180.0 - c["damping_reference_elbow_deg"]))
        self.d_full[0, 0] += c["joint_friction_1"]
        self.d_full[1, 1] += c["joint_friction_2"]
        # devices
        modes = []
        for j in (1, 2):
            mo = c[f"amplifier_{j}"] or c["amplifier"]
            modes.append(mo)
        self.amplifiers = [
            devices.Amplifier(modes[j - 1], self.dt, c[f"torque_per_volt_{j}"],
                              c[f"torque_limit_{j}"], c["torque_bandwidth_hz"],
                              c[f"velocity_per_volt_{j}"], c[f"velocity_loop_gain_{j}"],
                              c["velocity_input_bandwidth_hz"], c[f"no_load_speed_{j}"])
            for j in (1, 2)]
        cpr = (c["encoder_cpr"], c["encoder_cpr"]) if c["encoder_cpr"] > 0 else (
            c["encoder_cpr_1"], c["encoder_cpr_2"])
        self.encoders = [devices.Encoder(cpr[0], c["encoder_bits"]),
                         devices.Encoder(cpr[1], c["encoder_bits"])]
        self.tachos = [devices.Tachometer(c["tacho_v_per_rad_s"]) for _ in range(2)]
        self.strains = [devices.StrainGauge(c["strain_full_scale"]) for _ in range(2)]
        nd_ = c["accel_noise_density"] if c["noise"] else 0.0
        self.accels = [devices.Accelerometer(self.dt, range_g=c["accel_range_g"],
                                             sensitivity_v_per_g=c["accel_sensitivity"],
                                             noise_density_g_rthz=nd_, mass_kg=ma,
                                             highpass_hz=c["accel_highpass_hz"])
                       for _ in range(2)]
        cols = ["t", "theta1", "theta2", "theta1_dot", "theta2_dot"]
        cols += [f"delta1_{i+1}" for i in range(n)] + [f"delta2_{i+1}" for i in range(n)]
        cols += [f"delta1_{i+1}_dot" for i in range(n)] + [f"delta2_{i+1}_dot" for i in range(n)]
        cols += ["tau1", "tau2", "elbow_x", "elbow_y", "tip_x", "tip_y", "energy"]
        self.TRACE_COLUMNS = tuple(cols)
        self._setup_tables()
        # one right-hand side per step: written out entry by entry for one mode per link
        # (the default, 2.2x faster: _ScalarDynamics), the generic loops otherwise; both
        # pure float with sim_plant.fixedmath's sincos (not libm's, whose variant depends on the CPU),
        # so a run gives the same bits wherever it runs (tests compare the two paths)
        if n == 1 and not self._generic_only:
            self._dyn = _ScalarDynamics(self)
        else:
            self._dyn = _ListDynamics(self)

    def _rng_reset(self):
        c = self.config
        rng = devices.make_rng(c["seed"]) if c["noise"] else None
        for a in self.accels:
            a.rng = rng if a.noise_rms_g > 0 else None
            a.reset()

    def _initial_state(self):
        x = [0.0] * (2 * self.ndof)
        x[0], x[1] = self.q0
        return x

    # --- dynamics ----------------------------------------------------------------
    def _setup_tables(self):
        """Mode-shape values at the link ends as float tuples (kinematics, sensors)."""
        l1, l2 = self.links
        self._t = {"pe1": tuple(float(v) for v in l1.phi_e), "dpe1": tuple(float(v) for v in l1.dphi_e),
                   "pe2": tuple(float(v) for v in l2.phi_e), "dpe2": tuple(float(v) for v in l2.dphi_e),
                   "dd01": tuple(float(v) for v in l1.ddphi_0), "dd02": tuple(float(v) for v in l2.ddphi_0)}

    def _torques(self, x):
        """Joint torques at the tick instant (amplifier states at t_k)."""
        nd = self.ndof
        a1, a2 = self.amplifiers
        return (a1.torque(a1.state, float(x[nd])), a2.torque(a2.state, float(x[nd + 1])))

    def _qdd(self, x, taus):
        """Joint and modal accelerations (list of floats) for state x and joint torques."""
        return list(self._dyn.qdd(x, taus[0], taus[1]))

    def _deriv(self, x, u):
        a1, a2 = self.amplifiers
        nd = self.ndof
        t1 = a1.torque(u[0], x[nd])
        t2 = a2.torque(u[1], x[nd + 1])
        return x[nd:] + list(self._dyn.qdd(x, t1, t2))

    def _axpy(self, x, a, y):
        return [xi + a * yi for xi, yi in zip(x, y)]

    def _rk4_combine(self, x, h, k1, k2, k3, k4):
        c = h / 6.0
        return [xi + c * (a + 2.0 * b + 2.0 * cc + d)
                for xi, a, b, cc, d in zip(x, k1, k2, k3, k4)]

    def set_state(self, x):
        x = [float(v) for v in x]
        if len(x) != 2 * self.ndof:
            raise ValueError(f"{self.name}: state has {2 * self.ndof} entries, got {len(x)}")
        if self.config["elbow_locked"] and x[self.ndof + 1] != 0.0:
            raise ValueError(f"{self.name}: elbow_locked: the elbow rate must be 0")
        self._x = x
        self._last = None
        self.trace.rows[-1] = self._trace_row(self._x)

    # --- damping (Lee eq. 92) ----------------------------------------------------
    def _structural_damping(self, theta2_ref):
        nd = self.ndof
        q = [0.0] * nd
        q[1] = theta2_ref
        mass = self._mass(q)
        idx = np.concatenate((self.i_d1, self.i_d2))
        mff = mass[np.ix_(idx, idx)]
        kff = self.k_full[np.ix_(idx, idx)]
        w2, z = fm.eigh_generalized(kff, mff)  # z^T mff z = I (no LAPACK: the same bits on every CPU)
        zetas = list(self.config["damping_ratios"])
        while len(zetas) < len(w2):
            zetas.append(zetas[-1])
        inner = sum(2.0 * zetas[i] * math.sqrt(max(w2[i], 0.0)) * np.outer(z[:, i], z[:, i])
                    for i in range(len(w2)))
        dff = fm.matmul(fm.matmul(mff, inner), mff)
        d = np.zeros((nd, nd))
        d[np.ix_(idx, idx)] = dff
        return d

    def _mass(self, q):
        """M(q) as a numpy array (linear analysis), from the generic pure-float form."""
        return np.array(_ListDynamics(self).mass([float(v) for v in q])[0])

    # --- outputs -----------------------------------------------------------------
    @staticmethod
    def _dot(a, b):
        acc = 0.0
        for u, v in zip(a, b):
            acc += u * v
        return acc

    def _kinematics(self, x, taus):
        x = [float(v) for v in x]
        nd = self.ndof
        n = self.n1
        t = self._t
        dot = self._dot
        l1, l2 = self.links
        qd = x[nd:]
        qdd = self._qdd(x, taus)
        d1, d2 = x[2:2 + n], x[2 + n:nd]
        d1d, d2d = qd[2:2 + n], qd[2 + n:]
        d1dd, d2dd = qdd[2:2 + n], qdd[2 + n:]
        th2 = x[1]
        th1d, th1dd = qd[0], qdd[0]
        L1, L2 = l1.length, l2.length
        w1, w1d, w1dd = (dot(t["pe1"], v) for v in (d1, d1d, d1dd))
        sl1, sl1d, sl1dd = (dot(t["dpe1"], v) for v in (d1, d1d, d1dd))
        w2, w2d, w2dd = (dot(t["pe2"], v) for v in (d2, d2d, d2dd))
        sl2 = dot(t["dpe2"], d2)
        # link-1 tip acceleration, frame 1
        a1x = -th1dd * w1 - th1d * th1d * L1 - 2.0 * th1d * w1d
        a1y = w1dd + th1dd * L1 - th1d * th1d * w1
        psi = th2 + sl1
        sp, cp = fm.sincos(psi)
        om2 = th1d + qd[1] + sl1d
        om2d = th1dd + qdd[1] + sl1dd
        # link-2 tip acceleration, frame 2
        Ax, Ay = cp * a1x + sp * a1y, -sp * a1x + cp * a1y
        a2x = Ax - om2d * w2 - om2 * om2 * L2 - 2.0 * om2 * w2d
        a2y = Ay + w2dd + om2d * L2 - om2 * om2 * w2
        # sensitive axes: normal to the deformed link at each tip
        ss1, cs1 = fm.sincos(sl1)
        ss2, cs2 = fm.sincos(sl2)
        s1 = -ss1 * a1x + cs1 * a1y
        s2 = -ss2 * a2x + cs2 * a2y
        elbow, tip = self._positions(x)
        return {"qdd": qdd, "accel_sensor": (s1, s2), "accel_frame": ((a1x, a1y), (a2x, a2y)),
                "elbow": elbow, "tip": tip, "w": (w1, w2), "slope": (sl1, sl2)}

    def _sensors(self, x):
        nd = self.ndof
        n = self.n1
        kin = self._kinematics(x, self._torques(x))
        l1, l2 = self.links
        t = self._t
        enc = (self.encoders[0].counts(float(x[0])), self.encoders[1].counts(float(x[1])))
        acc = (self.accels[0].counts(kin["accel_sensor"][0]),
               self.accels[1].counts(kin["accel_sensor"][1]))
        tac = (self.tachos[0].counts(float(x[nd])), self.tachos[1].counts(float(x[nd + 1])))
        m1 = l1.ei * self._dot(t["dd01"], x[2:2 + n])
        m2 = l2.ei * self._dot(t["dd02"], x[2 + n:nd])
        stn = (self.strains[0].counts(m1), self.strains[1].counts(m2))
        return enc, acc, tac, stn

    def energy(self, x=None):
        """Kinetic + elastic energy (J) at state x (default: current)."""
        x = self._x if x is None else x
        return self._dyn.energy([float(v) for v in x])

    def _positions(self, x):
        nd = self.ndof
        n = self.n1
        t = self._t
        l1, l2 = self.links
        th1 = float(x[0])
        w1 = self._dot(t["pe1"], x[2:2 + n])
        sl1 = self._dot(t["dpe1"], x[2:2 + n])
        w2 = self._dot(t["pe2"], x[2 + n:nd])
        s1, c1 = fm.sincos(th1)
        elbow = (l1.length * c1 - w1 * s1, l1.length * s1 + w1 * c1)
        a2 = th1 + float(x[1]) + sl1
        s2, c2 = fm.sincos(a2)
        tip = (elbow[0] + l2.length * c2 - w2 * s2, elbow[1] + l2.length * s2 + w2 * c2)
        return elbow, tip

    def _trace_row(self, x):
        taus = self._torques(x)
        elbow, tip = self._positions(x)
        nd = self.ndof
        return tuple([self.tick * self.dt, float(x[0]), float(x[1]), float(x[nd]),
                      float(x[nd + 1])] + [float(v) for v in x[2:nd]]
                     + [float(v) for v in x[nd + 2:]]
                     + [taus[0], taus[1], elbow[0], elbow[1], tip[0], tip[1], self.energy(x)])

    def true_state(self):
        """Physical state at t_k (SI): see sim_plant docstring."""
        x = self._x
        nd = self.ndof
        n = self.n1
        taus = self._torques(x)
        kin = self._kinematics(x, taus)
        th1, th2 = float(x[0]), float(x[1])
        L1, L2 = self.links[0].length, self.links[1].length
        (s1, c1), (s12, c12) = fm.sincos(th1), fm.sincos(th1 + th2)
        rig = (L1 * c1 + L2 * c12, L1 * s1 + L2 * s12)
        return {
            "tick": self.tick, "t": self.time,
            "theta": [th1, th2], "theta_dot": [float(x[nd]), float(x[nd + 1])],
            "theta_ddot": [float(kin["qdd"][0]), float(kin["qdd"][1])],
            "elbow_deg": 180.0 - math.degrees(th2),
            "delta": [[float(v) for v in x[2:2 + n]], [float(v) for v in x[2 + n:nd]]],
            "delta_dot": [[float(v) for v in x[nd + 2:nd + 2 + n]],
                          [float(v) for v in x[nd + 2 + n:]]],
            "joint_torque": list(taus),
            "elbow_position": list(kin["elbow"]),
            "tip_position": list(kin["tip"]),
            "tip_deflection": list(kin["w"]),
            "tip_slope": list(kin["slope"]),
            "endpoint_x_error": kin["tip"][0] - rig[0],
            "endpoint_error": [kin["tip"][0] - rig[0], kin["tip"][1] - rig[1]],
            "tip_accel_link_frame": [list(v) for v in kin["accel_frame"]],
            "tip_accel_sensor": list(kin["accel_sensor"]),
            "energy": self.energy(x),
        }

    # --- linear analysis ---------------------------------------------------------
    def linear_matrices(self, joints=None, elbow_deg=None):
        """(M, C, K) linearised at rest at the current elbow angle (or elbow_deg)."""
        joints = joints or self.config["joints"]
        nd = self.ndof
        q = [0.0] * nd
        q[0] = float(self._x[0])
        q[1] = float(self._x[1]) if elbow_deg is None else math.radians(180.0 - elbow_deg)
        mass = self._mass(q)
        damp = self.d_full.copy()
        stiff = self.k_full.copy()
        c = self.config
        if joints == "locked":
            damp[0, 0] += c["velocity_loop_gain_1"]
            keep = [i for i in range(nd) if i != 1]
            ix = np.ix_(keep, keep)
            return mass[ix], damp[ix], stiff[ix]
        if joints == "servo":
            damp[0, 0] += c["velocity_loop_gain_1"]
            damp[1, 1] += c["velocity_loop_gain_2"]
        elif joints != "free":
            raise ValueError(f"joints must be locked|free|servo, got {joints!r}")
        return mass, damp, stiff

    def modes(self, joints=None, elbow_deg=None):
        """(frequencies_hz ascending, damping_ratios) of the oscillatory modes."""
        return modal.oscillatory_modes(*self.linear_matrices(joints, elbow_deg))


class _ScalarDynamics:
    """Pure-float M(q), h(q, qd) and qdd for one mode per link (the default).

    M = M_const + P2^T Mb2 P2 and h of the module doc, written out entry by entry for
    n = 1 (P2 has nonzeros only in the theta1 and delta1 columns of its V rows): the
    path of every default run, 2.2x faster than _ListDynamics at one mode per link (CPU
    time per tick, median of 5 x 1000 ticks, 81 vs 183 us, on the shared 2-core CI-class
    machine); tests compare the two.
    """

    def __init__(self, arm):
        l1, l2 = arm.links
        self.L1 = l1.length
        self.p = float(l1.phi_e[0])
        self.e = float(l1.dphi_e[0])
        gs = 1.0 if arm.config["geometric_stiffening"] else 0.0
        self.mp1 = float(l1.mphi[0, 0] - gs * l1.G[0, 0])  # Omega terms: Mphi - G
        mb1 = l1.body_matrix()
        self.A11 = float(mb1[2, 2])
        self.A12 = float(mb1[2, 3])
        self.A22 = float(mb1[3, 3])
        self.m2 = float(l2.mass)
        self.S2 = float(l2.S)
        self.I2 = float(l2.I)
        self.s2 = float(l2.s[0])
        self.sig2 = float(l2.sigma[0])
        self.mp2 = float(l2.mphi[0, 0])                     # deltad block: Mphi
        self.mq2 = float(l2.mphi[0, 0] - gs * l2.G[0, 0])  # Omega terms: Mphi - G
        self.k1 = float(l1.K[0, 0])
        self.k2 = float(l2.K[0, 0])
        d = arm.d_full
        self.c11, self.c12, self.c22 = float(d[2, 2]), float(d[2, 3]), float(d[3, 3])
        self.b1, self.b2 = float(d[0, 0]), float(d[1, 1])  # joint viscous friction
        jr, N = arm.rotor, arm.gear
        jh = float(arm.config["shoulder_hub_inertia"])
        e, p, L1, m2 = self.e, self.p, self.L1, self.m2
        # constant parts of M (hub, rotor, body 1 without d1^2, m2 terms without w^2)
        self.M00c = jh + jr + self.A11 + m2 * L1 * L1
        self.M01c = jr * N
        self.M02c = jr * e + self.A12 + m2 * L1 * p
        self.M11c = jr * N * N
        self.M12c = jr * N * e
        self.M22c = jr * e * e + self.A22 + m2 * p * p
        self.locked = bool(arm.config["elbow_locked"])

    def mass(self, q0, q1, q2, q3):
        """Upper triangle of M as a tuple (m00, m01, m02, m03, m11, m12, m13, m22, m23, m33)."""
        p, e = self.p, self.e
        w = p * q2
        psi = q1 + e * q2
        s, c = fm.sincos(psi)
        return self._mass(w, c, s, q2, q3)

    def _mass(self, w, c, s, q2, q3):
        p, e, L1 = self.p, self.e, self.L1
        a0 = -c * w + s * L1
        a1 = s * w + c * L1
        sd = self.s2 * q3
        I2 = self.I2 + self.mq2 * q3 * q3
        S2 = self.S2
        sp, cp = s * p, c * p
        m00 = self.M00c + self.m2 * w * w + self.mp1 * q2 * q2 + I2 - 2.0 * sd * a0 + 2.0 * S2 * a1
        m01 = self.M01c + I2 - sd * a0 + S2 * a1
        m02 = self.M02c + I2 * e - sd * (a0 * e + sp) + S2 * (a1 * e + cp)
        m03 = self.s2 * a1 + self.sig2
        m11 = self.M11c + I2
        m12 = self.M12c + I2 * e - sd * sp + S2 * cp
        m13 = self.sig2
        m22 = self.M22c + I2 * e * e - 2.0 * sd * sp * e + 2.0 * S2 * cp * e
        m23 = self.s2 * cp + self.sig2 * e
        m33 = self.mp2
        return (m00, m01, m02, m03, m11, m12, m13, m22, m23, m33), a0, a1, sd, c, s

    def qdd(self, x, tau1, tau2):
        q0, q1, q2, q3, v0, v1, v2, v3 = x
        p, e, L1 = self.p, self.e, self.L1
        w = p * q2
        wd = p * v2
        psi = q1 + e * q2
        s, c = fm.sincos(psi)
        (m00, m01, m02, m03, m11, m12, m13, m22, m23, m33), a0, a1, sd, c, s = \
            self._mass(w, c, s, q2, q3)
        om1 = v0
        om2 = v0 + v1 + e * v2
        ca0 = -v0 * v0 * L1 - 2.0 * v0 * wd
        ca1 = -v0 * v0 * w
        C0 = c * ca0 + s * ca1
        C1 = -s * ca0 + c * ca1
        om22 = om2 * om2
        mp2d = self.mq2 * q3
        g0 = self.m2 * C0 - om22 * self.S2 - 2.0 * om2 * self.s2 * v3
        g1 = self.m2 * C1 - om22 * sd
        g2 = -sd * C0 + self.S2 * C1 + 2.0 * om2 * mp2d * v3
        g3 = self.s2 * C1 - om22 * mp2d
        mp1d = self.mp1 * q2
        h0 = a0 * g0 + a1 * g1 + g2 + 2.0 * om1 * mp1d * v2
        h1 = g2
        h2 = s * p * g0 + c * p * g1 + e * g2 - om1 * om1 * mp1d
        h3 = g3
        r0 = tau1 - h0 - self.b1 * v0
        r1 = tau2 - h1 - self.b2 * v1
        r2 = -h2 - self.k1 * q2 - self.c11 * v2 - self.c12 * v3
        r3 = -h3 - self.k2 * q3 - self.c12 * v2 - self.c22 * v3
        if self.locked:  # theta2dd = 0: the rows and columns of theta1, delta1, delta2
            l20 = m02 / m00
            l30 = m03 / m00
            b22 = m22 - l20 * m02
            b23 = m23 - l20 * m03
            b33 = m33 - l30 * m03
            r2 -= l20 * r0
            r3 -= l30 * r0
            l32 = b23 / b22
            d33 = b33 - l32 * b23
            r3 -= l32 * r2
            a3 = r3 / d33
            a2 = (r2 - b23 * a3) / b22
            a0_ = (r0 - m02 * a2 - m03 * a3) / m00
            return a0_, 0.0, a2, a3
        # LDL^T-free symmetric Gaussian elimination (M is SPD)
        l10 = m01 / m00
        l20 = m02 / m00
        l30 = m03 / m00
        b11 = m11 - l10 * m01
        b12 = m12 - l10 * m02
        b13 = m13 - l10 * m03
        b22 = m22 - l20 * m02
        b23 = m23 - l20 * m03
        b33 = m33 - l30 * m03
        r1 -= l10 * r0
        r2 -= l20 * r0
        r3 -= l30 * r0
        l21 = b12 / b11
        l31 = b13 / b11
        c22 = b22 - l21 * b12
        c23 = b23 - l21 * b13
        c33 = b33 - l31 * b13
        r2 -= l21 * r1
        r3 -= l31 * r1
        l32 = c23 / c22
        d33 = c33 - l32 * c23
        r3 -= l32 * r2
        a3 = r3 / d33
        a2 = (r2 - c23 * a3) / c22
        a1_ = (r1 - b12 * a2 - b13 * a3) / b11
        a0_ = (r0 - m01 * a1_ - m02 * a2 - m03 * a3) / m00
        return a0_, a1_, a2, a3

    def energy(self, x):
        q0, q1, q2, q3, v0, v1, v2, v3 = x
        (m00, m01, m02, m03, m11, m12, m13, m22, m23, m33) = self.mass(q0, q1, q2, q3)[0]
        t = (m00 * v0 * v0 + m11 * v1 * v1 + m22 * v2 * v2 + m33 * v3 * v3
             + 2.0 * (m01 * v0 * v1 + m02 * v0 * v2 + m03 * v0 * v3
                      + m12 * v1 * v2 + m13 * v1 * v3 + m23 * v2 * v3))
        return 0.5 * t + 0.5 * (self.k1 * q2 * q2 + self.k2 * q3 * q3)


class _ListDynamics:
    """Pure-float M(q), h(q, qd) and qdd for any number of modes per link.

    M = M_const + P2^T Mb2 P2 and h of the module doc as loops over the modes (see
    _ScalarDynamics for the structure of P2); a dense symmetric solve by Gaussian
    elimination. The path for modes_per_link >= 2, and M(q) of the linear analysis
    (TwoLinkArm._mass: modes, the structural damping); tests compare it with
    _ScalarDynamics and with a brute-force kinetic energy.
    """

    def __init__(self, arm):
        l1, l2 = arm.links
        n = arm.n1
        self.n = n
        self.nd = nd = 2 + 2 * n
        self.L1 = l1.length
        self.p = [float(v) for v in l1.phi_e]
        self.e = [float(v) for v in l1.dphi_e]
        gs = 1.0 if arm.config["geometric_stiffening"] else 0.0
        # Omega terms use Mphi - G (geometric stiffness); the deltad block (mconst) Mphi
        self.mphi1 = [[float(v) for v in r] for r in (l1.mphi - gs * l1.G)]
        self.mphi2 = [[float(v) for v in r] for r in (l2.mphi - gs * l2.G)]
        self.m2, self.S2, self.I2 = float(l2.mass), float(l2.S), float(l2.I)
        self.s2 = [float(v) for v in l2.s]
        self.sig2 = [float(v) for v in l2.sigma]
        # constant part of M: everything but the configuration-dependent terms below
        mc = np.array(arm.m_const, dtype=float)
        i1 = np.arange(2, 2 + n)
        i2 = np.arange(2 + n, nd)
        mc[0, 0] += l2.mass * (l1.length * l1.length)
        mc[0, i1] += l2.mass * l1.length * l1.phi_e
        mc[i1, 0] += l2.mass * l1.length * l1.phi_e
        mc[np.ix_(i1, i1)] += l2.mass * np.outer(l1.phi_e, l1.phi_e)
        mc[np.ix_(i2, i2)] += l2.mphi
        mc[1, i2] += l2.sigma
        mc[i2, 1] += l2.sigma
        self.mconst = [[float(v) for v in r] for r in mc]
        self.K = [[float(v) for v in r] for r in arm.k_full]
        self.D = [[float(v) for v in r] for r in arm.d_full]
        self.locked = bool(arm.config["elbow_locked"])
        self.active = [i for i in range(nd) if not (self.locked and i == 1)]

    def mass(self, q):
        n, nd = self.n, self.nd
        p, e, L1 = self.p, self.e, self.L1
        d1 = q[2:2 + n]
        d2 = q[2 + n:nd]
        w = 0.0
        sl = 0.0
        for i in range(n):
            w += p[i] * d1[i]
            sl += e[i] * d1[i]
        psi = q[1] + sl
        s, c = fm.sincos(psi)
        a0 = -c * w + s * L1
        a1 = s * w + c * L1
        sd = 0.0
        dmd2 = 0.0
        dmd1 = 0.0
        m2d = [0.0] * n
        m1d = [0.0] * n
        for i in range(n):
            sd += self.s2[i] * d2[i]
            acc2 = 0.0
            acc1 = 0.0
            for j in range(n):
                acc2 += self.mphi2[i][j] * d2[j]
                acc1 += self.mphi1[i][j] * d1[j]
            m2d[i] = acc2
            m1d[i] = acc1
            dmd2 += d2[i] * acc2
            dmd1 += d1[i] * acc1
        I2 = self.I2 + dmd2
        S2 = self.S2
        M = [row[:] for row in self.mconst]
        M[0][0] += self.m2 * w * w + dmd1 + I2 - 2.0 * sd * a0 + 2.0 * S2 * a1
        t01 = I2 - sd * a0 + S2 * a1
        M[0][1] += t01
        M[1][0] += t01
        M[1][1] += I2
        for i in range(n):
            ii = 2 + i
            t0 = I2 * e[i] - sd * (a0 * e[i] + s * p[i]) + S2 * (a1 * e[i] + c * p[i])
            t1 = I2 * e[i] - sd * s * p[i] + S2 * c * p[i]
            M[0][ii] += t0
            M[ii][0] += t0
            M[1][ii] += t1
            M[ii][1] += t1
            for j in range(n):
                jj = 2 + j
                pe = p[i] * e[j] + e[i] * p[j]
                M[ii][jj] += I2 * e[i] * e[j] - sd * s * pe + S2 * c * pe
            for k in range(n):
                kk = 2 + n + k
                t = self.s2[k] * c * p[i] + self.sig2[k] * e[i]
                M[ii][kk] += t
                M[kk][ii] += t
        for k in range(n):
            kk = 2 + n + k
            t = self.s2[k] * a1 + self.sig2[k]
            M[0][kk] += t
            M[kk][0] += t
        return M, (w, c, s, a0, a1, sd, m1d, m2d)

    def qdd(self, x, tau1, tau2):
        n, nd = self.n, self.nd
        q, v = x[:nd], x[nd:]
        M, (w, c, s, a0, a1, sd, m1d, m2d) = self.mass(q)
        p, e, L1 = self.p, self.e, self.L1
        d1d = v[2:2 + n]
        d2d = v[2 + n:]
        wd = 0.0
        sld = 0.0
        s2d = 0.0
        m2dd = 0.0
        m1dd = 0.0
        for i in range(n):
            wd += p[i] * d1d[i]
            sld += e[i] * d1d[i]
            s2d += self.s2[i] * d2d[i]
            m2dd += m2d[i] * d2d[i]
            m1dd += m1d[i] * d1d[i]
        v0 = v[0]
        om1 = v0
        om2 = v0 + v[1] + sld
        ca0 = -v0 * v0 * L1 - 2.0 * v0 * wd
        ca1 = -v0 * v0 * w
        C0 = c * ca0 + s * ca1
        C1 = -s * ca0 + c * ca1
        om22 = om2 * om2
        g0 = self.m2 * C0 - om22 * self.S2 - 2.0 * om2 * s2d
        g1 = self.m2 * C1 - om22 * sd
        g2 = -sd * C0 + self.S2 * C1 + 2.0 * om2 * m2dd
        h = [0.0] * nd
        h[0] = a0 * g0 + a1 * g1 + g2 + 2.0 * om1 * m1dd
        h[1] = g2
        for i in range(n):
            h[2 + i] = s * p[i] * g0 + c * p[i] * g1 + e[i] * g2 - om1 * om1 * m1d[i]
            h[2 + n + i] = self.s2[i] * C1 - om22 * m2d[i]
        r = [-h[i] for i in range(nd)]
        r[0] += tau1
        r[1] += tau2
        K, D = self.K, self.D
        for i in range(nd):
            Ki, Di = K[i], D[i]
            acc = 0.0
            for j in range(2, nd):
                acc += Ki[j] * q[j]
            for j in range(nd):
                acc += Di[j] * v[j]
            r[i] -= acc
        # Gaussian elimination on the active rows (M is SPD, no pivoting needed)
        act = self.active
        na = len(act)
        A = [[M[i][j] for j in act] for i in act]
        b = [r[i] for i in act]
        for k in range(na):
            Ak = A[k]
            inv = 1.0 / Ak[k]
            for i in range(k + 1, na):
                Ai = A[i]
                f = Ai[k] * inv
                if f != 0.0:
                    for j in range(k + 1, na):
                        Ai[j] -= f * Ak[j]
                    b[i] -= f * b[k]
        sol = [0.0] * na
        for k in range(na - 1, -1, -1):
            Ak = A[k]
            acc = b[k]
            for j in range(k + 1, na):
                acc -= Ak[j] * sol[j]
            sol[k] = acc / Ak[k]
        out = [0.0] * nd
        for idx, i in enumerate(act):
            out[i] = sol[idx]
        return out

    def energy(self, x):
        nd = self.nd
        q, v = x[:nd], x[nd:]
        M, _ = self.mass(q)
        t = 0.0
        for i in range(nd):
            Mi = M[i]
            acc = 0.0
            for j in range(nd):
                acc += Mi[j] * v[j]
            t += v[i] * acc
        u = 0.0
        for i in range(2, nd):
            acc = 0.0
            for j in range(2, nd):
                acc += self.K[i][j] * q[j]
            u += q[i] * acc
        return 0.5 * (t + u)
