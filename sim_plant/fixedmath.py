"""The plant's arithmetic, the same bits on every CPU: elementary functions, sums and the
small linear algebra of the models, from IEEE-754 double operations only.

Why. A plant's trajectory is a long chain of rounded operations; one constant or one
sine a last bit off changes the trace's last digits after a few hundred ticks and, over a
longer run, an integer reading. The operations IEEE 754 defines to the bit (+ - * /,
sqrt, floor, conversions, and math.fsum, which is exactly rounded) give the same result
on any conforming CPU. What does not: glibc's libm picks its sin/cos/exp/pow by the CPU's
features (an FMA variant where the CPU has FMA and AVX2), OpenBLAS picks its dot/gemm/
LAPACK kernels by the CPU (Haswell, Prescott, SkylakeX, ... : other summation orders),
and numpy's own SIMD loops (AVX-512 sin/cos/exp) by its dispatch. The plant therefore
takes none of them on the path to a trajectory: this module's functions instead.

Functions (scalars; the `*_array` forms map them over a numpy array):
    sincos(x) -> (sin x, cos x), sin, cos, exp, sinh, cosh, atan2(y, x)
    dot(a, b)                  sum of the products, exactly rounded (fsum)
    matmul(a, b)               numpy arrays, every entry a dot()
    gauss_legendre(n)          nodes and weights on [-1, 1] (Newton on P_n)
    eigh_generalized(k, m)     K z = w2 M z, M symmetric positive definite (Jacobi)

Accuracy: sincos and exp within 2 ulp of the exact value (table of k pi/32 and 2^(j/64)
rounded once from exact rational arithmetic, short Taylor polynomials; tested against
libm over 10^5 arguments), not always correctly rounded; every result is a fixed function
of the argument. The hot path of the two-link plant calls sincos(): the compiled helper
sim_plant._fixedmath (C, built by `make setup`, -ffp-contract=off: the same operations in
the same order) gives the same bits as the Python below, faster; without it the Python is
used (tests compare the two).
"""
import math
from fractions import Fraction

import numpy as np

__all__ = ["sincos", "sin", "cos", "exp", "sinh", "cosh", "atan2", "atan2_array", "dot", "matmul", "sincos_array", "exp_array",
           "sinh_array", "cosh_array", "gauss_legendre", "eigh_generalized", "COMPILED"]


