"""flexarm.experiments.scenario: one experiment = (plant, controller, move, duration, overrides).

Shared by `flexarm sim` (SIL, flexarm.sil.core_loop) and `flexarm hil` (the same scenario over
vcan): both build a `Scenario` with `make_scenario(...)`, apply `scenario.node_params`
(the node's parameter table by name, values already quantised as the table holds them)
and `scenario.ctl_config` (the core controller, ctl.h), move the joints with
`scenario.moves`, and compute metrics from the trace (flexarm.experiments.metrics).

Overrides (`--set KEY=VALUE`):
  plant.NAME=VALUE   sim_plant configuration key (sim_plant.parameters(plant) lists them);
                     e.g. plant.encoder_cpr=1048576, plant.load_scale=2,
                     plant.passive_damping=1
  ctl.NAME=VALUE     the node's parameter table (protocol/params.toml): ctl.kp, ctl.kv,
                     ctl.ka, ctl.eta, ctl.move_ms, shaper.*, filter.* (also without the
                     `ctl.` prefix for shaper.*/filter.*); `ctl.kp=V` sets every joint,
                     `ctl.kp.j2=V` one joint. Values go through the table's range check
                     and Q format (what a PARAM_SET over CAN would store).
  Controller keys the table does not (yet) hold, SIL/HIL scenario level:
    ctl.kff_a[.jN]      acceleration feed-forward gain (kg m^2 or s), pd_ff
    ctl.profile=NAME    move profile: step | cycloid | pulse | quintic
    ctl.shaper_per_joint=1   shorthand for shaper.modes.jN = 1 << N: joint j is shaped
                        for mode j+1 only (section 4.2's independent two-impulse shapers)
                        instead of all modes convolved (shaper.modes = 7)
    ctl.inv_form=paper|sampled   inversion_cl: the paper's law as written (default), or the
                        sampled-data form (flexarm.design.inversion_sampled, designed here
                        for the node's tick from the nominal plant and its amplifier; it
                        takes the joint rate from the tachometer)
    ctl.inv_zeta=Z      the sampled form's damping ratio for the loop's undamped pairs (the
                        zero dynamics with F = 0) before they are mapped; 0 (default) = the
                        paper's continuous loop exactly (marginal: sensor quantisation then
                        random-walks the fast pair's ripple, docs/control-laws-dls-eta.md)
    ctl.rate=estimate|tacho  the joint rate the law uses: the firmware's filtered angle
                        difference (ctl.vel_filter_hz; default of the paper's form) or the
                        plant's tachometer (SENSOR_AUX; default of the sampled form)
    ctl.shaper_schedule=auto  two_link: the shaper's mode table (shaper.schedule.*, sched.h)
                        from the emulated arm's own modes (`flexarm-plant modes`, joints in
                        their velocity loops as in a shaped move) at elbow angles 45, 90,
                        135 and 180 deg, loaded with the other parameters (points last);
                        without it (or =off) the fixed shaper

Calibration of the emulated apparatus (documented choices; docs/experiments.md, "Calibration of the emulated apparatus"):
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
  * Supervisor plausibility limits (protocol/params.toml, sup.*) from the same devices
    (plausibility_params): sup.enc_step_max = ceil(ENC_STEP_MARGIN * max_j(no-load
    speed_j * 1 ms * cpr_j / 2 pi)) (two_link paper encoders: 56 counts; one_link at
    2^20 counts/rev: 20027), sup.acc_rail = the accelerometer's clipped ADC code. A step
    move (feedback: profile step) has no path to follow: its reference is the target from
    the first tick, so the whole move is following error at once, closed as fast as the
    torque-limited joint and the flexible link allow (hy52 elbow: 90 deg, still > 0.5 rad
    after 365 ms). There sup.follow_max = max_j |move_j| + the default 0.5 rad: the check
    catches a drive that runs away or the wrong way, not a slow one (docs/faults.md).
"""
import math
from dataclasses import dataclass, field

import numpy as np
import sim_plant
from sim_plant.devices import ADC_FULL_SCALE_CODE, G0 as G

from flexarm_protocol import params as prm
from flexarm.design import edge
from flexarm.design.ctl_config import CtlConfig, JointConfig
from flexarm_protocol.cli import UsageError
from flexarm_protocol.generated import BLOCKS, TICK_HZ

