"""flexarm.scenario: one experiment = (plant, controller, move, duration, overrides).

Shared by `flexarm sim` (SIL, flexarm.sil) and `flexarm hil` (the same scenario over
vcan): both build a `Scenario` with `make_scenario(...)`, apply `scenario.node_params`
(the node's parameter table by name, values already quantised as the table holds them)
and `scenario.ctl_config` (the core controller, ctl.h), move the joints with
`scenario.moves`, and compute metrics from the trace (flexarm.metrics).

Overrides (`--set KEY=VALUE`):
  plant.NAME=VALUE   sim_plant configuration key (sim_plant.parameters(plant) lists them);
                     e.g. plant.encoder_cpr=1048576, plant.load_scale=2,
                     plant.passive_damping=1
  ctl.NAME=VALUE     the node's parameter table (protocol/params.toml): ctl.kp, ctl.kv,
                     ctl.ka, ctl.eta, ctl.move_ms, shaper.*, filter.* (also without the
                     `ctl.` prefix for shaper.*/filter.*); `ctl.kp=V` sets every joint,
                     `ctl.kp.j1=V` one joint. Values go through the table's range check
                     and Q format (what a PARAM_SET over CAN would store).
  Controller keys the table does not (yet) hold, SIL/HIL scenario level:
    ctl.kff_a[.jN]      acceleration feed-forward gain (kg m^2 or s), pd_ff
    ctl.profile=NAME    move profile: step | cycloid | pulse | quintic
    ctl.shaper_per_joint=1   joint j is shaped for mode j+1 only (section 4.2's
                        independent two-impulse shapers) instead of all modes convolved

Calibration of the emulated apparatus (documented choices; README "Scenarios"):
  * Velocity amplifiers: the +-10 V input spans the motor's no-load speed, so the
    scenario sets plant.velocity_per_volt_j = no_load_speed_j / 10 V (shoulder 1.2,
    elbow 2.618 rad/s per V) unless given.
  * Hillsley-Yurkovich gains are in V/count (Kp) and V/V (Ka). With that amplifier
    gain g_v, the paper's encoders (shoulder 7200, elbow 2000 counts/rev) and
    accelerometers (1 V/g):
        kp [1/s] = Kp [V/count] * cpr_paper / (2 pi) * g_v
        ka [s/m] = -Ka [V/V] * sensitivity [V/g] / g * g_v   (sensor axis, HY_ACCEL_SIGN)
    Kp1 0.0025 -> 3.438 1/s, Kp2 0.01 -> 8.333 1/s, Ka1 -0.04 -> 4.895e-3 s/m,
    Ka2 -0.1 -> 2.670e-2 s/m. These SI gains do not change with plant.encoder_cpr.
  * De Luca-Siciliano PD gains kp = 2500 1/s^2, kv = 100 1/s act on the acceleration;
    for the torque amplifier they are multiplied by the joint inertia b11(0) of the
    nominal model; pd_ff adds kff_a = b11(0) (acceleration feed-forward).
"""
import math
from dataclasses import dataclass, field

import numpy as np
import sim_plant

from . import params as prm
from .ctl_config import CtlConfig, JointConfig
from .errors import UsageError

G = 9.80665
PLANTS = ("one_link", "two_link")
CONTROLLERS = ("pd", "pd_ff", "feedback", "shaped", "composite", "inversion_ol", "inversion_cl")
PROFILES = ("step", "cycloid", "pulse", "quintic")

# Hillsley-Yurkovich section 5.1/5.2: gains in the paper's units and its encoders.
HY_KP_V_PER_COUNT = (0.0025, 0.01)
HY_KA_V_PER_V = (-0.04, -0.1)
HY_CPR = (7200, 2000)
HY_MODES = ((1.07, 0.11), (2.33, 0.065))     # section 5.2 shaper design
HY_FILTER = (8, 7.0)                         # 8th-order Butterworth, 7 Hz
HY_SLEW_MS = 500                             # duration of the velocity pulse (see README)

# sim_plant's accelerometers read + along +theta (tip accelerating with the joint); the
# paper's negative Ka damp the mode with its sensors, so their axis is the opposite one:
# the SI gain is -Ka (checked: the paper's sign applied literally lowers the damping).
HY_ACCEL_SIGN = -1.0
AMP_FULL_SCALE_V = 10.0   # velocity amplifier: +-10 V input = +-no-load speed

