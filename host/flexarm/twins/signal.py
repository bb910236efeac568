"""Double-precision twins of the signal core (shaper, Butterworth, trajectories).

Everything here is the textbook / paper formula in float64, used by the tests to
check the fixed-point C core (flexarm.binding.core) and by the demo.
"""
import math

import numpy as np

EI_VTOL = 53687027 / 2**30   # 5 % less 6e-8, as SHAPER_EI_VTOL_Q30 in shaper.h


def _k(zeta, scale=1.0):
    return math.exp(-scale * zeta * math.pi / math.sqrt(1.0 - zeta * zeta))


def half_damped_period(f_hz, zeta):
    """t_1 of eqs. 5/16: pi / (w_n sqrt(1 - zeta^2)), seconds."""
    return 1.0 / (2.0 * f_hz * math.sqrt(1.0 - zeta * zeta))


def shaper_mode(f_hz, zeta, n, shaper_type="nimpulse"):
    """One mode's sequence: (times_s, amplitudes), amplitudes summing to 1."""
    t1 = half_damped_period(f_hz, zeta)
    if shaper_type == "nimpulse":
        k = _k(zeta)
        # eq. 21 with the sign of eqs. 8-9 / 18-20 (amplitudes decrease with j)
        w = [math.comb(n - 1, j) * k**j for j in range(n)]
        times = [j * t1 for j in range(n)]   # eq. 22
    elif shaper_type == "mzv":
        k = _k(zeta, 0.75)
        w = [1.0, math.sqrt(2.0) * k, k * k]
        times = [0.0, 0.75 * t1, 1.5 * t1]
    elif shaper_type == "ei":
        k = _k(zeta)
        v = EI_VTOL
        w = [(1 + v) / 4, (1 - v) / 2 * k, (1 + v) / 4 * k * k]
        times = [0.0, t1, 2 * t1]
    else:
        raise ValueError(shaper_type)
    s = sum(w)
    return times, [x / s for x in w]


def convolve(seq_a, seq_b):
    """eq. 23: convolution of two impulse sequences, sorted by time (stable)."""
    ta, aa = seq_a
    tb, ab = seq_b
    pairs = [(t1 + t2, a1 * a2) for t1, a1 in zip(ta, aa) for t2, a2 in zip(tb, ab)]
    pairs.sort(key=lambda p: p[0])
    return [p[0] for p in pairs], [p[1] for p in pairs]


def shaper(modes, n, shaper_type="nimpulse"):
    """Multi-mode sequence (convolution over modes, in order)."""
    seq = ([0.0], [1.0])
    for f, z in modes:
        seq = convolve(seq, shaper_mode(f, z, n, shaper_type))
    return seq


def residual_vibration(times, amps, f_hz, zeta):
    """Percentage vibration V (Singhose's expression): residual vibration of the
    shaped impulse response relative to that of a unit impulse,
    V = exp(-zeta w t_N) sqrt(C^2 + S^2), C, S = sum A_i exp(zeta w t_i) (cos, sin)(w_d t_i)."""
    w = 2 * math.pi * f_hz
    wd = w * math.sqrt(1 - zeta * zeta)
    t_n = max(times)
    c = sum(a * math.exp(zeta * w * (t - t_n)) * math.cos(wd * t) for t, a in zip(times, amps))
    s = sum(a * math.exp(zeta * w * (t - t_n)) * math.sin(wd * t) for t, a in zip(times, amps))
    return math.hypot(c, s)


def shaped_reference(times_ticks, amps, reference):
    """y(k) = sum A_i r(k - tick_i), r taken constant (= r[0]) before k = 0."""
    r = np.asarray(reference, dtype=float)
    y = np.zeros_like(r)
    for t, a in zip(times_ticks, amps):
        shifted = np.concatenate([np.full(t, r[0]), r[: len(r) - t]]) if t else r
        y += a * shifted[: len(r)]
    return y


def trajectory(kind, s, dist, duration_s):
    """(p - p0, v, a) of a rest-to-rest move at normalised time s in [0, 1) (floats).
    cycloid: De Luca-Siciliano section 5, v = (D/T)(1 - cos(2 pi t/T)),
    p = D (s - sin(2 pi s) / (2 pi)); quintic: minimum
    jerk; pulse: constant velocity D/T."""
    d, tt = dist, duration_s
    th = 2 * math.pi * s
    if kind == "cycloid":
        return d * (s - math.sin(th) / (2 * math.pi)), d / tt * (1 - math.cos(th)), d / tt**2 * 2 * math.pi * math.sin(th)
    if kind == "quintic":
        return (d * (10 * s**3 - 15 * s**4 + 6 * s**5), d / tt * (30 * s**2 - 60 * s**3 + 30 * s**4),
                d / tt**2 * (60 * s - 180 * s**2 + 120 * s**3))
    if kind == "pulse":
        return d * s, d / tt, 0.0
    raise ValueError(kind)
