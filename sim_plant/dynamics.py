"""The arms' per-tick arithmetic: right-hand sides, RK4 tick, outputs. Pure float code.

One source, two ways to run it (sim_plant.kernels):
  python    CPython runs these functions on lists (no numpy in the inner loop);
  compiled  numba compiles the very same functions (generic x86-64 target, no fast-math,
            no FMA contraction) and they run on float64 arrays.
Both evaluate the same IEEE operations in the same order, and the elementary functions
are sim_plant.detmath's (no libm), so the two give the same bits, on every CPU.

The two-link right-hand side exists twice: tl_mass/tl_accel for any number of modes per
link, and _tl_accel1, the same equations written out for one mode per link (the default
arm), because interpreted it is twice as fast, and the CAN plant node (HIL) interprets;
tests check both against the matrix form of the equations (tests/python/plant_reference.py).

Conventions: `par` is a flat parameter vector of the arm built once by the model
(layouts below, *_layout functions give the offsets); `dev` the devices' constants
(dev_layout: sub-steps, amplifier lags and their exponentials, sensor scales); `x` the
state [q..., qd...], advanced in place; the amplifiers' targets and states at the tick's
start as numbers; `wk` a scratch vector (*_wk_size); `out` the outputs at the new state
(*_ROW, *_out_size). Tick functions return a tuple (0, or 1 when an angle left
detmath.TRIG_LIMIT; the amplifier states at the tick's end; the raw sensor values).
"""
import math

from .detmath import TRIG_LIMIT, sincos

G0 = 9.80665  # m/s^2 per g

# --- devices (sim_plant.devices delegates its arithmetic here) ---------------------------


def sat16(x):
    """Round to nearest and saturate to the int16 range used on the bus (+-32767)."""
    if x != x:  # NaN guard: a broken model must not crash the bus codec
        return 0
    r = math.floor(x + 0.5)
    if r > 32767:
        return 32767
    if r < -32767:
        return -32767
    return r


def encoder_counts(angle, counts_per_rad, offset, half, mod):
    """floor(angle * cpr / 2pi) + offset, wrapped to the counter's width (two's complement)."""
    n = math.floor(angle * counts_per_rad) + offset
    return (n + half) % mod - half


def accel_counts(g, sensitivity, v_limit, counts_per_v):
    """ADC counts of an accelerometer reading g (in g, after high-pass and noise)."""
    v = g * sensitivity
    if v > v_limit:
        v = v_limit
    elif v < -v_limit:
        v = -v_limit
    return sat16(v * counts_per_v)


def amp_stage(mode, T, h, c, d0, fa, fm, fb):
    """(start, mid, end) amplifier values of one RK4 sub-step (devices.Amplifier.stage_values):
    velocity mode (mode 1) the exact input-filter samples c + d0 f (fa, fm, fb the
    exponentials at the sub-step's start, middle and end); torque mode the values that make
    RK4 exact for tau(t) = c + d exp(-t/T) (fa = exp(-s0/T), fm = exp(-h/T))."""
    if mode != 0.0:
        return c + d0 * fa, c + d0 * fm, c + d0 * fb
    E = fm
    d = d0 * fa
    i0 = c * h + d * T * (1.0 - E)
    i1 = 0.5 * c * h * h + d * (h * T - T * T * (1.0 - E))
    g4 = c + d * E
    gm = 0.5 * (6.0 * i0 / h - 6.0 * i1 / (h * h) - g4)
    g1 = 6.0 * i1 / (h * h) - 2.0 * gm
    return g1, gm, g4


# dev: [sub-steps, joints, then per joint DEV_J values, then per joint 3 * sub-steps
# exponentials (amp_stage's fa, fm, fb of each sub-step)]
DEV_HDR = 2
DEV_J = 13   # mode, T, end decay, counts/rad, offset, half, mod, accel sensitivity,
#              accel v limit, counts/V, tacho counts per rad/s, strain counts per N m, spare


def _stages(dev, i, c, state, h, wk, o_s):
    """Amplifier i's values of every RK4 stage into wk[o_s:] (per sub-step j: start, mid,
    end at o_s + (j * joints + i) * 3) for target c and state at the tick's start; returns
    the state at the tick's end (devices.Amplifier.end_tick)."""
    ns = int(dev[0])
    nj = int(dev[1])
    b = DEV_HDR + i * DEV_J
    d0 = state - c
    for j in range(ns):
        f = DEV_HDR + nj * DEV_J + (i * ns + j) * 3
        g1, gm, g4 = amp_stage(dev[b], dev[b + 1], h, c, d0, dev[f], dev[f + 1], dev[f + 2])
        o = o_s + (j * nj + i) * 3
        wk[o] = g1
        wk[o + 1] = gm
        wk[o + 2] = g4
    return c + (state - c) * dev[b + 2]