# De Luca-Siciliano section 5.
DLS_KP, DLS_KV = 2500.0, 100.0
DLS_T_MS = 2000

# Refuse link points with Gamma(eta) <= 0.01 (Gamma(0) = 1): close enough to eta* that a
# 1 % model error could put the zero dynamics on the unstable side. Gamma(0.9 ft) = 0.019
# on the emulated arm (eta* = 0.927 ft; paper 0.934 ft), Gamma(2 ft) = -0.335.
GAMMA_MARGIN = 0.01

DEFAULT_DURATION_S = {"one_link": 4.0, "two_link": 5.0}
EXTRA_CTL_KEYS = ("ctl.kff_a", "ctl.profile", "ctl.shaper_per_joint")
# Plant keys that are "the real arm differs from the model": the controller's model
# (inversion constants, PD inertia) stays nominal, as in the paper's robustness runs.
UNMODELLED_PLANT_KEYS = ("load_scale", "passive_damping", "noise", "seed")


def hy_gains_si(plant):
    """(kp per joint 1/s, ka per joint s/m) of section 5 mapped onto this plant's devices."""
    c = plant.config
    kp, ka = [], []
    for j in range(2):
        vpv = c[f"velocity_per_volt_{j + 1}"]
        kp.append(HY_KP_V_PER_COUNT[j] * HY_CPR[j] / (2 * math.pi) * vpv)
        ka.append(HY_ACCEL_SIGN * HY_KA_V_PER_V[j] * c["accel_sensitivity"] / G * vpv)
    return kp, ka


@dataclass
class Move:
    joint: int
    start_rad: float
    target_rad: float
    duration_ticks: int
    profile: str


@dataclass
class Scenario:
    plant: str
    controller: str
    move_deg: tuple
    duration_s: float
    overrides: dict
    plant_config: dict            # sim_plant.make_plant(plant, **plant_config)
    node_params: dict             # parameter name -> SI value, as quantised by the table
    ctl_config: CtlConfig
    modes: list                   # controller mode per joint (ctl_config.MODES names)
    moves: list                   # Move per joint
    move_tick: int = 1            # tick the moves start (tick 0 takes the first reading)
    eta_m: float = 0.0            # output point (one_link)
    use_modal_state: bool = False  # inversion_cl: modal state from the plant (section 5)
    meta: dict = field(default_factory=dict)

    @property
    def ticks(self):
        return int(round(self.duration_s * 1000))

    def make_plant(self):
        return sim_plant.make_plant(self.plant, **self.plant_config)

    def describe(self):
        return {"plant": self.plant, "controller": self.controller, "move_deg": list(self.move_deg),
                "duration_s": self.duration_s, "set": dict(self.overrides)}


