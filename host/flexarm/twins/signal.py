"""Double-precision twins of the signal core (shaper, Butterworth, trajectories).

Everything here is the textbook / paper formula in float64, used by the tests to
check the fixed-point C core (flexarm.binding.core) and by the demo.
"""
import math

import numpy as np

EI_V = 0.05   # vibration tolerance of the EI family (Klipper's SHAPER_VIBRATION_REDUCTION = 20)

# Per type: impulses per mode (None: n, the N-impulse shaper) and the damping range the
# definition holds on, [0, max] for the fits (Klipper's max_damping_ratio), [0, 0.99) for
# the closed forms. The list of type names itself is the parameter table's shaper.type
# choices (tests/python/test_core_shaper.py checks that both name the same types).
TYPES = {
    "nimpulse": (None, 0.99, False),
    "zv": (2, 0.99, False),
    "zvd": (3, 0.99, False),
    "mzv": (3, 0.99, False),
    "ei": (3, 0.4, True),
    "2hump_ei": (4, 0.3, True),
    "3hump_ei": (5, 0.2, True),
}

# 2-hump / 3-hump EI (Singhose, Seering, Singer, "Vibration reduction using multi-hump
# input shapers"; the curve fits Klipper's shaper_defs.py uses): per impulse, time in
# undamped periods and amplitude, each c0 + c1 z + c2 z^2 + c3 z^3.
EI2_T = ((0.0, 0.0, 0.0, 0.0), (0.49890, 0.16270, -0.54262, 6.16180),
         (0.99748, 0.18382, -1.58270, 8.17120), (1.49920, -0.09297, -0.28338, 1.85710))
EI2_A = ((0.16054, 0.76699, 2.26560, -1.22750), (0.33911, 0.45081, -2.58080, 1.73650),
         (0.34089, -0.61533, -0.68765, 0.42261), (0.15997, -0.60246, 1.00280, -0.93145))
EI3_T = ((0.0, 0.0, 0.0, 0.0), (0.49974, 0.23834, 0.44559, 12.4720),
         (0.99849, 0.29808, -2.36460, 23.3990), (1.49870, 0.10306, -2.01390, 17.0320),
         (1.99960, -0.28231, 0.61536, 5.40450))
EI3_A = ((0.11275, 0.76632, 3.29160, -1.44380), (0.23698, 0.61164, -2.57850, 4.85220),
         (0.30008, -0.19062, -2.14560, 0.13744), (0.23775, -0.73297, 0.46885, -2.08650),
         (0.11244, -0.45439, 0.96382, -1.46000))


def _k(zeta, scale=1.0):
    return math.exp(-scale * zeta * math.pi / math.sqrt(1.0 - zeta * zeta))


def half_damped_period(f_hz, zeta):
    """t_1 of eqs. 5/16: pi / (w_n sqrt(1 - zeta^2)), seconds."""
    return 1.0 / (2.0 * f_hz * math.sqrt(1.0 - zeta * zeta))


def check_mode(f_hz, zeta, shaper_type):
    """ValueError (one line) unless the type is known and (f, zeta) is in its range."""
    if shaper_type not in TYPES:
        raise ValueError(f"unknown shaper type {shaper_type!r} (known: {', '.join(TYPES)})")
    _, zmax, closed = TYPES[shaper_type]
    if not f_hz > 0:
        raise ValueError(f"mode frequency {f_hz:g} Hz must be positive")
    # a closed limit includes its Q30 rounding (0.4 is held as 0.4000000004)
    if not (0 <= zeta <= zmax + 2**-31 if closed else 0 <= zeta < zmax):
        rng = f"[0, {zmax:g}]" if closed else f"[0, {zmax:g})"
        raise ValueError(f"{shaper_type}: damping ratio {zeta:g} outside {rng}")


def _poly(c, z):
    return sum(ci * z**i for i, ci in enumerate(c))