def _sensors(dev, i, angle, rate, acc_axis, moment):
    """Joint i's (encoder, accelerometer without noise and high-pass, tacho, strain)."""
    b = DEV_HDR + i * DEV_J
    return (encoder_counts(angle, dev[b + 3], int(dev[b + 4]), int(dev[b + 5]), int(dev[b + 6])),
            accel_counts(acc_axis / G0, dev[b + 7], dev[b + 8], dev[b + 9]),
            sat16(rate * dev[b + 10]), sat16(moment * dev[b + 11]))

# --- amplifier (devices.Amplifier.torque) -----------------------------------------------


def amp_torque(mode, gain, vpv, lim, nls, state, rate):
    """Joint torque of an amplifier: mode 0 torque (state = torque), 1 velocity (state =
    filtered volts; loop torque limited by the current limit and the motor line)."""
    if mode == 0.0:
        return state
    t = gain * (vpv * state - rate)
    w = rate / nls
    hi = lim * (1.0 - w)   # motor line: back-EMF eats the supply voltage
    lo = -lim * (1.0 + w)
    if hi > lim:
        hi = lim
    if lo < -lim:
        lo = -lim
    if t > hi:
        t = hi
    elif t < lo:
        t = lo
    return t


AMP_PAR = 5   # per joint: mode, gain, velocity per volt, torque limit, no-load speed

# --- two-link arm (two_link.py module doc) ----------------------------------------------
# par: [n, L1, L2, m2, S2, I2, locked, ei1, ei2, amp j0 (5), amp j1 (5), b1, b2] then the
# vectors of tl_layout. The joints carry only their viscous frictions b1, b2 (K and D act
# on the flexible coordinates: Kff, Dff, 2n x 2n).
TL_HDR = 21
TL_ROW = 21   # out: tau1, tau2, s1, s2, a1x, a1y, a2x, a2y, elbow xy, tip xy, w1, w2,
#              sl1, sl2, energy, m_root1, m_root2, w1dd, w2dd; then the trace row (TwoLinkArm
#              TRACE_COLUMNS without t: 11 + 4 n values), then qdd (nd)


def tl_out_size(n):
    return TL_ROW + (11 + 4 * n) + (2 + 2 * n)


def tl_layout(n):
    """Offsets of the two-link parameter vectors: p e s2 sig2 pe2 dpe2 dd01 dd02 (n each),
    mphi1 mphi2 (n x n), mconst (nd x nd), Kff Dff (2n x 2n); and the total length."""
    nd = 2 + 2 * n
    o_p = TL_HDR
    o_m1 = o_p + 8 * n
    o_mc = o_m1 + 2 * n * n
    o_k = o_mc + nd * nd
    o_d = o_k + 4 * n * n
    return (o_p, o_p + n, o_p + 2 * n, o_p + 3 * n, o_p + 4 * n, o_p + 5 * n, o_p + 6 * n,
            o_p + 7 * n, o_m1, o_m1 + n * n, o_mc, o_k, o_d, o_d + 4 * n * n)


def tl_wk_size(n, ns=0):
    """Scratch for tl_* with ns sub-steps (ns = 0: no tick)."""
    nd = 2 + 2 * n
    return nd * nd + 2 * n + 2 + 5 * (2 * nd) + 6 * ns


