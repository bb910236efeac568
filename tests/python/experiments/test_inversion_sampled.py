"""The closed-loop inversion at a link point on the 1 kHz tick (De Luca-Siciliano section 4,
Figs. 15-17 at eta = 0.9 ft): the sampled-loop analysis (flexarm.design.inversion_sampled,
flexarm.experiments.dls_eta), the sampled-data form's design, the C form against its twin,
and the form on the emulated arm through the whole node (SIL)."""
import json
import math
from dataclasses import replace

import numpy as np
import pytest
import sim_plant

from flexarm import sil
from flexarm.binding import ctl as core_ctl
from flexarm.design import ctl_model, inversion_sampled as S
from flexarm.experiments import dls_eta, metrics, scenario
from flexarm.sil import core_loop
from flexarm.twins.ctl import RefController
from flexarm_protocol.cli import UsageError

FT = 0.3048
ETA_09 = 0.9 * FT
HI_RES = {"plant.encoder_cpr": "1048576"}
# The map's key points at the firmware's 1 kHz tick (largest stable eta, ft; sigma <=
# S.SIGMA_TOL), measured with `python -m flexarm.experiments dls_eta` (docs/control-laws-dls-eta.md);
# held to MAP_TOL_FT (the bisection resolves far finer: this is the tolerance the docs state).
MAP_1KHZ_FT = {"nominal": {"paper_estimate": 0.690, "paper_tacho": 0.146, "sampled_tacho": 0.927},
               "damped": {"paper_estimate": 0.731, "paper_tacho": 0.870, "sampled_tacho": 0.894}}
MAP_TOL_FT = 0.005


@pytest.fixture(scope="module")
def arm():
    return dls_eta.Arm()


def test_diagnosis_at_the_papers_point():
    """eta = 0.9 ft, 1 kHz: the continuous loop is the PD's -50 double pole and undamped zero
    dynamics (~2.8 and ~79 Hz); sampling with the state measured makes the fast pair grow,
    the amplifier's lag and a one-tick delay more, the firmware's rate estimate gives a real
    root near z = 3 (the SIL run's command triples every tick before it saturates); the
    internal integration is stable; the sampled form has the continuous loop's poles."""
    d = dls_eta.diagnosis()
    assert abs(d["gamma"] - 0.019) < 5e-4
    cont = np.array(d["continuous_loop"])
    # the PD's double pole comes out of eig split by rounding (|Im| ~ 50 sqrt(eps)): real below 1e-3
    real, osc = cont[np.abs(cont[:, 1]) < 1e-3], cont[np.abs(cont[:, 1]) >= 1e-3]
    assert len(real) == 2 and np.abs(real[:, 0] + 50).max() < 1e-3      # the output PD: s^2 + kv s + kp
    assert len(osc) == 4 and np.abs(osc[:, 0]).max() < 1e-6             # F = 0: undamped sink
    assert sorted(round(v) for v in d["zero_dynamics_hz"]) == [3, 79]
    lp = d["sampled_loops"]
    assert d["internal_integration"]["rho"] < 1 + 1e-9
    assert 50 < lp["zoh"]["sigma_per_s"] < lp["zoh_amp"]["sigma_per_s"] < lp["zoh_amp_delay1"]["sigma_per_s"]
    assert abs(lp["zoh"]["freq_hz"] - 79) < 2
    assert 2.8 < lp["zoh_amp_estimate"]["rho"] < 3.2 and lp["zoh_amp_estimate"]["freq_hz"] < 1e-6
    assert abs(lp["sampled_form"]["rho"] - 1.0) < 1e-8
    assert lp["sampled_form_estimate"]["rho"] > 2          # the form needs the rate measured
    assert d["at_peak_rate"]["sampled_tacho"]["sigma_per_s"] < S.SIGMA_TOL
    dm = d["damped_arm"]
    assert dm["continuous_loop_max_re"] < -10
    assert dm["sampled_tacho"]["sigma_per_s"] > 10        # damping the model lacks: unstable at 0.9 ft
    assert dm["sampled_tacho_design_knows_damping"]["sigma_per_s"] < -10


