"""The NBS link (Lee et al.): FEM beam, static pose against the paper, dynamics (energy,
torques, linearisation), sensors, determinism, bad input, CLI."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import sim_plant
from sim_plant import beam as cbeam
from sim_plant import devices, nbs_cases, nbs_check, nbs_link
from sim_plant.fem_beam import FemBeam, element_stiffness

PY = sys.executable


def plant(case="fig7", **over):
    cfg = nbs_cases.case_config(case)
    cfg.setdefault("noise", False)
    cfg.update(over)
    return sim_plant.make_plant("nbs_link", **cfg)


# --- the beam element and the assembled FEM (eqs. 13-19) ---------------------------------
def test_element_matrix_is_the_hermite_beam_reordered():
    ei, le = 3.7, 0.4
    k = element_stiffness(ei, le)
    # standard order [w1, s1, w2, s2]
    std = ei / le ** 3 * np.array([[12, 6 * le, -12, 6 * le], [6 * le, 4 * le ** 2, -6 * le, 2 * le ** 2],
                                   [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le ** 2, -6 * le, 4 * le ** 2]])
    p = [0, 2, 1, 3]        # the paper's [U_{i-1}, U_i, S_{i-1}, S_i]
    assert np.allclose(k, std[np.ix_(p, p)])
    assert np.allclose(k, k.T)


def test_static_deflection_exact_for_nodal_loads():
    """Cubic elements give the exact Euler-Bernoulli nodal deflection under nodal loads:
    w(L) = sum_j F_j x_j^2 (3L - x_j) / (6 EI)."""
    b = FemBeam(3.048, 0.0254, 0.02286, 6.895e10, 2713.0, 12, {12: 18.1})
    u = b.static_deflection(-9.81)
    f = b.node_mass[1:] * -9.81
    x = b.X[1:]
    L = b.length
    exact = np.sum(f * x ** 2 * (3 * L - x) / (6 * b.ei))
    assert u[-1] == pytest.approx(exact, rel=1e-10)
    # slopes (eq. 17): exact too, w'(L) = sum F x^2 / (2 EI)
    assert b.slopes(u)[-1] == pytest.approx(np.sum(f * x ** 2 / (2 * b.ei)), rel=1e-10)


def test_fem_first_mode_converges_to_the_continuous_clamped_mass_beam():
    """Lumped-mass FEM (n = 12) against the frequency equation of a uniform cantilever with
    a tip mass (sim_plant.beam), for the Fig. 7 and Fig. 10 arms."""
    for case in ("fig7", "fig10"):
        c = nbs_cases.case_config(case)
        p = plant(case)
        b = p.beam
        mu = b.beam_mass / b.length
        beta1 = cbeam.clamped_mass_betas(p.payload_mass / b.beam_mass, 0.0, 1)[0]
        w1 = beta1 ** 2 * math.sqrt(b.ei / (mu * b.length ** 4))
        assert b.omega[0] == pytest.approx(w1, rel=5e-3), case
        assert c["elements"] == 12


def test_modes_are_mass_orthonormal_and_damping_is_modal():
    p = plant(damping=0.02)
    b = p.beam
    z = b.Z
    assert np.allclose(z.T @ b.m @ z, np.eye(b.n), atol=1e-10)                     # eq. 91
    assert np.allclose(z.T @ b.K @ z, np.diag(b.omega ** 2), rtol=1e-9, atol=1e-6)
    assert np.allclose(z.T @ p.D @ z, np.diag(2 * 0.02 * b.omega), rtol=1e-9, atol=1e-9)  # eq. 93
    f, zeta = p.modes()
    assert all(v == pytest.approx(0.02, abs=1e-9) for v in zeta)


def test_etd_coefficients_against_the_matrix_exponential():
    """E, E2, Q and the constant-forcing sum F1 + 4 F2 + F3 = L^-1 (e^(Lh) - I) against
    scipy's expm, for slow modes (the series branch) and fast ones, damped or not."""
    import scipy.linalg
    h = 1e-3 / 6
    omega = np.array([1.5, 40.0, 900.0, 36000.0])
    for beta in (0.0, 0.05):
        c = nbs_link.etd_coefficients(omega, beta, h)
        for i, w in enumerate(omega):
            L = np.array([[0.0, 1.0], [-w * w, -2 * beta * w]])
            E, E2 = scipy.linalg.expm(L * h), scipy.linalg.expm(L * h / 2)
            assert np.allclose([c["E"][k][i] for k in range(4)], E.ravel(), rtol=1e-10, atol=1e-14)
            assert np.allclose([c["E2"][k][i] for k in range(4)], E2.ravel(), rtol=1e-10, atol=1e-14)
            q = np.linalg.solve(L, E2 - np.eye(2))[:, 1]
            assert np.allclose([c["Q"][0][i], c["Q"][1][i]], q, rtol=1e-8, atol=1e-16)
            phi1 = np.linalg.solve(L, E - np.eye(2))[:, 1]
            tot = [c["F1"][k][i] + 4 * c["F2"][k][i] + c["F3"][k][i] for k in range(2)]
            assert np.allclose(tot, phi1, rtol=1e-8, atol=1e-16)


