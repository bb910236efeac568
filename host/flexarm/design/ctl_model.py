"""Controller parameters from the plant description (sim_plant) and the papers.

- `inversion_model(plant, eta=...)`: the De Luca-Siciliano one-link model
  constants of the emulated arm (sim_plant one_link `paper_model()`), as the
  parameters the firmware's inversion law takes (nothing is hard-coded in C).
- `paper_feedback_gains(plant)`: the Hillsley-Yurkovich gains Kp = 0.0025,
  0.01 V/count and Ka = -0.04, -0.1 V/V mapped to SI for the emulated
  apparatus (docs/control-laws.md, "Feedback gains"):
      kp [(rad/s)/rad]     = Kp [V/count] * counts/rad * G_amp [rad/s/V]
      ka [(rad/s)/(m/s^2)] = Ka [V/V] * S [V/g] / g0 [m/s^2/g] * G_amp
- `two_link_config()` / `one_link_config()`: ready controller configurations
  for the paper scenarios.
"""
import math

import numpy as np
from sim_plant.devices import G0

from flexarm.design.ctl_config import CtlConfig, JointConfig
from flexarm.twins.inversion import InversionModel

PAPER_KP = (0.0025, 0.01)   # V/count (sec. 5.1-5.2)
PAPER_KA = (-0.04, -0.1)    # V/V
PAPER_SHAPER_MODES = ((1.07, 0.11), (2.33, 0.065))  # sec. 5.2, two-impulse each


def inversion_model(plant, eta=0.0, kp=2500.0, kv=100.0, gamma_margin=0.05, use_damping=False, modes=None):
    """InversionModel of a sim_plant one_link plant (SI). sigma = B12 - ML L phi_e - JL phi'_e."""
    pm = plant.paper_model()
    m = len(pm["k"]) if modes is None else modes
    pe = np.asarray(pm["phi_e"][:m])
    dpe = np.asarray(pm["dphi_e"][:m])
    b12 = np.asarray(pm["b12"][:m])
    sigma = b12 - pm["payload_mass"] * pm["length"] * pe - pm["payload_inertia"] * dpe
    phi_eta = list(np.ravel(pm["mode_shape"](eta))[:m]) if eta > 0 else []
    return InversionModel(b11_0=pm["b11_0"], m_link=pm["link_mass"], m_load=pm["payload_mass"],
                          j_load=pm["payload_inertia"], length=pm["length"], phi_e=list(pe), dphi_e=list(dpe),
                          sigma=list(sigma), k=list(pm["k"][:m]), f=list(pm["f"][:m]), use_damping=use_damping,
                          eta=eta, phi_eta=[float(v) for v in phi_eta], gamma_margin=gamma_margin, kp=kp, kv=kv)


def strain_row(plant, modes=None):
    """Root bending moment per modal amplitude (N m per m): EI phi_i''(0)/L^2, from the
    one_link plant's strain-gauge model (its `ei` and `ddphi_0`)."""
    r = [plant.ei * c for c in plant.ddphi_0]
    return r if modes is None else r[:modes]


def paper_feedback_gains(plant):
    """[(kp, ka)] per joint in SI for a velocity-amplifier plant (two_link)."""
    cfg = plant.config
    out = []
    for j in range(plant.joint_count):
        cpr = cfg.get("encoder_cpr", 0) or cfg[f"encoder_cpr_{j + 1}"]
        g_amp = cfg[f"velocity_per_volt_{j + 1}"] if f"velocity_per_volt_{j + 1}" in cfg else cfg["velocity_per_volt"]
        counts_per_rad = cpr / (2 * math.pi)
        kp = PAPER_KP[j] * counts_per_rad * g_amp
        ka = PAPER_KA[j] * cfg["accel_sensitivity"] / G0 * g_amp
        out.append((kp, ka))
    return out


def two_link_config(plant, out_limit=10.0, bumpless_ticks=20):
    """Velocity-amplifier joints with the paper's feedback gains and shaper."""
    joints = []
    for kp, ka in paper_feedback_gains(plant):
        joints.append(JointConfig(amp="velocity", out_limit=out_limit, bumpless_ticks=bumpless_ticks,
                                  vel_filter_hz=50.0, kp=kp, kv=0.0, kff_v=1.0, kff_a=0.0,
                                  fb={"kp": kp, "ka": ka, "filter_order": 8, "cutoff_hz": 7.0},
                                  slew={"type": "nimpulse", "n_impulses": 2, "modes": list(PAPER_SHAPER_MODES)}))
    return CtlConfig(joints)


def one_link_config(plant, eta=0.0, observer=None, use_damping=False, modes=None):
    """Torque-amplifier joint: PD gains of section 5 (kp = 2500, kv = 100 /s^2 scaled by b11(0)),
    the inversion law from the plant's model, optional observer design."""
    model = inversion_model(plant, eta=eta, use_damping=use_damping, modes=modes)
    b = model.b11_0
    limit = plant.config["torque_limit"]
    j = JointConfig(amp="torque", out_limit=limit, bumpless_ticks=0, vel_filter_hz=100.0, kp=2500.0 * b,
                    kv=100.0 * b, kff_v=0.0, kff_a=b, obs=observer)
    return CtlConfig([j], model)
