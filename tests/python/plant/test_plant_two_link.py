"""Two-link arm (Hillsley-Yurkovich): Table 1, damping, coupling, energy, both code paths."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import sim_plant
from sim_plant import devices, two_link
from sim_plant.two_link import TwoLinkArm

UPPER = dict(zip(two_link.TABLE1_ELBOW_DEG, two_link.TABLE1_UPPER_HZ))
FORE = dict(zip(two_link.TABLE1_ELBOW_DEG, two_link.TABLE1_FOREARM_HZ))


@pytest.mark.parametrize("modes_per_link", [1, 2])
def test_table1_frequencies_and_trends(modes_per_link):
    rows = two_link.table1(modes_per_link=modes_per_link)
    up = [r[1][0] for r in rows]
    fo = [r[1][1] for r in rows]
    for (e, (f1, f2), _), u, f in zip(rows, up, fo):
        assert f1 == pytest.approx(UPPER[e], rel=0.10)
        assert f2 == pytest.approx(FORE[e], rel=0.10)
        if modes_per_link == 1:  # the fitted model
            assert f1 == pytest.approx(UPPER[e], rel=0.02)
            assert f2 == pytest.approx(FORE[e], rel=0.02)
    # trends of Table 1: the upper-arm mode rises, the forearm mode falls as the angle closes
    assert up[-1] > up[0] and all(b >= a - 1e-3 for a, b in zip(up, up[1:]))
    assert fo[-1] < fo[0] and all(b < a for a, b in zip(fo, fo[1:]))


def test_damping_ratios():
    for e, _, (z1, z2) in two_link.table1():
        assert z1 == pytest.approx(0.11, rel=0.10)
        assert z2 == pytest.approx(0.065, rel=0.15)
        if e == 90.0:
            assert z1 == pytest.approx(0.11, rel=0.01)
            assert z2 == pytest.approx(0.065, rel=0.01)


def test_fit_is_a_least_squares_optimum():
    r = two_link.fit_table1()
    for k in ("elbow_mass", "stiffness_factor_1", "stiffness_factor_2", "velocity_loop_gain_1",
              "zeta_2"):
        assert r[k] == pytest.approx(two_link.FIT[k], rel=0.01)
    assert max(abs(v) for v in r["residuals"]) < 0.02


def test_boundary_conditions_change_modes():
    p = sim_plant.make_plant("two_link", noise=False, elbow_deg=90)
    locked = p.modes("locked")[0]
    free = p.modes("free")[0]
    servo = p.modes("servo")[0]
    assert free[0] > 2 * locked[0]  # free joints: pinned-pinned, much stiffer first mode
    assert servo != locked
    assert all(np.diff(free) > 0) and all(np.diff(servo) > 0)


class Generic(TwoLinkArm):
    """One mode per link on the generic path (_ListDynamics) instead of _ScalarDynamics."""
    _generic_only = True


def test_scalar_and_generic_paths_agree():
    """The two pure-float right-hand sides (one mode per link written out, and the loops
    over any number of modes) on the same states and along the same run."""
    cfg = dict(noise=False, amplifier="torque", joint_friction_2=0.01)
    fast = sim_plant.make_plant("two_link", **cfg)
    slow = Generic(**cfg)
    assert type(fast._dyn).__name__ == "_ScalarDynamics" and type(slow._dyn).__name__ == "_ListDynamics"
    nd = fast.ndof
    scale = np.array([1, 1] + [0.05] * (nd - 2) + [2, 2] + [0.3] * (nd - 2))
    rng = np.random.default_rng(5)
    for _ in range(5):
        x = list(map(float, rng.normal(size=2 * nd) * scale))
        a = np.array(fast._qdd(x, (0.4, -0.05)))
        b = np.array(slow._qdd(x, (0.4, -0.05)))
        assert np.allclose(a, b, rtol=1e-11, atol=1e-12)
        assert fast.energy(x) == pytest.approx(slow.energy(x), rel=1e-12)
    for k in range(50):
        cmd = [int(8000 * math.sin(k / 7)), int(-5000 * math.cos(k / 5))]
        ra, rb = fast.advance(cmd), slow.advance(cmd)
        assert ra.encoder == rb.encoder
    assert np.allclose(fast.state_vector(), slow.state_vector(), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("modes_per_link", [2, 3])
def test_generic_path_mass_matrix_symmetric_positive_definite(modes_per_link):
    """More modes per link run only the generic path: its M(q) is symmetric and positive
    definite at random deformed states (the brute-force kinetic energy of
    test_plant_two_link_kinetics checks its entries). Without the centrifugal-stiffening
    term: its -G delta^2 in the Omega entries is a small-deflection approximation that
    may make M indefinite at the large deflections drawn here."""
    p = sim_plant.make_plant("two_link", noise=False, modes_per_link=modes_per_link,
                             geometric_stiffening=False)
    assert type(p._dyn).__name__ == "_ListDynamics"
    nd = p.ndof
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.normal(size=nd) * np.r_[1.0, 1.0, [0.05] * (nd - 2)]
        m = p._mass(q)
        assert np.allclose(m, m.T, rtol=0, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(m) > 0)


def _free_spin(p):
    nd = p.ndof
    x = p.state_vector()
    x[nd] = 1.5       # shoulder spinning
    x[nd + 1] = -2.0  # elbow spinning
    x[2] = 0.02
    x[2 + p.n1] = -0.01
    x[nd + 2] = 0.1
    p.set_state(x)


@pytest.mark.parametrize("modes_per_link,ticks", [(1, 10000), (2, 1500)])
def test_energy_conserved_free_joints(modes_per_link, ticks):
    p = sim_plant.make_plant("two_link", noise=False, amplifier="torque",
                             damping_ratios="0", modes_per_link=modes_per_link, elbow_deg=120)
    _free_spin(p)
    e0 = p.energy()
    for _ in range(ticks):
        p.advance([0, 0])
    assert abs(p.energy() - e0) / e0 < 1e-6
    assert abs(p.state_vector()[1] - p.q0[1]) > 1.0  # large elbow motion: coupling exercised


def test_static_equilibrium_and_decay():
    p = sim_plant.make_plant("two_link", noise=False, elbow_deg=45, theta1_deg=10)
    x0 = p.state_vector()
    r0 = p.sample()
    for _ in range(300):
        r = p.advance([0, 0])
    assert p.state_vector() == x0
    assert r.accel == (0, 0) and r.encoder == r0.encoder
    x = list(x0)
    x[2] = 0.02
    p.set_state(x)
    for _ in range(8000):
        p.advance([0, 0])
    s = p.true_state()
    assert abs(s["delta"][0][0]) < 2e-5 and abs(s["delta"][1][0]) < 2e-5


def test_velocity_mode_step_response():
    """The analog velocity loop: the shoulder rate follows velocity_per_volt * V as a low-pass."""
    p = sim_plant.make_plant("two_link", noise=False, elbow_deg=90)
    code = 3277  # 1.0 V
    w_ref = p.config["velocity_per_volt_1"] * code * 10 / 32767
    rates = []
    for _ in range(3000):
        p.advance([code, 0])
        rates.append(p.true_state()["theta_dot"][0])
    rates = np.array(rates)
    assert rates[-1] == pytest.approx(w_ref, rel=0.02)
    assert rates[2] < 0.9 * w_ref  # low-pass (input filter, loop, arm) not instantaneous
    assert np.max(rates) < 1.5 * w_ref
    # torque limit: a full-scale step saturates the amplifier at first
    q = sim_plant.make_plant("two_link", noise=False)
    q.advance([32767, 32767])
    tr = q.trace.as_arrays()
    for j in (1, 2):  # on the motor line: limit * (1 - w / no-load speed)
        lim = q.config[f"torque_limit_{j}"] * (1 - tr[f"theta{j}_dot"][1]
                                                / q.config[f"no_load_speed_{j}"])
        assert tr[f"tau{j}"][1] == pytest.approx(lim, rel=1e-12)
        assert 0.8 * q.config[f"torque_limit_{j}"] < lim < q.config[f"torque_limit_{j}"]


def test_accelerometer_sees_tangential_and_centripetal():
    p = sim_plant.make_plant("two_link", noise=False, amplifier="torque", elbow_deg=180)
    nd = p.ndof
    x = p.state_vector()
    x[nd] = 2.0  # rigid spin at 2 rad/s, extended
    p.set_state(x)
    st = p.true_state()
    L1, L2 = p.links[0].length, p.links[1].length
    ax1 = st["tip_accel_link_frame"][0][0]
    ax2 = st["tip_accel_link_frame"][1][0]
    assert ax1 == pytest.approx(-4.0 * L1, rel=0.02)          # centripetal, link frame
    assert ax2 == pytest.approx(-4.0 * (L1 + L2), rel=0.02)
    # tangential: torque from rest gives a = L * thetadd plus flexible terms
    q = sim_plant.make_plant("two_link", noise=False, amplifier="torque", accel_noise_density=0)
    for _ in range(3):
        r = q.advance([10000, 0])
    s = q.true_state()
    expect = [round(a / devices.G0 * 32767 / 5) for a in s["tip_accel_sensor"]]
    assert list(r.accel) == expect and r.accel[0] != 0


def test_encoders_two_link():
    p = sim_plant.make_plant("two_link", noise=False, theta1_deg=90, elbow_deg=90)
    r = p.sample()
    assert r.encoder == (1800, 500)
    p = sim_plant.make_plant("two_link", noise=False, theta1_deg=90, encoder_cpr=1048576)
    assert p.sample().encoder[0] == 262144
    with pytest.raises(ValueError):
        sim_plant.make_plant("two_link", elbow_deg=90, theta2_deg=10)


class _Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


@pytest.fixture
def cli(capsys):
    """flexarm-plant in-process (the console script is checked once by subprocess)."""
    from sim_plant.cli import main

    def run(*args):
        try:
            rc = main(list(args))
        except SystemExit as exc:
            rc = exc.code
        out = capsys.readouterr()
        return _Result(rc, out.out, out.err)
    return run


def test_console_script_runs():
    r = subprocess.run([sys.executable, "-m", "sim_plant.cli", "modes", "--model", "two_link",
                        "--config", "elbow_deg=bent", "--json"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and "elbow_deg" in r.stderr


def test_cli_modes_table1(cli):
    r = cli("modes", "--model", "two_link", "--config", "elbow_deg=45", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["damped_frequencies_hz"][0] == pytest.approx(1.172, rel=0.05)
    assert out["damped_frequencies_hz"][1] == pytest.approx(2.344, rel=0.05)
    assert out["frequencies_hz"] == sorted(out["frequencies_hz"])
    r = cli("modes", "--model", "two_link", "--config", "joints=free", "--json")
    assert json.loads(r.stdout)["joints"] == "free"


@pytest.mark.parametrize("args", [
    ("modes", "--model", "nope", "--json"),
    ("modes", "--model", "two_link", "--config", "wings=2", "--json"),
    ("modes", "--model", "two_link", "--config", "joints=glued", "--json"),
    ("modes", "--model", "two_link", "--config", "length_1=-0.75", "--json"),
    ("modes", "--model", "one_link", "--config", "modes", "--json"),
    ("modes", "--json"),
    ("gamma", "--model", "two_link", "--json"),
    ("gamma", "--model", "one_link", "--samples", "1", "--json"),
])
def test_cli_bad_config_one_line(cli, args):
    r = cli(*args)
    assert r.returncode not in (0, None)
    assert r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1


def test_cli_gamma_and_one_link_modes(cli):
    r = cli("gamma", "--model", "one_link", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["eta_star_ft"] == pytest.approx(0.934, rel=0.10)
    assert len(out["eta_ft"]) == len(out["gamma"]) > 10
    r = cli("gamma", "--model", "one_link", "--config", "load_scale=2", "--json")
    assert json.loads(r.stdout)["eta_star_ft"] != out["eta_star_ft"]
    r = cli("modes", "--model", "one_link", "--json")
    f = json.loads(r.stdout)["frequencies_hz"]
    assert f[0] == pytest.approx(2.12, rel=0.05) and f[1] == pytest.approx(14.3, rel=0.05)


@pytest.mark.parametrize("elbow", two_link.TABLE1_ELBOW_DEG)
def test_table1_experiment_in_time_domain(elbow):
    """Section 3.2 procedure: forearm bracketed at the angle, a pulse voltage on the upper-arm
    actuator (a ~20 deg slew), tip accelerations recorded; their spectra peak at Table 1."""
    p = sim_plant.make_plant("two_link", noise=True, elbow_deg=elbow, elbow_locked=True)
    th2 = p.state_vector()[1]
    ticks = 0
    while math.degrees(p.state_vector()[0]) < 16.0 and ticks < 1000:
        p.advance([32767, 5000])  # the elbow command goes into the bracket
        ticks += 1
    acc = [p.advance([0, 0]).accel for _ in range(6000)]
    assert math.degrees(p.state_vector()[0]) == pytest.approx(20, abs=6)
    assert p.state_vector()[1] == th2
    a1 = np.array([a[0] for a in acc], dtype=float)
    a2 = np.array([a[1] for a in acc], dtype=float)

    def peak(x, lo, hi):
        x = (x - x.mean()) * np.hanning(len(x))
        n = 8 * len(x)
        spec = np.abs(np.fft.rfft(x, n))
        f = np.fft.rfftfreq(n, p.dt)
        band = (f > lo) & (f < hi)
        return f[band][np.argmax(spec[band])]
    assert peak(a1, 0.6, 1.7) == pytest.approx(UPPER[elbow], rel=0.05)
    assert peak(a2, 1.9, 3.5) == pytest.approx(FORE[elbow], rel=0.05)


def test_elbow_locked_both_paths():
    a = sim_plant.make_plant("two_link", noise=False, elbow_deg=90, elbow_locked=True)
    b = Generic(noise=False, elbow_deg=90, elbow_locked=True)
    for _ in range(200):
        a.advance([20000, 20000])
        b.advance([20000, 20000])
    assert np.allclose(a.state_vector(), b.state_vector(), rtol=1e-9, atol=1e-12)
    assert a.state_vector()[1] == pytest.approx(math.pi / 2)
    with pytest.raises(ValueError):
        x = a.state_vector()
        x[a.ndof + 1] = 1.0
        a.set_state(x)


def test_centrifugal_stiffening_keeps_a_fast_spin_bounded():
    """Without the foreshortening term the assumed-mode model softens by -Omega^2 Mphi and a
    9 rad/s spin makes the upper arm diverge; with it the deflection stays put."""
    out = {}
    for gs in (True, False):
        p = sim_plant.make_plant("two_link", noise=False, amplifier="torque", elbow_locked=True,
                                 geometric_stiffening=gs, damping_ratios="0")
        x = p.state_vector()
        x[p.ndof] = 9.0
        x[2] = 0.001
        p.set_state(x)
        peak = 0.0
        for _ in range(3000):
            p.advance([0, 0])
            peak = max(peak, abs(p.state_vector()[2]))
        out[gs] = peak
    assert out[True] < 0.0011
    assert out[False] > 0.05