def tl_mass(par, q, qo, wk):
    """M(q), q = x[qo:qo+nd], into wk[0:nd*nd] (row-major), Mphi1 d1 and Mphi2 d2 into
    wk[nd*nd:nd*nd+2n], sin and cos of the elbow frame angle after them. Returns
    (w, c, s, a0, a1, sd): tip deflection of link 1, cos/sin of the elbow frame angle,
    link-1 tip position in frame 2 (a0, a1), s2 . d2."""
    n = int(par[0])
    nd = 2 + 2 * n
    L1 = par[1]
    S2 = par[4]
    o_p = TL_HDR            # p, then e, s2, sig2 at +n, +2n, +3n
    o_e = o_p + n
    o_s2 = o_e + n
    o_sig = o_s2 + n
    o_m1 = o_p + 8 * n      # Mphi1 - G1, then Mphi2 - G2
    o_m2 = o_m1 + n * n
    o_mc = o_m2 + n * n
    q1 = qo + 2             # delta1
    q2 = q1 + n             # delta2
    w = 0.0
    sl = 0.0
    for i in range(n):
        w += par[o_p + i] * q[q1 + i]
        sl += par[o_e + i] * q[q1 + i]
    s, c = sincos(q[qo + 1] + sl)
    wk[nd * nd + 2 * n] = s
    wk[nd * nd + 2 * n + 1] = c
    a0 = -c * w + s * L1
    a1 = s * w + c * L1
    sd = 0.0
    dmd2 = 0.0
    dmd1 = 0.0
    o_md = nd * nd
    for i in range(n):
        sd += par[o_s2 + i] * q[q2 + i]
        acc2 = 0.0
        acc1 = 0.0
        for j in range(n):
            acc2 += par[o_m2 + i * n + j] * q[q2 + j]
            acc1 += par[o_m1 + i * n + j] * q[q1 + j]
        wk[o_md + i] = acc1          # Mphi1 d1 (Omega terms: Mphi - G)
        wk[o_md + n + i] = acc2      # Mphi2 d2
        dmd2 += q[q2 + i] * acc2
        dmd1 += q[q1 + i] * acc1
    wk[0:nd * nd] = par[o_mc:o_mc + nd * nd]
    I2 = par[5] + dmd2
    wk[0] += par[3] * w * w + dmd1 + I2 - 2.0 * sd * a0 + 2.0 * S2 * a1
    t01 = I2 - sd * a0 + S2 * a1
    wk[1] += t01
    wk[nd] += t01
    wk[nd + 1] += I2
    for i in range(n):
        ii = 2 + i
        pi = par[o_p + i]
        ei = par[o_e + i]
        t0 = I2 * ei - sd * (a0 * ei + s * pi) + S2 * (a1 * ei + c * pi)
        t1 = I2 * ei - sd * s * pi + S2 * c * pi
        wk[ii] += t0
        wk[ii * nd] += t0
        wk[nd + ii] += t1
        wk[ii * nd + 1] += t1
        for j in range(n):
            pe = pi * par[o_e + j] + ei * par[o_p + j]
            wk[ii * nd + 2 + j] += I2 * ei * par[o_e + j] - sd * s * pe + S2 * c * pe
        for k in range(n):
            kk = 2 + n + k
            t = par[o_s2 + k] * c * pi + par[o_sig + k] * ei
            wk[ii * nd + kk] += t
            wk[kk * nd + ii] += t
    for k in range(n):
        kk = 2 + n + k
        t = par[o_s2 + k] * a1 + par[o_sig + k]
        wk[kk] += t
        wk[kk * nd] += t
    return w, c, s, a0, a1, sd


