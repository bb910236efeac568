"""C inversion law (firmware/core/inversion.c) against its double twin."""
import math

import numpy as np
import pytest

from flexarm.binding import ctl as core_ctl
from flexarm.twins.inversion import InversionLaw
from flexarm_protocol.generated import TICK_S
from ctl_fixtures import cycloid, paper_like_model, simulate

FULL_SCALE = 20.0  # N m: the plant's torque amplifier limit (sim_plant one_link)
TOL = 1e-4 * FULL_SCALE


@pytest.fixture
def model():
    return paper_like_model().quantized()


def test_gamma_joint_output_is_one(model):
    inv = core_ctl.Inversion(model)
    assert inv.gamma() == pytest.approx(1.0, abs=1e-9)


def test_gamma_matches_twin_along_link():
    for eta, phis in ((0.2, [0.05, -0.1]), (0.3, [0.1, -0.15]), (0.6, [0.45, -0.3])):
        md = paper_like_model(eta=eta, phi_eta=phis, gamma_margin=0.0).quantized()
        rc, g = core_ctl.Inversion.gamma_of(md)
        assert rc == 0
        assert g == pytest.approx(InversionLaw(md).gamma, abs=1e-8)


def test_gamma_below_margin_refused():
    # phi(eta)/eta large enough to make Gamma negative (out-of-phase point, the paper's eta = 2 ft)
    md = paper_like_model(eta=0.6096, phi_eta=[1.6, 0.5]).quantized()
    assert InversionLaw(md).gamma <= md.gamma_margin
    assert core_ctl.Inversion.configure_status(md) == -3
    rc, g = core_ctl.Inversion.gamma_of(md)
    assert rc == 0 and g == pytest.approx(InversionLaw(md).gamma, abs=1e-8)


@pytest.mark.parametrize("bad", [dict(k=[0.0, 10.0]), dict(m_link=0.0), dict(eta=2.0, phi_eta=[0.1, 0.1]),
                                 dict(kp=-1.0), dict(b11_0=-0.1)])
def test_bad_parameters_refused(bad):
    assert core_ctl.Inversion.configure_status(paper_like_model(**bad)) == -2


def test_ustar_random_states(model):
    rng = np.random.default_rng(3)
    c, d = core_ctl.Inversion(model), InversionLaw(model)
    worst = 0.0
    for _ in range(300):
        a = rng.uniform(-30, 30)
        thd = rng.uniform(-3, 3)
        dl = rng.uniform(-0.02, 0.02, 2)
        dd = rng.uniform(-0.3, 0.3, 2)
        ref_u = d.ustar(a, thd, dl, dd)
        worst = max(worst, abs(c.ustar(a, thd, dl, dd) - ref_u))
    assert worst <= TOL


def _closed_loop_compare(model, kind):
    c, d = core_ctl.Inversion(model), InversionLaw(model)
    errs = []

    def ctl(k, x):
        t = k * TICK_S
        yd, yd_d, yd_dd = cycloid(t)
        m = model.m
        th, dl, thd, dd = x[0], x[1:m + 1], x[m + 1], x[m + 2:]
        if kind == "cl":
            ud = d.cl(yd, yd_d, yd_dd, th, thd, dl, dd)
            uc = c.cl(yd, yd_d, yd_dd, th, thd, dl, dd)
        else:
            ud = d.ol(yd, yd_d, yd_dd, th, thd)
            uc = c.ol(yd, yd_d, yd_dd, th, thd)
            d.advance(yd, yd_d, yd_dd)
            c.advance(yd, yd_d, yd_dd)
        errs.append(abs(uc - ud))
        return ud

    xs, us = simulate(d, ctl, 4000)
    return np.array(errs), xs, us


@pytest.mark.parametrize("kind", ["cl", "ol"])
def test_paper_trajectory_twin(model, kind):
    errs, xs, us = _closed_loop_compare(model, kind)
    assert np.max(np.abs(us)) > 0.5          # the law did work
    assert errs.max() <= TOL, errs.max()
    # joint tracks 0 -> 90 deg
    assert xs[-1, 0] == pytest.approx(math.pi / 2, abs=0.01)


def test_ol_reference_deflection_matches_twin(model):
    c, d = core_ctl.Inversion(model), InversionLaw(model)
    worst = 0.0
    peak = 0.0
    for k in range(4000):
        yd, yd_d, yd_dd = cycloid(k * TICK_S)
        c.advance(yd, yd_d, yd_dd)
        d.advance(yd, yd_d, yd_dd)
        _, _, dc, _ = c.ref_state(yd, yd_d)
        worst = max(worst, float(np.max(np.abs(dc - d.dref))))
        peak = max(peak, float(np.max(np.abs(d.dref))))
    assert peak > 1e-4
    assert worst <= 1e-4 * peak + 1e-7


def test_point_output_cl_twin():
    md = paper_like_model(eta=0.2743, phi_eta=[0.06, -0.12]).quantized()
    errs, xs, us = _closed_loop_compare(md, "cl")
    assert errs.max() <= TOL
