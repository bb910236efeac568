"""The C controller (ctl.h through flexarm.binding.ctl) against its double twin
(flexarm.twins.ctl) on identical inputs: the inputs recorded while the C
controller drives the plant emulator (SIL) over the paper trajectories are
replayed into the twin. Commands must agree to 1e-4 of full scale (the
amplifier's range: torque limit, or the velocity command limit)."""
import math

import numpy as np
import pytest
import sim_plant

from flexarm.binding import ctl as core_ctl
from flexarm.design import ctl_model, observer as observer_design
from flexarm.sil import core_loop as sil
from flexarm.twins.ctl import RefController

FT = 0.3048
TICKS = 4000


def _compare(log, twin_outs, full_scale):
    worst = 0.0
    for (_, c_out, _), d_out in zip(log, twin_outs):
        for cj, dj in zip(c_out, d_out):
            worst = max(worst, abs(cj["cmd"] - dj["cmd"]))
    return worst, worst / full_scale


def one_link_run(mode, eta=0.0, observer_modes=None, modal=False, tacho=True, plant_kw=None):
    plant = sim_plant.make_plant("one_link", **(plant_kw or {}))
    obs = None
    if observer_modes is not None:
        base = ctl_model.inversion_model(plant)
        obs = observer_design.design(base, m_obs=observer_modes)
    cfg = ctl_model.one_link_config(plant, eta=eta, observer=obs)
    schedule = {1: [("mode", 0, mode), ("move", 0, math.pi / 2, 2000, "cycloid")]}
    c = core_ctl.Controller(cfg)
    log = sil.run(plant, c, schedule, TICKS, use_tacho=tacho, modal=modal)
    twin = sil.replay(RefController(cfg), schedule, log)
    return cfg, log, twin


ONE_LINK_CASES = [
    ("pd", {}),
    ("pd_ff", {}),
    ("inversion_ol", {}),
    ("inversion_cl", {"modal": True}),
    ("inversion_cl", {"modal": True, "eta": 0.3 * FT}),
    # section 5: passive damping f_i = 0.2 sqrt(k_i), not compensated in the law (F dropped)
    ("inversion_cl", {"modal": True, "eta": 0.5 * FT, "plant_kw": {"passive_damping": 1.0}}),
    ("inversion_ol", {"plant_kw": {"passive_damping": 1.0, "load_scale": 2.0}}),
    ("inversion_cl", {"observer_modes": 2, "tacho": False}),
]


@pytest.mark.parametrize("mode,kw", ONE_LINK_CASES, ids=[f"{m}-{'-'.join(k)}" for m, k in ONE_LINK_CASES])
def test_one_link_twin(mode, kw):
    cfg, log, twin = one_link_run(mode, **kw)
    fs = cfg.joints[0].out_limit
    worst, rel = _compare(log, twin, fs)
    assert rel <= 1e-4, (worst, rel)
    # the run did something: the joint went 0 -> 90 deg within 0.5 deg
    final = log[-1][2]["theta"][0]
    assert abs(final - math.pi / 2) < math.radians(0.5), final
    peak = max(abs(o[0]["cmd"]) for _, o, _ in log)
    assert peak > 0.1


def test_gamma_refuses_out_of_phase_point():
    """The paper's eta = 2.0 ft (beyond eta*) is refused by the firmware; the
    plant's own Gamma (sim_plant) agrees with the firmware's."""
    plant = sim_plant.make_plant("one_link")
    for eta_ft, ok in ((0.0, True), (0.5, True), (2.0, False)):
        md = ctl_model.inversion_model(plant, eta=eta_ft * FT).quantized()
        rc, g = core_ctl.Inversion.gamma_of(md)
        assert rc == 0
        assert g == pytest.approx(float(np.ravel(plant.gamma(eta_ft * FT))[0]), abs=1e-6)
        cfg = ctl_model.one_link_config(plant, eta=eta_ft * FT)
        c = core_ctl.Controller()
        assert c.configure(cfg, check=False) == (0 if ok else -3)


def test_observer_estimates_match_twin():
    cfg, log, twin = one_link_run("inversion_cl", observer_modes=2, tacho=False)
    m = cfg.joints[0].obs.m_obs
    worst = 0.0
    for (_, c_out, _), d_out in zip(log, twin):
        est = d_out[0]["est"]
        c = c_out[0]
        worst = max(worst, abs(c["est_theta"] - est[0]), abs(c["est_omega"] - est[m + 1]))
        for i in range(m):
            worst = max(worst, abs(c["est_delta"][i] - est[1 + i]))
    assert worst <= 1e-3
    # and it estimates the real arm: deflection error small against the deflection itself
    true_d = np.array([st["delta"][0] for _, _, st in log])
    est_d = np.array([o[0]["est_delta"][0] for _, o, _ in log])
    assert np.max(np.abs(true_d)) > 1e-3
    assert np.max(np.abs(true_d[1000:] - est_d[1000:])) < 0.2 * np.max(np.abs(true_d))


TWO_LINK_CASES = ["feedback", "shaped", "composite", "shaped_fb"]


@pytest.mark.parametrize("mode", TWO_LINK_CASES)
def test_two_link_twin(mode):
    plant = sim_plant.make_plant("two_link")
    cfg = ctl_model.two_link_config(plant)
    prof = "step" if mode == "feedback" else "pulse"
    schedule = {1: [("mode", 0, mode), ("mode", 1, mode), ("move", 0, math.pi / 4, 1000, prof),
                    ("move", 1, math.pi / 2, 1000, prof)]}
    c = core_ctl.Controller(cfg)
    log = sil.run(plant, c, schedule, TICKS)
    twin = sil.replay(RefController(cfg), schedule, log)
    worst, rel = _compare(log, twin, cfg.joints[0].out_limit)
    assert rel <= 1e-4, (worst, rel)
    th = log[-1][2]["theta"]
    assert abs(th[0] - math.pi / 4) < math.radians(3) and abs(th[1] - math.pi / 2) < math.radians(3), th


