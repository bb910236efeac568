"""Modal analysis of a linearised mechanical system M qdd + C qd + K q = 0."""
import numpy as np
import scipy.linalg


def oscillatory_modes(mass, damping, stiffness):
    """Natural frequencies (Hz) and damping ratios of the complex eigenvalue pairs.

    Returns (frequencies_hz, damping_ratios), ascending in frequency. Rigid-body
    (zero) and real (overdamped or servo-lag) eigenvalues are not modes and are
    left out; undamped natural frequency |lambda|/2pi and zeta = -Re(lambda)/|lambda|.
    """
    m = np.atleast_2d(np.asarray(mass, dtype=float))
    c = np.atleast_2d(np.asarray(damping, dtype=float))
    k = np.atleast_2d(np.asarray(stiffness, dtype=float))
    n = m.shape[0]
    minv_k = np.linalg.solve(m, k)
    minv_c = np.linalg.solve(m, c)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv_k
    a[n:, n:] = -minv_c
    lam = scipy.linalg.eigvals(a)
    scale = max(1.0, float(np.max(np.abs(lam))))
    out = []
    for v in lam:
        if v.imag > 1e-9 * scale:
            w = abs(v)
            zeta = float(-v.real / w)
            if abs(zeta) < 1e-12:  # rounding of an undamped pair
                zeta = 0.0
            out.append((float(w / (2.0 * np.pi)), zeta))
    out.sort()
    return [f for f, _ in out], [z for _, z in out]


def damped_hz(frequencies_hz, damping_ratios):
    """Damped natural frequencies f sqrt(1 - zeta^2) (what an FFT of free decay shows)."""
    return [float(f * max(0.0, 1.0 - z * z) ** 0.5) for f, z in zip(frequencies_hz, damping_ratios)]
