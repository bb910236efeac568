"""Coarse/fine control of the NBS link: the host design (Bass-Gura, eqs. 71-81), the C core
(firmware/core/cfine.c through ctl_step) against its double twin (flexarm.twins.cfine) over
a whole Fig. 6 run, the switch of eq. 70, the transmission time, and the refusals."""
import math

import numpy as np
import pytest
import sim_plant
from sim_plant import nbs_cases, nbs_link

from flexarm.binding import ctl as core_ctl
from flexarm.design import nbs
from flexarm.design.ctl_config import CtlConfig, JointConfig
from flexarm.experiments import scenario
from flexarm.twins.cfine import CoarseFine
from flexarm_protocol.cli import UsageError

RAD_PER_COUNT = 2 * math.pi / (1 << 20)
VPV = 2.0                 # the scenario's drive: +-10 V = +-20 rad/s
FULL_SCALE = 10 * VPV


def case_design(case, period=1, reading="literal"):
    c = nbs_cases.CASES[case]["control"]
    lm = nbs_link.linear_model(**nbs_cases.case_config(case, elements=4))
    return nbs.design(lm, c=(c["c1"], c["c2"]), d=(c["d1"], c["d2"]), lambda0=c["lambda0"], gamma0=c["gamma0"],
                      xi=c["xi"], zeta=c["zeta"], period_ticks=period, reading=reading, plant_elements=12)


def test_eq75_literal_reading_and_placed_poles():
    d = case_design("fig8")
    for ax in d.axes:
        w = nbs.mode_frequencies(ax.A)
        assert np.all(np.diff(w) < 0)                 # omega_1 the largest
        lam = nbs.displacements(w, 25.0, 4.0)
        assert lam[0] == lam[1] == pytest.approx(25 * math.exp(-4))          # pairs 1, 2: omega_1
        assert lam[2] == lam[3] == pytest.approx(25 * math.exp(-4 * w[1] / w[0]))   # pairs 3, 4: omega_2
        assert nbs.pole_error(np.linalg.eigvals(ax.A - np.outer(ax.B, ax.C)), ax.poles_c) < 1e-6 * 25
        assert nbs.pole_error(np.linalg.eigvals(ax.A - np.outer(ax.L, ax.H)), ax.poles_l) < 1e-6 * 26.25
        # eq. 74 with conjugate pairs: real characteristic polynomial
        assert np.max(np.abs(np.poly(ax.poles_l).imag)) < 1e-9
    per_mode = nbs.displacements(nbs.mode_frequencies(d.axes[0].A), 25.0, 4.0, "per_mode")
    assert per_mode[1] > per_mode[0]


def _run_fig6(ticks, case="fig6"):
    """Fig. 6 (or `case`) closed loop with the C core; returns the raw inputs per tick and the C outputs."""
    d = case_design(case)
    cfg = nbs_cases.case_config(case, noise=False, tracker_period_ticks=1, velocity_per_volt=VPV)
    plant = sim_plant.make_plant("nbs_link", **cfg)
    joints = [JointConfig(amp="velocity", out_limit=FULL_SCALE, vel_filter_hz=50.0) for _ in range(2)]
    ctl = core_ctl.Controller(CtlConfig(joints, cf=d))
    r = plant.sample()
    log = []
    for k in range(ticks):
        if k == 1:
            for j in range(2):
                ctl.set_mode(j, "coarse_fine", k)
        trk = None if r.tracker is None else [v * 2.0 ** -11 for v in r.tracker]
        out = ctl.step(k, theta=[r.encoder[0] * RAD_PER_COUNT, r.encoder[1] * RAD_PER_COUNT], tracker=trk)
        cf = ctl.cf()
        log.append({"theta": [ctl.inputs.theta[j] / 2.0 ** 27 for j in range(2)], "tracker":
                    None if trk is None else [ctl.inputs.tracker[i] / 2.0 ** 24 for i in range(3)],
                    "cmd": [o["cmd"] for o in out], "x": cf["x"], "phase": cf["phase"], "u": cf["u"]})
        codes = [int(max(-32767, min(32767, round(o["cmd"] / VPV * 3276.7)))) for o in out]
        r = plant.advance(codes)
    return d, log


