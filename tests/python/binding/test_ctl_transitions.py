"""Mode transitions, moves while moving, stop, limits: the C controller and its
twin on identical inputs (SIL against the plant), and rest without limit cycles."""
import math

import numpy as np
import sim_plant

from flexarm.binding import ctl as core_ctl
from flexarm.design import ctl_model
from flexarm.sil import core_loop as sil
from flexarm.twins.ctl import RefController


def _worst(log, twin):
    return max(abs(c["cmd"] - d["cmd"]) for (_, co, _), do in zip(log, twin) for c, d in zip(co, do))


def test_two_link_switching_scenario():
    plant = sim_plant.make_plant("two_link")
    cfg = ctl_model.two_link_config(plant, out_limit=2.0)
    cfg.joints[0].out_limit = 0.5
    cfg.joints[0].rate_limit = 0.004   # 4 rad/s^2
    schedule = {
        1: [("mode", 0, "pd"), ("mode", 1, "composite"), ("move", 0, math.pi / 4, 1500, "cycloid"),
            ("move", 1, math.pi / 2, 800, "pulse")],
        400: [("mode", 0, "feedback")],                       # mode change while moving
        700: [("move", 0, -0.2, 900, "quintic")],             # new move while moving
        900: [("mode", 1, "shaped_fb")],                      # composite -> shaped+feedback mid-slew
        1300: [("stop", 0)],                                  # abort: hold
        1600: [("mode", 0, "shaped"), ("move", 0, 0.3, 600, "pulse"), ("mode", 1, "composite"),
               ("move", 1, 0.0, 600, "pulse")],
        2600: [("mode", 0, "idle")],
        2700: [("mode", 0, "hold")],
    }
    c = core_ctl.Controller(cfg)
    log = sil.run(plant, c, schedule, 3500)
    twin = sil.replay(RefController(cfg), schedule, log)
    assert _worst(log, twin) <= 1e-4 * 0.5
    cmds0 = np.array([o[0]["cmd"] for _, o, _ in log])
    flags0 = np.array([o[0]["flags"] for _, o, _ in log])
    assert np.max(np.abs(cmds0)) <= 0.5 + 1e-9
    assert np.any(flags0 & core_ctl.FLAGS["sat"]) and np.any(flags0 & core_ctl.FLAGS["rate"])
    active = (np.arange(len(cmds0)) > 2) & (np.arange(len(cmds0)) < 2600)
    assert np.max(np.abs(np.diff(cmds0))[active[1:]]) <= 0.004 + 1e-7   # rate limit held, also at switches
    assert np.all(cmds0[2601:2700] == 0.0)                               # idle
    modes = [o[0]["mode"] for _, o, _ in log]
    assert modes[1400] == 1 and modes[2650] == 0 and modes[-1] == 1      # HOLD after stop, IDLE, HOLD
    # the reference after the stop stays where it was frozen
    refs = np.array([o[0]["theta_ref"] for _, o, _ in log])
    assert np.ptp(refs[1301:1600]) == 0.0


def test_one_link_switching_scenario():
    plant = sim_plant.make_plant("one_link", passive_damping=1.0)
    cfg = ctl_model.one_link_config(plant)
    cfg.joints[0].bumpless_ticks = 30
    schedule = {1: [("mode", 0, "pd_ff"), ("move", 0, math.pi / 2, 2000, "cycloid")],
                500: [("mode", 0, "inversion_cl")],
                1000: [("mode", 0, "inversion_ol")],
                1500: [("move", 0, 1.0, 1000, "cycloid")],
                2200: [("mode", 0, "pd")]}
    c = core_ctl.Controller(cfg)
    log = sil.run(plant, c, schedule, 3500, use_tacho=True, modal=True)
    twin = sil.replay(RefController(cfg), schedule, log)
    assert _worst(log, twin) <= 1e-4 * cfg.joints[0].out_limit
    assert abs(log[-1][2]["theta"][0] - 1.0) < math.radians(0.5)


