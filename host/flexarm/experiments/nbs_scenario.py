"""flexarm.experiments.nbs_scenario: the NBS link (sim_plant nbs_link) under the coarse/fine
control of Lee et al. (firmware/core/cfine.h), as a flexarm.experiments.scenario.Scenario.

`flexarm sim --plant nbs_link --controller coarse_fine [--duration S] [--set KEY=VALUE ...]`:
  plant.case=figN     the paper's arm and control parameters of Fig. N (6..10; sim_plant.nbs_cases);
                      without it the plant's defaults (the Fig. 7 arm) and the common
                      parameters (g), (h)
  plant.KEY=V         any nbs_link key (target_theta_deg, length_m, damping, ...)
  ctl.period_ticks=N  the transmission time Delta t = N ms (eqs. 84-87), 1..20
  ctl.n_hat=N         observer elements (below the plant's n), ctl.cf_c/cf_d[.jN] (eqs. 68-69),
                      ctl.cf_lambda0, cf_gamma0, cf_xi, cf_zeta (eqs. 73-76), ctl.cf_switch_deg[.jN]
                      (eq. 70), ctl.cf_reading=literal|per_mode (eq. 75, flexarm.design.nbs),
                      ctl.cf_coarse=nhat|linear (eq. 67 with N-hat, the default, or without it)
The target is the plant's (plant.target_*); there is no --move.

Calibration of the emulated bench (documented choices, not in the paper):
  * Drives: the paper's controls are the joint accelerations without limit. The scenario
    spans the velocity loops' +-10 V over +-20 rad/s (plant.velocity_per_volt = 2): the fine
    law's first corrections after the switch ask for up to ~8 rad/s on the Fig. 7 arm, which
    the plant's default +-2 rad/s would clip (the paper's ideal has no such limit).
  * Tracker: plant.tracker_period_ticks = ctl.period_ticks, so that each update has a fresh
    reading (the bench's 100 Hz tracker matches Delta t = 10 ms; faster ones are over the CAN
    budget, docs/plant-nbs.md); its one-tick latency and 0.1 mm noise are the plant's.
  * Noise off by default (plant.noise=1 turns the plant's sensor noise on).
  * Tip accelerometers off (plant.accelerometers=0): the paper's controller uses the joint
    angles and the tracker only, and the +-5 g sensors clip in the fine stage's first
    corrections, which the node's supervisor would latch as an accelerometer fault.
  * A run stops once the tip deflection passes 2 beam lengths (meta diverged_at_s): the
    linear beam means nothing there and the integration would overflow.
"""
import math

from sim_plant import nbs_cases, nbs_link

from flexarm.design import nbs as nbs_design
from flexarm.design.ctl_config import CtlConfig, JointConfig
from flexarm.experiments import scenario as base
from flexarm_protocol.cli import UsageError

DRIVE_RAD_S_PER_V = 2.0
DIVERGE_LENGTHS = 2.0     # a run stops when the tip deflection passes twice the beam length (diverged)
EXTRA_KEYS = ("ctl.cf_reading", "ctl.cf_coarse")
RUNTIME_PLANT_KEYS = ("noise", "seed", "tracker_noise_m", "tracker_period_ticks", "tracker_latency_ticks",
                      "velocity_per_volt", "drive_bandwidth_hz", "substeps", "accel_noise_density")


def control_defaults(case):
    """The paper's control parameters of a case (nbs_cases) as parameter-table values."""
    c = nbs_cases.CASES[case]["control"] if case else nbs_cases.COMMON_CONTROL
    return {"ctl.cf_c.j1": c["c1"], "ctl.cf_c.j2": c["c2"], "ctl.cf_d.j1": c["d1"], "ctl.cf_d.j2": c["d2"],
            "ctl.cf_lambda0": c["lambda0"], "ctl.cf_gamma0": c["gamma0"], "ctl.cf_xi": c["xi"],
            "ctl.cf_zeta": c["zeta"], "ctl.cf_switch_deg.j1": c["switch_theta_deg"],
            "ctl.cf_switch_deg.j2": c["switch_phi_deg"], "ctl.n_hat": c["observer_elements"],
            "ctl.period_ticks": 1}


def edge_params(plant, table):
    """The node's device edge for the NBS bench (encoders, accelerometers, velocity drives)."""
    c = plant.config
    out = {}
    base._put(out, table, "node.joints", 2)
    for j in range(2):
        vals = {"amp.type": "velocity", "conv.enc_rad_per_count": 2 * math.pi / c["encoder_cpr"],
                "conv.acc_per_count": base.G * 5.0 / (c["accel_sensitivity"] * 32767.0),
                "amp.dac_per_unit": 3276.7 / c["velocity_per_volt"]}
        for name, v in vals.items():
            base._put(out, table, f"{name}.j{j + 1}", v)
    return out