# --- the static pose against the paper (Figs. 6-10) --------------------------------------
def hand_check_phi_f(case):
    """Small-deflection cantilever, tip payload + own weight, normal gravity at phi^f,
    phi^f = phi^t - asin(deflection / r^t) (independent of the FEM)."""
    c = nbs_cases.case_config(case)
    ro, ri, L = c["r_outer_m"], c["r_inner_m"], c["length_m"]
    ei = c["youngs_pa"] * math.pi / 4 * (ro ** 4 - ri ** 4)
    q = c["density_kg_m3"] * math.pi * (ro ** 2 - ri ** 2) * 9.81
    tip = c["payload_n"] * L ** 3 / (3 * ei) + q * L ** 4 / (8 * ei)
    phit = math.radians(c["target_phi_deg"])
    phi = phit
    for _ in range(100):
        phi = phit - math.asin(tip * math.sin(phi) / c["target_r_m"])
    return math.degrees(phi)


@pytest.mark.parametrize("case", list(nbs_cases.CASES))
def test_static_pose_against_the_paper(case):
    sp = plant(case).static_pose()
    paper = nbs_cases.CASES[case]["paper"]
    assert sp["payload_ratio"] == pytest.approx(paper["payload_ratio"], rel=0.02)
    assert sp["theta_f_deg"] == pytest.approx(45.0)
    assert sp["phi_f_deg"] == pytest.approx(hand_check_phi_f(case), abs=0.05)
    if case == "fig6":
        # reported, not fitted: the paper prints 43.07 deg, its own equations give 44.3 deg
        assert sp["phi_f_deg"] == pytest.approx(44.32, abs=0.05)
        assert abs(sp["phi_f_deg"] - paper["phi_f_deg"]) > 1.0
    else:
        assert sp["phi_f_deg"] == pytest.approx(paper["phi_f_deg"], abs=0.5)


@pytest.mark.parametrize("case", list(nbs_cases.CASES))
def test_static_pose_satisfies_eqs_25_28_29(case):
    p = plant(case)
    sp = p.static_pose()
    c = p.config
    phif = math.radians(sp["phi_f_deg"])
    lpd, dlt, r = sp["l_plus_d_m"], sp["tip_uz_m"], c["target_r_m"]
    assert lpd ** 2 + dlt ** 2 == pytest.approx(r ** 2, rel=1e-12)                       # eq. 28
    assert math.cos(phif) * lpd + math.sin(phif) * dlt == pytest.approx(
        r * math.cos(math.radians(c["target_phi_deg"])), abs=1e-9)                       # eq. 29
    uz = np.array(sp["static_deflection_m"])
    assert np.allclose(np.linalg.solve(p.beam.m, p.beam.K @ uz), -9.81 * math.sin(phif))  # eq. 25
    assert np.allclose(sp["tip_xyz_m"], sp["target_xyz_m"], atol=1e-9)
    assert sp["d_m"] == pytest.approx(lpd - c["length_m"])


def test_paper_units_converted_once():
    c = nbs_cases.case_config("fig9")
    assert c["length_m"] == pytest.approx(9.144) and c["target_r_m"] == pytest.approx(9.398)
    assert c["r_outer_m"] == pytest.approx(0.0508) and c["r_inner_m"] == pytest.approx(0.04826)
    assert c["youngs_pa"] == pytest.approx(6.895e10) and c["density_kg_m3"] == pytest.approx(2713.0)
    assert c["payload_n"] == pytest.approx(177.93, abs=0.01)
    # the model's defaults are the common parameters with the Fig. 7 arm
    defaults = sim_plant.parameters("nbs_link")
    for k, v in nbs_cases.case_config("fig7").items():
        assert defaults[k]["default"] == v, k


# --- kinematics (eqs. 2-11) ----------------------------------------------------------
def test_q_is_a_rotation_and_p_r_are_its_derivatives():
    def traj(t):
        return 0.3 + 0.7 * t - 0.4 * t * t, 1.1 - 0.5 * t + 0.9 * t * t
    t, h = 0.37, 1e-4
    th, ph = traj(t)
    q = nbs_link.q_matrix(th, ph)
    assert np.allclose(q.T @ q, np.eye(3)) and np.linalg.det(q) == pytest.approx(1.0)      # eq. 3
    qm, qp = nbs_link.q_matrix(*traj(t - h)), nbs_link.q_matrix(*traj(t + h))
    qd = (qp - qm) / (2 * h)
    qdd = (qp - 2 * q + qm) / (h * h)
    thd, phd = 0.7 - 0.8 * t, -0.5 + 1.8 * t
    assert np.allclose(q.T @ qd, nbs_link.w_matrix(ph, thd, phd), atol=1e-7)              # eq. 11
    assert np.allclose(q.T @ qdd, nbs_link.p_matrix(ph, thd, phd, -0.8, 1.8), atol=1e-5)  # eq. 10


