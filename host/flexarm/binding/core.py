"""flexarm.binding.core: ctypes binding to the firmware core (build/host/libflexarm_core.so).

The shared library is built from exactly the firmware/core/*.c sources the firmware
runs (`make lib`). This module holds the library loading, the shared helpers for
Q-format conversion and the wrappers of the signal core (fx, shaper, butter, traj).
Other areas add their own modules (e.g. flexarm.binding.ctl) that call `lib()` and
`declare()` from here; keep signatures of the helpers below stable.

Environment: FLEXARM_CORE_LIB overrides the library path.

Stable API (other modules build on it):
  lib(), declare(name, restype, argtypes), lib_path(), CoreLibraryMissing
  to_q(value, q, bits=32), from_q(raw, q), to_w56(value), from_w56(raw)
  fx_exp_q, fx_sqrt_q, fx_div_q, fx_mul_q, fx_sin_q30, fx_cos_q30, fx_atan2_q27, fx_w56(name, *raw)
  shaper_design(modes, n, type, fs_hz) -> dict; Shaper(initial).configure/install/step/run/reset/sequence,
      .duration_ticks, .centroid_ticks; ShaperError(.code), ShaperMode, ShaperSeq, ShaperState
  butter_design(order, cutoff_hz, fs_hz) -> [(b0, b1, b2, a1, a2) raw Q30]; sos_to_float(sections);
      Butter(initial).configure/install/step/run/reset, .sections, .order; ButterError(.code)
  Traj(kind, start_tick, duration_ticks, fs_hz, p0_q27, dist_q27).eval(tick) -> (pos_q27, vel_q24,
      acc_q20), .done(tick); TrajError(.code)
"""
import ctypes
import os
from pathlib import Path

from flexarm_protocol.cli import UsageError
from flexarm_protocol.generated import TICK_HZ
from flexarm import REPO_ROOT
from flexarm.errors import FlexarmError

LIB_ENV = "FLEXARM_CORE_LIB"
DEFAULT_LIB = REPO_ROOT / "build" / "host" / "libflexarm_core.so"

_lib = None
_declared = set()


class CoreLibraryMissing(UsageError, RuntimeError):
    """The shared library has not been built (run `make lib`); the CLI prints it as one line."""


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


# ---------------------------------------------------------------- shaper

SHAPER_HISTORY = 4096
SHAPER_MAX_IMPULSES = 128
SHAPER_MAX_MODES = 4
SHAPER_TYPES = {"nimpulse": 0, "mzv": 1, "ei": 2}
SHAPER_STATUS = {
    0: "ok",
    1: "damping ratio outside [0, 0.99)",
    2: "frequency not positive or above fs/4",
    3: "impulse count invalid for this shaper type",
    4: f"total duration longer than the history buffer ({SHAPER_HISTORY - 1} ticks)",
    5: f"more than {SHAPER_MAX_IMPULSES} impulses after convolution",
    6: f"need 1 to {SHAPER_MAX_MODES} modes",
    7: "unknown shaper type",
    8: "sample rate outside [1, 100000] Hz",
    9: "malformed impulse sequence",
}


class ShaperMode(ctypes.Structure):
    _fields_ = [("freq_q16", ctypes.c_uint32), ("zeta_q30", ctypes.c_int32)]


class ShaperSeq(ctypes.Structure):
    _fields_ = [
        ("count", ctypes.c_uint32),
        ("tick", ctypes.c_uint32 * SHAPER_MAX_IMPULSES),
        ("amp_q30", ctypes.c_int32 * SHAPER_MAX_IMPULSES),
        ("time_q24", ctypes.c_int64 * SHAPER_MAX_IMPULSES),
        ("duration_ticks", ctypes.c_uint32),
        ("centroid_q16", ctypes.c_uint32),
    ]


class ShaperState(ctypes.Structure):
    _fields_ = [
        ("seq", ShaperSeq),
        ("hist", ctypes.c_int32 * SHAPER_HISTORY),
        ("head", ctypes.c_uint32),
        ("fill", ctypes.c_int32),
        ("valid", ctypes.c_uint32),
    ]


class ShaperError(FlexarmError, ValueError):
    """The firmware refused a shaper design; .code is the shaper_status_t value."""

    def __init__(self, code):
        super().__init__(SHAPER_STATUS.get(code, f"shaper error {code}"))
        self.code = code