PLANTS = ("one_link", "two_link", "nbs_link")
CONTROLLERS = ("pd", "pd_ff", "feedback", "shaped", "composite", "inversion_ol", "inversion_cl", "coarse_fine")
PROFILES = ("step", "cycloid", "pulse", "quintic")

# Hillsley-Yurkovich section 5.1/5.2: gains in the paper's units and its encoders.
HY_KP_V_PER_COUNT = (0.0025, 0.01)
HY_KA_V_PER_V = (-0.04, -0.1)
HY_CPR = (7200, 2000)
HY_MODES = ((1.07, 0.11), (2.33, 0.065))     # section 5.2 shaper design
HY_FILTER = (8, 7.0)                         # 8th-order Butterworth, 7 Hz
HY_SLEW_MS = 500                             # duration of the velocity pulse (see docs/experiments.md, "Calibration")

# sim_plant's accelerometers read + along +theta (tip accelerating with the joint); the
# paper's negative Ka damp the mode with its sensors, so their axis is the opposite one:
# the SI gain is -Ka (checked: the paper's sign applied literally lowers the damping).
HY_ACCEL_SIGN = -1.0
AMP_FULL_SCALE_V = 10.0   # velocity amplifier: +-10 V input = +-no-load speed

# De Luca-Siciliano section 5.
DLS_KP, DLS_KV = 2500.0, 100.0
DLS_T_MS = 2000
DLS_VEL_FILTER_HZ = 200.0   # the joint-rate estimate of the one-link scenarios (ctl.vel_filter_hz)

# Refuse link points with Gamma(eta) <= 0.01 (Gamma(0) = 1): close enough to eta* that a
# 1 % model error could put the zero dynamics on the unstable side. Gamma(0.9 ft) = 0.019
# on the emulated arm (eta* = 0.927 ft; paper 0.934 ft), Gamma(2 ft) = -0.335.
GAMMA_MARGIN = 0.01

# Plausibility limits (plausibility_params): margins over the physical bound.
ENC_STEP_MARGIN = 4.0     # a link can back-drive its joint past the motor's no-load speed

DEFAULT_DURATION_S = {"one_link": 4.0, "two_link": 5.0, "nbs_link": 8.0}
EXTRA_CTL_KEYS = ("ctl.eta", "ctl.gamma_margin", "ctl.shaper_per_joint", "ctl.inv_form", "ctl.inv_zeta", "ctl.rate",
                  "ctl.shaper_schedule")
INV_FORMS = ("paper", "sampled")
RATES = ("estimate", "tacho")
SHAPER_ALL_MODES = 7      # shaper.modes: every configured mode, convolved (section 5.2)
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
    move_tick: int = 2            # tick the moves start (step 0 IDLE, mode from step 1)
    eta_m: float = 0.0            # output point (one_link)
    use_modal_state: bool = False  # inversion_cl: modal state from the plant (section 5)
    use_tacho: bool = False       # joint rate from the tachometer (SENSOR_AUX, node.aux_enable)
    engine: str = "node"          # node: node_step (firmware app + core); core: ctl_step only
    meta: dict = field(default_factory=dict)

    @property
    def ticks(self):
        return int(round(self.duration_s * TICK_HZ))

    def make_plant(self):
        return sim_plant.make_plant(self.plant, **self.plant_config)

    def describe(self):
        return {"plant": self.plant, "controller": self.controller, "move_deg": list(self.move_deg),
                "duration_s": self.duration_s, "set": dict(self.overrides)}

    def node_configuration(self):
        """The node's configuration for this scenario, in the order it is written, the same
        for the SIL node engine (flexarm.sil.runner.NodeRun) and over CAN (flexarm.hil.plan):
        every joint IDLE first (idle-only parameters need it), then the coarse/fine design
        block's words (PARAM_REQ set at the ids of params.toml [block.cf_design],
        flexarm_protocol.generated.BLOCKS; before cf.enable, which checks them), then the
        parameters by name in node_params' order (cf.enable after ctl.period_ticks and the
        block) except the modes: ctl.mode.* are the start (self.modes), set by the caller.
        Steps: ("mode", joint, "idle"), ("word", param_id, raw), ("param", name, SI value)."""
        steps = [("mode", j, "idle") for j in range(len(self.modes))]
        words = getattr(self, "cf_words", None) or ()
        if words:
            block = BLOCKS["cf_design"]
            if len(words) != block["words"]:
                raise ValueError(f"coarse/fine design block: {len(words)} words, the node's has {block['words']}")
            steps += [("word", block["base"] + i, int(w)) for i, w in enumerate(words)]
        steps += [("param", name, value) for name, value in self.node_params.items()
                  if not name.startswith("ctl.mode.")]
        return steps