def test_forcing_is_eqs_21_22_at_the_papers_special_case():
    # eq. 12: phi = pi/2, phi_d = phi_dd = 0 -> F_y = -(th_dd (X + d) - th_d^2 U_y)
    fx, fy, fz = nbs_link.forcing(math.pi / 2, 0.8, 0.0, 2.0, 0.0, 1.5, 0.1, -0.2, 0.3, 0.4, 9.81)
    assert fy == pytest.approx(-(2.0 * 1.5 - 0.8 ** 2 * 0.1), abs=1e-12)
    assert fz == pytest.approx(-9.81, abs=1e-12)


# --- dynamics ------------------------------------------------------------------------
def test_energy_conserved_without_damping_and_drive_input():
    """Joints held by their loops at zero command, beam released straight at phi = 45 deg:
    kinetic + elastic + gravitational energy stays constant over a 2 s run."""
    p = plant(initial_deflection="none", phi0_deg=45.0)
    e0 = p.energy()
    for _ in range(2000):
        p.advance([0, 0])
    e = p.trace.as_arrays()["energy"]
    uz = p.trace.as_arrays()["tip_uz"]
    assert np.ptp(uz) > 0.2                      # it does swing (the static droop is 0.16 m)
    assert np.max(np.abs(e - e0)) < 1e-9 * abs(e0)


def test_jacobi_integral_conserved_in_a_steady_spin():
    """Constant theta rate, phi fixed, no acceleration input (u = 0): in the frame turning
    about the vertical the Jacobi integral T2 - T0 + V is conserved; this exercises the
    Coriolis and centrifugal terms of eqs. 21-22."""
    p = plant(initial_deflection="none", phi0_deg=60.0)
    code = 16000
    w = p.config["velocity_per_volt"] * devices.dac_volts(code)
    sv = p.state_vector()
    sv[2 + 2 * p.n] = w
    p.set_state(sv)

    def jacobi():
        return nbs_check.jacobi_integral(p)

    j0 = jacobi()
    js = []
    for _ in range(1500):
        p.advance([code, 0])
        js.append(jacobi())
    assert abs(p.nodal_state()["theta_dot"] - w) < 1e-12
    assert np.ptp(p.trace.as_arrays()["energy"]) > 10.0     # the drive does work on the arm
    assert np.max(np.abs(np.array(js) - j0)) < 1e-9 * abs(j0)


def test_power_balance_identity_with_the_joint_torques_of_eqs_30_31():
    """dE/dt along the equations of motion = T_theta theta_d + T_phi phi_d - U_d^T D U_d,
    at random states and joint accelerations (energy, eq. 89 and eqs. 30-31 agree)."""
    rng = np.random.default_rng(3)
    for damping, hub in ((0.0, 0.0), (0.03, 2.5)):
        p = plant(damping=damping, hub_mass_kg=hub, hub_inertia_kg_m2=0.3 * hub)
        n = p.n
        for _ in range(3):
            v = np.array(p.state_vector())
            v[0:2] = rng.uniform(-1, 1), rng.uniform(0.3, 2.8)
            v[2:2 + 2 * n] += rng.normal(0, 0.05, 2 * n)
            v[2 + 2 * n:4 + 2 * n] = rng.normal(0, 1.0, 2)
            v[4 + 2 * n:] = rng.normal(0, 0.3, 2 * n)
            thdd, phdd = rng.normal(0, 3.0, 2)
            x = p.internal_state(v)
            ayy, azz = p.beam_accel(x, thdd, phdd)
            vdot = np.concatenate((v[2 + 2 * n:4 + 2 * n], v[4 + 2 * n:], [thdd, phdd], ayy, azz))
            eps = 1e-6
            de = (p.energy(p.internal_state(v + eps * vdot))
                  - p.energy(p.internal_state(v - eps * vdot))) / (2 * eps)
            tth, tph = p.joint_torques(x, thdd, phdd)
            ud = v[4 + 2 * n:]
            diss = ud[:n] @ p.D @ ud[:n] + ud[n:] @ p.D @ ud[n:]
            power = tth * v[2 + 2 * n] + tph * v[3 + 2 * n] - diss
            assert de == pytest.approx(power, rel=1e-6, abs=1e-6 * (1 + abs(tth) + abs(tph)))