def parse_sets(items):
    """["k=v", ...] -> dict (one-line UsageError on a bad item)."""
    out = {}
    for item in items or ():
        if "=" not in item:
            raise UsageError(f"--set {item!r}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        k, v = k.strip(), v.strip()
        if not k or not v:
            raise UsageError(f"--set {item!r}: expected KEY=VALUE")
        out[k] = v
    return out


def parse_move(text, joints):
    try:
        vals = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        raise UsageError(f"--move {text!r}: expected DEG[,DEG]") from None
    if len(vals) != joints:
        raise UsageError(f"--move {text!r}: the {joints}-joint plant needs {joints} value(s)")
    if not all(math.isfinite(v) and abs(v) <= 360 for v in vals):
        raise UsageError(f"--move {text!r}: angles must be finite and within +-360 deg")
    return vals


def _table_key(key):
    """User key -> parameter table name(s) (ctl.kp -> ctl.kp.j0..; shaper.* as is)."""
    name = key[4:] if key.startswith("ctl.") and key[4:].split(".")[0] in ("shaper", "filter") else key
    try:
        return prm.expand(name)
    except ValueError as e:
        raise UsageError(f"--set {key}: {e}") from None


def _quantised(name, value):
    p = prm.lookup(name)
    try:
        raw = p.to_raw(value)
    except ValueError as e:
        raise UsageError(f"--set {name}={value}: {e}") from None
    return p.from_raw(raw)


def _plant_defaults(plant_name, plant_config):
    try:
        return sim_plant.make_plant(plant_name, **plant_config)
    except ValueError as e:
        raise UsageError(str(e).splitlines()[0]) from None


def make_scenario(plant, controller, move, duration_s=None, sets=None):
    """Build a scenario; raises UsageError (one line) on bad input, including a refused
    controller configuration (e.g. an inversion output point beyond eta*)."""
    if plant not in PLANTS:
        raise UsageError(f"--plant {plant!r}: must be one of {', '.join(PLANTS)}")
    if controller not in CONTROLLERS:
        raise UsageError(f"--controller {controller!r}: must be one of {', '.join(CONTROLLERS)}")
    joints = 1 if plant == "one_link" else 2
    move_deg = parse_move(move, joints) if not isinstance(move, (tuple, list)) else tuple(float(v) for v in move)
    if len(move_deg) != joints:
        raise UsageError(f"--move: the {joints}-joint plant needs {joints} value(s)")
    if duration_s is None:
        duration_s = DEFAULT_DURATION_S[plant]
    if not (0.01 <= float(duration_s) <= 600):
        raise UsageError(f"--duration {duration_s}: must be in [0.01, 600] s")
    sets = dict(sets or {})
    plant_cfg, table, extra = {"noise": False}, {}, {}
    for key, value in sets.items():
        if key.startswith("plant."):
            plant_cfg[key[6:]] = value
        elif key.split(".jN")[0] in EXTRA_CTL_KEYS or any(key.startswith(k + ".j") for k in EXTRA_CTL_KEYS):
            extra[key] = value
        elif key.startswith(("ctl.", "shaper.", "filter.")):
            names = _table_key(key)
            for n in names:
                table[n] = _quantised(n, value)
        else:
            raise UsageError(f"--set {key}: keys start with plant. or ctl.")
    if controller in ("inversion_ol", "inversion_cl") and plant != "one_link":
        raise UsageError(f"--controller {controller}: the inversion law is for the one_link plant")
    if controller in ("feedback", "shaped", "composite") and plant != "two_link":
        # allowed, but the one-link arm has neither paper gains nor shaper design: refuse clearly
        raise UsageError(f"--controller {controller}: the Hillsley-Yurkovich laws are set up for two_link")
    if plant == "two_link" and controller in ("pd_ff",):
        pass
    if plant == "two_link":
        probe = _plant_defaults(plant, plant_cfg).config
        for j in (1, 2):   # the amplifier's +-10 V input spans the motor's speed range
            plant_cfg.setdefault(f"velocity_per_volt_{j}", repr(probe[f"no_load_speed_{j}"] / AMP_FULL_SCALE_V))
        plant_cfg.setdefault("theta1_deg", "0")
        plant_cfg.setdefault("theta2_deg", str(-move_deg[1]))   # ends extended (section 5.2)
    real = _plant_defaults(plant, plant_cfg)
    model_cfg = {k: v for k, v in plant_cfg.items() if k not in UNMODELLED_PLANT_KEYS}
    nominal = _plant_defaults(plant, model_cfg)
    if plant == "one_link":
        sc = _one_link(real, nominal, controller, move_deg, table, extra)
    else:
        sc = _two_link(real, controller, move_deg, table, extra)
    sc.plant, sc.controller, sc.move_deg = plant, controller, move_deg
    sc.duration_s, sc.overrides, sc.plant_config = float(duration_s), sets, plant_cfg
    _check_ctl(sc)
    return sc


def _joint_table(table, name, j, default):
    return table.get(f"{name}.j{j}", default)


def _extra(extra, name, j, default, conv=float):
    for key in (f"{name}.j{j}", name):
        if key in extra:
            try:
                return conv(extra[key])
            except ValueError:
                raise UsageError(f"--set {key}={extra[key]}: bad value") from None
    return default


def _edge_params(plant, table):
    """Node parameters of the device edge (conversions, amplifier), from the plant's devices."""
    c = plant.config
    out = {}
    n = plant.joint_count
    for j in range(n):
        if plant.name == "one_link":
            cpr = c["encoder_cpr"]
            amp = c["amplifier"]
            per_volt = c["torque_per_volt"] if amp == "torque" else c["velocity_per_volt"]
        else:
            cpr = c["encoder_cpr"] or c[f"encoder_cpr_{j + 1}"]
            amp = plant.amplifier_modes[j]
            per_volt = c[f"torque_per_volt_{j + 1}"] if amp == "torque" else c[f"velocity_per_volt_{j + 1}"]
        vals = {"amp.type": amp, "conv.enc_rad_per_count": 2 * math.pi / cpr,
                "conv.acc_per_count": c["accel_range_g"] * G / 32767.0,
                "amp.dac_per_unit": 3276.7 / per_volt}
        for name, v in vals.items():
            full = f"{name}.j{j}"
            out[full] = table.get(full, _quantised(full, v))
    return out


def _profile(extra, default):
    p = extra.get("ctl.profile", default)
    if p not in PROFILES:
        raise UsageError(f"--set ctl.profile={p}: must be one of {', '.join(PROFILES)}")
    return p


def _two_link(plant, controller, move_deg, table, extra):
    kp_si, ka_si = hy_gains_si(plant)
    params = _edge_params(plant, table)
    f1 = table.get("shaper.f1_hz", _quantised("shaper.f1_hz", HY_MODES[0][0]))
    z1 = table.get("shaper.z1", _quantised("shaper.z1", HY_MODES[0][1]))
    f2 = table.get("shaper.f2_hz", _quantised("shaper.f2_hz", HY_MODES[1][0]))
    z2 = table.get("shaper.z2", _quantised("shaper.z2", HY_MODES[1][1]))
    n_imp = int(table.get("shaper.impulses", 2))
    stype = table.get("shaper.type", "nimpulse")
    order = int(table.get("filter.order", HY_FILTER[0]))
    cutoff = table.get("filter.cutoff_hz", _quantised("filter.cutoff_hz", HY_FILTER[1]))
    params.update({"shaper.f1_hz": f1, "shaper.z1": z1, "shaper.f2_hz": f2, "shaper.z2": z2,
                   "shaper.impulses": n_imp, "shaper.type": stype, "filter.order": order,
                   "filter.cutoff_hz": cutoff})
    per_joint = _extra(extra, "ctl.shaper_per_joint", 0, 0, int) == 1
    all_modes = [(f, z) for f, z in ((f1, z1), (f2, z2)) if f > 0]
    default_profile = {"feedback": "step", "pd": "pulse", "pd_ff": "pulse"}.get(controller, "pulse")
    profile = _profile(extra, default_profile)
    move_ms = int(table.get("ctl.move_ms.j0", HY_SLEW_MS))
    joints, moves, modes = [], [], []
    start = (math.radians(float(plant.config["theta1_deg"])), math.radians(float(plant.config["theta2_deg"])))
    if plant.config["q0"]:
        start = tuple(plant.config["q0"][:2])
    for j in range(2):
        kp = _joint_table(table, "ctl.kp", j, _quantised(f"ctl.kp.j{j}", kp_si[j]))
        ka = _joint_table(table, "ctl.ka", j, _quantised(f"ctl.ka.j{j}", ka_si[j]))
        kv = _joint_table(table, "ctl.kv", j, 0.0)
        params.update({f"ctl.kp.j{j}": kp, f"ctl.ka.j{j}": ka, f"ctl.kv.j{j}": kv,
                       f"ctl.mode.j{j}": controller, f"ctl.move_ms.j{j}": move_ms})
        if per_joint:
            smodes = [all_modes[j]] if j < len(all_modes) else []
        else:
            smodes = all_modes
        out_limit = plant.config[f"no_load_speed_{j + 1}"]
        jc = JointConfig(amp=plant.amplifier_modes[j], out_limit=out_limit, kp=kp, kv=kv,
                         kff_v=1.0 if controller in ("pd", "pd_ff") else 0.0,
                         kff_a=_extra(extra, "ctl.kff_a", j, 0.0),
                         fb={"kp": kp, "ka": ka, "filter_order": order, "cutoff_hz": cutoff},
                         slew={"type": stype, "n_impulses": n_imp, "modes": smodes} if smodes else None)
        joints.append(jc)
        moves.append(Move(j, start[j], start[j] + math.radians(move_deg[j]), move_ms, profile))
        modes.append(controller)
    sc = Scenario("two_link", controller, move_deg, 0.0, {}, {}, params, CtlConfig(joints), modes, moves)
    sc.meta = {"start_rad": list(start), "target_rad": [m.target_rad for m in moves],
               "kp_si": kp_si, "ka_si": ka_si, "lengths": [plant.config["length_1"], plant.config["length_2"]]}
    return sc


def inversion_model(nominal, eta_m, kp=DLS_KP, kv=DLS_KV, margin=None):
    """flexarm.ref_inversion.InversionModel of the nominal one-link plant (section 2)."""
    from .ref_inversion import InversionModel
    margin = GAMMA_MARGIN if margin is None else margin
    pm = nominal.paper_model()
    L, ml, jl = pm["length"], pm["payload_mass"], pm["payload_inertia"]
    sigma = [b - ml * L * pe - jl * dpe for b, pe, dpe in zip(pm["b12"], pm["phi_e"], pm["dphi_e"])]
    phi_eta = [float(v) for v in np.ravel(pm["mode_shape"](np.array([eta_m])))] if eta_m > 0 else []
    return InversionModel(b11_0=pm["b11_0"], m_link=pm["link_mass"], m_load=ml, j_load=jl, length=L,
                          phi_e=pm["phi_e"], dphi_e=pm["dphi_e"], sigma=sigma, k=pm["k"], f=pm["f"],
                          use_damping=False, eta=eta_m, phi_eta=phi_eta, gamma_margin=margin, kp=kp, kv=kv)


def _one_link(plant, nominal, controller, move_deg, table, extra):
    params = _edge_params(plant, table)
    amp = plant.amplifier_modes[0]
    if amp != "torque":
        raise UsageError("one_link scenarios need plant.amplifier=torque (section 5: torque input)")
    b11 = nominal.paper_model()["b11_0"]
    kp = _joint_table(table, "ctl.kp", 0, _quantised("ctl.kp.j0", DLS_KP * b11))
    kv = _joint_table(table, "ctl.kv", 0, _quantised("ctl.kv.j0", DLS_KV * b11))
    eta = _joint_table(table, "ctl.eta", 0, 0.0)
    move_ms = int(table.get("ctl.move_ms.j0", DLS_T_MS))
    params.update({"ctl.kp.j0": kp, "ctl.kv.j0": kv, "ctl.eta.j0": eta, "ctl.mode.j0": controller,
                   "ctl.move_ms.j0": move_ms})
    kff_a = _extra(extra, "ctl.kff_a", 0, b11 if controller == "pd_ff" else 0.0)
    inv = None
    if controller in ("inversion_ol", "inversion_cl"):
        inv = inversion_model(nominal, eta)
    elif eta != 0:
        raise UsageError("--set ctl.eta: the output point is used by the inversion controllers only")
    jc = JointConfig(amp="torque", out_limit=plant.config["torque_limit"], kp=kp, kv=kv, kff_v=0.0,
                     kff_a=kff_a, vel_filter_hz=200.0)
    start = math.radians(float(plant.config["theta1_deg"]))
    if plant.config["q0"]:
        start = plant.config["q0"][0]
    profile = _profile(extra, "cycloid")
    mv = Move(0, start, start + math.radians(move_deg[0]), move_ms, profile)
    sc = Scenario("one_link", controller, move_deg, 0.0, {}, {}, params, CtlConfig([jc], inv), [controller], [mv])
    sc.eta_m = eta
    sc.use_modal_state = controller == "inversion_cl"
    pm = nominal.paper_model()
    sc.meta = {"start_rad": [start], "target_rad": [mv.target_rad], "length": pm["length"], "eta_m": eta,
               "b11_0": b11, "gamma_zero_m": nominal.gamma_zero()}
    return sc


def _check_ctl(sc):
    """Configure the C controller once: refusals become one-line usage errors."""
    from .core_ctl import Controller
    from .ctl_config import MODE_ID
    ctl = Controller()
    rc = ctl.configure(sc.ctl_config, check=False)
    if rc != 0:
        if rc == -3:  # CTL_ERR_GAMMA
            eta_star = sc.meta.get("gamma_zero_m")
            star = f"{eta_star:.4f} m ({eta_star / 0.3048:.3f} ft)" if eta_star else "none"
            raise UsageError(f"ctl.eta={sc.eta_m:.4f} m refused by the firmware: stability bound "
                             f"Gamma(eta) <= margin {sc.ctl_config.inversion.gamma_margin} "
                             f"(first zero eta* = {star}); the link-point law needs 0 <= eta < eta*")
        raise UsageError(f"controller configuration refused by the firmware (ctl_configure {rc})")
    for j, m in enumerate(sc.modes):
        if ctl.set_mode(j, MODE_ID[m], 0, check=False) != 0:
            raise UsageError(f"controller {m!r} refused for joint {j} (needs another amplifier or law)")
