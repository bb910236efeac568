"""Recorded inputs of the target replay scenarios (tests/target/harness/replay.h).

Each function returns (scenario_id, config_words, rows): rows is a list of per-tick
input word lists. write_input() stores them in the replay input format. The sensor
trajectories come from closed-loop runs of the double-precision models (the C core
is not involved in producing them), quantised to the firmware's Q formats.
"""
import math
import random
import struct
from pathlib import Path

import numpy as np

from flexarm.design import edge
from flexarm_protocol.generated import TICK_HZ, TICK_S
from sim_plant.devices import G0 as G

REPO = Path(__file__).resolve().parents[2]
IN_MAGIC = 0x49525846
OUT_MAGIC = 0x4F525846


def q(v, frac):
    """float -> int32 in Q(frac), rounded and saturated (the C side's convention)."""
    return int(np.clip(round(float(v) * (1 << frac)), -(1 << 31), (1 << 31) - 1))


def write_input(path, scenario, cfg, rows):
    n_in = len(rows[0])
    words = [IN_MAGIC, 1, scenario, len(rows), n_in, len(cfg)] + list(cfg)
    for r in rows:
        assert len(r) == n_in
        words.extend(r)
    signed = [w - (1 << 32) if w >= (1 << 31) else w for w in words]
    Path(path).write_bytes(struct.pack(f"<{len(signed)}i", *signed))


def read_output(path):
    """(scenario, ticks, n_out, numpy int32 array ticks x n_out)."""
    data = Path(path).read_bytes()
    magic, scenario, ticks, n_out = struct.unpack_from("<IIII", data)
    if magic != OUT_MAGIC:
        raise ValueError(f"{path}: not a replay output")
    arr = np.frombuffer(data, dtype="<i4", offset=16)
    return scenario, ticks, n_out, arr.reshape(ticks, n_out)


# -- scenario 1: fx primitives on random operands --------------------------------------
def fx_inputs(ticks=2000, seed=7):
    rng = random.Random(seed)
    special = [0, 1, -1, -(1 << 31), (1 << 31) - 1, 1 << 27, -(1 << 27), 3 << 24]
    rows = []
    for _ in range(ticks):
        row = []
        for _ in range(4):
            if rng.random() < 0.15:
                row.append(rng.choice(special))
            else:
                row.append(rng.getrandbits(32) - (1 << 31) >> rng.randrange(0, 24))
        rows.append(row)
    return 1, [], rows


# -- scenario 2: signal core of the two-link composite move (Hillsley-Yurkovich) ----------
TWO_LINK_MODES = ((1.07, 0.11), (2.33, 0.065))     # sec. 5.2, Table 1 configuration
TWO_LINK_MOVES = ((100, 1000, math.radians(45)), (300, 800, -math.radians(30)))  # start, ticks, D


def two_link_signal_inputs(ticks=3000, shaper_type=0, n_impulses=3):
    """Tip accelerations of the two-link plant (sim_plant, noise on) during the shaped
    slew of both joints: the velocity pulses shaped in double precision (flexarm.twins.signal)
    drive the velocity-loop amplifiers; the accelerometer ADC counts are converted to
    m/s^2 Q24 as the node's edge conversion does (+-32767 counts = +-5 g)."""
    import sim_plant
    from flexarm.twins import signal as ref_signal

    plant = sim_plant.make_plant("two_link")
    times, amps = ref_signal.shaper(TWO_LINK_MODES, n_impulses)
    delays = [int(round(t * TICK_HZ)) for t in times]
    vel = np.zeros((2, ticks))
    for j, (k0, n, dist) in enumerate(TWO_LINK_MOVES):
        vel[j, k0:k0 + n] = dist / (n * TICK_S)
    shaped = np.array([ref_signal.shaped_reference(delays, amps, v) for v in vel])
    v_per_volt = [plant.config["velocity_per_volt_1"], plant.config["velocity_per_volt_2"]]
    acc_per_count = edge.mps2_per_count(plant.config["accel_sensitivity"])
    rows = []
    readings = plant.sample()
    for k in range(ticks):
        rows.append([q(c * acc_per_count, 24) for c in readings.accel])
        codes = [edge.dac_code(shaped[j, k], v_per_volt[j]) for j in range(2)]
        readings = plant.advance(codes)
    cfg = [shaper_type, n_impulses, len(TWO_LINK_MODES)]
    for f, z in TWO_LINK_MODES:
        cfg += [q(f, 16), q(z, 30)]
    cfg += [8, q(7.0, 16)]                             # 8th-order Butterworth, 7 Hz
    for k0, n, dist in TWO_LINK_MOVES:
        cfg += [k0, n, q(dist, 27)]
    return 2, cfg, rows


