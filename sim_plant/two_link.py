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
(~12 and ~17 Hz) at a higher cost per step (a larger system, more sub-steps).

Code: the equations above in matrix form are transcribed in
tests/python/plant_reference.py (numpy); the plant runs them written out entry by
entry (P2 has nonzeros only in the theta1 and delta columns of its V rows) in
sim_plant.dynamics (tl_mass, tl_accel, tl_outputs) for any modes_per_link, and once more
fully written out for one mode per link (dynamics._tl_accel1: twice as fast interpreted,
the CAN node's path); each runs interpreted or compiled with the same bits
(sim_plant.kernels), tested against the matrix form. The constant matrices are built with
CPU-independent arithmetic (beam, detlinalg).
"""
import math

import numpy as np

from flexarm_protocol.generated import TICK_S

from . import beam, detlinalg, detmath, devices, dynamics, kernels, modal
from .plant import INTEGRATOR_PARAM, ConfigError, Param, Plant, in_range, non_negative, positive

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
    INTEGRATOR_PARAM,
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
    Param("encoder_cpr_1", 7200, "counts/rev", "int", "shoulder encoder (1800 lines x4)",
          lambda v: None if v > 0 else "must be > 0"),
    Param("encoder_cpr_2", 2000, "counts/rev", "int", "elbow encoder (500 pulses/rev x4)",
          lambda v: None if v > 0 else "must be > 0"),
    Param("encoder_cpr", 0, "counts/rev", "int", "if > 0: both encoders (e.g. 1048576)",
          lambda v: None if v >= 0 else "must be >= 0"),
    Param("encoder_bits", 32, "bit", "int", "hardware counter width (16, 24 or 32)",
          lambda v: None if v in (16, 24, 32) else "must be 16, 24 or 32"),
    Param("accel_range_g", 5.0, "g", "float", "accelerometer range (output saturates)", positive),
    Param("accel_sensitivity", 1.0, "V/g", "float", "accelerometer sensitivity", positive),
    Param("accel_noise_density", 50e-6, "g/sqrt(Hz)", "float", "accelerometer noise density",
          non_negative),
    Param("accel_highpass_hz", 0.0, "Hz", "float",
          "piezo accelerometer low-frequency corner (0 = DC response)", non_negative),
    Param("noise", True, "1", "bool", "sensor noise on/off"),
    Param("seed", 1, "1", "int", "noise seed (PCG64)", non_negative),
    Param("tacho_v_per_rad_s", 1.0, "V/(rad/s)", "float", "tachometer gain (+-10 V ADC)", positive),
    Param("strain_full_scale", 5.0, "N m", "float", "root strain gauge full scale", positive),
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
        self.modes = beam.mode_set(tip_load_mass / mb, tip_load_inertia / (mb * L * L), n)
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

    def _build(self):
        c = self.config
        n = c["modes_per_link"]
        self.n1 = self.n2 = n
        E = c["modulus"]
        L1, L2 = c["length_1"], c["length_2"]
        rho_a1 = c["density"] * c["height_1"] * c["thickness_1"]
        rho_a2 = c["density"] * c["height_2"] * c["thickness_2"]
        t1, t2 = c["thickness_1"], c["thickness_2"]   # powers as products: no libm pow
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
        self.mb2_0 = link2.body_matrix()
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
        # damping: eq. 92 from the mass matrix at rest (which does not involve D)
        self.d_full = np.zeros((nd, nd))
        self._par_list = self._parameters()
        self.d_full = self._structural_damping(math.radians(180.0 - c["damping_reference_elbow_deg"]))
        self.d_full[0, 0] += c["joint_friction_1"]
        self.d_full[1, 1] += c["joint_friction_2"]
        self._par_list = self._parameters()
        self._setup_kernels(c["integrator"], lambda ns: dynamics.tl_wk_size(n, ns),
                           dynamics.tl_out_size(n), dynamics.TL_ROW)
        self._acc_axis = (2, 3)     # out: the accelerometers' axis accelerations

    def _rng_reset(self):
        c = self.config
        rng = devices.make_rng(c["seed"]) if c["noise"] else None
        for a in self.accels:
            a.rng = rng if a.noise_rms_g > 0 else None
            a.reset()

    def _initial_state(self):
        x = [0.0] * (2 * self.ndof)
        x[0], x[1] = self.q0
        return self._kern.vector(x)

    # --- dynamics (sim_plant.dynamics: tl_*) ---------------------------------------
    def _parameters(self):
        """The flat parameter vector of dynamics.tl_* (layout: dynamics.tl_layout)."""
        l1, l2 = self.links
        n = self.n1
        nd = self.ndof
        c = self.config
        gs = 1.0 if c["geometric_stiffening"] else 0.0
        i1 = np.arange(2, 2 + n)
        i2 = np.arange(2 + n, nd)
        # constant part of M: m_const + the body-2 terms that do not depend on q
        # (elementwise numpy only: the same bits on every CPU)
        mc = np.array(self.m_const, dtype=float)
        mc[0, 0] += l2.mass * (l1.length * l1.length)
        mc[0, i1] += l2.mass * l1.length * l1.phi_e
        mc[i1, 0] += l2.mass * l1.length * l1.phi_e
        mc[np.ix_(i1, i1)] += l2.mass * np.outer(l1.phi_e, l1.phi_e)
        mc[np.ix_(i2, i2)] += l2.mphi                       # deltad block: Mphi
        mc[1, i2] += l2.sigma
        mc[i2, 1] += l2.sigma
        head = [n, l1.length, l2.length, l2.mass, l2.S, l2.I,
                1.0 if c["elbow_locked"] else 0.0, l1.ei, l2.ei]
        for a in self.amplifiers:
            head += a.kernel_parameters()
        head += [self.d_full[0, 0], self.d_full[1, 1]]   # the joints' viscous friction
        assert len(head) == dynamics.TL_HDR
        # D and K act on the flexible coordinates only (plus the joint friction above)
        joint_part = self.d_full[:2, :] - np.diag(np.diag(self.d_full))[:2, :]
        assert not np.any(joint_part) and not np.any(self.d_full[2:, :2])
        assert not np.any(self.k_full[:2, :]) and not np.any(self.k_full[:, :2])
        vecs = [l1.phi_e, l1.dphi_e, l2.s, l2.sigma, l2.phi_e, l2.dphi_e, l1.ddphi_0, l2.ddphi_0,
                l1.mphi - gs * l1.G, l2.mphi - gs * l2.G, mc, self.k_full[2:, 2:], self.d_full[2:, 2:]]
        par = [float(v) for v in head]
        for v in vecs:
            par += [float(e) for e in np.ravel(v)]
        assert len(par) == dynamics.tl_layout(n)[-1]
        return par

    def _mass_at(self, x):
        """M(q) (numpy array) at state x, by the same code as the integrator."""
        nd = self.ndof
        wk = [0.0] * dynamics.tl_wk_size(self.n1)
        kernels.get("python").tl_mass(self._par_list, [float(v) for v in x], 0, wk)
        return np.array(wk[:nd * nd]).reshape(nd, nd)

    def _qdd(self, x, taus):
        """Joint and modal accelerations (list of floats) for state x and joint torques."""
        nd = self.ndof
        acc = [0.0] * nd
        wk = [0.0] * dynamics.tl_wk_size(self.n1)
        kernels.get("python").tl_accel(self._par_list, [float(v) for v in x], 0,
                                       float(taus[0]), float(taus[1]), wk, acc, 0, False)
        return acc

    def _outputs_at(self, x, u):
        """dynamics.tl_outputs at state x with amplifier states u, as a list."""
        n = self.n1
        out = [0.0] * dynamics.tl_out_size(n)
        wk = [0.0] * dynamics.tl_wk_size(n)
        rc = kernels.get("python").tl_outputs(self._par_list, [float(v) for v in x],
                                              float(u[0]), float(u[1]), wk, out)
        if rc:
            self._angle_error()
        return out

    def _tick_kernel(self):
        return self._kern.tl_tick

    def _torques(self, x):
        """Joint torques at the tick instant (amplifier states at t_k)."""
        o = self._outputs(x)
        return o[0], o[1]

    def set_state(self, x):
        x = [float(v) for v in x]
        if len(x) != 2 * self.ndof:
            raise ValueError(f"{self.name}: state has {2 * self.ndof} entries, got {len(x)}")
        if self.config["elbow_locked"] and x[self.ndof + 1] != 0.0:
            raise ValueError(f"{self.name}: elbow_locked: the elbow rate must be 0")
        self._x = self._kern.vector(x)
        self._state_changed()

    # --- damping (Lee eq. 92) ----------------------------------------------------
    def _structural_damping(self, theta2_ref):
        """D = Mff [sum_i 2 zeta_i omega_i Z_i Z_i^T] Mff of the joint-locked flexible modes
        (z^T Mff z = I) at elbow theta2_ref. With Mff = L L^T and L^-1 Kff L^-T = V W V^T:
        Z = L^-T V, so D = L V diag(2 zeta_i omega_i) V^T L^T (detlinalg: the same bits on
        every CPU)."""
        nd = self.ndof
        x = [0.0] * (2 * nd)
        x[1] = theta2_ref
        mass = self._mass_at(x)
        idx = list(range(2, nd))
        mff = [[float(mass[i, j]) for j in idx] for i in idx]
        kff = [[float(self.k_full[i, j]) for j in idx] for i in idx]
        L = detlinalg.cholesky(mff)
        m = len(idx)
        # A = L^-1 K L^-T: columns L^-1 (K L^-T)
        lk = [detlinalg.solve_lower(L, [kff[i][j] for i in range(m)]) for j in range(m)]  # L^-1 K, by columns
        lkt = [[lk[j][i] for j in range(m)] for i in range(m)]                              # rows of L^-1 K
        a = [detlinalg.solve_lower(L, row) for row in lkt]                                # (L^-1 (L^-1 K)^T)
        a = [[0.5 * (a[i][j] + a[j][i]) for j in range(m)] for i in range(m)]
        w2, v = detlinalg.sym_eig(a)
        zetas = list(self.config["damping_ratios"])
        while len(zetas) < m:
            zetas.append(zetas[-1])
        lv = detlinalg.matmul(L, v)
        g = [2.0 * zetas[i] * math.sqrt(max(w2[i], 0.0)) for i in range(m)]
        dff = [[detlinalg.dot([lv[i][k] * g[k] for k in range(m)], [lv[j][k] for k in range(m)])
                for j in range(m)] for i in range(m)]
        d = np.zeros((nd, nd))
        for i in range(m):
            for j in range(m):
                d[2 + i, 2 + j] = 0.5 * (dff[i][j] + dff[j][i])
        return d

    # --- outputs -----------------------------------------------------------------
    def _sensors(self, x):
        o = self._outputs(x)
        ac = self.accels
        nd = self.ndof
        xs = self._xlist(x)
        enc = (self.encoders[0].counts(xs[0]), self.encoders[1].counts(xs[1]))
        acc = (ac[0].counts(o[2]), ac[1].counts(o[3]))
        tac = (self.tachos[0].counts(xs[nd]), self.tachos[1].counts(xs[nd + 1]))
        stn = (self.strains[0].counts(o[17]), self.strains[1].counts(o[18]))
        return enc, acc, tac, stn

    def energy(self, x=None):
        """Kinetic + elastic energy (J) at state x (default: current)."""
        if x is None:
            return self._outputs(self._x)[16]
        return self._outputs_at(x, [a.state for a in self.amplifiers])[16]


    def true_state(self):
        """Physical state at t_k (SI): see sim_plant docstring."""
        x = self._xlist(self._x)
        nd = self.ndof
        n = self.n1
        o = self._outputs(self._x)
        qdd = o[self._row[1]:]
        th1, th2 = x[0], x[1]
        L1, L2 = self.links[0].length, self.links[1].length
        s1, c1 = detmath.sincos(th1)
        s12, c12 = detmath.sincos(th1 + th2)
        rig = (L1 * c1 + L2 * c12, L1 * s1 + L2 * s12)
        tip = [o[10], o[11]]
        return {
            "tick": self.tick, "t": self.time,
            "theta": [th1, th2], "theta_dot": [x[nd], x[nd + 1]],
            "theta_ddot": [qdd[0], qdd[1]],
            "elbow_deg": 180.0 - math.degrees(th2),
            "delta": [x[2:2 + n], x[2 + n:nd]],
            "delta_dot": [x[nd + 2:nd + 2 + n], x[nd + 2 + n:]],
            "joint_torque": [o[0], o[1]],
            "elbow_position": [o[8], o[9]],
            "tip_position": tip,
            "tip_deflection": [o[12], o[13]],
            "tip_slope": [o[14], o[15]],
            "endpoint_x_error": tip[0] - rig[0],
            "endpoint_error": [tip[0] - rig[0], tip[1] - rig[1]],
            "tip_accel_link_frame": [[o[4], o[5]], [o[6], o[7]]],
            "tip_accel_sensor": [o[2], o[3]],
            "energy": o[16],
        }

    # --- linear analysis ---------------------------------------------------------
    def linear_matrices(self, joints=None, elbow_deg=None):
        """(M, C, K) linearised at rest at the current elbow angle (or elbow_deg)."""
        joints = joints or self.config["joints"]
        nd = self.ndof
        x = np.zeros(2 * nd)
        x[0] = float(self._x[0])
        x[1] = float(self._x[1]) if elbow_deg is None else math.radians(180.0 - elbow_deg)
        mass = self._mass_at(x)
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
