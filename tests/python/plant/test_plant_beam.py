"""Clamped-mass assumed modes (De Luca-Siciliano section 2) against the analytical solution."""
import math

import numpy as np
import pytest

from sim_plant import beam
from sim_plant.two_link import _Link

# Clamped-free beam: the classical roots of 1 + cos b cosh b = 0.
CLAMPED_FREE = (1.8751040687, 4.6940911330, 7.8547574382)


def test_clamped_free_roots():
    b = beam.clamped_mass_betas(0.0, 0.0, 3)
    assert np.allclose(b, CLAMPED_FREE, rtol=1e-9)


@pytest.mark.parametrize("m,j", [(0.0, 0.0), (0.3, 0.0), (1.0, 0.05), (0.054, 0.0)])
def test_mode_shapes_satisfy_boundary_conditions(m, j):
    ms = beam.ModeSet(m, j, 3)
    for i, b in enumerate(ms.betas):
        assert abs(beam.frequency_equation(b, m, j)) < 1e-8 * max(1.0, math.cosh(b))
        phi0 = ms.phi(0.0, 0)[i, 0]
        dphi0 = ms.phi(0.0, 1)[i, 0]
        assert abs(phi0) < 1e-12 and abs(dphi0) < 1e-12
        # mass conditions at xi = 1 (section 2)
        d2, d1 = ms.phi(1.0, 2)[i, 0], ms.phi(1.0, 1)[i, 0]
        d3, d0 = ms.phi(1.0, 3)[i, 0], ms.phi(1.0, 0)[i, 0]
        scale = b ** 3 * max(1.0, abs(d0))
        assert abs(d2 - j * b ** 4 * d1) < 1e-8 * scale
        assert abs(d3 + m * b ** 4 * d0) < 1e-8 * scale
    mom = ms.moments()
    assert np.allclose(np.diag(mom["int_phi_phi"]), 1.0, atol=1e-12)


@pytest.mark.parametrize("m,j", [(0.0, 0.0), (0.5, 0.0), (1.2, 0.03)])
def test_ritz_frequencies_equal_analytical(m, j):
    """A clamped link whose mass model carries the same tip load as its assumed shapes:
    eig(K, M) must be the analytical omega_i^2 = beta_i^4 EI / (rho A L^4)."""
    L, rho_a, ei = 0.8, 0.5, 3.0
    mb = rho_a * L
    link = _Link(L, rho_a, ei, m * mb, j * mb * L * L, 3, [(L, m * mb, 0.0)], j * mb * L * L)
    mff = link.body_matrix()[3:, 3:]
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(mff, link.K)).real)
    exact = link.modes.betas ** 4 * ei / (rho_a * L ** 4)
    assert np.allclose(w2, exact, rtol=1e-9)
    # exact eigenfunctions are mass- and stiffness-orthogonal
    off = mff - np.diag(np.diag(mff))
    assert np.max(np.abs(off)) < 1e-9 * np.max(np.diag(mff))


def test_gamma_at_root_is_one_and_first_zero():
    xs = np.linspace(0, 1, 11)
    assert beam.first_zero(xs, 1 - 2 * xs) == pytest.approx(0.5)
    assert beam.first_zero(xs, 1 + xs) is None


def test_southwell_coefficient_of_a_rotating_cantilever():
    """Centrifugal stiffening: omega^2(Omega) = omega_0^2 + (S - 1) Omega^2 with the first-mode
    Southwell coefficient S = 1.193 of a uniform cantilever spun about its root."""
    link = _Link(1.0, 1.0, 1.0, 0.0, 0.0, 1, [], 0.0)
    s = link.G[0, 0] / link.mphi[0, 0]
    assert s == pytest.approx(1.193, abs=0.002)