def test_joint_torques_are_eqs_30_31_as_printed():
    """The home-frame form used by the plant against eqs. 30-31 literally (f* = Q f, x* = Q x)."""
    p = plant(hub_mass_kg=3.0, hub_inertia_kg_m2=0.4)
    rng = np.random.default_rng(7)
    n = p.n
    v = np.array(p.state_vector())
    v[0:2] = 0.4, 0.9
    v[2:2 + 2 * n] += rng.normal(0, 0.05, 2 * n)
    v[2 + 2 * n:] = rng.normal(0, 0.5, 2 + 2 * n)
    thdd, phdd = 1.3, -0.7
    x = p.internal_state(v)
    s = p.nodal_state(x)
    ayy, azz = p.beam_accel(x, thdd, phdd)
    th, ph, thd, phd = s["theta"], s["phi"], s["theta_dot"], s["phi_dot"]
    tt, tp = 0.0, 0.0
    q, qd, qdd = (nbs_link.q_matrix(th, ph), None, None)
    w = nbs_link.w_matrix(ph, thd, phd)
    pm = nbs_link.p_matrix(ph, thd, phd, thdd, phdd)
    for i in range(n + 1):
        xh = np.array([p.xd_all[i], 0.0 if i == 0 else s["uy"][i - 1], 0.0 if i == 0 else s["uz"][i - 1]])
        vh = np.array([0.0, 0.0 if i == 0 else s["uy_dot"][i - 1], 0.0 if i == 0 else s["uz_dot"][i - 1]])
        ah = np.array([0.0, 0.0 if i == 0 else ayy[i - 1], 0.0 if i == 0 else azz[i - 1]])
        astar = q @ (pm @ xh + 2 * w @ vh + ah)                 # eq. 5
        fstar = -p.mass_all[i] * astar + p.mass_all[i] * 9.81 * np.array([0, 0, -1.0])   # eq. 8
        xs = q @ xh
        tt += fstar[0] * xs[1] - fstar[1] * xs[0]
        tp += (fstar[2] * (xs[0] * math.cos(th) + xs[1] * math.sin(th))
               - xs[2] * (fstar[0] * math.cos(th) + fstar[1] * math.sin(th)))
    e = 1.0 / 2 - p.d
    ip = 0.4 + 3.0 * e * e
    tt += ip * (math.sin(ph) ** 2 * thdd + 2 * math.sin(ph) * math.cos(ph) * phd * thd)
    tp += ip * (phdd - math.sin(ph) * math.cos(ph) * thd ** 2) + 3.0 * 9.81 * e * math.sin(ph)
    got = p.joint_torques(x, thdd, phdd)
    assert got[0] == pytest.approx(tt, rel=1e-10)
    assert got[1] == pytest.approx(tp, rel=1e-10)


def test_static_torque_correction_is_eq_34():
    """At the final pose at rest, T_phi - T'_phi = g cos(phi^f) sum m_i U_z^f(i) (eq. 34)."""
    p = plant()
    lm = p.linear_model()
    v = np.zeros(4 + 4 * p.n)
    v[0], v[1] = lm["theta_f"], lm["phi_f"]
    v[2 + p.n:2 + 2 * p.n] = lm["uz_f"]
    x = p.internal_state(v)
    tth, tph = p.joint_torques(x, 0.0, 0.0)
    t_rigid = 9.81 * math.sin(lm["phi_f"]) * -float(p.mass_all @ p.xd_all)          # eq. 33
    assert tth == pytest.approx(0.0, abs=1e-9)
    assert tph - t_rigid == pytest.approx(9.81 * math.cos(lm["phi_f"]) * float(p.mdiag @ lm["uz_f"]),
                                          rel=1e-10)


def nodal_reference_run(p, codes, steps_per_tick):
    """Independent integration of eq. 89 in nodal coordinates (classical RK4, small steps)
    along the drives' exact joint motion."""
    n = p.n
    v = np.array(p.state_vector())
    th, ph, thd, phd = v[0], v[1], v[2 + 2 * n], v[3 + 2 * n]
    u = np.concatenate((v[2:2 + 2 * n], v[4 + 2 * n:]))
    minv = 1.0 / np.diag(p.beam.m)
    K, D = p.beam.K, p.D
    h = p.dt / steps_per_tick
    drives = [nbs_link.VelocityDrive(p.config["velocity_per_volt"], p.config["drive_bandwidth_hz"])
              for _ in range(2)]
    tips = []

    def rhs(uu, s, j0):
        _, td, tdd = drives[0].motion(j0[0], j0[2], s)
        pp, pd, pdd = drives[1].motion(j0[1], j0[3], s)
        uy, uz, uyd, uzd = uu[:n], uu[n:2 * n], uu[2 * n:3 * n], uu[3 * n:]
        _, fy, fz = nbs_link.forcing(pp, td, pd, tdd, pdd, p.xd, uy, uz, uyd, uzd, p.g)
        return np.concatenate((uyd, uzd, -minv * (K @ uy + D @ uyd) + fy, -minv * (K @ uz + D @ uzd) + fz))

    for code in codes:
        for d, c in zip(drives, code):
            d.command(c)
        j0 = (th, ph, thd, phd)
        for k in range(steps_per_tick):
            s = k * h
            k1 = rhs(u, s, j0)
            k2 = rhs(u + 0.5 * h * k1, s + 0.5 * h, j0)
            k3 = rhs(u + 0.5 * h * k2, s + 0.5 * h, j0)
            k4 = rhs(u + h * k3, s + h, j0)
            u = u + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        th, thd, _ = drives[0].motion(j0[0], j0[2], p.dt)
        ph, phd, _ = drives[1].motion(j0[1], j0[3], p.dt)
        q = nbs_link.q_matrix(th, ph)
        tips.append(q @ np.array([p.xd_all[-1], u[n - 1], u[2 * n - 1]]))
    return np.array(tips), u