def test_rest_no_limit_cycle_c_and_twin():
    """Constant sensor values (an arm at rest off its target): after the filters and
    the observer settle, the command stays within 1 LSB and equals the twin's."""
    plant = sim_plant.make_plant("two_link")
    cfg = ctl_model.two_link_config(plant)
    c, d = core_ctl.Controller(cfg), RefController(cfg)
    for ctl in (c, d):
        for j in range(2):
            ctl.set_mode(j, "shaped_fb", 0)
        ctl.move(0, 0.31, 300, "pulse", 0)
        ctl.move(1, -0.52, 300, "pulse", 0)
    inp = {"theta": [0.3, -0.5], "tip_acc": [0.013, -0.021]}
    raw = []
    for k in range(4000):
        oc = c.step(k, **inp)
        od = d.step(k, **inp)
        raw.append([o["cmd_raw"] for o in oc])
        for a, b in zip(oc, od):
            assert abs(a["cmd"] - b["cmd"]) <= 1e-4 * 10.0
    tail = np.array(raw[3000:])
    assert np.all(np.ptp(tail, axis=0) <= 1)

    plant1 = sim_plant.make_plant("one_link")
    from flexarm.design import observer as observer_design
    cfg1 = ctl_model.one_link_config(plant1, observer=observer_design.design(ctl_model.inversion_model(plant1)))
    c1 = core_ctl.Controller(cfg1)
    c1.set_mode(0, "inversion_cl", 0)
    c1.move(0, 0.2, 0, "step", 0)
    # the arm at rest at its target (a torque-driven observer model integrates any
    # non-zero command, so rest means zero error): estimate and command stay put
    out = [c1.step(k, theta=[0.2], tip_acc=[0.0])[0] for k in range(6000)]
    raw = [o["cmd_raw"] for o in out]
    assert np.ptp(raw[5000:]) <= 1
    assert abs(out[-1]["est_theta"] - 0.2) < 1e-6


def test_reconfiguration_at_rest_twin():
    """ctl_reconfigure (gains, bumpless time, filter cutoff, shaper design) at rest and
    mid-move: the C controller and its twin agree; the references are untouched and the
    command has no step at the reconfigurations."""
    import copy
    plant = sim_plant.make_plant("two_link")
    cfg = ctl_model.two_link_config(plant, out_limit=2.0)
    gains = copy.deepcopy(cfg)
    gains.joints[0].kp *= 2.0
    gains.joints[1].fb = dict(gains.joints[1].fb, kp=gains.joints[1].fb["kp"] * 1.5)
    gains.joints[0].bumpless_ticks = 80
    cutoff = copy.deepcopy(gains)
    cutoff.joints[1].fb = dict(cutoff.joints[1].fb, cutoff_hz=5.0)
    shaper = copy.deepcopy(cutoff)
    shaper.joints[0].slew = dict(shaper.joints[0].slew, modes=[(1.1, 0.1), (2.4, 0.07)])
    schedule = {
        1: [("mode", 0, "pd"), ("mode", 1, "feedback"), ("move", 0, math.pi / 4, 1000, "cycloid"),
            ("move", 1, math.pi / 2, 800, "cycloid")],
        2500: [("reconfigure", gains)],
        2800: [("reconfigure", cutoff)],
        3100: [("reconfigure", shaper), ("mode", 0, "shaped_fb")],
        3400: [("move", 0, 0.5, 600, "quintic")],
        3700: [("reconfigure", gains)],                      # mid-move: the move continues
    }
    c = core_ctl.Controller(cfg)
    log = sil.run(plant, c, schedule, 5000)
    twin = sil.replay(RefController(cfg), schedule, log)
    assert _worst(log, twin) <= 1e-4 * 2.0
    for j, target in ((0, math.pi / 4), (1, math.pi / 2)):
        refs = np.array([o[j]["theta_ref"] for _, o, _ in log])
        assert np.all(np.abs(refs[1100:3400] - target) < 1e-8)           # held through 2500/2800/3100
        cmds = np.array([o[j]["cmd"] for _, o, _ in log])
        for k in (2500, 2800, 3100):
            assert abs(cmds[k] - cmds[k - 1]) <= 1e-3 + 2 * np.max(np.abs(np.diff(cmds[k - 50:k])))
    refs0 = np.array([o[0]["theta_ref"] for _, o, _ in log])
    assert abs(refs0[4100] - 0.5) < 1e-8 and np.all(np.diff(refs0[3400:4000]) <= 0)   # one monotone move