def _tl_accel1(par, x, xo, tau1, tau2, wk, acc, ao, want_t):
    """tl_accel for one mode per link (the default arm), written out entry by entry: the
    same equations (tl_mass, then tau - h - K q - D qd and a symmetric elimination), about
    twice as fast interpreted (the CAN plant node's path). Also leaves in wk what tl_mass
    does (Mphi d, sin and cos of the elbow frame angle)."""
    q0 = x[xo]
    q1 = x[xo + 1]
    q2 = x[xo + 2]
    q3 = x[xo + 3]
    v0 = x[xo + 4]
    v1 = x[xo + 5]
    v2 = x[xo + 6]
    v3 = x[xo + 7]
    L1 = par[1]
    m2 = par[3]
    S2 = par[4]
    p = par[TL_HDR]
    e = par[TL_HDR + 1]
    s2 = par[TL_HDR + 2]
    sig = par[TL_HDR + 3]
    mp1 = par[TL_HDR + 8]      # Mphi1 - G1
    mp2 = par[TL_HDR + 9]      # Mphi2 - G2
    o = TL_HDR + 10            # mconst (4 x 4), then Kff, Dff (2 x 2)
    # M(q) (tl_mass with n = 1)
    w = p * q2
    s, c = sincos(q1 + e * q2)
    wk[18] = s
    wk[19] = c
    a0 = -c * w + s * L1
    a1 = s * w + c * L1
    sd = s2 * q3
    acc1 = mp1 * q2
    acc2 = mp2 * q3
    wk[16] = acc1
    wk[17] = acc2
    I2 = par[5] + q3 * acc2
    m00 = par[o] + (m2 * w * w + q2 * acc1 + I2 - 2.0 * sd * a0 + 2.0 * S2 * a1)
    m01 = par[o + 1] + (I2 - sd * a0 + S2 * a1)
    m02 = par[o + 2] + (I2 * e - sd * (a0 * e + s * p) + S2 * (a1 * e + c * p))
    m03 = par[o + 3] + (s2 * a1 + sig)
    m11 = par[o + 5] + I2
    m12 = par[o + 6] + (I2 * e - sd * s * p + S2 * c * p)
    m13 = par[o + 7]
    pe = p * e + e * p
    m22 = par[o + 10] + (I2 * e * e - sd * s * pe + S2 * c * pe)
    m23 = par[o + 11] + (s2 * c * p + sig * e)
    m33 = par[o + 15]
    t = 0.0
    if want_t:
        t = (m00 * v0 * v0 + m11 * v1 * v1 + m22 * v2 * v2 + m33 * v3 * v3
             + 2.0 * (m01 * v0 * v1 + m02 * v0 * v2 + m03 * v0 * v3
                      + m12 * v1 * v2 + m13 * v1 * v3 + m23 * v2 * v3))
    # h(q, qd) and r = tau - h - K q - D qd
    om2 = v0 + v1 + e * v2
    ca0 = -v0 * v0 * L1 - 2.0 * v0 * (p * v2)
    ca1 = -v0 * v0 * w
    C0 = c * ca0 + s * ca1
    C1 = -s * ca0 + c * ca1
    om22 = om2 * om2
    g0 = m2 * C0 - om22 * S2 - 2.0 * om2 * (s2 * v3)
    g1 = m2 * C1 - om22 * sd
    g2 = -sd * C0 + S2 * C1 + 2.0 * om2 * (acc2 * v3)
    ok = o + 16
    od = ok + 4
    r0 = tau1 - (a0 * g0 + a1 * g1 + g2 + 2.0 * v0 * (acc1 * v2)) - par[19] * v0
    r1 = tau2 - g2 - par[20] * v1
    r2 = -(s * p * g0 + c * p * g1 + e * g2 - v0 * v0 * acc1) \
        - (par[ok] * q2 + par[od] * v2 + par[ok + 1] * q3 + par[od + 1] * v3)
    r3 = -(s2 * C1 - om22 * acc2) \
        - (par[ok + 2] * q2 + par[od + 2] * v2 + par[ok + 3] * q3 + par[od + 3] * v3)
    # symmetric Gaussian elimination (M is SPD)
    l20 = m02 / m00
    l30 = m03 / m00
    if par[6] != 0.0:   # elbow locked: theta2dd = 0, the rows of theta1, delta1, delta2
        b22 = m22 - l20 * m02
        b23 = m23 - l20 * m03
        b33 = m33 - l30 * m03
        r2 -= l20 * r0
        r3 -= l30 * r0
        l32 = b23 / b22
        d33 = b33 - l32 * b23
        r3 -= l32 * r2
        a3 = r3 / d33
        a2 = (r2 - b23 * a3) / b22
        acc[ao] = (r0 - m02 * a2 - m03 * a3) / m00
        acc[ao + 1] = 0.0
        acc[ao + 2] = a2
        acc[ao + 3] = a3
        return 0.5 * t
    l10 = m01 / m00
    b11 = m11 - l10 * m01
    b12 = m12 - l10 * m02
    b13 = m13 - l10 * m03
    b22 = m22 - l20 * m02
    b23 = m23 - l20 * m03
    b33 = m33 - l30 * m03
    r1 -= l10 * r0
    r2 -= l20 * r0
    r3 -= l30 * r0
    l21 = b12 / b11
    l31 = b13 / b11
    c22 = b22 - l21 * b12
    c23 = b23 - l21 * b13
    c33 = b33 - l31 * b13
    r2 -= l21 * r1
    r3 -= l31 * r1
    l32 = c23 / c22
    d33 = c33 - l32 * c23
    r3 -= l32 * r2
    a3 = r3 / d33
    a2 = (r2 - c23 * a3) / c22
    a1_ = (r1 - b12 * a2 - b13 * a3) / b11
    acc[ao] = (r0 - m01 * a1_ - m02 * a2 - m03 * a3) / m00
    acc[ao + 1] = a1_
    acc[ao + 2] = a2
    acc[ao + 3] = a3
    return 0.5 * t