def test_modal_etdrk4_matches_a_nodal_rk4_reference():
    """The plant's modal exponential integrator against classical RK4 on the nodal eq. 89
    (40 steps per tick), through a joint motion with coupling of both planes."""
    p = plant(elements=6, damping=0.01, initial_deflection="static")
    rng = np.random.default_rng(11)
    codes, a, b = [], 0.0, 0.0
    for k in range(300):
        a += 60.0 if k < 150 else -60.0
        b -= 40.0 if k < 150 else -40.0
        codes.append((int(a), int(b + rng.integers(-20, 20))))
    ref_tips, ref_u = nodal_reference_run(p, codes, 40)
    tips = []
    for code in codes:
        p.advance(list(code))
        tips.append(p.true_state()["tip_position"])
    err = np.max(np.abs(np.array(tips) - ref_tips))
    sv = np.array(p.state_vector())
    n = p.n
    # deflections of ~0.3 m agree to the plant's own step error (test_default_substeps_converged)
    assert np.max(np.abs(sv[2:2 + 2 * n] - ref_u[:2 * n])) < 3e-7
    assert err < 3e-7


def test_default_substeps_converged():
    """The automatic step count (drive pole w_c h <= 0.25) against 8x as many steps; the
    error is 4th order in the step (3 steps: 2e-6 m, 6: 1.4e-7 m, 12: 9e-9 m)."""
    runs = []
    for sub in (0, 48):
        p = plant(substeps=sub)
        for k in range(400):
            p.advance([min(40 * k, 8000), -min(30 * k, 6000)])
        runs.append(np.array(p.state_vector()))
    assert plant().substeps == 6
    n = plant().n
    assert np.max(np.abs(runs[0][2:2 + 2 * n] - runs[1][2:2 + 2 * n])) < 3e-7


def test_static_state_stays_at_rest():
    """Statically deflected at its initial pose with zero command, nothing moves."""
    p = plant(noise=True)
    r0 = p.sample()
    for _ in range(500):
        r = p.advance([0, 0])
    assert r.encoder == r0.encoder
    s = p.nodal_state()
    assert np.max(np.abs(s["uz_dot"])) < 1e-12 and np.max(np.abs(s["uy"])) == 0.0


# --- the linear model about the final configuration (eqs. 40-62) ------------------------
def test_linear_model_is_the_linearisation_of_the_plant():
    """Finite-difference Jacobian of the nonlinear eq. 89 (with eqs. 21-22) at the final
    configuration against A1, A2 (eq. 52), B1, B2 (eqs. 42-45)."""
    p = plant(damping=0.01)
    lm = p.linear_model()
    n = p.n
    v0 = np.zeros(4 + 4 * n)
    v0[0], v0[1] = lm["theta_f"], lm["phi_f"]
    v0[2 + n:2 + 2 * n] = lm["uz_f"]

    def acc(v, thdd=0.0, phdd=0.0):
        ay, az = p.beam_accel(p.internal_state(v), thdd, phdd)
        return ay, az

    ay0, az0 = acc(v0)
    assert np.max(np.abs(ay0)) < 1e-12 and np.max(np.abs(az0)) < 1e-9      # equilibrium
    # state index maps: alpha1 = [U_y, theta, U_y_dot, theta_dot], alpha2 likewise
    idx1 = list(range(2, 2 + n)) + [0] + list(range(4 + 2 * n, 4 + 3 * n)) + [2 + 2 * n]
    idx2 = list(range(2 + n, 2 + 2 * n)) + [1] + list(range(4 + 3 * n, 4 + 4 * n)) + [3 + 2 * n]
    eps = 1e-6
    for a, idx, plane in ((lm["A1"], idx1, 0), (lm["A2"], idx2, 1)):
        jac = np.zeros((n, 2 * n + 2))
        for col, i in enumerate(idx):
            dv = np.zeros_like(v0)
            dv[i] = eps
            jac[:, col] = (acc(v0 + dv)[plane] - acc(v0 - dv)[plane]) / (2 * eps)
        assert np.allclose(jac, a[n + 1:2 * n + 1], rtol=1e-5, atol=1e-5 * np.max(np.abs(a)))
    b1 = (acc(v0, eps, 0)[0] - acc(v0, -eps, 0)[0]) / (2 * eps)
    b2 = (acc(v0, 0, eps)[1] - acc(v0, 0, -eps)[1]) / (2 * eps)
    assert np.allclose(b1, lm["B1"][n + 1:2 * n + 1], atol=1e-6)
    assert np.allclose(b2, lm["B2"][n + 1:2 * n + 1], atol=1e-6)
    assert lm["B1"][-1] == lm["B2"][-1] == 1.0