@pytest.mark.slow
@pytest.mark.parametrize("case", ["fig6", "fig8"])
def test_fixed_point_against_double_twin_over_fig6(case):
    """The C core's Fig. 6 run replayed into the double twin on the firmware's constants:
    the same measurements, and at each update the twin's estimate is propagated with the
    acceleration the firmware applied (as an observer is fed the applied command; the
    observer with its own feedback, A - B C - L H, is unstable by itself and would amplify
    any rounding difference), while the twin's own law gives its u and rate command. The
    coarse stage includes N-hat (eq. 67); Fig. 8 (6 m arm, 2 m deflections in the coarse
    stage) checks the formats on a long arm."""
    d, log = _run_fig6(6000, case)
    assert d.nhat
    tw = CoarseFine(d.quantized())
    cmd_err, u_err, x_err, phases = 0.0, 0.0, 0.0, []
    for k, rec in enumerate(log):
        if k == 1:
            tw.start(k, rec["theta"], (0.0, 0.0))
        w = tw.step(k, rec["tracker"], applied=rec["u"])
        if w is None:
            continue
        phases.append((rec["phase"], tw.phase))
        cmd_err = max(cmd_err, max(abs(w[j] - rec["cmd"][j]) for j in range(2)))
        u_err = max(u_err, max(abs(tw.u[j] - rec["u"][j]) for j in range(2)))
        x_err = max(x_err, max(float(np.max(np.abs(np.asarray(rec["x"][a]) - tw.x_used[a]))) for a in range(2)))
    assert all(p == q for p, q in phases) and any(p == 2 for p, _ in phases)   # the same switch tick
    assert cmd_err <= 1e-4 * FULL_SCALE, cmd_err                 # rate commands within 1e-4 of full scale
    assert x_err <= 1e-3, x_err                                  # estimates within 1e-3 (m, rad, m/s, rad/s)
    print(f"{case} C vs twin: rate command {cmd_err:.3g} rad/s ({cmd_err / FULL_SCALE:.2g} of full scale), "
          f"u {u_err:.3g} rad/s^2, estimate {x_err:.3g}")


def test_nhat_is_the_plants_nonlinear_part():
    """N-hat of the twin (eqs. 47, 49) on an observer as fine as the plant (both n = 4) equals
    the plant's nodal accelerations (eqs. 20-22) less the linear model's (eq. 52, 42-45) at
    random states far from the final pose."""
    cfg = nbs_cases.case_config("fig8", elements=4, noise=False)
    plant = sim_plant.make_plant("nbs_link", **cfg)
    d = nbs.design(nbs_link.linear_model(**cfg), plant_elements=12)
    lm = plant.linear_model()
    tw = CoarseFine(d)
    rng = np.random.default_rng(5)
    n = 4
    for _ in range(20):
        th, ph = d.theta_f + rng.uniform(-1, 1), d.phi_f + rng.uniform(-1, 1)
        thd, phd, u1, u2 = rng.uniform(-2, 2, 4)
        uy, uzp, uyd, uzd = (rng.uniform(-1, 1, n) for _ in range(4))
        uz = np.asarray(lm["uz_f"]) + uzp
        x = [th, ph] + list(uy) + list(uz) + [thd, phd] + list(uyd) + list(uzd)
        ay, az = plant.beam_accel(plant.internal_state(x), u1, u2)
        a1 = np.concatenate([uy, [th - d.theta_f], uyd, [thd]])
        a2 = np.concatenate([uzp, [ph - d.phi_f], uzd, [phd]])
        tw.x_used = [a1, a2]
        n1, n2 = tw.nhat(u1)
        lin1 = (lm["A1"] @ a1 + lm["B1"] * u1)[n + 1:2 * n + 1]
        lin2 = (lm["A2"] @ a2 + lm["B2"] * u2)[n + 1:2 * n + 1]
        assert np.allclose(n1, ay - lin1, rtol=1e-9, atol=1e-9 * np.max(np.abs(ay)))
        assert np.allclose(n2, az - lin2, rtol=1e-9, atol=1e-9 * np.max(np.abs(az)))