def tl_accel(par, x, xo, tau1, tau2, wk, acc, ao, want_t):
    """Accelerations qdd of state x[xo:xo+2nd] for joint torques into acc[ao:ao+nd];
    returns the kinetic energy 1/2 qd^T M qd if want_t (else 0; M is factored in place)."""
    n = int(par[0])
    if par[0] == 1.0:
        return _tl_accel1(par, x, xo, tau1, tau2, wk, acc, ao, want_t)
    nd = 2 + 2 * n
    nf = 2 * n
    L1 = par[1]
    m2 = par[3]
    S2 = par[4]
    locked = par[6] != 0.0
    o_p = TL_HDR
    o_e = o_p + n
    o_s2 = o_e + n
    o_k = o_p + 8 * n + 2 * n * n + nd * nd   # Kff, then Dff
    o_d = o_k + nf * nf
    vo = xo + nd
    w, c, s, a0, a1, sd = tl_mass(par, x, xo, wk)
    o_md = nd * nd
    t = 0.0
    if want_t:   # kinetic energy
        for i in range(nd):
            a = 0.0
            for j in range(nd):
                a += wk[i * nd + j] * x[vo + j]
            t += x[vo + i] * a
    wd = 0.0
    sld = 0.0
    s2d = 0.0
    m2dd = 0.0
    m1dd = 0.0
    for i in range(n):
        d1d = x[vo + 2 + i]
        d2d = x[vo + 2 + n + i]
        wd += par[o_p + i] * d1d
        sld += par[o_e + i] * d1d
        s2d += par[o_s2 + i] * d2d
        m2dd += wk[o_md + n + i] * d2d
        m1dd += wk[o_md + i] * d1d
    v0 = x[vo]
    om2 = v0 + x[vo + 1] + sld
    ca0 = -v0 * v0 * L1 - 2.0 * v0 * wd
    ca1 = -v0 * v0 * w
    C0 = c * ca0 + s * ca1
    C1 = -s * ca0 + c * ca1
    om22 = om2 * om2
    g0 = m2 * C0 - om22 * S2 - 2.0 * om2 * s2d
    g1 = m2 * C1 - om22 * sd
    g2 = -sd * C0 + S2 * C1 + 2.0 * om2 * m2dd
    # right-hand side r = tau - h - K q - D qd into acc (joints: friction only)
    acc[ao] = tau1 - (a0 * g0 + a1 * g1 + g2 + 2.0 * v0 * m1dd) - par[19] * v0
    acc[ao + 1] = tau2 - g2 - par[20] * x[vo + 1]
    for i in range(nf):
        if i < n:
            hi = s * par[o_p + i] * g0 + c * par[o_p + i] * g1 + par[o_e + i] * g2 \
                - v0 * v0 * wk[o_md + i]
        else:
            hi = par[o_s2 + i - n] * C1 - om22 * wk[o_md + i]
        a = 0.0   # (K q + D qd)_i
        kb = o_k + i * nf
        db = o_d + i * nf
        for j in range(nf):
            a += par[kb + j] * x[xo + 2 + j] + par[db + j] * x[vo + 2 + j]
        acc[ao + 2 + i] = -hi - a
    # Gaussian elimination on the active rows (M is SPD: no pivoting); elbow locked:
    # row and column 1 left out (theta2dd = 0)
    for k in range(nd):
        if locked and k == 1:
            continue
        kn = k * nd
        pk = wk[kn + k]
        rk = acc[ao + k]
        for i in range(k + 1, nd):
            if locked and i == 1:
                continue
            inn = i * nd
            f = wk[inn + k] / pk
            if f != 0.0:
                for j in range(k + 1, nd):
                    wk[inn + j] -= f * wk[kn + j]
                acc[ao + i] -= f * rk
    for k in range(nd - 1, -1, -1):
        if locked and k == 1:
            acc[ao + 1] = 0.0
            continue
        kn = k * nd
        a = acc[ao + k]
        for j in range(k + 1, nd):
            a -= wk[kn + j] * acc[ao + j]   # acc[ao + 1] is 0 when locked
        acc[ao + k] = a / wk[kn + k]
    return 0.5 * t


def _tl_torques(par, x, xo, nd, u0, u1):
    t1 = amp_torque(par[9], par[10], par[11], par[12], par[13], u0, x[xo + nd])
    t2 = amp_torque(par[14], par[15], par[16], par[17], par[18], u1, x[xo + nd + 1])
    return t1, t2


def _tl_deriv(par, x, xo, u0, u1, wk, kv, ko):
    """kv[ko:ko+2nd] = d/dt of state x[xo:]: [qd, qdd]."""
    n = int(par[0])
    nd = 2 + 2 * n
    t1, t2 = _tl_torques(par, x, xo, nd, u0, u1)
    for i in range(nd):
        kv[ko + i] = x[xo + nd + i]
    tl_accel(par, x, xo, t1, t2, wk, kv, ko + nd, False)