def make_nbs_scenario(move, duration_s, sets):
    if move is not None:
        raise UsageError("--move: the NBS link's target is plant.target_theta_deg, plant.target_phi_deg, "
                         "plant.target_r_m (or plant.case=figN)")
    if duration_s is None:
        duration_s = base.DEFAULT_DURATION_S["nbs_link"]
    if not (0.01 <= float(duration_s) <= 600):
        raise UsageError(f"--duration {duration_s}: must be in [0.01, 600] s")
    sets = dict(sets or {})
    case = sets.get("plant.case")
    if case is not None and case not in nbs_cases.CASES:
        raise UsageError(f"--set plant.case={case}: must be one of {', '.join(nbs_cases.CASES)}")
    plant_cfg = {"noise": False, "velocity_per_volt": DRIVE_RAD_S_PER_V, "accelerometers": False}
    if case:
        plant_cfg.update(nbs_cases.case_config(case))
    table, extra = {}, {}
    for key, value in sets.items():
        if key == "plant.case":
            continue
        if key.startswith("plant."):
            plant_cfg[key[6:]] = value
        elif key in EXTRA_KEYS:
            extra[key] = value
        elif key.startswith("ctl."):
            for n in base._table_key(key):
                table[n] = base._quantised(n, value)
        else:
            raise UsageError(f"--set {key}: keys start with plant. or ctl.")
    params = {}
    for name, v in control_defaults(case).items():
        base._put(params, table, name, v)
    period = int(params["ctl.period_ticks"])
    plant_cfg.setdefault("tracker_period_ticks", period)
    real = base._plant_defaults("nbs_link", plant_cfg)
    reading = extra.get("ctl.cf_reading", "literal")
    if reading not in nbs_design.READINGS:
        raise UsageError(f"--set ctl.cf_reading={reading}: must be one of {', '.join(nbs_design.READINGS)}")
    coarse = extra.get("ctl.cf_coarse", "nhat")
    if coarse not in nbs_design.COARSE:
        raise UsageError(f"--set ctl.cf_coarse={coarse}: must be one of {', '.join(nbs_design.COARSE)}")
    model_cfg = {k: v for k, v in real.config.items() if k not in RUNTIME_PLANT_KEYS}
    n_hat = int(params["ctl.n_hat"])
    if n_hat >= real.n:
        raise UsageError(f"ctl.n_hat={n_hat}: the observer must have fewer elements than the plant's n = {real.n}")
    lm = nbs_link.linear_model(**dict(model_cfg, elements=n_hat))
    try:
        cf = nbs_design.design(lm, c=(params["ctl.cf_c.j1"], params["ctl.cf_c.j2"]),
                               d=(params["ctl.cf_d.j1"], params["ctl.cf_d.j2"]), lambda0=params["ctl.cf_lambda0"],
                               gamma0=params["ctl.cf_gamma0"], xi=params["ctl.cf_xi"], zeta=params["ctl.cf_zeta"],
                               switch_deg=(params["ctl.cf_switch_deg.j1"], params["ctl.cf_switch_deg.j2"]),
                               period_ticks=period, dt=real.dt, reading=reading, plant_elements=real.n,
                               coarse=coarse)
    except ValueError as e:
        raise UsageError(str(e).splitlines()[0]) from None
    params.update(edge_params(real, table))
    # encoder plausibility: 4x the drives' full-scale rate per tick (2^20 counts/rev at 20 rad/s: 13351)
    base._put(params, table, "sup.enc_step_max",
              int(math.ceil(4 * 10.0 * real.config["velocity_per_volt"] * real.dt * real.config["encoder_cpr"]
                            / (2 * math.pi))))
    params["node.tracker_enable"] = True
    base._user_table_rest(params, table)
    params["cf.enable"] = True            # after the design block (Scenario.cf_words) and ctl.period_ticks
    for j in (1, 2):
        params[f"ctl.mode.j{j}"] = "coarse_fine"
    out_limit = 10.0 * real.config["velocity_per_volt"]
    joints = [JointConfig(amp="velocity", out_limit=out_limit, vel_filter_hz=50.0) for _ in range(2)]
    pose = real.static_pose()
    sc = base.Scenario("nbs_link", "coarse_fine", (), float(duration_s), sets, plant_cfg, params,
                       CtlConfig(joints, cf=cf), ["coarse_fine", "coarse_fine"], [], engine="core")
    sc.cf_words = cf.words()              # the node's design block (params.toml block.cf_design)
    c = real.config
    sc.meta = {"case": case, "start_rad": [math.radians(c["theta0_deg"]), math.radians(c["phi0_deg"])],
               "target_rad": [pose["theta_f_deg"] * math.pi / 180, pose["phi_f_deg"] * math.pi / 180],
               "target_tip_deg": [c["target_theta_deg"], c["target_phi_deg"]],
               "target_xyz_m": pose["target_xyz_m"], "theta_f_deg": pose["theta_f_deg"],
               "phi_f_deg": pose["phi_f_deg"], "period_ticks": period, "n_hat": n_hat, "elements": real.n,
               "reading": reading, "coarse": coarse, "paper": dict(nbs_cases.CASES[case]["paper"]) if case else {},
               "diverge_m": DIVERGE_LENGTHS * c["length_m"]}
    _check(sc)
    return sc


def _check(sc):
    """Configure the C controller once: a refusal is one line naming the reason."""
    from flexarm.binding.ctl import Controller
    ctl = Controller()
    rc = ctl.configure(sc.ctl_config, check=False)
    reasons = {-9: "the fine observer's integer error dynamics do not decay (cfine.h stability check)",
               -2: "a parameter is outside the firmware's range (n-hat 1..4, Delta t 1..20 ticks, Q formats, "
                   "matrix entries below 2^28)",
               -4: "coarse/fine needs two joints with velocity amplifiers"}
    if rc != 0:
        raise UsageError(f"controller configuration refused by the firmware: {reasons.get(rc, f'ctl_configure {rc}')}")
    for j in range(2):
        if ctl.set_mode(j, "coarse_fine", 0, check=False) != 0:
            raise UsageError(f"coarse_fine refused for joint {j + 1}")

