"""CPU-independent elementary functions: sin, cos, exp, sinh, cosh in IEEE double.

Why: the C library's sin/cos/exp (glibc libm, also behind numpy's float64 ufuncs) pick
an implementation per processor at load time (ifunc: an FMA/AVX2 variant or the SSE2
one). The variants differ in the last bit for some arguments, so the same plant gave
different trajectories on different CPUs (the host vs the QEMU guest of the HIL tier).
These functions use only +, -, *, / and exact scaling (ldexp), which IEEE 754 defines
to the bit, with the evaluation order written out (no fused multiply-add: CPython
never fuses, and the compiled plant kernels are built without contraction for a generic
x86-64 target, sim_plant.kernels). So they give the same bits on every CPU, interpreted
or compiled by numba from this same source.

Algorithms: the FreeBSD/musl msun ones (Sun fdlibm lineage).
  sin, cos: argument reduction by pi/2 in three 33-bit pieces (Cody-Waite, the
    "medium" path of __rem_pio2, exact for |x| < 2^20 pi/2), then the minimax
    polynomials __sin/__cos on [-pi/4, pi/4] (no reduction inside it); error < 1 ulp. |x| beyond TRIG_LIMIT
    returns NaN (the plant refuses such angles before it gets there).
  exp: x = k ln2 + r, |r| <= ln2/2, ln2 in two pieces, the Remez rational of e_exp.c,
    2^k by ldexp; error < 1 ulp; overflow to inf, underflow to 0.
  sinh, cosh: from exp (sinh by its Taylor series for |x| < 0.5, no cancellation).
"""
import math

TRIG_LIMIT = 1647099.0   # about 2^20 * pi/2: the three-piece reduction is exact below it

_PIO4 = 7.85398163397448278999e-01
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00    # first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11    # next 33 bits
_PIO2_3 = 2.02226624871116645580e-21    # third 33 bits
_PIO2_3T = 8.47842766036889956997e-32   # pi/2 - (PIO2_1 + PIO2_2 + PIO2_3)

_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10

_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11

_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INVLN2 = 1.44269504088896338700e+00
_P1 = 1.66666666666666019037e-01
_P2 = -2.77777777770155933842e-03
_P3 = 6.61375632143793436117e-05
_P4 = -1.65339022054652515390e-06
_P5 = 4.13813679705723846039e-08
_EXP_HI = 709.782712893383973096     # exp(x) overflows above
_EXP_LO = -745.13321910194110842     # exp(x) underflows to 0 below


def _ksin(x, y):
    """sin(x + y) for |x + y| <= pi/4, y the tail of x (musl __sin, iy = 1)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


def _kcos(x, y):
    """cos(x + y) for |x + y| <= pi/4 (musl __cos)."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


def _reduce(x):
    """(n mod 4, y0, y1): x = n pi/2 + y0 + y1, |y0 + y1| <= pi/4 (about), for |x| < TRIG_LIMIT."""
    fn = math.floor(x * _INVPIO2 + 0.5)
    r = x - fn * _PIO2_1               # exact: fn has <= 21 bits, PIO2_1 33
    w = fn * _PIO2_2                   # exact product
    t = r
    r = t - w
    e2 = (t - r) - w                   # the rounding error of r = t - w, exactly
    w = fn * _PIO2_3
    t = r
    r = t - w
    e3 = (t - r) - w
    w = fn * _PIO2_3T - (e2 + e3)      # x - fn pi/2 = r - w to about 118 bits
    y0 = r - w
    y1 = (r - y0) - w
    return int(fn) & 3, y0, y1


def sincos(x):
    """(sin x, cos x), the same bits on every CPU; NaN beyond +-TRIG_LIMIT or for NaN."""
    if -_PIO4 <= x <= _PIO4:   # no reduction (fdlibm)
        return _ksin(x, 0.0), _kcos(x, 0.0)
    if not (-TRIG_LIMIT < x < TRIG_LIMIT):
        return math.nan, math.nan
    q, y0, y1 = _reduce(x)
    s = _ksin(y0, y1)
    c = _kcos(y0, y1)
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s


def sin(x):
    """sin x (see sincos)."""
    return sincos(x)[0]


def cos(x):
    """cos x (see sincos)."""
    return sincos(x)[1]


def exp(x):
    """e^x, the same bits on every CPU (e_exp.c): < 1 ulp."""
    if x != x:
        return x
    if x > _EXP_HI:
        return math.inf
    if x < _EXP_LO:
        return 0.0
    k = math.floor(x * _INVLN2 + 0.5)
    hi = x - k * _LN2_HI                # exact: k has <= 11 bits, LN2_HI 32
    lo = k * _LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    return math.ldexp(y, int(k))


def sinh(x):
    """sinh x: Taylor series below |x| = 0.5 (no cancellation), (e^x - e^-x)/2 above."""
    if -0.5 < x < 0.5:
        z = x * x
        # x (1 + z/3! + z^2/5! + ... + z^8/17!): the truncation error is below 1e-19 x
        p = 1.0 / 355687428096000.0
        p = 1.0 / 1307674368000.0 + z * p
        p = 1.0 / 6227020800.0 + z * p
        p = 1.0 / 39916800.0 + z * p
        p = 1.0 / 362880.0 + z * p
        p = 1.0 / 5040.0 + z * p
        p = 1.0 / 120.0 + z * p
        p = 1.0 / 6.0 + z * p
        return x + x * (z * p)
    e = exp(x)
    return 0.5 * (e - 1.0 / e)


def cosh(x):
    """cosh x = (e^x + e^-x)/2."""
    e = exp(x)
    return 0.5 * (e + 1.0 / e)