# ---- constants, computed once from exact rational arithmetic (no libm) -----------------------
def _pi(bits=320):
    """pi as a Fraction to `bits` bits (Machin's formula in integers)."""
    one = 1 << (bits + 16)

    def atan_inv(n):
        total, term, k, n2, sign = 0, one // n, 1, n * n, 1
        while term:
            total += sign * (term // k)
            term //= n2
            k += 2
            sign = -sign
        return total
    return Fraction(16 * atan_inv(5) - 4 * atan_inv(239), one)


def _leading(v, bits):
    """The leading `bits` significant bits of the positive Fraction v (truncated)."""
    e = math.frexp(float(v))[1]
    scale = Fraction(2) ** (bits - e)
    return Fraction(math.floor(v * scale)) / scale


_FIX = 1 << 300                                  # fixed point of the table computations


def _to_fix(v):
    return math.floor(v * _FIX)


def _sin_cos_exact(a, terms=110):
    """(sin a, cos a) rounded once to doubles; a a Fraction with |a| < 7 (Taylor in
    300-bit fixed point: the error, < 2^-280, does not reach a double's rounding)."""
    x = _to_fix(a)
    s = c = 0
    p = _FIX
    for n in range(terms):
        q = n % 4
        if q == 0:
            c += p
        elif q == 1:
            s += p
        elif q == 2:
            c -= p
        else:
            s -= p
        p = p * x // (_FIX * (n + 1))
    return float(Fraction(s, _FIX)), float(Fraction(c, _FIX))


def _exp_exact(a, terms=80):
    """exp(a) rounded once to a double, a a Fraction with |a| < 1 (fixed point as above)."""
    x = _to_fix(a)
    total, p = 0, _FIX
    for n in range(terms):
        total += p
        p = p * x // (_FIX * (n + 1))
    return float(Fraction(total, _FIX))


PI_EXACT = _pi()
_TABLE_N = 32                                    # sincos table step pi/32 (64 entries: the full turn)
_STEP = PI_EXACT / _TABLE_N
_P1 = _leading(_STEP, 30)                        # step = P1 + P2 + P3; k * P1, k * P2 exact for |k| < 2^20 (|x| <= 1e5)
_P2 = _leading(_STEP - _P1, 30)
SC_P1, SC_P2, SC_P3 = float(_P1), float(_P2), float(_STEP - _P1 - _P2)
SC_INV = float(1 / _STEP)
SC_REDUCE_MAX = 1.0e5                            # |k| < 2^20 below: k P1, k P2 exact; beyond: exact (Fractions), slow
_SC = [((0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0))[k // 16] if k % 16 == 0 else _sin_cos_exact(_STEP * k)
       for k in range(2 * _TABLE_N)]                # multiples of pi/2 exact
SC_SIN = tuple(v[0] for v in _SC)
SC_COS = tuple(v[1] for v in _SC)
# Taylor coefficients (-1)^k / (2k+1)! and (-1)^k / (2k)!, |r| <= pi/64: truncation < 1e-21
S1, S2, S3, S4 = (float(Fraction((-1) ** k, math.factorial(2 * k + 1))) for k in range(1, 5))
C1, C2, C3, C4, C5 = (float(Fraction((-1) ** k, math.factorial(2 * k))) for k in range(1, 6))

_LN2 = Fraction(sum((1 << 320) // (k << k) for k in range(1, 320)), 1 << 320)   # ln 2 = sum 1/(k 2^k)
_EXP_N = 64                                      # exp table 2^(j/64)
_ESTEP = _LN2 / _EXP_N
_L1 = _leading(_ESTEP, 32)
EX_L1, EX_L2 = float(_L1), float(_ESTEP - _L1)
EX_INV = float(1 / _ESTEP)
EX_TABLE = tuple(_exp_exact(_ESTEP * j) for j in range(_EXP_N))
# 1/n!, |r| <= ln2/128: truncation < 1e-21
E2, E3, E4, E5 = (float(Fraction(1, math.factorial(n))) for n in range(2, 6))
# 1/n! of sinh's series below |x| = 0.5 (truncation < 1e-22)
H3, H5, H7, H9, H11, H13, H15, H17 = (float(Fraction(1, math.factorial(n))) for n in range(3, 18, 2))
EX_MAX = 709.78                                  # exp overflows past about this
EX_MIN = -745.2                                  # and is 0 below


_PI_LARGE = []                                   # pi to 1200 bits, made on first use


def _sincos_large(x):
    """x reduced exactly by pi/32 (Fractions, pi to 1200 bits: |x| < 2^1024 leaves > 150
    bits of the remainder), then the same polynomial as sincos()."""
    if not _PI_LARGE:
        _PI_LARGE.append(_pi(1200) / _TABLE_N)
    step = _PI_LARGE[0]
    fx = Fraction(x)
    k = math.floor(fx / step + Fraction(1, 2))
    r = float(fx - k * step)
    return _sincos_poly(r, k)


def _sincos_poly(r, k):
    z = r * r
    s = r + r * z * (S1 + z * (S2 + z * (S3 + z * S4)))
    cm = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * C5))))   # cos r - 1
    if k == 0:
        return s, 1.0 + cm
    i = k & 63
    sa = SC_SIN[i]
    ca = SC_COS[i]
    return sa + (sa * cm + ca * s), ca + (ca * cm - sa * s)


