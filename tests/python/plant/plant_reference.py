"""References for the plants' per-tick code (sim_plant.dynamics).

The two-link equations of motion in the matrix form of sim_plant.two_link's module doc
(M = m_const + P2^T Mb2 P2 + ..., h = P2^T (Mb2 c2 + v2) + body-1 terms), with numpy and
math.sin/cos: an independent transcription that the expanded per-tick code
(sim_plant.dynamics) is checked against, and a reference integrator (the plant's RK4,
amplifier stage values and end-of-tick rule) to replay a run with."""
import math

import numpy as np


class Reference:
    """numpy M(q), h(q, qd), qdd for a built TwoLinkArm `arm` (its constant matrices)."""

    def __init__(self, arm):
        self.arm = arm
        l1, l2 = arm.links
        n = arm.n1
        nd = arm.ndof
        gs = 1.0 if arm.config["geometric_stiffening"] else 0.0
        self.pe1, self.dpe1 = l1.phi_e, l1.dphi_e
        self.mphi1, self.mphi2 = l1.mphi - gs * l1.G, l2.mphi - gs * l2.G
        self.s2, self.S2, self.L1 = l2.s, l2.S, l1.length
        self.p2 = np.zeros((3 + n, nd))
        self.p2[2, 0] = 1.0
        self.p2[2, 1] = 1.0
        self.p2[2, 2:2 + n] = l1.dphi_e
        self.p2[3:, 2 + n:] = np.eye(n)
        self.pa = np.zeros((2, nd))
        self.pa[1, 0] = l1.length
        self.pa[1, 2:2 + n] = l1.phi_e
        self.mb2_0 = l2.body_matrix()
        self.unlocked = np.array([i for i in range(nd) if i != 1])

    def mass_bias(self, x):
        arm = self.arm
        nd, n = arm.ndof, arm.n1
        x = np.asarray(x, dtype=float)
        q, qd = x[:nd], x[nd:]
        d1, d2 = q[2:2 + n], q[2 + n:]
        d1d, d2d = qd[2:2 + n], qd[2 + n:]
        th1d = qd[0]
        w1e = float(self.pe1 @ d1)
        w1ed = float(self.pe1 @ d1d)
        psi = q[1] + float(self.dpe1 @ d1)
        cp, sp = math.cos(psi), math.sin(psi)
        om1 = th1d
        om2 = th1d + qd[1] + float(self.dpe1 @ d1d)
        mphi1_d1 = self.mphi1 @ d1
        mphi2_d2 = self.mphi2 @ d2
        sd2 = float(self.s2 @ d2)
        mb2 = self.mb2_0.copy()
        mb2[0, 2] = mb2[2, 0] = -sd2
        mb2[2, 2] += float(d2 @ mphi2_d2)
        pa = self.pa.copy()
        pa[0, 0] = -w1e
        p2 = self.p2.copy()
        p2[0] = cp * pa[0] + sp * pa[1]
        p2[1] = -sp * pa[0] + cp * pa[1]
        ca0 = -th1d * th1d * self.L1 - 2.0 * th1d * w1ed
        ca1 = -th1d * th1d * w1e
        c2 = np.zeros(3 + n)
        c2[0] = cp * ca0 + sp * ca1
        c2[1] = -sp * ca0 + cp * ca1
        v2 = np.empty(3 + n)
        v2[0] = -om2 * om2 * self.S2 - 2.0 * om2 * float(self.s2 @ d2d)
        v2[1] = -om2 * om2 * sd2
        v2[2] = 2.0 * om2 * float(mphi2_d2 @ d2d)
        v2[3:] = -om2 * om2 * mphi2_d2
        mass = arm.m_const + p2.T @ mb2 @ p2
        mass[0, 0] += float(d1 @ mphi1_d1)
        h = p2.T @ (mb2 @ c2 + v2)
        h[0] += 2.0 * om1 * float(mphi1_d1 @ d1d)
        h[2:2 + n] -= om1 * om1 * mphi1_d1
        return mass, h

    def qdd(self, x, taus):
        arm = self.arm
        nd = arm.ndof
        x = np.asarray(x, dtype=float)
        mass, h = self.mass_bias(x)
        rhs = -h - arm.k_full @ x[:nd] - arm.d_full @ x[nd:]
        rhs[0] += taus[0]
        rhs[1] += taus[1]
        if arm.config["elbow_locked"]:
            keep = self.unlocked
            out = np.zeros(nd)
            out[keep] = np.linalg.solve(mass[np.ix_(keep, keep)], rhs[keep])
            return out
        return np.linalg.solve(mass, rhs)

    def energy(self, x):
        nd = self.arm.ndof
        x = np.asarray(x, dtype=float)
        mass, _ = self.mass_bias(x)
        q, qd = x[:nd], x[nd:]
        return float(0.5 * qd @ mass @ qd + 0.5 * q @ self.arm.k_full @ q)


class OneLinkReference:
    """De Luca-Siciliano section 2 as the paper writes it: B(delta) [thetadd; deltadd] +
    [n1; n2] + [b_j thetad; K delta + F deltad] = [u; 0], B assembled and solved with numpy
    (the plant inverts B by its closed-form partition)."""

    def __init__(self, arm):
        self.arm = arm

    def qdd(self, x, taus):
        a = self.arm
        m = a._m
        x = np.asarray(x, dtype=float)
        d, thd, dd = x[1:m + 1], x[m + 1], x[m + 2:]
        w = float(a.phi_e @ d)
        wd = float(a.phi_e @ dd)
        ml = a.payload[0]
        B = np.zeros((m + 1, m + 1))
        B[0, 0] = a.b11_0 + ml * w * w
        B[0, 1:] = B[1:, 0] = a.b12
        B[1:, 1:] = a.b22
        rhs = np.empty(m + 1)
        rhs[0] = taus[0] - 2.0 * ml * thd * w * wd - a.config["joint_friction"] * thd
        rhs[1:] = ml * thd * thd * w * a.phi_e - a.k * d - a.f * dd
        return np.linalg.solve(B, rhs)


def replay(arm, codes, ref=None):
    """Integrate `arm`'s initial state under the DAC codes (one list per tick) with a
    reference right-hand side (default: Reference(arm); any object with qdd(x, taus)) and
    the plant's RK4 and amplifier rules: the state after each tick, as an array (ticks,
    len(x)). `arm` is reset before and after (its amplifiers are used)."""
    arm.reset()
    ref = ref or Reference(arm)
    x = np.array(arm.state_vector())
    nq = len(x) // 2
    ns, h = arm.substeps, arm.dt / arm.substeps
    amps = arm.amplifiers
    rate = [nq + j for j in range(len(amps))] if len(amps) > 1 else [nq]
    out = []

    def deriv(x, u):
        t = [a.torque(uj, float(x[i])) for a, uj, i in zip(amps, u, rate)]
        return np.concatenate([x[nq:], ref.qdd(x, t)])

    for c in codes:
        for a, v in zip(amps, c):
            a.command(v)
        st = [a.stage_values(ns, h) for a in amps]
        for j in range(ns):
            u1 = [s[j][0] for s in st]
            um = [s[j][1] for s in st]
            u4 = [s[j][2] for s in st]
            k1 = deriv(x, u1)
            k2 = deriv(x + 0.5 * h * k1, um)
            k3 = deriv(x + 0.5 * h * k2, um)
            k4 = deriv(x + h * k3, u4)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        for a in amps:
            a.end_tick(arm.dt)
        out.append(x.copy())
    arm.reset()
    return np.array(out)