def shaper_mode(f_hz, zeta, n=None, shaper_type="nimpulse"):
    """One mode's sequence: (times_s, amplitudes), amplitudes summing to 1; n is the
    impulse count of the N-impulse shaper (the other types have theirs)."""
    check_mode(f_hz, zeta, shaper_type)
    t1 = half_damped_period(f_hz, zeta)
    td = 2 * t1                               # damped period
    if shaper_type in ("nimpulse", "zv", "zvd"):
        n = {"zv": 2, "zvd": 3}.get(shaper_type, n)
        if n is None or not 2 <= n <= 16:
            raise ValueError(f"nimpulse: impulse count {n} outside 2..16")
        k = _k(zeta)
        # eq. 21 with the sign of eqs. 8-9 / 18-20 (amplitudes decrease with j)
        w = [math.comb(n - 1, j) * k**j for j in range(n)]
        times = [j * t1 for j in range(n)]   # eq. 22
    elif shaper_type == "mzv":
        k = _k(zeta, 0.75)
        w = [1.0, math.sqrt(2.0) * k, k * k]
        times = [0.0, 0.375 * td, 0.75 * td]
    elif shaper_type == "ei":
        v, z = EI_V, zeta
        a1 = (0.24968 + 0.24961 * v) + (0.80008 + 1.23328 * v) * z + (0.49599 + 3.17316 * v) * z * z
        a3 = (0.25149 + 0.21474 * v) + (-0.83249 + 1.41498 * v) * z + (0.85181 - 4.90094 * v) * z * z
        t2 = (0.4999 + (0.46159 + 8.57843 * v) * v * z + (4.26169 - 108.644 * v) * v * z * z
              + (1.75601 + 336.989 * v) * v * z**3)
        w = [a1, 1.0 - a1 - a3, a3]
        times = [0.0, t2 * td, td]
    else:
        tc, ac = (EI2_T, EI2_A) if shaper_type == "2hump_ei" else (EI3_T, EI3_A)
        period = 1.0 / f_hz
        times = [_poly(c, zeta) * period for c in tc]
        w = [_poly(c, zeta) for c in ac]
    s = sum(w)
    return times, [x / s for x in w]


def elbow_angle(theta1_rad):
    """sched.h: the configuration of the mode table, pi - |theta_1| clamped to [0, pi] (rad)."""
    return min(math.pi, max(0.0, math.pi - abs(theta1_rad)))


def schedule_modes(elbows, modes, elbow, mask=7):
    """Double twin of sched_modes_at: the modes of the slots in mask at elbow angle `elbow`
    (rad) of the table (elbows[k] rad ascending, modes[k] = [(f, zeta)] per slot, f = 0 an
    unused slot): linear between breakpoints, held outside."""
    k = 0
    w = 0.0
    if elbow >= elbows[-1]:
        k = len(elbows) - 1
    elif elbow > elbows[0]:
        while elbow >= elbows[k + 1]:
            k += 1
        w = (elbow - elbows[k]) / (elbows[k + 1] - elbows[k])
    out = []
    for s, (f, z) in enumerate(modes[k]):
        if not (mask >> s) & 1 or f <= 0:
            continue
        if w == 0.0:
            out.append((f, z))
        else:
            f2, z2 = modes[k + 1][s]
            out.append((f + w * (f2 - f), z + w * (z2 - z)))
    return out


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


def switched_reference(first, switches, reference):
    """The shaper with switched sequences (shaper.h shaper_switch): `first` = (ticks, amps) from
    sample 0, `switches` = [(b, ticks, amps)] with b the index of the first sample whose
    increment the new sequence shapes (ascending). Each segment's part of the reference,
    r_s(m) = r(clamp(m, b_s - 1, b_{s+1} - 1)) - r(b_s - 1) (the first from r itself, unbounded
    below), is convolved with its sequence; y is their sum. r is r[0] before sample 0."""
    r = np.asarray(reference, dtype=float)
    n = len(r)
    idx = np.arange(n)
    bounds = [b for b, _, _ in switches]
    seqs = [first] + [(t, a) for _, t, a in switches]
    y = np.zeros(n)
    for s, (ticks, amps) in enumerate(seqs):
        hi = bounds[s] - 1 if s < len(bounds) else n - 1
        if s == 0:
            part = r[np.minimum(idx, hi)]
        else:
            lo = bounds[s - 1] - 1
            part = r[np.clip(idx, lo, hi)] - r[lo]
        y += shaped_reference(ticks, amps, part) if s == 0 else _shift_sum(ticks, amps, part)
    return y


def _shift_sum(ticks, amps, part):
    """sum A_i part(k - t_i) with part 0 before sample 0 (a later segment's part is 0 there)"""
    n = len(part)
    y = np.zeros(n)
    for t, a in zip(ticks, amps):
        y[t:] += a * part[: n - t] if t < n else 0.0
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
