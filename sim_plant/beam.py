"""Clamped-mass assumed modes of an Euler-Bernoulli link (De Luca-Siciliano, section 2).

A uniform link of length L, clamped at the joint (xi = 0) and carrying a tip
payload of mass M_L and rotary inertia J_L (xi = 1), has eigenfunctions

    phi(xi) = C1 (sin b xi - sinh b xi) + C2 (cos b xi - cosh b xi)

(the clamped conditions give C3 = -C1, C4 = -C2), whose parameters b = beta_i
are the positive roots of the frequency equation of section 2

    (1 + cos b cosh b) - M b (sin b cosh b - cos b sinh b)
      - J b^3 (sin b cosh b + cos b sinh b) + M J b^4 (1 - cos b cosh b) = 0,

M = M_L / (rho A L), J = J_L / (rho A L^3), and omega_i^2 = beta_i^4 EI / (rho A L^4).

Normalisation (chosen so that the paper's b_ii = m_b + M_L phi_ie^2 + J_L phi'_ie^2
holds): integral_0^1 phi_i(xi)^2 dxi = 1, sign such that phi_i(1) > 0.
Derivatives returned by `ModeSet` are with respect to xi (dimensionless); divide
by L (L^2) for slopes (curvatures) in physical units.

Pure functions; used by both arm models and by `gamma` (eq. for Gamma(eta), section 4),
which the firmware's double-precision twin may reuse. The mode shapes and their integrals
take their sines, exponentials, sums and products from sim_plant.fixedmath, not from
libm, BLAS or numpy's SIMD loops: the same bits on every CPU (a plant's constants, and so
its trajectory, do not depend on where it runs).
"""
import math

import numpy as np

from . import fixedmath as fm

# Gauss-Legendre nodes on [0, 1] for the modal integrals (exact for the
# polynomial-times-trig integrands far beyond what 2-4 modes need).
_GL_X, _GL_W = fm.gauss_legendre(96)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
_GL_WL = [float(v) for v in _GL_W]


def frequency_equation(beta, mass_ratio, inertia_ratio):
    """Left-hand side of the clamped-mass frequency equation (section 2).

    mass_ratio = M_L/(rho A L), inertia_ratio = J_L/(rho A L^3); zero at each beta_i.
    """
    m, j = mass_ratio, inertia_ratio
    if np.ndim(beta) == 0:                        # the root search's scalars: the same operations
        b = float(beta)
        s, c = fm.sincos(b)
        sh, ch = fm.sinh(b), fm.cosh(b)
        b3 = b * b * b
        return ((1.0 + c * ch) - m * b * (s * ch - c * sh)
                - j * b3 * (s * ch + c * sh) + m * j * (b3 * b) * (1.0 - c * ch))
    b = np.asarray(beta, dtype=float)
    s, c = fm.sincos_array(b)
    sh, ch = fm.sinh_array(b), fm.cosh_array(b)
    b3 = b * b * b
    return ((1.0 + c * ch) - m * b * (s * ch - c * sh)
            - j * b3 * (s * ch + c * sh) + m * j * (b3 * b) * (1.0 - c * ch))


def clamped_mass_betas(mass_ratio, inertia_ratio, count):
    """The first `count` positive roots beta_i of the frequency equation, ascending."""
    if count < 1:
        raise ValueError("number of modes must be >= 1")
    if mass_ratio < 0 or inertia_ratio < 0:
        raise ValueError("payload mass and inertia must be >= 0")
    roots = []
    step = 0.01
    b0 = 1e-3
    f0 = float(frequency_equation(b0, mass_ratio, inertia_ratio))
    while len(roots) < count:
        b1 = b0 + step
        f1 = float(frequency_equation(b1, mass_ratio, inertia_ratio))
        if f0 == 0.0:
            roots.append(b0)
        elif f0 * f1 < 0.0:
            lo, hi, flo = b0, b1, f0
            for _ in range(200):  # bisection: deterministic, to full precision
                mid = 0.5 * (lo + hi)
                fm = float(frequency_equation(mid, mass_ratio, inertia_ratio))
                if fm == 0.0 or hi - lo < 1e-15 * hi:
                    lo = hi = mid
                    break
                if (fm < 0.0) == (flo < 0.0):
                    lo, flo = mid, fm
                else:
                    hi = mid
            roots.append(0.5 * (lo + hi))
        b0, f0 = b1, f1
        if b0 > 200.0:
            raise ValueError("frequency equation: roots not found")
    return np.array(roots[:count])