# -- scenario 3: one-link inversion on a closed-loop run (De Luca-Siciliano sec. 5) --------
def one_link_inversion_inputs(ticks=2500, scenario=3):
    from ctl_fixtures import cycloid, paper_like_model, simulate
    from flexarm.twins.inversion import InversionLaw

    model = paper_like_model().quantized()
    law = InversionLaw(model)
    m = model.m

    def controller(k, x):
        yd, yd_d, yd_dd = cycloid(k * TICK_S)
        return law.cl(yd, yd_d, yd_dd, x[0], x[m + 1], x[1:m + 1], x[m + 2:])

    xs, _ = simulate(law, controller, ticks)
    raw = model.raw()
    cfg = [raw["n_modes"], raw["b11_0"], raw["m_link"], raw["m_load"], raw["j_load"], raw["length"]]
    for name in ("phi_e", "dphi_e", "sigma", "k", "f"):
        cfg += raw[name]
    cfg += [1 if raw["use_damping"] else 0, raw["eta"]] + raw["phi_eta"]
    cfg += [raw["gamma_margin"], raw["kp"], raw["kv"]]
    rows = []
    for k, x in enumerate(xs):
        yd, yd_d, yd_dd = cycloid(k * TICK_S)
        delta = list(x[1:m + 1]) + [0.0] * (4 - m)
        delta_dot = list(x[m + 2:]) + [0.0] * (4 - m)
        rows.append([q(yd, 27), q(yd_d, 24), q(yd_dd, 20), q(x[0], 27), q(x[m + 1], 24)]
                    + [q(v, 27) for v in delta] + [q(v, 24) for v in delta_dot])
    return scenario, cfg, rows


# -- scenarios 5 and 6: the whole node on raw sensor values ------------------------------
def _node_run(scenario, plant_name, settings, requests, ticks):
    """Closed loop: the host build of the node (flexarm.binding.node, ctypes) against the plant
    (sim_plant); records the raw sensor values the node saw each tick and the requests, as
    words. settings: (name, SI value) applied at tick 0; requests: (tick, kind, a, b, c)."""
    import sim_plant
    from flexarm_protocol import params as prm
    from flexarm.binding.node import SilNode

    plant = sim_plant.make_plant(plant_name, noise=True)
    node = SilNode(node_id=1)
    reqs = []
    for name, value in settings:
        p = prm.lookup(name)
        reqs.append((0, 1, p.id, p.wire(p.to_raw(value)), 0))
    reqs += list(requests)
    n = plant.joint_count
    rows, sil_dac = [], []
    readings = plant.sample()
    i = 0
    for k in range(ticks):
        while i < len(reqs) and reqs[i][0] == k:
            _, kind, a, b, c = reqs[i]
            if kind == 1:
                node.param_op("set", a, b)
            elif kind == 2:
                from flexarm.binding.node import lib
                lib().node_move(node._p, a, b, c & 0xFFFF, c >> 16)
            elif kind == 3:
                node.set_mode(a, b)
            i += 1
        pad = lambda v: list(v) + [0] * (3 - len(v))   # noqa: E731
        enc, acc = pad(readings.encoder), pad(readings.accel)
        tach, strain = pad(readings.tacho), pad(readings.strain)
        valid = (1 << n) - 1
        rows.append(enc + acc + tach + strain + [valid])
        dac, _ = node.step(k, enc, acc, valid=valid, tach=tach, strain=strain)
        sil_dac.append(dac)
        readings = plant.advance(dac[:n])
    cfg = [1, len(reqs)]
    for r in reqs:
        cfg += list(r)
    _node_run.last_sil_dac = sil_dac
    return scenario, cfg, rows


def two_link_node_inputs(ticks=2500):
    """Two-link arm, velocity amplifiers: composite moves of both joints."""
    from flexarm_protocol import params as prm
    composite = prm.lookup("ctl.mode.j1").choices.index("composite")
    return _node_run(5, "two_link", [("node.joints", 2)],
                     [(0, 3, NODE_ALL, composite, 0),
                      (100, 2, 0, q(math.radians(45), 27), 1200),
                      (300, 2, 1, q(-math.radians(30), 27), 1000)], ticks)