@pytest.mark.parametrize("fs", [250.0, 1000.0, 10000.0])
@pytest.mark.parametrize("eta_ft", [0.0, 0.5, 0.9, 0.92])
def test_design_maps_the_continuous_poles(fs, eta_ft, arm):
    """The sampled loop of the form has the eigenvalues exp(lambda T) of the paper's
    continuous loop, the amplifier's pole c and the amplifier estimate's c."""
    md = arm.model(eta_ft * FT)
    T = 1.0 / fs
    corr = S.design(md, T, arm.bw)
    want = np.concatenate([np.exp(S.continuous_loop(S.linear_arm(md), md) * T), [corr.amp_pole] * 2])
    got = np.linalg.eigvals(S.sampled_loop(md, T, "sampled", "exact", amp_bandwidth_hz=arm.bw, correction=corr))
    assert np.sort(np.abs(got)) == pytest.approx(np.sort(np.abs(want)), abs=1e-6)
    for w in want:
        assert np.min(np.abs(got - w)) < 1e-4 * max(1.0, abs(w)) + 1e-6


@pytest.mark.parametrize("arm_name", ["nominal", "damped"])
def test_map_key_points_at_1khz(arm_name):
    """The largest stable eta at the firmware's tick for each loop of the map."""
    res = dls_eta.stability_map(fs_grid=(1000.0,), arms=((arm_name, 0.0 if arm_name == "nominal" else 1.0),))
    got = {k: v["eta_max_m"][0] / FT for k, v in res[arm_name]["loops"].items()}
    for k, want in MAP_1KHZ_FT[arm_name].items():
        assert abs(got[k] - want) <= MAP_TOL_FT, (k, got[k], want)
    if arm_name == "nominal":
        assert got["paper_estimate"] < dls_eta.ETA_PAPER_FT < got["sampled_tacho"]