def tl_outputs(par, x, u0, u1, wk, out):
    """Torques, accelerations, accelerometer axes, positions, energy at state x (see
    TL_ROW); u0, u1 the amplifier states at that instant. 0, or 1 out of range."""
    n = int(par[0])
    nd = 2 + 2 * n
    L1 = par[1]
    L2 = par[2]
    o_p, o_e, o_s2, o_sig, o_pe2, o_dpe2, o_dd1, o_dd2, o_m1, o_m2, o_mc, o_k, o_d, end = tl_layout(n)
    th1 = x[0]
    if not (-TRIG_LIMIT < th1 < TRIG_LIMIT and -TRIG_LIMIT < x[1] < TRIG_LIMIT):
        return 1
    t1, t2 = _tl_torques(par, x, 0, nd, u0, u1)
    ro = TL_ROW
    qo = ro + 11 + 4 * n
    kin = tl_accel(par, x, 0, t1, t2, wk, out, qo, True)
    w1 = 0.0
    w1d = 0.0
    w1dd = 0.0
    sl1 = 0.0
    sl1d = 0.0
    sl1dd = 0.0
    w2 = 0.0
    w2d = 0.0
    w2dd = 0.0
    sl2 = 0.0
    m1 = 0.0
    m2 = 0.0
    u = 0.0
    for i in range(n):
        d1 = x[2 + i]
        d2 = x[2 + n + i]
        w1 += par[o_p + i] * d1
        w1d += par[o_p + i] * x[nd + 2 + i]
        w1dd += par[o_p + i] * out[qo + 2 + i]
        sl1 += par[o_e + i] * d1
        sl1d += par[o_e + i] * x[nd + 2 + i]
        sl1dd += par[o_e + i] * out[qo + 2 + i]
        w2 += par[o_pe2 + i] * d2
        w2d += par[o_pe2 + i] * x[nd + 2 + n + i]
        w2dd += par[o_pe2 + i] * out[qo + 2 + n + i]
        sl2 += par[o_dpe2 + i] * d2
        m1 += par[o_dd1 + i] * d1
        m2 += par[o_dd2 + i] * d2
    nf = 2 * n
    for i in range(nf):   # elastic energy 1/2 q^T K q
        a = 0.0
        for j in range(nf):
            a += par[o_k + i * nf + j] * x[2 + j]
        u += x[2 + i] * a
    th1d = x[nd]
    th1dd = out[qo]
    # link-1 tip acceleration, frame 1
    a1x = -th1dd * w1 - th1d * th1d * L1 - 2.0 * th1d * w1d
    a1y = w1dd + th1dd * L1 - th1d * th1d * w1
    sp = wk[nd * nd + 2 * n]       # sin, cos(theta2 + slope1): from tl_mass
    cp = wk[nd * nd + 2 * n + 1]
    om2 = th1d + x[nd + 1] + sl1d
    om2d = th1dd + out[qo + 1] + sl1dd
    # link-2 tip acceleration, frame 2
    ax = cp * a1x + sp * a1y
    ay = -sp * a1x + cp * a1y
    a2x = ax - om2d * w2 - om2 * om2 * L2 - 2.0 * om2 * w2d
    a2y = ay + w2dd + om2d * L2 - om2 * om2 * w2
    # sensitive axes: normal to the deformed link at each tip
    ss1, cs1 = sincos(sl1)
    ss2, cs2 = sincos(sl2)
    # positions
    s1, c1 = sincos(th1)
    ex = L1 * c1 - w1 * s1
    ey = L1 * s1 + w1 * c1
    s2, c2 = sincos(th1 + x[1] + sl1)
    out[0] = t1
    out[1] = t2
    out[2] = -ss1 * a1x + cs1 * a1y
    out[3] = -ss2 * a2x + cs2 * a2y
    out[4] = a1x
    out[5] = a1y
    out[6] = a2x
    out[7] = a2y
    out[8] = ex
    out[9] = ey
    out[10] = ex + L2 * c2 - w2 * s2
    out[11] = ey + L2 * s2 + w2 * c2
    out[12] = w1
    out[13] = w2
    out[14] = sl1
    out[15] = sl2
    out[16] = kin + 0.5 * u
    out[17] = par[7] * m1
    out[18] = par[8] * m2
    out[19] = w1dd
    out[20] = w2dd
    # the trace row: theta1, theta2, their rates, deltas, delta rates, tau, elbow, tip, energy
    out[ro] = x[0]
    out[ro + 1] = x[1]
    out[ro + 2] = x[nd]
    out[ro + 3] = x[nd + 1]
    for i in range(2 * n):
        out[ro + 4 + i] = x[2 + i]
        out[ro + 4 + 2 * n + i] = x[nd + 2 + i]
    out[ro + 2 * nd] = t1
    out[ro + 2 * nd + 1] = t2
    out[ro + 2 * nd + 2] = out[8]
    out[ro + 2 * nd + 3] = out[9]
    out[ro + 2 * nd + 4] = out[10]
    out[ro + 2 * nd + 5] = out[11]
    out[ro + 2 * nd + 6] = out[16]
    return 0


def _deriv(model, par, x, xo, u0, u1, wk, kv, ko):
    if model == 0:
        _tl_deriv(par, x, xo, u0, u1, wk, kv, ko)
    else:
        _ol_deriv(par, x, xo, u0, u1, wk, kv, ko)