def one_link_node_inputs(ticks=2500):
    """One-link arm, torque amplifier: the section-5 move under the inversion law."""
    from flexarm_protocol import params as prm
    inv = prm.lookup("ctl.mode.j1").choices.index("inversion_cl")
    return _node_run(6, "one_link", [("node.joints", 1), ("amp.type.j1", "torque")],
                     [(0, 3, 0, inv, 0), (100, 2, 0, q(math.pi / 2, 27), 2000)], ticks)


NODE_ALL = 15


# -- scenarios 7 and 8: the controller (ctl.h) in closed loop --------------------------
class ReplayLib:
    """ctypes binding of build/target/harness/libreplay.so (the scenarios, host build)."""

    def __init__(self):
        import ctypes
        path = REPO / "build" / "target" / "harness" / "libreplay.so"
        if not path.exists():
            raise RuntimeError(f"{path} missing: run make target-harness")
        self.ct = ctypes
        self.lib = ctypes.CDLL(str(path))
        self.i32 = ctypes.POINTER(ctypes.c_int32)

    def init(self, scenario, cfg):
        arr = (self.ct.c_int32 * max(1, len(cfg)))(*cfg)
        rc = self.lib.replay_lib_init(self.ct.c_uint32(scenario), arr, self.ct.c_uint32(len(cfg)))
        if rc != 0:
            raise RuntimeError(f"scenario {scenario}: init refused the configuration ({rc})")

    def step(self, scenario, tick, words, n_out):
        inp = (self.ct.c_int32 * len(words))(*words)
        out = (self.ct.c_int32 * n_out)()
        self.lib.replay_lib_step(self.ct.c_uint32(scenario), self.ct.c_uint32(tick), inp, out)
        return list(out)


CTL_IN_MODAL = 1 << 16
CTL_MODE = {"composite": 6, "inv_cl": 9}
CTL_PROFILE = {"cycloid": 1, "vpulse": 2}


def _ctl_joint(amp, out_limit, pd_kp=0, pd_kv=0, fb=None, slew=None, mode=0, rate_limit=0,
               bumpless_ticks=20, vel_filter_hz=50.0):
    w = [amp, out_limit, rate_limit, bumpless_ticks, q(vel_filter_hz, 16), pd_kp, pd_kv, 0, 0]
    w += [1, *fb] if fb else [0, 0, 0, 0, 0]
    if slew:
        typ, n, modes = slew
        w += [1, typ, n, len(modes)]
        for f, z in list(modes) + [(0.0, 0.0)] * (2 - len(modes)):
            w += [q(f, 16), q(z, 30)]
    else:
        w += [0] * 8
    w += [mode, 0]
    assert len(w) == 24
    return w


def _inversion_words(model):
    raw = model.raw()
    w = [raw["n_modes"], raw["b11_0"], raw["m_link"], raw["m_load"], raw["j_load"], raw["length"]]
    for name in ("phi_e", "dphi_e", "sigma", "k", "f"):
        w += raw[name]
    w += [1 if raw["use_damping"] else 0, raw["eta"]] + raw["phi_eta"]
    return w + [raw["gamma_margin"], raw["kp"], raw["kv"]]


def _inversion_ctl_words(model):
    """The 48 inversion words of scenarios 8 and 10 (scen_ctl.h): scenario 3's, then the form."""
    raw = model.raw()
    return (_inversion_words(model) + [raw["form"], raw["dk_theta"]] + raw["dk_delta"] + [raw["dk_theta_dot"]]
            + raw["dk_delta_dot"] + [raw["dk_tau"], raw["amp_pole"]])


COMPOSITE_MOVE_TICK = 100   # the tick both joints' moves start in the composite/scheduled replays