def _modes_array(modes):
    arr = (ShaperMode * max(1, len(modes)))()
    for i, (f_hz, zeta) in enumerate(modes):
        f_raw = int(round(float(f_hz) * 65536))
        if f_raw < 0 or f_raw > 0xFFFFFFFF:
            raise ShaperError(2)
        z_raw = int(round(float(zeta) * 2**30))
        if not -2**31 <= z_raw < 2**31:
            raise ShaperError(1)
        arr[i].freq_q16 = f_raw
        arr[i].zeta_q30 = z_raw
    return arr


def _seq_dict(seq, fs_hz):
    n = seq.count
    ticks = [int(seq.tick[i]) for i in range(n)]
    amps_raw = [int(seq.amp_q30[i]) for i in range(n)]
    return {
        "ticks": ticks,
        "times_s": [t / fs_hz for t in ticks],
        "design_times_s": [seq.time_q24[i] / 2**24 / fs_hz for i in range(n)],
        "amplitudes": [a / 2**30 for a in amps_raw],
        "amplitudes_q30": amps_raw,
        "duration_ticks": int(seq.duration_ticks),
        "duration_s": seq.duration_ticks / fs_hz,
        "centroid_ticks": seq.centroid_q16 / 65536,
        "centroid_s": seq.centroid_q16 / 65536 / fs_hz,
    }


def shaper_design(modes, n, shaper_type="nimpulse", fs_hz=TICK_HZ):
    """Design through the C core. modes: [(f_hz, zeta), ...]. Returns a dict
    (ticks, times_s as applied, design_times_s unrounded, amplitudes, amplitudes_q30,
    duration, centroid). Raises ShaperError with the firmware's status code."""
    if shaper_type not in SHAPER_TYPES:
        raise ShaperError(7)
    fn = declare("shaper_design", ctypes.c_int,
                 [ctypes.POINTER(ShaperSeq), ctypes.c_int, ctypes.POINTER(ShaperMode),
                  ctypes.c_uint32, ctypes.c_uint32, ctypes.c_uint32])
    seq = ShaperSeq()
    arr = _modes_array(modes)
    st = fn(ctypes.byref(seq), SHAPER_TYPES[shaper_type], arr, len(modes), int(n), int(fs_hz))
    if st != 0:
        raise ShaperError(st)
    return _seq_dict(seq, fs_hz)


class Shaper:
    """A real-time shaper instance (shaper_t) in the C core."""

    def __init__(self, initial=0):
        self._s = ShaperState()
        declare("shaper_init", None, [ctypes.POINTER(ShaperState), ctypes.c_int32])(ctypes.byref(self._s), initial)

    def configure(self, modes, n, shaper_type="nimpulse", fs_hz=TICK_HZ):
        """Design and activate; on refusal raise ShaperError (previous shaper stays)."""
        if shaper_type not in SHAPER_TYPES:
            raise ShaperError(7)
        fn = declare("shaper_configure", ctypes.c_int,
                     [ctypes.POINTER(ShaperState), ctypes.c_int, ctypes.POINTER(ShaperMode),
                      ctypes.c_uint32, ctypes.c_uint32, ctypes.c_uint32])
        st = fn(ctypes.byref(self._s), SHAPER_TYPES[shaper_type], _modes_array(modes), len(modes), int(n), int(fs_hz))
        if st != 0:
            raise ShaperError(st)

    def install(self, ticks, amplitudes_q30):
        """Activate an externally designed sequence after the firmware's checks
        (ShaperError on refusal, previous shaper stays)."""
        if not 1 <= len(ticks) <= SHAPER_MAX_IMPULSES or len(ticks) != len(amplitudes_q30):
            raise ShaperError(9)
        seq = ShaperSeq()
        seq.count = len(ticks)
        for i, (t, a) in enumerate(zip(ticks, amplitudes_q30)):
            seq.tick[i], seq.amp_q30[i] = int(t), int(a)
        fn = declare("shaper_install", ctypes.c_int, [ctypes.POINTER(ShaperState), ctypes.POINTER(ShaperSeq)])
        st = fn(ctypes.byref(self._s), ctypes.byref(seq))
        if st != 0:
            raise ShaperError(st)

    def reset(self, value):
        declare("shaper_reset", None, [ctypes.POINTER(ShaperState), ctypes.c_int32])(ctypes.byref(self._s), value)

    def step(self, r):
        """One tick: raw int32 reference in, raw int32 shaped reference out."""
        return declare("shaper_step", ctypes.c_int32, [ctypes.POINTER(ShaperState), ctypes.c_int32])(
            ctypes.byref(self._s), r)

    def run(self, samples):
        return [self.step(int(r)) for r in samples]

    @property
    def duration_ticks(self):
        return int(self._s.seq.duration_ticks)

    @property
    def centroid_ticks(self):
        return self._s.seq.centroid_q16 / 65536

    def sequence(self, fs_hz=TICK_HZ):
        return _seq_dict(self._s.seq, fs_hz)