def _py_sincos(x):
    """(sin x, cos x): x = k pi/32 + r, |r| <= pi/64; sin/cos(k pi/32) from the table."""
    if not -SC_REDUCE_MAX <= x <= SC_REDUCE_MAX:
        if x != x or x in (math.inf, -math.inf):
            return math.nan, math.nan
        return _sincos_large(x)
    k = math.floor(x * SC_INV + 0.5)
    r = ((x - k * SC_P1) - k * SC_P2) - k * SC_P3
    z = r * r
    s = r + r * z * (S1 + z * (S2 + z * (S3 + z * S4)))
    cm = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * C5))))
    if k == 0:                                   # |x| <= pi/64: the table's (0, 1)
        return s, 1.0 + cm
    i = k & 63
    sa = SC_SIN[i]
    ca = SC_COS[i]
    return sa + (sa * cm + ca * s), ca + (ca * cm - sa * s)


def _py_exp(x):
    """exp(x) = 2^m 2^(j/64) exp(r), |r| <= ln2/128; 2^m by ldexp (exact)."""
    if not x <= EX_MAX:
        return math.inf if x == x else math.nan
    if x < EX_MIN:
        return 0.0
    k = math.floor(x * EX_INV + 0.5)
    r = (x - k * EX_L1) - k * EX_L2
    p = r + r * r * (E2 + r * (E3 + r * (E4 + r * E5)))    # exp(r) - 1
    t = EX_TABLE[k & 63]
    v = t + t * p
    try:
        return math.ldexp(v, k >> 6)
    except OverflowError:
        return math.inf


try:                                             # the compiled twin (C, same operations): faster
    from sim_plant import _fixedmath as _c
    _c.init(SC_P1, SC_P2, SC_P3, SC_INV, SC_REDUCE_MAX, SC_SIN, SC_COS, (S1, S2, S3, S4), (C1, C2, C3, C4, C5),
            EX_L1, EX_L2, EX_INV, EX_MAX, EX_MIN, EX_TABLE, (E2, E3, E4, E5), _sincos_large)
    sincos, exp = _c.sincos, _c.exp
    COMPILED = True
except ImportError:
    sincos, exp = _py_sincos, _py_exp
    COMPILED = False


def sin(x):
    return sincos(x)[0]


def cos(x):
    return sincos(x)[1]


def sinh(x):
    """sinh x: Taylor below |x| = 0.5 (no cancellation), (e^x - e^-x)/2 above (within 3 ulp)."""
    if abs(x) < 0.5:
        z = x * x
        return x + x * z * (H3 + z * (H5 + z * (H7 + z * (H9 + z * (H11 + z * (H13 + z * (H15 + z * H17)))))))
    e = exp(x)
    return 0.5 * (e - 1.0 / e)


def cosh(x):
    e = exp(x)
    return 0.5 * (e + 1.0 / e)


def _map(fn, a):
    a = np.asarray(a, dtype=float)
    return np.array([fn(float(v)) for v in a.ravel()], dtype=float).reshape(a.shape)


def sincos_array(a):
    """(sin a, cos a) of a numpy array, entry by entry."""
    a = np.asarray(a, dtype=float)
    pairs = [sincos(float(v)) for v in a.ravel()]
    return (np.array([p[0] for p in pairs], dtype=float).reshape(a.shape),
            np.array([p[1] for p in pairs], dtype=float).reshape(a.shape))


def exp_array(a):
    return _map(exp, a)


def sinh_array(a):
    return _map(sinh, a)


def cosh_array(a):
    return _map(cosh, a)


def dot(a, b):
    """sum_i a_i b_i: each product rounded, the sum exactly rounded (math.fsum)."""
    return math.fsum(float(u) * float(v) for u, v in zip(a, b))