def rk4_tick(model, par, x, ns, h, joints, wk, o_k, o_s):
    """`ns` RK4 steps of length h on x (in place) for model 0 (two-link) or 1 (one-link);
    the amplifier values of the stages at wk[o_s:] (see _stages), k1..k4 and the stage
    state in wk[o_k:o_k + 5 * len(x)]. The update is Plant's documented RK4 formula."""
    m = len(x)
    o1 = o_k
    o2 = o1 + m
    o3 = o2 + m
    o4 = o3 + m
    ot = o4 + m
    c = h / 6.0
    hh = 0.5 * h
    for j in range(ns):
        b = o_s + j * joints * 3
        u1a = wk[b]
        uma = wk[b + 1]
        u4a = wk[b + 2]
        u1b = u1a
        umb = uma
        u4b = u4a
        if joints > 1:
            u1b = wk[b + 3]
            umb = wk[b + 4]
            u4b = wk[b + 5]
        _deriv(model, par, x, 0, u1a, u1b, wk, wk, o1)
        for i in range(m):
            wk[ot + i] = x[i] + hh * wk[o1 + i]
        _deriv(model, par, wk, ot, uma, umb, wk, wk, o2)
        for i in range(m):
            wk[ot + i] = x[i] + hh * wk[o2 + i]
        _deriv(model, par, wk, ot, uma, umb, wk, wk, o3)
        for i in range(m):
            wk[ot + i] = x[i] + h * wk[o3 + i]
        _deriv(model, par, wk, ot, u4a, u4b, wk, wk, o4)
        for i in range(m):
            x[i] = x[i] + c * (wk[o1 + i] + 2.0 * wk[o2 + i] + 2.0 * wk[o3 + i] + wk[o4 + i])


def tl_tick(par, dev, x, c0, s0, c1, s1, h, wk, out):
    """One tick of the two-link arm: the amplifiers' stage values (targets c, states s at
    the tick's start), ns RK4 steps on x, tl_outputs and the sensors at the new state.
    Returns (0 or 1, the amplifiers' states at the tick's end, then the raw sensors:
    encoders, accelerometers (no noise, no high-pass), tachos, strains; joint 0 first)."""
    n = int(par[0])
    nd = 2 + 2 * n
    ns = int(dev[0])
    if not (-TRIG_LIMIT < x[0] < TRIG_LIMIT and -TRIG_LIMIT < x[1] < TRIG_LIMIT):
        return 1, s0, s1, 0, 0, 0, 0, 0, 0, 0, 0
    o_k = nd * nd + 2 * n + 2
    o_s = o_k + 5 * (2 * nd)
    e0 = _stages(dev, 0, c0, s0, h, wk, o_s)
    e1 = _stages(dev, 1, c1, s1, h, wk, o_s)
    rk4_tick(0, par, x, ns, h, 2, wk, o_k, o_s)
    if tl_outputs(par, x, e0, e1, wk, out):
        return 1, e0, e1, 0, 0, 0, 0, 0, 0, 0, 0
    a = _sensors(dev, 0, x[0], x[nd], out[2], out[17])
    b = _sensors(dev, 1, x[1], x[nd + 1], out[3], out[18])
    return 0, e0, e1, a[0], b[0], a[1], b[1], a[2], b[2], a[3], b[3]


# --- one-link arm (one_link.py module doc) ----------------------------------------------
# par: [m, L, ml, b11s, bj, b11_0, ei, amp (5)] then pe dpe k f g b12 dd0 (m each), binv b22 (m x m)
OL_HDR = 7 + AMP_PAR
OL_ROW = 11   # out: tau, thdd, w, slope, ax, ay, a_sensor, tip x, tip y, energy, moment;
#              then the trace row (OneLinkArm TRACE_COLUMNS without t: 7 + 2 m), then
#              thetadd, deltadd (m)


def ol_out_size(m):
    return OL_ROW + (7 + 2 * m) + (1 + m)


def ol_layout(m):
    o_pe = OL_HDR
    o_dpe = o_pe + m
    o_k = o_dpe + m
    o_f = o_k + m
    o_g = o_f + m
    o_b12 = o_g + m
    o_dd0 = o_b12 + m
    o_binv = o_dd0 + m
    o_b22 = o_binv + m * m
    end = o_b22 + m * m
    return o_pe, o_dpe, o_k, o_f, o_g, o_b12, o_dd0, o_binv, o_b22, end


def ol_wk_size(m, ns=0):
    """Scratch for ol_* with ns sub-steps (ns = 0: no tick)."""
    return m + 5 * (2 * m + 2) + 3 * ns