def parse_sets(items, option="--set"):
    """["k=v", ...] -> dict (one-line UsageError on a bad item, naming `option`)."""
    out = {}
    for item in items or ():
        if "=" not in item:
            raise UsageError(f"{option} {item!r}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        k, v = k.strip(), v.strip()
        if not k or not v:
            raise UsageError(f"{option} {item!r}: expected KEY=VALUE")
        out[k] = v
    return out


def split_sets(items):
    """["k=v", ...] (parse_sets) -> (plant config items ["NAME=VALUE"] of the plant.NAME
    keys, {key: value} of the node's ctl.* / group.name keys); UsageError otherwise."""
    plant, ctl = [], {}
    for key, value in parse_sets(items).items():
        if key.startswith("plant."):
            plant.append(f"{key[len('plant.'):]}={value}")
        elif key.startswith("ctl.") or "." in key:
            ctl[key] = value
        else:
            raise UsageError(f"--set {key}={value}: KEY must start with plant. or ctl.")
    return plant, ctl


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
    """User key -> parameter table name(s) (ctl.kp -> ctl.kp.j1..; shaper.* as is)."""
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
    if (plant == "nbs_link") != (controller == "coarse_fine"):
        raise UsageError(f"--controller {controller}: the NBS link runs coarse_fine, and coarse_fine is for nbs_link")
    if plant == "nbs_link":
        from flexarm.experiments.nbs_scenario import make_nbs_scenario
        return make_nbs_scenario(move, duration_s, sets)
    if move is None:
        raise UsageError(f"--move DEG[,DEG] is required for the {plant} plant")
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
        elif key in EXTRA_CTL_KEYS or any(key.startswith(k + ".j") for k in EXTRA_CTL_KEYS):
            extra[key] = value
        elif key.startswith(("ctl.", "shaper.", "filter.")):
            for n in _table_key(key):
                table[n] = _quantised(n, value)
        else:
            raise UsageError(f"--set {key}: keys start with plant. or ctl.")
    if controller in ("inversion_ol", "inversion_cl") and plant != "one_link":
        raise UsageError(f"--controller {controller}: the inversion law is for the one_link plant")
    if controller in ("feedback", "shaped", "composite") and plant != "two_link":
        raise UsageError(f"--controller {controller}: the Hillsley-Yurkovich laws are set up for two_link")
    if controller == "inversion_cl":   # section 5: the closed loop on the measured modal state
        plant_cfg.setdefault("modal_sensor", "1")
    if plant == "one_link" and _rate_choice(controller, extra) == "tacho":
        plant_cfg.setdefault("aux_frames", "1")   # the plant node sends SENSOR_AUX (tachometer)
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


def _choice(extra, name, choices, default):
    v = extra.get(name, default)
    if v not in choices:
        raise UsageError(f"--set {name}={v}: must be one of {', '.join(choices)}")
    return v


def _inv_form(controller, extra):
    form = _choice(extra, "ctl.inv_form", INV_FORMS, "paper")
    if form != "paper" and controller != "inversion_cl":
        raise UsageError(f"--set ctl.inv_form={form}: a form of the closed-loop inversion (--controller inversion_cl)")
    return form


def _rate_choice(controller, extra):
    return _choice(extra, "ctl.rate", RATES, "tacho" if _inv_form(controller, extra) == "sampled" else "estimate")


def _extra(extra, name, j, default, conv=float):
    for key in (f"{name}.j{j + 1}", name):
        if key in extra:
            try:
                return conv(extra[key])
            except ValueError:
                raise UsageError(f"--set {key}={extra[key]}: bad value") from None
    return default


def _put(params, table, name, value):
    """params[name] = the user's table value if given, else `value` quantised by the table."""
    params[name] = table[name] if name in table else _quantised(name, value)


def edge_params(plant, table):
    """Node parameters of the device edge (conversions, amplifier), from the plant's devices
    (flexarm.design.edge)."""
    out = {}
    for name, v in edge.node_values(plant).items():
        _put(out, table, name, v)
    return out


def _no_load_speed(plant, j):
    c = plant.config
    return c["no_load_speed"] if plant.name == "one_link" else c[f"no_load_speed_{j + 1}"]


def plausibility_params(plant, params, table, move_deg):
    """sup.* plausibility limits consistent with the plant's devices and the scenario's
    calibration (module docstring), as node parameters by name."""
    out = {}
    steps = [_no_load_speed(plant, j) * plant.dt * edge.encoder_cpr(plant, j) / (2 * math.pi)
             for j in range(plant.joint_count)]
    _put(out, table, "sup.enc_step_max", int(math.ceil(ENC_STEP_MARGIN * max(steps))))
    rails = [min(ADC_FULL_SCALE_CODE, int(round(a.v_limit * a.counts_per_v))) for a in plant.accels]
    _put(out, table, "sup.acc_rail", min(rails))
    default_max = prm.lookup("sup.follow_max").default
    follow_max = default_max
    for j in range(plant.joint_count):
        if params[f"ctl.profile.j{j + 1}"] == "step":   # the whole move is following error at once
            follow_max = max(follow_max, abs(math.radians(move_deg[j])) + default_max)
    _put(out, table, "sup.follow_max", min(follow_max, prm.lookup("sup.follow_max").max))
    return out


def _profile(extra, table, j, default):
    p = table.get(f"ctl.profile.j{j + 1}", default)
    if p not in PROFILES:
        raise UsageError(f"--set ctl.profile={p}: must be one of {', '.join(PROFILES)}")
    return p


def _joint_params(params, table, j, controller, shaper_modes=SHAPER_ALL_MODES, **vals):
    """The per-joint controller parameters of the table (names as protocol/params.toml)."""
    for key, v in vals.items():
        _put(params, table, f"ctl.{key}.j{j + 1}", v)
    _put(params, table, f"shaper.modes.j{j + 1}", shaper_modes)
    params[f"ctl.mode.j{j + 1}"] = controller


def _user_table_rest(params, table):
    """The user's table values that no scenario default names (e.g. ctl.pos_max), so that
    no --set is dropped; written after the scenario's own values."""
    for name, value in table.items():
        params.setdefault(name, value)


def joint_config(params, j):
    """JointConfig of joint j from the node's parameters, as firmware/app/node_ctl.c maps
    them onto ctl_params_t (nctl_build): accfb always on; the shaper convolves the modes
    with shaper.fi_hz > 0 that shaper.modes.jN selects, and is on when shaper.f1_hz > 0
    and it has a mode."""
    g = lambda name: params[f"{name}.j{j + 1}"]  # noqa: E731
    mask = int(g("shaper.modes"))
    modes = [(params[f"shaper.f{i}_hz"], params[f"shaper.z{i}"]) for i in (1, 2, 3)
             if params[f"shaper.f{i}_hz"] > 0 and (mask >> (i - 1)) & 1]
    slew = None
    if params["shaper.f1_hz"] > 0 and modes:
        slew = {"type": params["shaper.type"], "n_impulses": int(params["shaper.impulses"]), "modes": modes}
    return JointConfig(amp=g("amp.type"), out_limit=g("ctl.out_limit"), rate_limit=g("ctl.rate_limit"),
                       bumpless_ticks=int(g("ctl.bumpless_ms")), vel_filter_hz=g("ctl.vel_filter_hz"),
                       kp=g("ctl.kp"), kv=g("ctl.kv"), kff_v=g("ctl.kff_v"), kff_a=g("ctl.kff_a"),
                       fb={"kp": g("ctl.fb_kp"), "ka": g("ctl.ka"), "filter_order": int(params["filter.order"]),
                           "cutoff_hz": params["filter.cutoff_hz"]},
                       slew=slew)


def _global_params(params, table, shaper_modes, impulses, filt):
    f = list(shaper_modes) + [(0.0, 0.02)] * (3 - len(shaper_modes))
    for i, (fr, z) in enumerate(f[:3], start=1):
        _put(params, table, f"shaper.f{i}_hz", fr)
        _put(params, table, f"shaper.z{i}", z)
    _put(params, table, "shaper.type", "nimpulse")
    _put(params, table, "shaper.impulses", impulses)
    _put(params, table, "filter.order", filt[0])
    _put(params, table, "filter.cutoff_hz", filt[1])


def _moves(params, start, move_deg):
    return [Move(j, start[j], start[j] + math.radians(move_deg[j]), int(params[f"ctl.move_ms.j{j + 1}"]),
                 params[f"ctl.profile.j{j + 1}"]) for j in range(len(start))]


def _two_link(plant, controller, move_deg, table, extra):
    kp_si, ka_si = hy_gains_si(plant)
    params = edge_params(plant, table)
    _global_params(params, table, HY_MODES, 2, HY_FILTER)
    profile = {"feedback": "step"}.get(controller, "pulse")
    # section 4.2's independent shapers: joint j shaped for mode j+1 only
    per_joint = _extra(extra, "ctl.shaper_per_joint", 0, 0, int) == 1
    for j in range(2):
        _joint_params(params, table, j, controller, shaper_modes=(1 << j) if per_joint else SHAPER_ALL_MODES,
                      kp=kp_si[j], kv=0.0, kff_v=1.0, kff_a=0.0, fb_kp=kp_si[j],
                      ka=ka_si[j], out_limit=plant.config[f"no_load_speed_{j + 1}"], rate_limit=0.0,
                      bumpless_ms=0, vel_filter_hz=50.0, move_ms=HY_SLEW_MS, profile=profile)
    params.update(plausibility_params(plant, params, table, move_deg))
    sched = _extra(extra, "ctl.shaper_schedule", 0, "off", str)
    if sched not in ("auto", "off"):
        raise UsageError(f"--set ctl.shaper_schedule={sched}: must be auto or off")
    if sched == "auto":
        from flexarm.design import schedule
        for name, value in schedule.table_params(schedule.plant_table("two_link", plant.config)).items():
            _put(params, table, name, value)
    _user_table_rest(params, table)
    if "shaper.schedule.points" in params:     # the table is checked as a whole when points is written
        params["shaper.schedule.points"] = params.pop("shaper.schedule.points")
    joints = [joint_config(params, j) for j in range(2)]
    start = (math.radians(float(plant.config["theta1_deg"])), math.radians(float(plant.config["theta2_deg"])))
    if plant.config["q0"]:
        start = tuple(plant.config["q0"][:2])
    moves = _moves(params, start, move_deg)
    sc = Scenario("two_link", controller, move_deg, 0.0, {}, {}, params, CtlConfig(joints), [controller] * 2, moves)
    sc.meta = {"start_rad": list(start), "target_rad": [m.target_rad for m in moves],
               "kp_si": kp_si, "ka_si": ka_si, "lengths": [plant.config["length_1"], plant.config["length_2"]]}
    return sc


def inversion_model(nominal, eta_m, kp=DLS_KP, kv=DLS_KV, margin=None):
    """flexarm.twins.inversion.InversionModel of the nominal one-link plant (section 2)."""
    from flexarm.twins.inversion import InversionModel
    margin = GAMMA_MARGIN if margin is None else margin
    pm = nominal.paper_model()
    L, ml, jl = pm["length"], pm["payload_mass"], pm["payload_inertia"]
    sigma = [b - ml * L * pe - jl * dpe for b, pe, dpe in zip(pm["b12"], pm["phi_e"], pm["dphi_e"])]
    phi_eta = [float(v) for v in np.ravel(pm["mode_shape"](np.array([eta_m])))] if eta_m > 0 else []
    return InversionModel(b11_0=pm["b11_0"], m_link=pm["link_mass"], m_load=ml, j_load=jl, length=L,
                          phi_e=pm["phi_e"], dphi_e=pm["dphi_e"], sigma=sigma, k=pm["k"], f=pm["f"],
                          use_damping=False, eta=eta_m, phi_eta=phi_eta, gamma_margin=margin, kp=kp, kv=kv)


def _one_link(plant, nominal, controller, move_deg, table, extra):
    params = edge_params(plant, table)
    if plant.amplifier_modes[0] != "torque":
        raise UsageError("one_link scenarios need plant.amplifier=torque (section 5: torque input)")
    b11 = nominal.paper_model()["b11_0"]
    _global_params(params, table, [], 2, HY_FILTER)
    _joint_params(params, table, 0, controller, kp=DLS_KP * b11, kv=DLS_KV * b11, kff_v=0.0,
                  kff_a=b11 if controller == "pd_ff" else 0.0, fb_kp=0.0, ka=0.0,
                  out_limit=min(plant.config["torque_limit"], 127.0), rate_limit=0.0, bumpless_ms=0, vel_filter_hz=DLS_VEL_FILTER_HZ,
                  move_ms=DLS_T_MS, profile="cycloid")
    params.update(plausibility_params(plant, params, table, move_deg))
    eta = _extra(extra, "ctl.eta", 0, 0.0)
    if not 0 <= eta <= plant.length:
        raise UsageError(f"--set ctl.eta={eta}: the output point must be in [0, L = {plant.length:.4f} m]")
    inv = None
    form = _inv_form(controller, extra)
    if controller in ("inversion_ol", "inversion_cl"):
        inv = inversion_model(nominal, eta, margin=_extra(extra, "ctl.gamma_margin", 0, GAMMA_MARGIN))
        if form == "sampled":
            from flexarm.design.inversion_sampled import sampled_model
            zeta = _extra(extra, "ctl.inv_zeta", 0, 0.0)
            if not 0.0 <= zeta < 1.0:
                raise UsageError(f"--set ctl.inv_zeta={zeta}: must be in [0, 1)")
            try:   # for the node's tick, the nominal arm and its current loop
                inv = sampled_model(inv, nominal.dt, nominal.config["torque_bandwidth_hz"], zeta_zd=zeta)
            except ValueError as e:
                raise UsageError(f"--set ctl.inv_form=sampled: {e}") from None
    elif eta != 0:
        raise UsageError("--set ctl.eta: the output point is used by the inversion controllers only")
    start = math.radians(float(plant.config["theta1_deg"]))
    if plant.config["q0"]:
        start = plant.config["q0"][0]
    moves = _moves(params, [start], move_deg)
    # the plant node's SENSOR_MODAL frames (plant.modal_sensor, set for inversion_cl) feed INV_CL
    modal = bool(plant.config["modal_sensor"])
    params["node.modal_enable"] = modal
    tacho = _rate_choice(controller, extra) == "tacho"
    if tacho:   # the joint rate from the tachometer: volts per rad/s into the +-10 V ADC
        _put(params, table, "node.aux_enable", True)
        _put(params, table, "conv.tach_per_count.j1", 10.0 / 32767.0 / plant.config["tacho_v_per_rad_s"])
    _user_table_rest(params, table)
    if inv is not None:
        _inversion_table(params, inv)
    sc = Scenario("one_link", controller, move_deg, 0.0, {}, {}, params, CtlConfig([joint_config(params, 0)], inv),
                  [controller], moves)
    sc.eta_m = eta
    sc.use_modal_state = modal
    sc.use_tacho = tacho
    pm = nominal.paper_model()
    sc.meta = {"start_rad": [start], "target_rad": [moves[0].target_rad], "length": pm["length"], "eta_m": eta,
               "b11_0": b11, "gamma_zero_m": nominal.gamma_zero(), "inv_form": form,
               "rate": "tacho" if tacho else "estimate"}
    return sc


def _inversion_table(params, inv):
    """The inversion model, output point eta and its PD gains as the node's inv.* parameters
    (protocol/params.toml; raw values as ctl_configure gets them in the core engine), then
    inv.enable = 1 last: enabling makes the node check the model, Gamma(eta) included."""
    from flexarm.design.node_params import inversion_params
    for name, raw in inversion_params(inv).items():
        params[name] = prm.lookup(name).from_raw(raw)
    params["inv.enable"] = True


def _check_ctl(sc):
    """Configure the C controller once: refusals become one-line usage errors."""
    from flexarm.binding.ctl import Controller
    from flexarm.design.ctl_config import MODE_ID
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
