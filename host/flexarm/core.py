"""flexarm.core: ctypes binding to the firmware core (build/host/libflexarm_core.so).

The shared library is built from exactly the firmware/core/*.c sources the firmware
runs (`make lib`). This module holds the library loading, the shared helpers for
Q-format conversion and the wrappers of the signal core (fx, shaper, butter, traj).
Other areas add their own modules (e.g. flexarm.core_ctl) that call `lib()` and
`declare()` from here; keep signatures of the helpers below stable.

Environment: FLEXARM_CORE_LIB overrides the library path.
"""
import ctypes
import os
from pathlib import Path

LIB_ENV = "FLEXARM_CORE_LIB"
_REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_LIB = _REPO_ROOT / "build" / "host" / "libflexarm_core.so"

_lib = None
_declared = set()


class CoreLibraryMissing(RuntimeError):
    """The shared library has not been built (run `make lib`)."""


def lib_path():
    """Path of the shared library that will be loaded."""
    return Path(os.environ.get(LIB_ENV, DEFAULT_LIB))


def lib():
    """The loaded ctypes.CDLL (loaded once per process)."""
    global _lib
    if _lib is None:
        path = lib_path()
        if not path.exists():
            raise CoreLibraryMissing(f"{path} not found; run `make lib`")
        _lib = ctypes.CDLL(str(path))
    return _lib


def declare(name, restype, argtypes):
    """Set restype/argtypes of a C function once and return it."""
    fn = getattr(lib(), name)
    if name not in _declared:
        fn.restype = restype
        fn.argtypes = list(argtypes)
        _declared.add(name)
    return fn


# ---------------------------------------------------------------- Q helpers

def to_q(value, q, bits=32):
    """Nearest raw integer of `value` in Q q (ties away from zero), saturated to `bits`."""
    raw = int(round(float(value) * (1 << q)))
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return max(lo, min(hi, raw))


def from_q(raw, q):
    """Float value of a raw Q q integer."""
    return raw / float(1 << q)


W56 = 56


def to_w56(value):
    """Nearest raw W56 (int64, 56 fractional bits) of `value`."""
    return to_q(value, W56, bits=64)


def from_w56(raw):
    return raw / float(1 << W56)


# ---------------------------------------------------------------- fx

_i32, _i64, _u32, _u64, _uint = ctypes.c_int32, ctypes.c_int64, ctypes.c_uint32, ctypes.c_uint64, ctypes.c_uint


def fx_exp_q(x, q_in, q_out):
    return declare("fx_exp_q", _i32, [_i32, _uint, _uint])(x, q_in, q_out)


def fx_sqrt_q(x, q):
    return declare("fx_sqrt_q", _i32, [_i32, _uint])(x, q)


def fx_div_q(num, den, q):
    return declare("fx_div_q", _i32, [_i32, _i32, _uint])(num, den, q)


def fx_mul_q(a, b, q):
    return declare("fx_mul_q", _i32, [_i32, _i32, _uint])(a, b, q)


def fx_sin_q30(angle_q27):
    return declare("fx_sin_q30", _i32, [_i32])(angle_q27)


def fx_cos_q30(angle_q27):
    return declare("fx_cos_q30", _i32, [_i32])(angle_q27)


def fx_atan2_q27(y, x):
    return declare("fx_atan2_q27", _i32, [_i32, _i32])(y, x)


def fx_w56(name, *args):
    """Call one of the W56 design-time functions by short name: mul, div, sqrt,
    exp, sin, cos, tan, atan2 (raw int64 in, raw int64 out)."""
    fn = declare(f"fx_w56_{name}", _i64, [_i64] * len(args))
    return fn(*args)
