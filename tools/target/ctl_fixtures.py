"""Shared fixtures of the controller tests: model data, trajectories, a small
reference simulation of the assumed-modes arm (used only to produce realistic
state trajectories to feed identical inputs to the C law and its twin)."""
import math

import numpy as np

from flexarm.twins.inversion import InversionModel
from flexarm_protocol.generated import TICK_S

FT = 0.3048


def paper_like_model(**kw):
    """A two-mode one-link model in the spirit of De Luca-Siciliano section 5
    (4 ft link, ~2 and ~14 Hz clamped modes). Test data only: the plant's own
    constants come from sim_plant (flexarm.design.ctl_model)."""
    L = 4 * FT
    m_b, m_l = 0.3472, 0.01892
    base = dict(b11_0=m_b * L * L / 3 + m_l * L * L + 0.1356, m_link=m_b, m_load=m_l, j_load=0.0, length=L,
                phi_e=[2.0, -2.0], dphi_e=[2.2, -5.0], sigma=[0.26, -0.05], k=[80.85, 2897.8],
                f=[0.2 * math.sqrt(80.85), 0.2 * math.sqrt(2897.8)], use_damping=False, eta=0.0,
                phi_eta=[], gamma_margin=0.05, kp=2500.0, kv=100.0)
    base.update(kw)
    return InversionModel(**base)


def cycloid(t, dist=math.pi / 2, T=2.0):
    """Section 5 trajectory: yd_d = (D/T)(1 - cos(2 pi t/T)) (0..T), rest after."""
    if t <= 0:
        return 0.0, 0.0, 0.0
    if t >= T:
        return dist, 0.0, 0.0
    w = 2 * math.pi / T
    return (dist * (t / T - math.sin(w * t) / (2 * math.pi)), dist / T * (1 - math.cos(w * t)),
            dist / T * w * math.sin(w * t))


def arm_derivative(law, u, x):
    """x = [theta, delta(m), theta_dot, delta_dot(m)] of the model in `law` (ref_inversion)."""
    m = law.md.m
    th_d = x[m + 1]
    d, dd = x[1:m + 1], x[m + 2:]
    s = law.pe @ d
    b11 = law.md.b11_0 + law.md.m_load * s * s
    B = np.zeros((m + 1, m + 1))
    B[0, 0] = b11
    B[0, 1:] = B[1:, 0] = law.b12
    B[1:, 1:] = law.b22
    n1 = 2 * law.md.m_load * th_d * s * (law.pe @ dd)
    n2 = -law.md.m_load * th_d ** 2 * law.pe * s
    F = np.asarray(law.md.f[:m]) if law.md.use_damping else np.zeros(m)
    rhs = np.concatenate([[u - n1], -(n2 + law.K * d + F * dd)])
    acc = np.linalg.solve(B, rhs)
    return np.concatenate([x[m + 1:], acc])


def simulate(law, controller, ticks, dt=TICK_S, substeps=4):
    """RK4 of the arm under controller(k, x) -> torque (held over the tick)."""
    m = law.md.m
    x = np.zeros(2 * (m + 1))
    xs, us = [], []
    h = dt / substeps
    for k in range(ticks):
        u = controller(k, x.copy())
        xs.append(x.copy())
        us.append(u)
        for _ in range(substeps):
            k1 = arm_derivative(law, u, x)
            k2 = arm_derivative(law, u, x + h / 2 * k1)
            k3 = arm_derivative(law, u, x + h / 2 * k2)
            k4 = arm_derivative(law, u, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(xs), np.array(us)