def test_reduced_observer_on_a_four_mode_plant():
    """Lee et al.: the observer (and here the law) use fewer modes than the plant."""
    plant = sim_plant.make_plant("one_link", modes=4)
    assert len(plant.modes()[0]) == 4
    base = ctl_model.inversion_model(plant, modes=2)
    cfg = ctl_model.one_link_config(plant, observer=observer_design.design(base, m_obs=2), modes=2)
    schedule = {1: [("mode", 0, "inversion_cl"), ("move", 0, math.pi / 2, 2000, "cycloid")]}
    log = sil.run(plant, core_ctl.Controller(cfg), schedule, TICKS)
    twin = sil.replay(RefController(cfg), schedule, log)
    worst, rel = _compare(log, twin, cfg.joints[0].out_limit)
    assert rel <= 1e-4, (worst, rel)
    assert abs(log[-1][2]["theta"][0] - math.pi / 2) < math.radians(0.1)


def test_observer_with_root_strain_gauge():
    """Lee et al.'s observer with the optional base strain gauge as a third measurement."""
    plant = sim_plant.make_plant("one_link")
    base = ctl_model.inversion_model(plant)
    obs = observer_design.design(base, m_obs=2, strain_row=ctl_model.strain_row(plant))
    assert obs.out_kind == (0, 1, 2)
    assert np.max(np.abs(obs.error_poles())) < 1.0
    cfg = ctl_model.one_link_config(plant, observer=obs)
    schedule = {1: [("mode", 0, "inversion_cl"), ("move", 0, math.pi / 2, 2000, "cycloid")]}
    log = sil.run(plant, core_ctl.Controller(cfg), schedule, TICKS, use_strain=True)
    twin = sil.replay(RefController(cfg), schedule, log)
    worst, rel = _compare(log, twin, cfg.joints[0].out_limit)
    assert rel <= 1e-4, (worst, rel)
    true_d = np.array([st["delta"][0] for _, _, st in log])
    est_d = np.array([o[0]["est_delta"][0] for _, o, _ in log])
    assert np.max(np.abs(true_d[1000:] - est_d[1000:])) < 0.2 * np.max(np.abs(true_d))
    assert abs(log[-1][2]["theta"][0] - math.pi / 2) < math.radians(0.5)
    # strain channel really used: the moment input was non-zero during the move
    assert max(abs(inp["strain"][0]) for inp, _, _ in log) > 0.01


def test_observer_behind_a_velocity_loop_amplifier():
    """The observer model with a velocity-loop amplifier input (rad/s command)."""
    from flexarm.design.ctl_config import CtlConfig, JointConfig
    plant = sim_plant.make_plant("one_link", amplifier="velocity")
    obs = observer_design.design(ctl_model.inversion_model(plant),
                                 velocity_loop_gain=plant.config["velocity_loop_gain"])
    assert obs.u_q == 24 and np.max(np.abs(obs.error_poles())) < 1.0
    cfg = CtlConfig([JointConfig(amp="velocity", out_limit=10.0, kp=5.0, kff_v=1.0, obs=obs)])
    schedule = {1: [("mode", 0, "pd"), ("move", 0, math.pi / 2, 2000, "cycloid")]}
    log = sil.run(plant, core_ctl.Controller(cfg), schedule, TICKS)
    twin = sil.replay(RefController(cfg), schedule, log)
    worst, rel = _compare(log, twin, 10.0)
    assert rel <= 1e-4, (worst, rel)
    true_d = np.array([st["delta"][0] for _, _, st in log])
    est_d = np.array([o[0]["est_delta"][0] for _, o, _ in log])
    assert np.max(np.abs(true_d[1000:] - est_d[1000:])) < 0.1 * np.max(np.abs(true_d))


@pytest.mark.parametrize("mode,kw", [("pd", {}), ("inversion_cl", {"observer_modes": 2})],
                         ids=["pd", "inversion_cl-observer"])
def test_held_samples_twin(mode, kw):
    """ctl.h CTL_IN_HELD (a lost frame's sample held by the node, superv.h): every 7th tick
    joint 0's inputs are the previous tick's; the rate estimate (angle difference, no
    tachometer) and the observer skip them. C and twin agree, and the move still ends
    at the target."""
    plant = sim_plant.make_plant("one_link")
    obs = None
    if "observer_modes" in kw:
        obs = observer_design.design(ctl_model.inversion_model(plant), m_obs=kw["observer_modes"])
    cfg = ctl_model.one_link_config(plant, observer=obs)
    schedule = {1: [("mode", 0, mode), ("move", 0, math.pi / 2, 2000, "cycloid")]}
    log = sil.run(plant, core_ctl.Controller(cfg), schedule, TICKS, use_tacho=False, hold_every=7)
    assert sum(1 for inp, _, _ in log if inp.get("held")) > TICKS // 8
    twin = sil.replay(RefController(cfg), schedule, log)
    worst, rel = _compare(log, twin, cfg.joints[0].out_limit)
    assert rel <= 1e-4, (worst, rel)
    assert abs(log[-1][0]["theta"][0] - math.pi / 2) < math.radians(0.5)
