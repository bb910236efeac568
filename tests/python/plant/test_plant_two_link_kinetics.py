"""Independent check of the two-link mass matrix: brute-force kinetic energy of the
deformed links (Gauss points) and lumped bodies, velocities by finite differences."""
import math

import numpy as np
import pytest

import sim_plant

XG, WG = np.polynomial.legendre.leggauss(40)
XG = 0.5 * (XG + 1.0)
WG = 0.5 * WG


def _rot(a, v):
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _bodies(p, q):
    """List of (mass, position) and (inertia, angle) of everything that moves."""
    l1, l2 = p.links
    n = p.n1
    c = p.config
    d1, d2 = np.asarray(q[2:2 + n]), np.asarray(q[2 + n:2 + 2 * n])
    L1, L2 = l1.length, l2.length
    pts, rots = [], []
    w1 = lambda x: float(d1 @ l1.modes.phi(x / L1)[:, 0])  # noqa: E731
    w2 = lambda x: float(d2 @ l2.modes.phi(x / L2)[:, 0])  # noqa: E731
    for xg, wg in zip(XG, WG):
        x = xg * L1
        pts.append((l1.rho_a * L1 * wg, _rot(q[0], (x, w1(x)))))
    p1e = _rot(q[0], (L1, w1(L1)))
    slope1 = float(d1 @ l1.modes.phi(1.0, 1)[:, 0]) / L1
    pts.append((c["elbow_mass"] + c["accel_mass"], p1e))
    pts.append((c["forearm_hub_mass"], p1e))
    a2 = q[0] + slope1 + q[1]
    for xg, wg in zip(XG, WG):
        x = xg * L2
        pts.append((l2.rho_a * L2 * wg, p1e + _rot(a2, (x, w2(x)))))
    pts.append((c["accel_mass"], p1e + _rot(a2, (L2, w2(L2)))))
    rots.append((c["shoulder_hub_inertia"], q[0]))
    rots.append((c["elbow_inertia"], q[0] + slope1))
    rots.append((c["elbow_rotor_inertia"], q[0] + slope1 + c["elbow_gear_ratio"] * q[1]))
    rots.append((c["forearm_hub_inertia"], a2))
    return pts, rots


def _kinetic(p, q, qd, eps=1e-6):
    qp = np.asarray(q) + eps * np.asarray(qd)
    qm = np.asarray(q) - eps * np.asarray(qd)
    bp, rp = _bodies(p, qp)
    bm, rm = _bodies(p, qm)
    t = 0.0
    for (m, xp), (_, xm) in zip(bp, bm):
        v = (xp - xm) / (2 * eps)
        t += 0.5 * m * float(v @ v)
    for (j, ap), (_, am) in zip(rp, rm):
        t += 0.5 * j * ((ap - am) / (2 * eps)) ** 2
    return t


@pytest.mark.parametrize("modes_per_link", [1, 2])
def test_mass_matrix_matches_brute_force_kinetic_energy(modes_per_link):
    # without the centrifugal-stiffening term, which is not in these kinematics
    p = sim_plant.make_plant("two_link", noise=False, modes_per_link=modes_per_link,
                             geometric_stiffening=False)
    nd = p.ndof
    rng = np.random.default_rng(11)
    for _ in range(4):
        q = rng.normal(size=nd) * np.r_[1.0, 1.0, [0.03] * (nd - 2)]
        qd = rng.normal(size=nd) * np.r_[1.0, 1.0, [0.2] * (nd - 2)]
        x = np.concatenate([q, qd])
        kin = p.energy(list(x)) - 0.5 * q @ p.k_full @ q
        assert kin == pytest.approx(_kinetic(p, q, qd), rel=1e-7)


def test_geometric_stiffness_is_the_foreshortening_term():
    """-1/2 Omega^2 delta^T G delta is the rotational kinetic energy of the foreshortened
    link, Omega^2 int rho x u dx with u(x) = -1/2 int_0^x w'^2 (brute force, link 2 alone)."""
    p = sim_plant.make_plant("two_link", noise=False, modes_per_link=2)
    l2 = p.links[1]
    d = np.array([0.03, -0.01])
    xs = XG * l2.length
    slope = lambda x: float(d @ l2.modes.phi(x / l2.length, 1)[:, 0]) / l2.length  # noqa: E731
    def u(x):
        t = XG * x
        return -0.5 * x * sum(w * slope(tt) ** 2 for tt, w in zip(t, WG))
    brute = sum(l2.rho_a * l2.length * w * x * u(x) for x, w in zip(xs, WG))
    brute += p.config["accel_mass"] * l2.length * u(l2.length)
    assert -0.5 * d @ l2.G @ d == pytest.approx(brute, rel=1e-6)