def matmul(a, b):
    """a @ b for numpy arrays (1-D or 2-D), every entry a dot(): no BLAS kernel in it."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    av = a[None, :] if a.ndim == 1 else a
    bv = b[:, None] if b.ndim == 1 else b
    if av.shape[1] != bv.shape[0]:
        raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not fit")
    cols = [list(bv[:, j]) for j in range(bv.shape[1])]
    out = np.array([[dot(row, col) for col in cols] for row in av.tolist()], dtype=float)
    if a.ndim == 1 and b.ndim == 1:
        return float(out[0, 0])
    if a.ndim == 1:
        return out[0]
    if b.ndim == 1:
        return out[:, 0]
    return out


def gauss_legendre(n):
    """Gauss-Legendre nodes (ascending) and weights on [-1, 1]: Newton's method on P_n from
    the three-term recurrence, started at cos(pi (i - 1/4) / (n + 1/2)), mirrored."""
    if n < 1:
        raise ValueError("gauss_legendre: n must be >= 1")
    xs = [0.0] * n
    ws = [0.0] * n
    for i in range((n + 1) // 2):
        x = cos(float(PI_EXACT * Fraction(4 * i + 3, 4 * n + 2)))
        last = False
        for it in range(100):                      # to |dx| <= 1e-15, then one step more
            p0, p1 = 1.0, x
            for k in range(2, n + 1):
                p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
            dp = n * (x * p1 - p0) / (x * x - 1.0) if n > 1 else 1.0
            dx = p1 / dp
            x -= dx
            if abs(dx) <= 1e-15:
                if it and last:
                    break
                last = True
            else:
                last = False
        p0, p1 = 1.0, x
        for k in range(2, n + 1):
            p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
        dp = n * (x * p1 - p0) / (x * x - 1.0) if n > 1 else 1.0
        w = 2.0 / ((1.0 - x * x) * dp * dp)
        if 2 * i + 1 == n:
            x = 0.0
        xs[i], xs[n - 1 - i] = -x, x
        ws[i] = ws[n - 1 - i] = w
    return np.array(xs), np.array(ws)


def eigh_generalized(k, m, sweeps=60):
    """K z = w2 M z for symmetric K and symmetric positive definite M (small, dense):
    Cholesky M = L L^T, cyclic Jacobi on L^-1 K L^-T. Returns (w2 ascending, Z) with
    Z^T M Z = I (columns; the sign of each is a fixed function of K and M)."""
    k = [[float(v) for v in row] for row in np.asarray(k, dtype=float)]
    m = [[float(v) for v in row] for row in np.asarray(m, dtype=float)]
    n = len(k)
    low = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            s = m[i][j] - math.fsum(low[i][p] * low[j][p] for p in range(j))
            if i == j:
                if not s > 0.0:
                    raise ValueError("eigh_generalized: M is not positive definite")
                low[i][i] = math.sqrt(s)
            else:
                low[i][j] = s / low[j][j]

    def solve_lower(b):                            # L y = b
        y = [0.0] * n
        for i in range(n):
            y[i] = (b[i] - math.fsum(low[i][p] * y[p] for p in range(i))) / low[i][i]
        return y

    def solve_upper(b):                            # L^T y = b
        y = [0.0] * n
        for i in range(n - 1, -1, -1):
            y[i] = (b[i] - math.fsum(low[p][i] * y[p] for p in range(i + 1, n))) / low[i][i]
        return y

    cols = [solve_lower([k[r][c] for r in range(n)]) for c in range(n)]   # L^-1 K, by columns
    b = [solve_lower([cols[c][r] for c in range(n)]) for r in range(n)]   # (L^-1 (L^-1 K)^T)
    a = [[0.5 * (b[i][j] + b[j][i]) for j in range(n)] for i in range(n)]
    v = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    for _ in range(sweeps):
        off = math.fsum(a[i][j] * a[i][j] for i in range(n) for j in range(n) if i != j)
        if off == 0.0:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p][q]
                if apq == 0.0:
                    continue
                theta = (a[q][q] - a[p][p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for r in range(n):                 # A <- A J (columns p, q)
                    arp, arq = a[r][p], a[r][q]
                    a[r][p] = c * arp - s * arq
                    a[r][q] = s * arp + c * arq
                for r in range(n):                 # A <- J^T A (rows p, q)
                    apr, aqr = a[p][r], a[q][r]
                    a[p][r] = c * apr - s * aqr
                    a[q][r] = s * apr + c * aqr
                a[p][q] = a[q][p] = 0.0
                for r in range(n):
                    vrp, vrq = v[r][p], v[r][q]
                    v[r][p] = c * vrp - s * vrq
                    v[r][q] = s * vrp + c * vrq
    order = sorted(range(n), key=lambda i: (a[i][i], i))
    w2 = np.array([a[i][i] for i in order])
    z = np.zeros((n, n))
    for out_col, i in enumerate(order):
        col = solve_upper([v[r][i] for r in range(n)])
        pivot = max(range(n), key=lambda r: (abs(col[r]), -r))
        sign = -1.0 if col[pivot] < 0.0 else 1.0          # fixed sign: largest entry positive
        z[:, out_col] = [sign * c for c in col]
    return w2, z


# ---- atan2 (the trace's endpoint angle) ------------------------------------------------------
def _atan_exact(a, terms=400):
    """atan(a) rounded once to a double, a a Fraction in [0, 1] (Euler's series in fixed point:
    atan a = sum 2^2n (n!)^2 / (2n+1)! a^(2n+1) / (1 + a^2)^(n+1))."""
    x = _to_fix(a)
    q = x * x // _FIX                            # a^2
    den = _FIX + q                               # 1 + a^2
    term = x * _FIX // den                       # n = 0: a / (1 + a^2)
    total = 0
    for n in range(terms):
        total += term
        term = term * (2 * n + 2) * q // ((2 * n + 3) * den)
        if term == 0:
            break
    return float(Fraction(total, _FIX))


_AT_N = 32                                       # atan table at k/32, k = 0..32
AT_TABLE = tuple(_atan_exact(Fraction(k, _AT_N)) for k in range(_AT_N + 1))
AT_PI = float(PI_EXACT)
AT_PI_2 = float(PI_EXACT / 2)
# (-1)^k / (2k+1), |u| <= 1/64: truncation < 1e-22
A3, A5, A7, A9 = (float(Fraction((-1) ** k, 2 * k + 1)) for k in range(1, 5))


def _atan01(t):
    """atan t for t in [0, 1]: atan(k/32) + atan((t - k/32) / (1 + t k/32))."""
    k = math.floor(t * _AT_N + 0.5)
    c = k / _AT_N
    u = (t - c) / (1.0 + t * c)
    z = u * u
    return AT_TABLE[k] + (u + u * z * (A3 + z * (A5 + z * (A7 + z * A9))))


def atan2(y, x):
    """atan2(y, x) in [-pi, pi] as libm's for the quadrants and signed zeros, within 2 ulp of
    it (tested); a nan or infinite argument goes to libm (exact special cases there)."""
    if y != y or x != x or y in (math.inf, -math.inf) or x in (math.inf, -math.inf):
        return math.atan2(y, x)
    ay, ax = abs(y), abs(x)
    if ax == 0.0 and ay == 0.0:
        a = 0.0 if math.copysign(1.0, x) > 0 else AT_PI
        return math.copysign(a, y)
    if ay <= ax:
        a = _atan01(ay / ax)                     # |angle from the x axis| <= pi/4
    else:
        a = AT_PI_2 - _atan01(ax / ay)
    if x < 0.0 or (x == 0.0 and math.copysign(1.0, x) < 0):
        a = AT_PI - a
    return -a if (y < 0.0 or (y == 0.0 and math.copysign(1.0, y) < 0)) else a


def atan2_array(y, x):
    """atan2 entry by entry of two numpy arrays (broadcast)."""
    y, x = np.broadcast_arrays(np.asarray(y, dtype=float), np.asarray(x, dtype=float))
    return np.array([atan2(float(a), float(b)) for a, b in zip(y.ravel(), x.ravel())],
                    dtype=float).reshape(y.shape)
