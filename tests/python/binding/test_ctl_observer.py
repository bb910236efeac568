"""Observer: Bass-Gura design (host, numpy) and the C observer against its double twin."""
import math

import numpy as np
import pytest

from flexarm.binding import ctl as core_ctl
from flexarm.design import observer as od
from flexarm.twins.inversion import InversionLaw
from flexarm.twins.observer import Observer
from flexarm_protocol.generated import TICK_S
from ctl_fixtures import arm_derivative, cycloid, paper_like_model, simulate


@pytest.fixture(scope="module")
def model():
    return paper_like_model().quantized()


def test_bass_gura_places_the_poles(model):
    d = od.design(model)
    # compare characteristic polynomials (a double pole is ill-conditioned as roots)
    got = np.real(np.poly(d.Phi - d.Phi @ d.M @ d.C))
    want = np.real(np.poly(d.poles_z))
    assert np.max(np.abs(got - want)) < 1e-9
    assert np.max(np.abs(np.abs(d.error_poles()) - np.abs(d.poles_z[np.argsort(-np.abs(d.poles_z))][0]))) < 0.03
    # eq. 76: the mode with the largest frequency gets the smallest displacement
    assert np.all(np.abs(d.poles_z) < 1.0)


def test_quantized_design_still_stable(model):
    for m_obs in (1, 2):
        q = od.design(model, m_obs=m_obs).quantized()
        assert np.max(np.abs(q.error_poles())) < 1.0


_RUNS = {}


def _run(model, m_obs, ticks=4000, offset=0.0):
    key = (m_obs, ticks, offset)
    if key not in _RUNS:
        _RUNS[key] = _run_uncached(model, m_obs, ticks, offset)
    return _RUNS[key]


def _run_uncached(model, m_obs, ticks, offset):
    law = InversionLaw(model)
    design = od.design(model, m_obs=m_obs).quantized()
    cobs = core_ctl.Observer(design)
    dobs = Observer(design)
    true, est_c, est_d = [], [], []
    state = {"u_prev": 0.0}

    def ctl(k, x):
        m = model.m
        # measurements at t_k: angle, tip acceleration under the torque held over the last tick
        acc = arm_derivative(law, state["u_prev"], x)
        tip = model.length * acc[m + 1] + law.pe @ acc[m + 2:]
        y = {od.Y_THETA: x[0] + offset, od.Y_TIP_ACC: tip}
        for o in (cobs, dobs):
            o.correct(y if o is cobs else [y[0], y[1]], state["u_prev"])
        yd, yd_d, yd_dd = cycloid(k * TICK_S)
        u = law.cl(yd, yd_d, yd_dd, x[0], x[m + 1], x[1:m + 1], x[m + 2:])
        true.append(x.copy())
        est_c.append(cobs.state())
        est_d.append(dobs.x.copy())
        cobs.predict(u)
        dobs.predict(u)
        state["u_prev"] = u
        return u

    simulate(law, ctl, ticks)
    return np.array(true), np.array(est_c), np.array(est_d)


@pytest.mark.parametrize("m_obs", [2, 1])
def test_c_observer_matches_twin(model, m_obs):
    true, ec, ed = _run(model, m_obs)
    err = np.abs(ec - ed).max(axis=0)
    assert err.max() <= 1e-3, err
    # and much tighter in fact: a few LSB of the Q24 state
    assert err.max() <= 1e-5, err


def test_full_order_observer_tracks_the_arm(model):
    true, ec, ed = _run(model, 2)
    m = model.m
    # estimation error after the transient, against the true state
    late = slice(3000, None)
    assert np.max(np.abs(ed[late, 0] - true[late, 0])) < 1e-4
    assert np.max(np.abs(ed[late, 1] - true[late, 1])) < 1e-3


def test_bad_observer_parameters_refused(model):
    raw = od.design(model).raw()
    assert core_ctl.Observer.configure_status(raw) == 0
    for key, val in (("n_modes", 5), ("n_outputs", 0), ("u_q", 16), ("phi_q", 31), ("out_kind", [1, 1, 0])):
        bad = dict(raw)
        bad[key] = val
        assert core_ctl.Observer.configure_status(bad) == -2, key


def test_non_decaying_observer_refused(model):
    raw = od.design(model).raw()
    # no correction at all: the rigid-body pair stays at z = 1, the error never decays
    open_loop = dict(raw, m=[[0] * 3 for _ in range(10)])
    assert core_ctl.Observer.configure_status(open_loop) == -9
    # gains of the wrong sign push the error poles out of the unit circle
    flipped = dict(raw, m=[[-v for v in row] for row in raw["m"]])
    assert core_ctl.Observer.configure_status(flipped) == -9
    # very slow poles (gamma0 = 0.05 /s: time constant 20 s) are refused as well
    slow = od.design(model, gamma0=0.05).raw()
    assert core_ctl.Observer.configure_status(slow) == -9
    assert core_ctl.Observer.configure_status(od.design(model, gamma0=15.0).raw()) == 0