def two_link_composite_inputs(ticks=3500, scheduled=False):
    """Composite control of the two-link arm (Hillsley-Yurkovich 5.2): upper arm 45 deg,
    forearm 90 deg, two-impulse shaper for 1.07 Hz / 0.11 and 2.33 Hz / 0.065, then
    eqs. 24-25 with the paper's gains (Kp1 0.0025 V/count, Ka1 -0.04 V/V, Kp2 0.01 V/count,
    Ka2 -0.1 V/V) converted to SI for the emulated encoders, accelerometers and velocity
    amplifiers. The controller (host build) runs against sim_plant; inputs are recorded."""
    import sim_plant
    plant = sim_plant.make_plant("two_link")
    c = plant.config
    cpr = [c["encoder_cpr_1"], c["encoder_cpr_2"]]
    vpv = [c["velocity_per_volt_1"], c["velocity_per_volt_2"]]
    scales = edge.DeviceScales(plant)
    gains = ((0.0025, -0.04), (0.01, -0.1))
    joints = []
    for j, (kp_v, ka_v) in enumerate(gains):
        kp = kp_v * cpr[j] / (2 * math.pi) * vpv[j]           # (rad/s)/rad
        ka = ka_v / G * vpv[j]                                   # (rad/s)/(m/s^2)
        fb = (q(kp, 16), q(ka, 20), 8, q(7.0, 16))
        joints += _ctl_joint(0, q(10.0 * vpv[j], 24), pd_kp=q(kp, 16), fb=fb,
                             slew=(0, 2, TWO_LINK_MODES), mode=CTL_MODE["composite"])
    moves = [(COMPOSITE_MOVE_TICK, 0, q(math.radians(45), 27), 1000, CTL_PROFILE["vpulse"]),
             (COMPOSITE_MOVE_TICK, 1, q(math.radians(90), 27), 1000, CTL_PROFILE["vpulse"])]
    cfg = [2, 0] + joints + [0] * 48 + [len(moves)]   # no inversion: its 48 words (scen_ctl.h) zero
    for m in moves:
        cfg += list(m)
    scenario = 7
    if scheduled:   # the mode table of the emulated arm's modes at 45..180 deg (design.schedule)
        from flexarm.design import schedule
        rows = schedule.plant_table("two_link")
        cfg += [len(rows), 3, 3, 3]
        for k in range(8):
            e, ms = rows[min(k, len(rows) - 1)]
            cfg += [q(math.radians(e), 27)]
            for f, z in list(ms) + [(0.0, 0.02)] * (3 - len(ms)):
                cfg += [q(f, 16), q(z, 30)]
        scenario = 12
    lib = ReplayLib()
    lib.init(scenario, cfg)
    rows = []
    r = plant.sample()
    for k in range(ticks):
        si = scales.inputs(r)
        theta = [q(v, 27) for v in si["theta"]]
        omega = [q(v, 24) for v in si["omega"]]
        acc = [q(v, 24) for v in si["tip_acc"]]
        valid = 0x77                          # theta, omega, acc of joints 0 and 1
        words = theta + omega + acc + [0] * 8 + [valid]
        rows.append(words)
        out = lib.step(scenario, k, words, 16)
        codes = scales.codes([out[8 * j] / (1 << 24) for j in range(2)])
        r = plant.advance(codes)
    return scenario, cfg, rows


def one_link_inversion_ctl_inputs(ticks=2500):
    """u_CL,PD of the controller (joint output, eta = 0) with the modal state as input,
    on the assumed-modes one-link arm (RK4 of the same model, tools/target/ctl_fixtures.py):
    the section-5 cycloid of 90 deg in 2 s."""
    from ctl_fixtures import paper_like_model
    return _inversion_ctl_run(8, paper_like_model().quantized(), ticks)


def one_link_inversion_sampled_ctl_inputs(ticks=2500):
    """Scenario 10: the sampled-data form of INV_CL (inv.form = sampled) at eta = 0.9 ft
    on the emulated section-5 arm's model (sim_plant one_link, Gamma = 0.019), designed for
    the 1 ms tick and an ideal torque input (the recording's arm is the model itself)."""
    import sim_plant
    from dataclasses import replace
    from flexarm.design.ctl_model import inversion_model
    from flexarm.design.inversion_sampled import sampled_model

    plant = sim_plant.make_plant("one_link")
    model = replace(inversion_model(plant, eta=0.9 * 0.3048), gamma_margin=0.01)
    return _inversion_ctl_run(10, sampled_model(model, plant.dt).quantized(), ticks)


def _inversion_ctl_run(scenario, model, ticks):
    from ctl_fixtures import simulate
    from flexarm.twins.inversion import InversionLaw

    law = InversionLaw(model)
    m = model.m
    joint0 = _ctl_joint(1, q(20.0, 20), pd_kp=q(50.0, 16), pd_kv=q(5.0, 16), mode=CTL_MODE["inv_cl"])
    joint1 = _ctl_joint(1, q(20.0, 20))
    moves = [(0, 0, q(math.pi / 2, 27), 2000, CTL_PROFILE["cycloid"])]
    cfg = [1, 1] + joint0 + joint1 + _inversion_ctl_words(model) + [len(moves)]
    for mv in moves:
        cfg += list(mv)
    lib = ReplayLib()
    lib.init(scenario, cfg)
    rows = []

    def controller(k, x):
        delta = list(x[1:m + 1]) + [0.0] * (4 - m)
        delta_dot = list(x[m + 2:]) + [0.0] * (4 - m)
        words = ([q(x[0], 27), 0, q(x[m + 1], 24), 0, 0, 0] + [q(v, 27) for v in delta]
                 + [q(v, 24) for v in delta_dot] + [0x1 | 0x2 | CTL_IN_MODAL])
        rows.append(words)
        return lib.step(scenario, k, words, 16)[0] / (1 << 20)

    simulate(law, controller, ticks)
    return scenario, cfg, rows