def test_dls_eta_command_writes_the_map(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(dls_eta, "FS_GRID", (500.0, 1000.0))
    monkeypatch.setattr(dls_eta, "continuous_run", lambda eta_m, **kw: {"max_tip_error_m": 1.0 + eta_m})
    png = tmp_path / "map.png"
    assert dls_eta.main(["--json", "--png", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert png.stat().st_size > 10000 and out["png"] == str(png)
    assert out["fs_hz"] == [500.0, 1000.0] and set(out["map"]) == {"nominal", "damped"}
    assert set(out["map"]["nominal"]["loops"]) == {"paper_estimate", "paper_tacho", "sampled_tacho"}
    assert abs(out["eta_star_ft"] - 0.927) < 1e-3 and out["eta_paper_ft"] == 0.9


def _sampled_cfg(plant, eta):
    cfg = ctl_model.one_link_config(plant, eta=eta)
    inv = S.sampled_model(replace(cfg.inversion, gamma_margin=0.01), plant.dt, plant.config["torque_bandwidth_hz"])
    return replace(cfg, inversion=inv)


def test_sampled_form_c_equals_twin_over_10s():
    """The C form (ctl_step, INV_CL, inv.form = sampled) driving the emulated arm at
    eta = 0.9 ft for 10 s, the twin replayed on its inputs: commands within 1e-4 of full
    scale; the run stays bounded and the output y(eta) holds the target (the joint itself
    keeps moving with the undamped zero dynamics, as in the paper's loop with F = 0)."""
    plant = sim_plant.make_plant("one_link", encoder_cpr=1048576)
    cfg = _sampled_cfg(plant, ETA_09)
    schedule = {1: [("mode", 0, "inversion_cl"), ("move", 0, math.pi / 2, 2000, "cycloid")]}
    log = core_loop.run(plant, core_ctl.Controller(cfg), schedule, 10000, use_tacho=True, modal=True)
    twin = core_loop.replay(RefController(cfg), schedule, log)
    worst = max(abs(c[0]["cmd"] - t[0]["cmd"]) for (_, c, _), t in zip(log, twin))
    assert worst / cfg.joints[0].out_limit <= 1e-4, worst
    p = S.law_terms(cfg.inversion)[1]
    y = np.array([st["theta"][0] + p @ np.asarray(st["delta"][:len(p)]) for _, _, st in log])
    cmd = np.array([c[0]["cmd"] for _, c, _ in log])
    assert np.abs(cmd).max() < 0.5 * cfg.joints[0].out_limit
    assert np.abs(y[-1000:] - math.pi / 2).max() < math.radians(0.01)   # the output holds the target


@pytest.fixture(scope="module")
def runs():
    """The section-5 move through the whole node (SIL): joint output, eta = 0.9 ft with the
    paper's law (diverges), with the sampled form (4 s and 10 s), and the paper's loop in
    continuous time at 0.9 ft."""
    out = {}
    for name, sets, dur in (("joint", {}, 4.0), ("paper_09", {"ctl.eta": "0.27432"}, 1.0),
                            ("sampled_09", {"ctl.eta": "0.27432", "ctl.inv_form": "sampled"}, 4.0),
                            ("sampled_09_10s", {"ctl.eta": "0.27432", "ctl.inv_form": "sampled"}, 10.0),
                            ("sampled_09_10s_zeta", {"ctl.eta": "0.27432", "ctl.inv_form": "sampled",
                                                     "ctl.inv_zeta": "0.005"}, 10.0)):
        sc = scenario.make_scenario("one_link", "inversion_cl", "90", dur, {**HI_RES, **sets})
        tr = sil.run(sc)
        out[name] = (tr, metrics.run_metrics(tr))
    out["continuous_09"] = dls_eta.continuous_run(ETA_09)
    return out


def test_sampled_form_reproduces_the_continuous_loop(runs):
    """At eta = 0.9 ft on the 1 kHz tick the sampled form does what the paper's loop does in
    continuous time: the output error stays at 1e-3 deg scale (Fig. 15), the end-point error
    is within 1 % of the continuous loop's. The paper says it is halved against the joint
    output; on the emulated arm the continuous loop itself gives ~0.61 (not a sampling
    effect: docs/control-laws-dls-eta.md)."""
    joint, smp, cont = runs["joint"][1], runs["sampled_09"][1], runs["continuous_09"]
    assert smp["max_output_error_deg"] < 2e-3
    assert abs(smp["max_tip_error_m"] / cont["max_tip_error_m"] - 1.0) < 0.01
    assert 0.55 < smp["max_tip_error_m"] / joint["max_tip_error_m"] < 0.65
    assert runs["paper_09"][1]["max_tip_error_m"] > 0.3       # the paper's law diverges at 1 kHz


def _peaks(tr):
    """Peak |torque| (N m) in each second of a run."""
    t, u = tr["t"], np.abs(tr["torque"])
    return [float(u[(t >= k) & (t < k + 1)].max()) for k in range(int(round(t[-1])))]


def test_sampled_form_bounded_over_10s(runs):
    """10 s at eta = 0.9 ft: the output holds the target; the fast zero dynamics (F = 0:
    |z| = 1 by design, as in the paper's loop) ring at ~79 Hz and, driven by the
    tachometer's quantisation (0.61 mrad/s per count), their torque ripple random-walks
    up (1.8 N m in the first second, 7.5 N m in the tenth as measured) but stays under
    half the torque limit; with inv_zeta = 0.005 it stays at ~2 N m
    (docs/control-laws-dls-eta.md)."""
    tr, m = runs["sampled_09_10s"]
    assert m["max_tip_error_m"] == pytest.approx(runs["sampled_09"][1]["max_tip_error_m"], rel=1e-9)
    last = tr["t"] >= tr["t"][-1] - 1.0
    yd = metrics.desired(tr)
    assert np.degrees(np.abs(np.radians(tr["y_eta"][last]) - yd[last])).max() < 1e-3
    assert max(_peaks(tr)) < 10.0
    assert m["final_tip_error_m"] < 0.005
    trz, mz = runs["sampled_09_10s_zeta"]
    assert max(_peaks(trz)[5:]) < 3.0
    assert mz["max_output_error_deg"] < 2e-3
    assert abs(mz["max_tip_error_m"] / m["max_tip_error_m"] - 1.0) < 0.01


def test_form_and_rate_keys_refused_where_they_do_not_apply():
    with pytest.raises(UsageError, match="inv_form"):
        scenario.make_scenario("one_link", "inversion_ol", "90", 1.0, {"ctl.inv_form": "sampled"})
    with pytest.raises(UsageError, match="must be one of"):
        scenario.make_scenario("one_link", "inversion_cl", "90", 1.0, {"ctl.inv_form": "discrete"})
    with pytest.raises(UsageError, match="must be one of"):
        scenario.make_scenario("one_link", "inversion_cl", "90", 1.0, {"ctl.rate": "gyro"})
    sc = scenario.make_scenario("one_link", "inversion_cl", "90", 1.0, {"ctl.eta": "0.27432", "ctl.inv_form": "sampled"})
    assert sc.use_tacho and sc.plant_config["aux_frames"] == "1" and sc.node_params["inv.form"] == "sampled"
    assert sc.ctl_config.inversion.form == "sampled" and sc.ctl_config.inversion.dk_tau < 0