def ol_accel(par, x, xo, tau, wk, acc, ao):
    """(thetadd, deltadd) of De Luca-Siciliano section 2 by the closed-form partition of B:
    thetadd into acc[ao], deltadd into acc[ao+1:ao+1+m]; wk[0:m] scratch (r2)."""
    m = int(par[0])
    o_pe, o_dpe, o_k, o_f, o_g, o_b12, o_dd0, o_binv, o_b22, end = ol_layout(m)
    thd = x[xo + m + 1]
    w = 0.0
    wd = 0.0
    for i in range(m):
        w += par[o_pe + i] * x[xo + 1 + i]
        wd += par[o_pe + i] * x[xo + m + 2 + i]
    ml = par[2]
    c2 = ml * thd * thd * w  # -n2 = c2 * Phi_e
    gr = 0.0
    for i in range(m):
        r2 = c2 * par[o_pe + i] - par[o_k + i] * x[xo + 1 + i] - par[o_f + i] * x[xo + m + 2 + i]
        wk[i] = r2
        gr += par[o_g + i] * r2
    # b11(delta) - B12^T B22^-1 B12, n1 = 2 M_L thetad w wd
    thdd = (tau - par[4] * thd - 2.0 * ml * thd * w * wd - gr) / (par[3] + ml * w * w)
    acc[ao] = thdd
    for i in range(m):
        a = -par[o_g + i] * thdd
        for j in range(m):
            a += par[o_binv + i * m + j] * wk[j]
        acc[ao + 1 + i] = a
    return w


def _ol_deriv(par, x, xo, u0, u1, wk, kv, ko):
    m = int(par[0])
    tau = amp_torque(par[7], par[8], par[9], par[10], par[11], u0, x[xo + m + 1])
    for i in range(m + 1):
        kv[ko + i] = x[xo + m + 1 + i]
    ol_accel(par, x, xo, tau, wk, kv, ko + m + 1)


def ol_outputs(par, x, u0, wk, out):
    """Torque, accelerations, accelerometer axis, tip, energy and root moment at x."""
    m = int(par[0])
    L = par[1]
    o_pe, o_dpe, o_k, o_f, o_g, o_b12, o_dd0, o_binv, o_b22, end = ol_layout(m)
    th = x[0]
    if not (-TRIG_LIMIT < th < TRIG_LIMIT):
        return 1
    thd = x[m + 1]
    tau = amp_torque(par[7], par[8], par[9], par[10], par[11], u0, thd)
    ro = OL_ROW
    ao = ro + 7 + 2 * m
    qo = ao + 1
    w = ol_accel(par, x, 0, tau, wk, out, ao)
    thdd = out[ao]
    wd = 0.0
    wdd = 0.0
    slope = 0.0
    mom = 0.0
    for i in range(m):
        wd += par[o_pe + i] * x[m + 2 + i]
        wdd += par[o_pe + i] * out[qo + i]
        slope += par[o_dpe + i] * x[1 + i]
        mom += par[o_dd0 + i] * x[1 + i]
    # tip acceleration in the link frame (x along the undeformed link)
    ax = -thdd * w - thd * thd * L - 2.0 * thd * wd
    ay = wdd + thdd * L - thd * thd * w
    ss, cs = sincos(slope)
    s_, c = sincos(th)
    # energy (paper's model)
    t = (par[5] + par[2] * w * w) * thd * thd
    for i in range(m):
        vi = x[m + 2 + i]
        t += 2.0 * par[o_b12 + i] * thd * vi
        for j in range(m):
            t += par[o_b22 + i * m + j] * vi * x[m + 2 + j]
        t += par[o_k + i] * x[1 + i] * x[1 + i]
    out[0] = tau
    out[1] = thdd
    out[2] = w
    out[3] = slope
    out[4] = ax
    out[5] = ay
    out[6] = -ss * ax + cs * ay
    out[7] = L * c - w * s_
    out[8] = L * s_ + w * c
    out[9] = 0.5 * t
    out[10] = par[6] * mom
    # the trace row: theta, theta_dot, deltas, delta rates, torque, tip x, tip y, w, energy
    out[ro] = th
    out[ro + 1] = thd
    for i in range(m):
        out[ro + 2 + i] = x[1 + i]
        out[ro + 2 + m + i] = x[m + 2 + i]
    out[ro + 2 + 2 * m] = tau
    out[ro + 3 + 2 * m] = out[7]
    out[ro + 4 + 2 * m] = out[8]
    out[ro + 5 + 2 * m] = w
    out[ro + 6 + 2 * m] = out[9]
    return 0


def ol_tick(par, dev, x, c0, s0, c1, s1, h, wk, out):
    """One tick of the one-link arm (see tl_tick; c1, s1 unused)."""
    m = int(par[0])
    ns = int(dev[0])
    if not (-TRIG_LIMIT < x[0] < TRIG_LIMIT):
        return 1, s0, s1, 0, 0, 0, 0
    o_s = m + 5 * (2 * m + 2)
    e0 = _stages(dev, 0, c0, s0, h, wk, o_s)
    rk4_tick(1, par, x, ns, h, 1, wk, m, o_s)
    if ol_outputs(par, x, e0, wk, out):
        return 1, e0, s1, 0, 0, 0, 0
    a = _sensors(dev, 0, x[0], x[m + 1], out[6], out[10])
    return 0, e0, s1, a[0], a[1], a[2], a[3]