class ModeSet:
    """m clamped-mass eigenfunctions for given payload ratios (see module doc)."""

    def __init__(self, mass_ratio, inertia_ratio, count):
        self.mass_ratio = float(mass_ratio)
        self.inertia_ratio = float(inertia_ratio)
        self.betas = clamped_mass_betas(mass_ratio, inertia_ratio, count)
        coef = []
        for b in self.betas:
            b = float(b)
            s, c = fm.sincos(b)
            sh, ch = fm.sinh(b), fm.cosh(b)
            j = self.inertia_ratio
            b3 = b * b * b
            # first row of Q(beta) (moment condition); the null vector is orthogonal to it
            a0 = (-s - sh) - j * b3 * (c - ch)
            a1 = (-c - ch) - j * b3 * (-s - sh)
            if abs(a0) + abs(a1) < 1e-300:
                m = self.mass_ratio
                a0 = (-c - ch) + m * b * (s - sh)
                a1 = (s - sh) + m * b * (c - ch)
            c1, c2 = a1, -a0
            raw = self._eval(b, c1, c2, _GL_X, 0)
            norm = math.sqrt(fm.dot(_GL_WL, raw * raw))
            tip = float(self._eval(b, c1, c2, np.array([1.0]), 0)[0])
            sign = 1.0 if tip >= 0.0 else -1.0
            coef.append((sign * c1 / norm, sign * c2 / norm))
        self.coef = coef

    @staticmethod
    def _eval(b, c1, c2, xi, order):
        x = b * np.asarray(xi, dtype=float)
        s, c = fm.sincos_array(x)
        sh, ch = fm.sinh_array(x), fm.cosh_array(x)
        if order == 0:
            return c1 * (s - sh) + c2 * (c - ch)
        if order == 1:
            return b * (c1 * (c - ch) + c2 * (-s - sh))
        if order == 2:
            return b * b * (c1 * (-s - sh) + c2 * (-c - ch))
        if order == 3:
            return b * b * b * (c1 * (-c - ch) + c2 * (s - sh))
        raise ValueError("derivative order must be 0..3")

    @property
    def count(self):
        return len(self.betas)

    def phi(self, xi, order=0):
        """Array (count, len(xi)) of d^order phi_i / d xi^order at xi (0..1)."""
        xi = np.atleast_1d(np.asarray(xi, dtype=float))
        return np.array([self._eval(b, c1, c2, xi, order)
                         for b, (c1, c2) in zip(self.betas, self.coef)])

    def tip(self, order=0):
        """Vector of d^order phi_i/dxi^order at xi = 1."""
        return self.phi(1.0, order)[:, 0]

    def integral(self, fn):
        """Integral over xi in [0, 1] of fn(xi) (vectorised callable), Gauss-Legendre."""
        return fm.dot(_GL_WL, fn(_GL_X))

    def slope_integral(self, weight):
        """int_0^1 weight(xi) phi'_i(xi) phi'_j(xi) dxi (slopes in d/dxi), matrix (m, m)."""
        d = self._phi_gl(1)
        return fm.matmul(d * (_GL_W * weight(_GL_X)), d.T)

    def moments(self):
        """Modal integrals over xi in [0,1]: dict with
        int_phi (m,), int_xi_phi (m,), int_phi_phi (m,m), int_ddphi_ddphi (m,m)."""
        p = self._phi_gl(0)
        pp = self._phi_gl(2)
        w = _GL_W
        return {
            "int_phi": fm.matmul(p, w),
            "int_xi_phi": fm.matmul(p, w * _GL_X),
            "int_phi_phi": fm.matmul(p * w, p.T),
            "int_ddphi_ddphi": fm.matmul(pp * w, pp.T),
        }

    def _phi_gl(self, order):
        """phi(_GL_X, order), computed once per order (the integrals share the nodes)."""
        cache = self.__dict__.setdefault("_gl_cache", {})
        if order not in cache:
            cache[order] = self.phi(_GL_X, order)
        return cache[order].copy()


def gamma(eta, length, phi_fn, b12, b22):
    """Gamma(eta) = 1 - Phi^T(eta/L)/eta * B22^{-1} B12 (De Luca-Siciliano, section 4).

    eta: array of link points in (0, L] (same length unit as `length`; eta=0 gives 1);
    phi_fn(xi) -> array (m, len(xi)) of mode shapes; b12 (m,), b22 (m, m) at delta = 0.
    """
    eta = np.atleast_1d(np.asarray(eta, dtype=float))
    g = np.linalg.solve(np.asarray(b22, dtype=float), np.asarray(b12, dtype=float))
    out = np.ones_like(eta)
    pos = eta > 0
    out[pos] = 1.0 - (g @ phi_fn(eta[pos] / length)) / eta[pos]
    return out


def first_zero(xs, ys):
    """First sign change of samples ys(xs), located by linear interpolation; None if none."""
    xs = np.asarray(xs, dtype=float)
    ys = np.asarray(ys, dtype=float)
    idx = np.nonzero(np.signbit(ys[1:]) != np.signbit(ys[:-1]))[0]
    if idx.size == 0:
        return None
    i = int(idx[0])
    x0, x1, y0, y1 = xs[i], xs[i + 1], ys[i], ys[i + 1]
    return float(x0 - y0 * (x1 - x0) / (y1 - y0))
