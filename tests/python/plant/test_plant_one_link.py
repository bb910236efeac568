"""One-link arm (De Luca-Siciliano): section-5 reconstruction, Gamma(eta), energy, equilibria."""
import math

import numpy as np
import pytest

import sim_plant
from sim_plant import one_link

FT = 0.3048


def test_section5_frequencies():
    p = sim_plant.make_plant("one_link", noise=False)
    f, z = p.modes()  # joint locked: the clamped-mass modes
    assert f[0] == pytest.approx(2.12, rel=0.05)
    assert f[1] == pytest.approx(14.3, rel=0.05)
    assert all(abs(v) < 1e-9 for v in z)  # F = 0 by default
    # the paper's equivalent springs are used as K, in lbf/ft
    assert p.k / one_link.LBF_PER_FT == pytest.approx([5.54, 198.56], rel=1e-12)


def test_gamma_first_zero_reproduces_fig14():
    g = sim_plant.gamma_samples(count=801)
    assert g["gamma"][0] == 1.0
    assert g["eta_star_ft"] == pytest.approx(0.934, rel=0.10)
    assert g["eta_star_ft"] == pytest.approx(0.934, rel=0.02)  # what the fit achieves
    # the points beyond eta* are in opposite phase up to the second node (~3.65 ft)
    eta = np.array(g["eta_ft"])
    gam = np.array(g["gamma"])
    mid = (eta > 1.1) & (eta < 3.4)
    assert np.all(gam[mid] < 0)
    assert gam[-1] > 0  # whipping tip


def test_gamma_is_initial_point_acceleration_distribution():
    """Fig. 14: at t = 0 from rest, y''(eta) = Gamma(eta) * theta''."""
    p = sim_plant.make_plant("one_link", noise=False)
    x = p.state_vector()
    thdd, dd = p._accel(x, 1.0)
    eta = np.linspace(0.1, p.length, 25)
    ydd = thdd + (np.array(dd) @ p.mode_set.phi(eta / p.length)) / eta
    assert np.allclose(ydd, p.gamma(eta) * thdd, rtol=1e-10, atol=1e-12)


def test_fit_reproduces_constants():
    r = one_link.fit_section5()
    assert r["mass_ratio"] == pytest.approx(one_link.FIT_MASS_RATIO, rel=2e-3)
    assert r["link_mass_slug"] == pytest.approx(one_link.FIT_LINK_MASS_SLUG, rel=2e-3)
    assert r["inertia_ratio"] < 1e-6


def test_double_load_and_passive_damping():
    nom = sim_plant.make_plant("one_link", noise=False)
    dbl = sim_plant.make_plant("one_link", noise=False, load_scale=2)
    assert dbl.payload[0] == pytest.approx(2 * nom.payload[0])
    assert dbl.modes()[0][0] < nom.modes()[0][0]
    pd = sim_plant.make_plant("one_link", noise=False, passive_damping=1)
    k_paper = pd.k / one_link.LBF_PER_FT
    assert pd.f / one_link.LBF_PER_FT == pytest.approx(0.2 * np.sqrt(k_paper), rel=1e-12)
    f, z = pd.modes()
    assert all(0.3 < v < 1.0 for v in z)


@pytest.mark.parametrize("modes", [2, 3])
def test_energy_conserved_free_joint(modes):
    """F = 0, torque mode, zero torque: energy constant to 1e-6 over 10 s (nonlinear terms on)."""
    p = sim_plant.make_plant("one_link", noise=False, modes=modes)
    x = p.state_vector()
    m = modes
    x[m + 1] = 2.0          # joint spinning at 2 rad/s
    x[1] = 0.02             # 2 cm first-mode deflection
    x[2] = -0.002
    x[m + 2] = 0.05
    p.set_state(x)
    e0 = p.energy()
    for _ in range(10000):
        p.advance([0])
    e1 = p.energy()
    assert abs(e1 - e0) / e0 < 1e-6
    assert abs(p.state_vector()[0]) > 5.0  # it really moved


def test_static_equilibrium_any_angle():
    p = sim_plant.make_plant("one_link", noise=False, theta1_deg=30)
    r0 = p.sample()
    for _ in range(500):
        r = p.advance([0])
    assert p.state_vector() == [math.radians(30), 0, 0, 0, 0, 0]
    assert r.encoder == r0.encoder and r.accel == (0,) and r.strain == (0,)


def test_deflection_decays_to_equilibrium_with_passive_damping():
    p = sim_plant.make_plant("one_link", noise=False, passive_damping=1, amplifier="velocity")
    x = p.state_vector()
    x[1] = 0.01
    p.set_state(x)
    for _ in range(5000):
        p.advance([0])
    s = p.true_state()
    assert abs(s["delta"][0]) < 1e-6 and abs(s["theta_dot"][0]) < 1e-5


def test_link_point_angle_and_endpoint_error():
    p = sim_plant.make_plant("one_link", noise=False)
    x = p.state_vector()
    x[1] = 0.01
    p.set_state(x)
    st = p.true_state()
    L = p.length
    y_tip = p.link_point_angles([L])[0]
    assert y_tip == pytest.approx(st["tip_deflection"] / L)
    assert st["tip_position"][1] == pytest.approx(st["tip_deflection"])
    assert p.endpoint_error(0.0)[1] == pytest.approx(st["tip_deflection"])
    with pytest.raises(ValueError):
        p.link_point_angles([0.0])


def test_torque_step_response():
    """Current loop: first-order lag of 1 kHz bandwidth, exact at the tick instants."""
    p = sim_plant.make_plant("one_link", noise=False)
    p.advance([16384])
    tau = p.trace.as_arrays()["torque"]
    target = p.config["torque_per_volt"] * 16384 * 10 / 32767
    tc = 1 / (2 * math.pi * p.config["torque_bandwidth_hz"])
    assert tau[1] == pytest.approx(target * (1 - math.exp(-p.dt / tc)), rel=1e-12)
    # early motion is the rigid-body response theta = tau t^2 / (2 J_eff) to first order
    for _ in range(9):
        p.advance([16384])
    th = p.true_state()["theta"][0]
    assert 0 < th < target * 0.01 ** 2 / (2 * (p.b11_0 - p.s))


def test_q0_and_conflicts():
    p = sim_plant.make_plant("one_link", q0="0.5")
    assert p.state_vector()[0] == 0.5
    with pytest.raises(ValueError):
        sim_plant.make_plant("one_link", q0="0.5", theta1_deg=3)
    with pytest.raises(ValueError):
        sim_plant.make_plant("one_link", load_scale=-1)
    with pytest.raises(ValueError):
        sim_plant.make_plant("one_link", amplifier="current")