def test_measurement_matrices_are_the_linearised_delta():
    """H1, H2 (eqs. 59-60) against the finite-difference derivative of delta (eq. 58)."""
    p = plant()
    lm = p.linear_model()
    n = p.n
    v0 = np.zeros(4 + 4 * n)
    v0[0], v0[1] = lm["theta_f"], lm["phi_f"]
    v0[2 + n:2 + 2 * n] = lm["uz_f"]
    assert np.allclose(p.delta(p.internal_state(v0)), 0.0, atol=1e-9)
    eps = 1e-7
    for i, col, row in ((0, n, 0), (1, n, 1), (1 + n, n - 1, 0), (1 + 2 * n, n - 1, 1)):
        dv = np.zeros_like(v0)
        dv[i] = eps
        d = (np.array(p.delta(p.internal_state(v0 + dv)))
             - np.array(p.delta(p.internal_state(v0 - dv)))) / (2 * eps)
        h = lm["H1"] if row == 0 else lm["H2"]
        assert d[1 + row] == pytest.approx(h[col], rel=1e-6, abs=1e-9)


def test_modes_about_the_final_configuration_agree_with_the_linearised_plant():
    """modes() (the eigenvalues of A1, A2) against the eigenvalues of the finite-difference
    Jacobian of the plant's full nonlinear derivative (beam + drives) at the final pose."""
    p = plant(damping=0.005)
    freqs, zetas = p.modes()
    n = p.n
    assert len(freqs) == 2 * n
    assert np.allclose(freqs[0::2], p.beam.frequencies_hz, rtol=1e-9)
    assert np.allclose(freqs[1::2], p.beam.frequencies_hz, rtol=1e-9)
    lm = p.linear_model()
    v0 = np.zeros(4 + 4 * n)
    v0[0], v0[1] = lm["theta_f"], lm["phi_f"]
    v0[2 + n:2 + 2 * n] = lm["uz_f"]
    wc = p.w_c

    def deriv(v):
        thdd, phdd = -wc * v[2 + 2 * n], -wc * v[3 + 2 * n]     # drives at zero command
        ay, az = p.beam_accel(p.internal_state(v), thdd, phdd)
        return np.concatenate((v[2 + 2 * n:], [thdd, phdd], ay, az))

    m = len(v0)
    jac = np.zeros((m, m))
    for i in range(m):
        dv = np.zeros(m)
        dv[i] = 1e-6
        jac[:, i] = (deriv(v0 + dv) - deriv(v0 - dv)) / 2e-6
    lam = np.linalg.eigvals(jac)
    osc = sorted(abs(v) / (2 * math.pi) for v in lam if v.imag > 1e-6)
    assert np.allclose(osc, freqs, rtol=1e-6)
    reals = sorted(v.real for v in lam if abs(v.imag) <= 1e-6)
    assert np.allclose(reals[:2], [-wc, -wc], rtol=1e-6)      # the two velocity loops
    # the CLI gives the same
    r = subprocess.run([PY, "-m", "sim_plant.cli", "modes", "--model", "nbs_link",
                        "--config", "damping=0.005", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert np.allclose(out["frequencies_hz"], freqs) and out["joints"] == "locked"


def test_observer_model_with_four_elements():
    """The paper's n-hat = 4 observer model of the same arm: same pose, coarser FEM."""
    full = nbs_link.linear_model(**nbs_cases.case_config("fig7"))
    obs = nbs_link.linear_model(**nbs_cases.case_config("fig7", elements=4))
    assert obs["A1"].shape == (10, 10) and obs["B2"].shape == (10,) and obs["H1"].shape == (10,)
    assert obs["mass"].shape == (4, 4) and obs["stiffness"].shape == (4, 4)
    assert obs["frequencies_hz"][0] == pytest.approx(full["frequencies_hz"][0], rel=2e-3)
    assert obs["phi_f"] == pytest.approx(full["phi_f"], abs=math.radians(0.05))
    assert np.allclose(obs["A"][:10, :10], obs["A1"]) and np.allclose(obs["B"][10:, 1], obs["B2"])


# --- sensors --------------------------------------------------------------------------
def test_sensor_readings_at_rest():
    p = plant()
    r = p.sample()
    cpr = p.config["encoder_cpr"]
    assert r.encoder == (0, cpr // 4)                 # theta = 0, phi = 90 deg
    # the U_z accelerometer reads the specific force g (tilted by the tip slope)
    slope = float(p.beam.slopes(p.nodal_state()["uz"])[-1])
    expect = 9.81 / devices.G0 / math.sqrt(1 + slope ** 2) * 32767 / 5.0
    assert r.accel[0] == 0 and abs(r.accel[1] - expect) <= 0.5
    assert r.tracker is not None and r.tracker_status == 0
    tip = p.true_state()["tip_position"]
    assert r.tracker == devices.Tracker3D.quantise(tip)[0]


def test_tracker_period_latency_and_range():
    p = plant(tracker_period_ticks=5, tracker_latency_ticks=2)
    tips = [p.true_state()["tip_position"]]
    for k in range(1, 21):
        r = p.advance([4000, -3000])
        tips.append(p.true_state()["tip_position"])
        if k % 5:
            assert r.tracker is None
        else:
            assert r.tracker == devices.Tracker3D.quantise(tips[k - 2])[0]
    assert devices.Tracker3D.quantise((16.5, -0.1, 0.0)) == ((32767, -205, 0), 1)
    # the DBC frame has the device's scale and range
    from flexarm_protocol import codec
    msg = codec.database().get_message_by_name("SENSOR_TRACKER")
    sig = {s.name: s for s in msg.signals}
    for ax in "XYZ":
        assert sig[ax].scale == devices.TRACKER_LSB_M and sig[ax].unit == "m"
        assert sig[ax].maximum == pytest.approx(32767 * devices.TRACKER_LSB_M)
    assert msg.cycle_time == 10


def test_tracker_noise_and_determinism():
    def run(**over):
        p = plant(noise=True, **over)
        out = []
        for k in range(60):
            out.append(p.advance([k * 50, -k * 30]).as_dict())
        return out, p.trace.rows
    a, ta = run()
    b, tb = run()
    assert a == b and ta == tb
    c, _ = run(seed=2)
    assert [x["tracker"] for x in a] != [x["tracker"] for x in c]
    assert [x["encoder"] for x in a] == [x["encoder"] for x in c]
    # reset reproduces the run
    p = plant(noise=True)
    first = [p.advance([k * 50, -k * 30]).as_dict() for k in range(60)]
    p.reset()
    assert [p.advance([k * 50, -k * 30]).as_dict() for k in range(60)] == first == a


def test_plant_node_sends_the_tracker_frame_every_tenth_sync():
    import can
    from flexarm_protocol import codec, e2e
    from sim_plant.node import PlantNode
    host = can.Bus(interface="virtual", channel="nbs-tracker-test")
    pbus = can.Bus(interface="virtual", channel="nbs-tracker-test")
    try:
        p = plant()
        node = PlantNode(p, pbus, lockstep=True)
        tid = codec.can_id("SENSOR_TRACKER")
        rx = e2e.E2EReceiver(max_delta=14)
        seen = []
        for k in range(25):
            fid, data = codec.encode("SYNC", {}, counter=k)
            host.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            node.handle(pbus.recv(timeout=1))
            while True:
                m = host.recv(timeout=0.05)
                if m is None:
                    break
                if m.arbitration_id == tid:
                    assert rx.check(tid, bytes(m.data), 8) in (e2e.E2EClass.OK, e2e.E2EClass.LOST_SOME)
                    v = codec.decode("SENSOR_TRACKER", m.data)
                    assert (v["X"], v["Y"], v["Z"]) == p.sample().tracker
                    seen.append(k)
            fid, data = codec.encode("COMMAND", {"Dac1": 0, "Dac2": 0, "Flags": 0}, counter=k)
            host.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            node.handle(pbus.recv(timeout=1))
        assert seen == [0, 10, 20]
    finally:
        host.shutdown()
        pbus.shutdown()


# --- drives -----------------------------------------------------------------------------
def test_drive_follows_the_rate_command_as_a_first_order_loop():
    p = plant()
    code = 10000
    w = p.config["velocity_per_volt"] * devices.dac_volts(code)
    for _ in range(3):
        p.advance([code, 0])
    wc = 2 * math.pi * 200.0
    t = 3 * p.dt
    assert p.nodal_state()["theta_dot"] == pytest.approx(w * (1 - math.exp(-wc * t)), rel=1e-12)
    assert p.nodal_state()["theta"] == pytest.approx(w * (t - (1 - math.exp(-wc * t)) / wc), rel=1e-12)
    assert p.amplifier_modes == ("velocity", "velocity")


def test_prescribed_joint_motion_is_the_drive_motion_when_they_agree():
    """set_joint_motion (eq. 20 with theta(t), phi(t) given) against the drives turning at
    the same constant rate: the same trajectory."""
    code = 12000
    a = plant(initial_deflection="none", phi0_deg=70.0)
    w = a.config["velocity_per_volt"] * devices.dac_volts(code)
    sv = a.state_vector()
    sv[2 + 2 * a.n] = w
    a.set_state(sv)
    b = plant(initial_deflection="none", phi0_deg=70.0)
    phi0 = math.radians(70.0)
    b.set_joint_motion(lambda t: (w * t, w + 0 * t, 0 * t, phi0 + 0 * t, 0 * t, 0 * t))
    for _ in range(300):
        a.advance([code, 0])
        b.advance([0, 0])
    assert np.allclose(a.trace.as_arrays()["tip_y"], b.trace.as_arrays()["tip_y"], atol=1e-12, rtol=0)
    assert np.allclose(a.state_vector(), b.state_vector(), atol=1e-12, rtol=0)
    b.set_joint_motion(None)
    r = b.advance([0, 0])          # back on the drives: held at zero command from theta_d = w
    assert b.nodal_state()["theta_dot"] < w and r.tick == 301


def test_default_drive_close_to_the_papers_ideal_joint_motion():
    """The 1 kHz law + 200 Hz drive against the continuous theta_dd = u (sim_plant.nbs_check,
    docs/plant-nbs.md), over the first second of the Fig. 7 coarse move."""
    from sim_plant import nbs_check
    r = nbs_check.drive_fidelity(duration=1.0, bandwidths=(200.0,))["runs"][0]
    assert r["max_theta_dev_deg"] < 0.02 and r["max_phi_dev_deg"] < 0.02
    assert r["max_tip_dev_mm"] < 3.0


# --- API, bad input, CLI ----------------------------------------------------------------
def test_api_like_the_other_models():
    p = sim_plant.make_plant("nbs_link", noise=False)
    assert p.joint_count == 2 and "nbs_link" in sim_plant.MODELS
    r0 = p.sample()
    r1 = p.advance([3000, -3000])
    assert r1.tick == 1 and p.sample() is r1 and len(p.trace) == 2
    assert set(p.trace.columns) >= {"theta1", "theta2", "tip_x", "tip_y", "tip_z", "energy"}
    assert set(r0.as_dict()) == {"tick", "encoder", "accel", "tacho", "strain", "tracker",
                                 "tracker_status"}
    with pytest.raises(ValueError, match="expected 2 command codes"):
        p.advance([0])
    with pytest.raises(ValueError, match="not an int16 DAC code"):
        p.advance([40000, 0])
    sv = p.state_vector()
    p.set_state(sv)
    assert np.allclose(p.state_vector(), sv, atol=1e-15)
    ts = p.true_state()
    assert ts["final"]["phi_f"] == pytest.approx(math.radians(42.3018), abs=1e-5)


@pytest.mark.parametrize("over,msg", [
    ({"r_inner_m": 0.0254}, "non-physical geometry: r_inner_m"),
    ({"r_inner_m": 0.03}, "non-physical geometry"),
    ({"target_r_m": 3.0}, "unreachable target: target_r_m = 3 m is shorter than the beam"),
    ({"slide_max_m": 0.2}, "unreachable target: it needs the slide at d = 0.2503 m, outside"),
    ({"target_r_m": 3.048, "slide_min_m": 0.0}, "unreachable target: it needs the slide at d = -"),
    ({"target_phi_deg": 200}, "must be in \\[0, 180\\]"),
    ({"elements": 0}, "must be in"),
    ({"payload_node": 13}, "payload_node=13"),
    ({"damping": 1.0}, "must be in \\[0, 1\\)"),
    ({"bogus": 1}, "unknown config key"),
    ({"joints": "free"}, "must be one of locked\\|servo"),
])
def test_bad_input_refused_with_one_line(over, msg):
    with pytest.raises(ValueError, match=msg) as exc:
        plant(**over)
    assert "\n" not in str(exc.value)


def test_static_cli_contract():
    r = subprocess.run([PY, "-m", "sim_plant.cli", "static", "--model", "nbs_link", "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for k in ("d_m", "theta_f_deg", "phi_f_deg", "payload_ratio", "tip_deflection_m"):
        assert isinstance(out[k], float), k
    assert out["phi_f_deg"] == pytest.approx(42.30, abs=0.01)      # Fig. 7 arm by default
    assert out["payload_ratio"] == pytest.approx(5.70, abs=0.01)
    cfg = nbs_cases.case_config("fig10")
    args = [f"--config={k}={v}" for k, v in cfg.items()]
    r = subprocess.run([PY, "-m", "sim_plant.cli", "static", "--model", "nbs_link", *args, "--json"],
                       capture_output=True, text=True)
    assert json.loads(r.stdout)["phi_f_deg"] == pytest.approx(34.18, abs=0.01)
    r2 = subprocess.run([PY, "-m", "sim_plant.cli", "static", "--model", "nbs_link", "--case", "fig10",
                         "--json"], capture_output=True, text=True)
    assert json.loads(r2.stdout)["phi_f_deg"] == json.loads(r.stdout)["phi_f_deg"]
    for bad in (["--config", "r_inner_m=0.03"], ["--config", "target_r_m=2"],
                ["--config", "slide_max_m=0.1"], ["--model", "two_link"]):
        model = [] if "--model" in bad else ["--model", "nbs_link"]
        argv = [PY, "-m", "sim_plant.cli", "static"] + model + bad
        r = subprocess.run(argv, capture_output=True, text=True)
        assert r.returncode == 2 and r.stdout == ""
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_initial_static_rest_is_kept_exactly_until_the_first_command():
    """Commands 0 from the statically deflected start: the state stays the initial one bit
    for bit however many ticks pass (the integration alone drifts by rounding), so a node's
    long idle over CAN before the start gives SIL's trace; the first command ends the rest,
    and a straight beam (initial_deflection=none) is integrated from the first tick."""
    p = nbs_link.NbsLink(elements=4)
    first = np.array(p.trace.rows[0][1:])
    for _ in range(50):
        p.advance([0, 0])
    assert all(np.array_equal(np.array(r[1:]), first) for r in p.trace.rows)
    p.advance([100, 0])
    p.advance([0, 0])
    assert not np.array_equal(np.array(p.trace.rows[-1][1:]), first)
    straight = nbs_link.NbsLink(elements=4, initial_deflection="none")
    s0 = np.array(straight.trace.rows[0][1:])
    straight.advance([0, 0])
    assert not np.array_equal(np.array(straight.trace.rows[-1][1:]), s0)   # it falls under gravity
