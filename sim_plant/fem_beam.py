"""Finite-element cantilever of Lee et al. (NBS), "Finite element analysis": a hollow
cylindrical beam of n elements with lumped nodal masses.

Nodes i = 0..n at X_i = i l / n (node 0 clamped at the hub: U_0 = S_0 = 0). Per
bending plane (U_y or U_z, the same matrices for a round tube) each node carries a
displacement U_i and a slope S_i = dU/dX. Element i (Fig. 3) connects nodes i-1, i:

    K^i [U_{i-1}, U_i, S_{i-1}, S_i]^T = [f_{i-1}, f_i, M_{i-1}, M_i]^T         (13)

    K^i = EI / l_i^3 [[ 12,    -12,    6 l_i,   6 l_i  ],
                      [-12,     12,   -6 l_i,  -6 l_i  ],
                      [ 6 l_i, -6 l_i, 4 l_i^2, 2 l_i^2],
                      [ 6 l_i, -6 l_i, 2 l_i^2, 4 l_i^2]]                     (14)

Assembled and clamped: K_a U + K_b S = f (15), K_c U + K_d S = M (16); no nodal
moments (M = 0) gives S = -K_d^-1 K_c U (17) and K U = f (18) with

    K = K_a - K_b K_d^-1 K_c                                                   (19)

Lumped masses: each element's mass rho A l_i goes half to each of its nodes; point
masses (the payload m^a) are added at their nodes; m = diag(m_1 .. m_n) (eq. 20; the
clamped node 0's share moves with the hub and enters only the torques and energy).
Modes (eqs. 90-91): K Z_i = omega_i^2 m Z_i with Z_i^T m Z_j = delta_ij. Structural
damping (eq. 92): D = 2 beta m [sum_i omega_i Z_i Z_i^T] m, so Z_i^T D Z_i = 2 beta omega_i
(eq. 93). Eq. 90 writes m-bar, "the mass matrix of the structure itself"; eq. 91 writes
m: the lumped m of eq. 88 (beam plus payload) is used for both, the reading under which
eq. 93 holds with eq. 91's normalisation, i.e. every mode of the loaded arm has the
damping ratio beta.

SI throughout; numpy only. Used by sim_plant.nbs_link (plant and observer models).
"""
import math

import numpy as np


def tube_section(r_outer, r_inner):
    """(area m^2, second moment of area m^4) of a hollow circular section."""
    if not (r_outer > 0 and math.isfinite(r_outer)):
        raise ValueError(f"non-physical geometry: outer radius {r_outer!r} m must be > 0")
    if not (0 <= r_inner < r_outer):
        raise ValueError(f"non-physical geometry: inner radius {r_inner!r} m must be in "
                         f"[0, outer radius {r_outer!r} m)")
    area = math.pi * (r_outer ** 2 - r_inner ** 2)
    inertia = math.pi / 4.0 * (r_outer ** 4 - r_inner ** 4)
    return area, inertia


def element_stiffness(ei, le):
    """K^i of eq. 14, ordering [U_{i-1}, U_i, S_{i-1}, S_i]."""
    l1, l2 = le, le * le
    return ei / le ** 3 * np.array([[12.0, -12.0, 6 * l1, 6 * l1],
                                    [-12.0, 12.0, -6 * l1, -6 * l1],
                                    [6 * l1, -6 * l1, 4 * l2, 2 * l2],
                                    [6 * l1, -6 * l1, 2 * l2, 4 * l2]])


class FemBeam:
    """The clamped FEM beam (module docstring).

    length, r_outer, r_inner (m), youngs (Pa), density (kg/m^3), elements n >= 1,
    point_masses {node index 1..n: kg} (the payload).

    Attributes: n, X (n+1 node coordinates, X_0 = 0), le, area, inertia, ei, beam_mass,
    node_mass (n+1 lumped masses incl. point masses), m (n x n diag of nodes 1..n),
    K (n x n, eq. 19), slope_map (n x n: S = slope_map U, eq. 17),
    omega (n natural frequencies rad/s, ascending), Z (n x n, columns m-orthonormal).
    """

    def __init__(self, length, r_outer, r_inner, youngs, density, elements, point_masses=None):
        for name, v in (("length", length), ("Young's modulus", youngs), ("density", density)):
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"beam {name} must be > 0, got {v!r}")
        n = int(elements)
        if n != elements or n < 1:
            raise ValueError(f"number of beam elements must be an integer >= 1, got {elements!r}")
        self.area, self.inertia = tube_section(r_outer, r_inner)
        self.length = float(length)
        self.n = n
        self.le = self.length / n
        self.X = np.arange(n + 1) * self.le
        self.ei = youngs * self.inertia
        self.beam_mass = density * self.area * self.length
        node_mass = np.full(n + 1, density * self.area * self.le)
        node_mass[0] *= 0.5
        node_mass[-1] *= 0.5
        for node, mass in (point_masses or {}).items():
            if not 0 <= node <= n:
                raise ValueError(f"point mass at node {node}: nodes are 0..{n}")
            if mass < 0:
                raise ValueError(f"point mass at node {node} must be >= 0, got {mass!r}")
            node_mass[node] += mass
        self.node_mass = node_mass
        self.m = np.diag(node_mass[1:])
        self._assemble()
        self._modes()

    def _assemble(self):
        n = self.n
        nn = n + 1
        kg = np.zeros((2 * nn, 2 * nn))          # [U_0..U_n, S_0..S_n]
        ke = element_stiffness(self.ei, self.le)
        for i in range(1, nn):                   # element i joins nodes i-1, i (eq. 13)
            idx = [i - 1, i, nn + i - 1, nn + i]
            kg[np.ix_(idx, idx)] += ke
        self.K_global = kg
        u = np.arange(1, nn)                     # clamped: U_0 = S_0 = 0 removed
        s = np.arange(nn + 1, 2 * nn)
        ka, kb = kg[np.ix_(u, u)], kg[np.ix_(u, s)]
        kc, kd = kg[np.ix_(s, u)], kg[np.ix_(s, s)]
        self.slope_map = -np.linalg.solve(kd, kc)                 # eq. 17
        k = ka + kb @ self.slope_map                              # eq. 19
        self.K = 0.5 * (k + k.T)                                  # symmetric to rounding

    def _modes(self):
        import scipy.linalg
        w2, z = scipy.linalg.eigh(self.K, self.m)                 # eqs. 90-91
        if np.any(w2 <= 0):
            raise ValueError("beam stiffness matrix is not positive definite")
        self.omega = np.sqrt(w2)
        self.Z = z

    @property
    def frequencies_hz(self):
        return self.omega / (2.0 * math.pi)

    def damping_matrix(self, beta):
        """D of eq. 92 for damping ratio beta (n x n)."""
        inner = (self.Z * (2.0 * beta * self.omega)) @ self.Z.T
        return self.m @ inner @ self.m

    def static_deflection(self, accel):
        """U with K U = m (accel * 1): the deflection under a uniform acceleration field
        normal to the beam (eq. 25 with accel = -g sin(phi^f)), nodes 1..n."""
        return np.linalg.solve(self.K, np.diag(self.m) * accel)

    def slopes(self, u):
        """Nodal slopes S_1..S_n of a displacement U_1..U_n (eq. 17)."""
        return self.slope_map @ np.asarray(u, dtype=float)

    def root_moment(self, u):
        """Bending moment M_0 at the clamped node from element 1 (eq. 13, row 3), N m."""
        u1 = float(u[0])
        s1 = float(self.slopes(u)[0])
        return self.ei / self.le ** 3 * (-6.0 * self.le * u1 + 2.0 * self.le ** 2 * s1)