# -- scenario 11: coarse/fine control of the NBS link (Lee et al.) ----------------------
def cfine_words(design_raw):
    """cfine_params_t of flexarm.design.nbs.CfDesign.raw() as the words of scen_cfine.h."""
    from flexarm.design.nbs import axis_words
    w = [design_raw[k] for k in ("n_hat", "period_ticks", "theta_f", "phi_f", "l_plus_d", "uz_f_tip", "nhat",
                                 "grav")]
    w += list(design_raw["xd"]) + list(design_raw["uzf"])
    for ax in design_raw["ax"]:
        w += axis_words(ax)
    return w


def nbs_coarse_fine_inputs(ticks=3000, case="fig6"):
    """The paper's Fig. 6 arm under coarse/fine control at Delta t = 1 ms (the scenario of
    `flexarm sim --plant nbs_link --controller coarse_fine --set plant.case=fig6`): the
    controller (host build) closes the loop on sim_plant's nbs_link, the encoder angles and
    tracker readings are recorded; the switch to fine control falls at ~0.67 s."""
    from flexarm.experiments import scenario
    sc = scenario.make_scenario("nbs_link", "coarse_fine", None, ticks / 1000.0, {"plant.case": case})
    plant = sc.make_plant()
    cpr = plant.config["encoder_cpr"]
    vpv = plant.config["velocity_per_volt"]
    cfg = [q(10.0 * vpv, 24)] + cfine_words(sc.ctl_config.cf.raw())
    lib = ReplayLib()
    lib.init(11, cfg)
    rows = []
    r = plant.sample()
    for k in range(ticks):
        theta = [q(r.encoder[j] * 2 * math.pi / cpr, 27) for j in range(2)]
        valid = 0x11
        trk = [0, 0, 0]
        if r.tracker is not None:
            trk = [int(v) << 13 for v in r.tracker]            # counts of 2^-11 m -> m Q24
            valid |= 1 << 17                                    # CTL_IN_TRACKER
        words = theta + trk + [valid]
        rows.append(words)
        out = lib.step(11, k, words, 11)
        codes = [int(np.clip(round(out[j] / (1 << 24) / vpv / 10.0 * 32767), -32767, 32767)) for j in range(2)]
        r = plant.advance(codes)
    return 11, cfg, rows


# -- scenario 9: one core operation per tick (cost breakdown for make bench) -------------
COST_OPS = ("traj_eval cycloid", "traj_eval pulse", "shaper_step 2 modes ZV", "butter_step order 8",
            "shaper_reset (4096 history)", "accfb_filter + law", "shaper_job_run 1 step",
            "shaper_step switched, ZVD parts")


def core_costs_inputs(ticks=9600, seed=11):
    rng = random.Random(seed)
    return 9, [], [[rng.randrange(-(1 << 27), 1 << 27)] for _ in range(ticks)]


SCENARIOS = {
    "fx": fx_inputs,
    "two_link_signal": two_link_signal_inputs,
    "one_link_inversion_cl": lambda: one_link_inversion_inputs(scenario=3),
    "one_link_inversion_ol": lambda: one_link_inversion_inputs(scenario=4),
    "two_link_node": two_link_node_inputs,
    "one_link_node": one_link_node_inputs,
    "two_link_composite": two_link_composite_inputs,
    "two_link_scheduled": lambda: two_link_composite_inputs(scheduled=True),
    "one_link_inversion": one_link_inversion_ctl_inputs,
    "one_link_inversion_sampled": one_link_inversion_sampled_ctl_inputs,
    "core_costs": core_costs_inputs,
    "nbs_coarse_fine": nbs_coarse_fine_inputs,
}
# the whole node_step per tick (supervisor, conversions, controller, trace): reported
NODES = ("two_link_node", "one_link_node")
# the budget applies to these (two_link_scheduled: the shaper scheduled on the elbow angle,
# design steps in the ticks before the moves start and during them)
CONTROLLERS = ("two_link_composite", "two_link_scheduled", "one_link_inversion", "one_link_inversion_sampled",
               "nbs_coarse_fine")
# reported beside them: the signal core, the inversion law alone, the whole node_step
COMPONENTS = ("two_link_signal", "one_link_inversion_cl", "one_link_inversion_ol")