# ---------------------------------------------------------------- butter

BUTTER_MAX_SECTIONS = 4
BUTTER_STATUS = {
    0: "ok",
    1: "order outside 1..8",
    2: "cutoff outside [fs/1000, fs/4]",
    3: "sample rate outside [1, 100000] Hz",
    4: f"section count outside 1..{BUTTER_MAX_SECTIONS}",
    5: "a section is not strictly stable",
    6: "DC gain not exactly 1 or coefficients too large",
}


class ButterSos(ctypes.Structure):
    _fields_ = [("b0", ctypes.c_int32), ("b1", ctypes.c_int32), ("b2", ctypes.c_int32),
                ("a1", ctypes.c_int32), ("a2", ctypes.c_int32)]


class ButterState(ctypes.Structure):
    _fields_ = [
        ("order", ctypes.c_uint32), ("n_sections", ctypes.c_uint32),
        ("cutoff_q16", ctypes.c_uint32), ("fs_hz", ctypes.c_uint32),
        ("sos", ButterSos * BUTTER_MAX_SECTIONS),
        ("h", (ctypes.c_int32 * 2) * (BUTTER_MAX_SECTIONS + 1)),
        ("e", (ctypes.c_int32 * 2) * BUTTER_MAX_SECTIONS),
        ("last_input", ctypes.c_int32),
    ]


class ButterError(FlexarmError, ValueError):
    """The firmware refused a filter design; .code is the butter_status_t value."""

    def __init__(self, code):
        super().__init__(BUTTER_STATUS.get(code, f"filter error {code}"))
        self.code = code


def _cutoff_q16(cutoff_hz):
    raw = int(round(float(cutoff_hz) * 65536))
    if raw < 0 or raw > 0xFFFFFFFF:
        raise ButterError(2)
    return raw


def butter_design(order, cutoff_hz, fs_hz):
    """Quantised sections as designed by the firmware: list of (b0, b1, b2, a1, a2) raw Q30."""
    fn = declare("butter_design", ctypes.c_int,
                 [ctypes.POINTER(ButterSos), ctypes.POINTER(ctypes.c_uint32), ctypes.c_uint32,
                  ctypes.c_uint32, ctypes.c_uint32])
    sos = (ButterSos * BUTTER_MAX_SECTIONS)()
    ns = ctypes.c_uint32(0)
    st = fn(sos, ctypes.byref(ns), int(order), _cutoff_q16(cutoff_hz), int(fs_hz))
    if st != 0:
        raise ButterError(st)
    return [(s.b0, s.b1, s.b2, s.a1, s.a2) for s in sos[: ns.value]]


def sos_to_float(sections):
    """Raw Q30 sections -> scipy-style sos array rows [b0 b1 b2 1 a1 a2] (exact values)."""
    import numpy as np
    return np.array([[b0 / 2**30, b1 / 2**30, b2 / 2**30, 1.0, a1 / 2**30, a2 / 2**30]
                     for b0, b1, b2, a1, a2 in sections])