def test_switch_when_eq70_holds_and_command_continuous():
    d, log = _run_fig6(2500)
    ph = [rec["phase"] for rec in log]
    assert 2 in ph
    k = ph.index(2)
    nh = d.n_hat
    # eq. 70 at the switch: both estimated joint offsets within 5 deg; not one update before
    assert all(abs(log[k]["x"][a][nh]) <= math.radians(5) + 1e-9 for a in range(2))
    assert any(abs(log[k - 1]["x"][a][nh]) > math.radians(5) for a in range(2))
    # the rate command is continuous: its step at the switch is u dt (the acceleration
    # changes law, the rate integrates it)
    for j in range(2):
        step = abs(log[k]["cmd"][j] - log[k - 1]["cmd"][j])
        assert step <= abs(log[k]["u"][j]) * 0.001 + 1e-6


def test_transmission_time_holds_u():
    d = case_design("fig7", period=5)
    assert d.period_ticks == 5
    cfg = nbs_cases.case_config("fig7", noise=False, tracker_period_ticks=5, velocity_per_volt=VPV)
    plant = sim_plant.make_plant("nbs_link", **cfg)
    joints = [JointConfig(amp="velocity", out_limit=FULL_SCALE) for _ in range(2)]
    ctl = core_ctl.Controller(CtlConfig(joints, cf=d))
    r = plant.sample()
    us, ups = [], []
    for k in range(200):
        if k == 1:
            for j in range(2):
                ctl.set_mode(j, "coarse_fine", k)
        trk = None if r.tracker is None else [v * 2.0 ** -11 for v in r.tracker]
        out = ctl.step(k, theta=[r.encoder[0] * RAD_PER_COUNT, r.encoder[1] * RAD_PER_COUNT], tracker=trk)
        cf = ctl.cf()
        if k >= 1:
            us.append(tuple(cf["u"]))
            ups.append(cf["update"])
        r = plant.advance([int(round(o["cmd"] / VPV * 3276.7)) for o in out])
    # u and delta are computed on the tracker's schedule (the ticks that are multiples of
    # Delta t, when its reading arrives) and held between
    assert [k for k, up in enumerate(ups, start=1) if up] == list(range(5, 200, 5))
    for i in range(1, len(us)):
        if not ups[i]:
            assert us[i] == us[i - 1]


def _sets(**kw):
    return [f"{k}={v}" for k, v in kw.items()]


@pytest.mark.parametrize("sets, reason", [
    ({"ctl.n_hat": "4", "plant.elements": "4"}, "fewer elements than the plant"),
    ({"ctl.period_ticks": "21"}, "ctl.period_ticks"),
    ({"ctl.period_ticks": "0"}, "ctl.period_ticks"),
    ({"ctl.cf_gamma0": "0.01", "ctl.cf_zeta": "40"}, "error dynamics do not decay"),
])
def test_bad_input_is_one_line(sets, reason):
    with pytest.raises(UsageError) as e:
        scenario.make_scenario("nbs_link", "coarse_fine", None, 1.0, dict(sets, **{"plant.case": "fig7"}))
    msg = str(e.value)
    assert "\n" not in msg and reason in msg, msg


def test_refused_observer_keeps_the_previous_configuration():
    good = case_design("fig7")
    joints = [JointConfig(amp="velocity", out_limit=FULL_SCALE) for _ in range(2)]
    a = core_ctl.Controller(CtlConfig(joints, cf=good))
    b = core_ctl.Controller(CtlConfig(joints, cf=good))
    bad = case_design("fig7")
    bad.axes[1].Phi_f = np.eye(10)            # error dynamics that do not decay
    outs = []
    for k in range(60):
        for c in (a, b):
            if k == 1:
                for j in range(2):
                    c.set_mode(j, "coarse_fine", k)
        if k == 5:
            assert b.reconfigure(CtlConfig(joints, cf=bad), k, check=False) == -9   # CTL_ERR_UNSTABLE
        inp = dict(theta=[0.0, math.pi / 2], tracker=[1.0, 0.0, 0.0] if k % 3 == 0 else None)
        outs.append((a.step(k, **inp), b.step(k, **inp)))
    assert all(x == y for x, y in outs)
    assert b.cf()["phase"] == 1