class Butter:
    """A filter instance (butter_t) in the C core; samples are raw int32."""

    def __init__(self, initial=0):
        self._f = ButterState()
        declare("butter_init", None, [ctypes.POINTER(ButterState), ctypes.c_int32])(ctypes.byref(self._f), initial)

    def configure(self, order, cutoff_hz, fs_hz):
        fn = declare("butter_configure", ctypes.c_int,
                     [ctypes.POINTER(ButterState), ctypes.c_uint32, ctypes.c_uint32, ctypes.c_uint32])
        st = fn(ctypes.byref(self._f), int(order), _cutoff_q16(cutoff_hz), int(fs_hz))
        if st != 0:
            raise ButterError(st)

    def install(self, sections):
        """Activate externally designed raw Q30 sections [(b0, b1, b2, a1, a2), ...]
        after the firmware's checks (ButterError on refusal, filter unchanged)."""
        arr = (ButterSos * max(1, len(sections)))()
        for i, sec in enumerate(sections[:len(arr)]):
            arr[i] = ButterSos(*[int(v) for v in sec])
        fn = declare("butter_install", ctypes.c_int,
                     [ctypes.POINTER(ButterState), ctypes.POINTER(ButterSos), ctypes.c_uint32])
        st = fn(ctypes.byref(self._f), arr, len(sections))
        if st != 0:
            raise ButterError(st)

    def reset(self, value):
        declare("butter_reset", None, [ctypes.POINTER(ButterState), ctypes.c_int32])(ctypes.byref(self._f), value)

    def step(self, x):
        return declare("butter_step", ctypes.c_int32, [ctypes.POINTER(ButterState), ctypes.c_int32])(
            ctypes.byref(self._f), x)

    def run(self, samples):
        """Filter a sequence of raw int32 samples (numpy int32 array out)."""
        import numpy as np
        x = np.ascontiguousarray(np.asarray(samples, dtype=np.int64).clip(-2**31, 2**31 - 1).astype(np.int32))
        y = np.empty_like(x)
        p32 = ctypes.POINTER(ctypes.c_int32)
        fn = declare("butter_run", None, [ctypes.POINTER(ButterState), p32, p32, ctypes.c_size_t])
        fn(ctypes.byref(self._f), x.ctypes.data_as(p32), y.ctypes.data_as(p32), len(x))
        return y

    @property
    def sections(self):
        return [(s.b0, s.b1, s.b2, s.a1, s.a2) for s in self._f.sos[: self._f.n_sections]]

    @property
    def order(self):
        return int(self._f.order)


# ---------------------------------------------------------------- traj

TRAJ_TYPES = {"cycloid": 0, "quintic": 1, "pulse": 2}
TRAJ_STATUS = {0: "ok", 1: "unknown trajectory type", 2: "duration must be 1 .. 2^31-1 ticks",
               3: "sample rate outside [1, 100000] Hz", 4: "end position outside the angle range (+-16 rad)"}


class TrajState(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("start_tick", ctypes.c_uint32), ("duration_ticks", ctypes.c_uint32),
                ("fs_hz", ctypes.c_uint32), ("p0_q27", ctypes.c_int32), ("dist_q27", ctypes.c_int32),
                ("inv_n_w56", ctypes.c_uint64), ("inv_n_frac", ctypes.c_uint32), ("pulse_vel_q24", ctypes.c_int32),
                ("vel_k", ctypes.c_int64), ("acc_k", ctypes.c_int64), ("acc_k_ok", ctypes.c_bool)]


class TrajPoint(ctypes.Structure):
    _fields_ = [("pos_q27", ctypes.c_int32), ("vel_q24", ctypes.c_int32), ("acc_q20", ctypes.c_int32)]


class TrajError(FlexarmError, ValueError):
    def __init__(self, code):
        super().__init__(TRAJ_STATUS.get(code, f"trajectory error {code}"))
        self.code = code


class Traj:
    """A trajectory (traj_t) in the C core. Raw: p0/dist Q27 rad, results Q27/Q24/Q20."""

    def __init__(self, kind, start_tick, duration_ticks, fs_hz, p0_q27, dist_q27):
        if kind not in TRAJ_TYPES:
            raise TrajError(1)
        self._t = TrajState()
        fn = declare("traj_init", ctypes.c_int, [ctypes.POINTER(TrajState), ctypes.c_int, ctypes.c_uint32,
                                                  ctypes.c_uint32, ctypes.c_uint32, ctypes.c_int32, ctypes.c_int32])
        st = fn(ctypes.byref(self._t), TRAJ_TYPES[kind], start_tick & 0xFFFFFFFF, int(duration_ticks), int(fs_hz),
                int(p0_q27), int(dist_q27))
        if st != 0:
            raise TrajError(st)

    def eval(self, tick):
        """(pos_q27, vel_q24, acc_q20) raw at `tick`."""
        pt = TrajPoint()
        declare("traj_eval", None, [ctypes.POINTER(TrajState), ctypes.c_uint32, ctypes.POINTER(TrajPoint)])(
            ctypes.byref(self._t), tick & 0xFFFFFFFF, ctypes.byref(pt))
        return pt.pos_q27, pt.vel_q24, pt.acc_q20

    def done(self, tick):
        return bool(declare("traj_done", ctypes.c_bool, [ctypes.POINTER(TrajState), ctypes.c_uint32])(
            ctypes.byref(self._t), tick & 0xFFFFFFFF))
