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
  shaper_type_info(type) -> (impulses or None, zeta limit); SHAPER_TYPES (the table's choices)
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
from flexarm_protocol import params as prm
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
SHAPER_MAX_PARTS = 4
SHAPER_PART_MAX_IMPULSES = 32
# shaper_type_t values are the indices of the parameter table's shaper.type choices
# (protocol/params.toml, the one list of shaper types)
SHAPER_TYPES = {name: i for i, name in enumerate(prm.lookup("shaper.type").choices)}
SHAPER_STATUS = {
    0: "ok",
    1: "damping ratio outside the type's range",
    2: "frequency not positive or above fs/4",
    3: "impulse count outside 2..16 (nimpulse)",
    4: f"total duration longer than the history buffer ({SHAPER_HISTORY - 1} ticks)",
    5: f"more than {SHAPER_MAX_IMPULSES} impulses after convolution",
    6: f"need 1 to {SHAPER_MAX_MODES} modes",
    7: "unknown shaper type",
    8: "sample rate outside [1, 100000] Hz",
    9: "malformed impulse sequence",
    10: f"earlier sequences still shaping, no room for another (switch refused)",
    11: "design not finished",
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


class ShaperPart(ctypes.Structure):
    _fields_ = [
        ("count", ctypes.c_uint32),
        ("tick", ctypes.c_uint32 * SHAPER_PART_MAX_IMPULSES),
        ("amp_q30", ctypes.c_int32 * SHAPER_PART_MAX_IMPULSES),
        ("duration_ticks", ctypes.c_uint32),
        ("bounded", ctypes.c_bool),
        ("from_", ctypes.c_uint32),
        ("hi", ctypes.c_uint32),
        ("base", ctypes.c_int32),
        ("top", ctypes.c_int32),
    ]


class ShaperState(ctypes.Structure):
    _fields_ = [
        ("seq", ShaperSeq),
        ("hist", ctypes.c_int32 * SHAPER_HISTORY),
        ("head", ctypes.c_uint32),
        ("fill", ctypes.c_int32),
        ("valid", ctypes.c_uint32),
        ("pushed", ctypes.c_uint32),
        ("last", ctypes.c_int32),
        ("still", ctypes.c_uint32),
        ("offset", ctypes.c_int64),
        ("cur_bounded", ctypes.c_bool),
        ("cur_from", ctypes.c_uint32),
        ("cur_base", ctypes.c_int32),
        ("n_parts", ctypes.c_uint32),
        ("part", ShaperPart * SHAPER_MAX_PARTS),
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


def shaper_type_info(shaper_type):
    """(impulses per mode or None for the N-impulse type, first refused damping ratio as the
    core's Q30 limit / 2^30) of a type, from the C core (shaper_type_info)."""
    if shaper_type not in SHAPER_TYPES:
        raise ShaperError(7)
    n = ctypes.c_uint32()
    lim = ctypes.c_int32()
    fn = declare("shaper_type_info", ctypes.c_bool,
                 [ctypes.c_int, ctypes.POINTER(ctypes.c_uint32), ctypes.POINTER(ctypes.c_int32)])
    if not fn(SHAPER_TYPES[shaper_type], ctypes.byref(n), ctypes.byref(lim)):
        raise ShaperError(7)
    return (int(n.value) or None), lim.value / 2**30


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


class ShaperJob:
    """The resumable design (shaper_job_t): run(steps) -> "busy" | "ok" | "error"; .status
    (shaper_status_t), .steps, sequence() (dict as shaper_design's, None unless ok)."""

    def __init__(self, modes, n, shaper_type="nimpulse", fs_hz=1000):
        if shaper_type not in SHAPER_TYPES:
            raise ShaperError(7)
        self._buf = ctypes.create_string_buffer(16384)
        self.fs_hz = fs_hz
        declare("shaper_job_start", None, [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ShaperMode),
                                           ctypes.c_uint32, ctypes.c_uint32, ctypes.c_uint32])(
            self._buf, SHAPER_TYPES[shaper_type], _modes_array(modes), len(modes), int(n), int(fs_hz))
        self.status = 11

    def run(self, steps):
        self.status = declare("shaper_job_run", ctypes.c_int, [ctypes.c_void_p, ctypes.c_uint32])(self._buf, steps)
        return {0: "ok", 11: "busy"}.get(self.status, "error")

    @property
    def steps(self):
        return int(declare("shaper_job_steps", ctypes.c_uint32, [ctypes.c_void_p])(self._buf))

    def sequence(self):
        p = declare("shaper_job_seq", ctypes.POINTER(ShaperSeq), [ctypes.c_void_p])(self._buf)
        return _seq_dict(p.contents, self.fs_hz) if p else None


def _shaper_seq(ticks, amplitudes_q30):
    """A shaper_seq_t of impulse ticks and Q30 amplitudes (ShaperError 9, the core's bad
    request, when the counts differ or are outside 1..SHAPER_MAX_IMPULSES)."""
    if not 1 <= len(ticks) <= SHAPER_MAX_IMPULSES or len(ticks) != len(amplitudes_q30):
        raise ShaperError(9)
    seq = ShaperSeq()
    seq.count = len(ticks)
    for i, (t, a) in enumerate(zip(ticks, amplitudes_q30)):
        seq.tick[i], seq.amp_q30[i] = int(t), int(a)
    return seq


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
        seq = _shaper_seq(ticks, amplitudes_q30)
        fn = declare("shaper_install", ctypes.c_int, [ctypes.POINTER(ShaperState), ctypes.POINTER(ShaperSeq)])
        st = fn(ctypes.byref(self._s), ctypes.byref(seq))
        if st != 0:
            raise ShaperError(st)

    def switch(self, ticks, amplitudes_q30):
        """shaper_switch: from the next step on, increments are shaped by this sequence, the
        earlier ones keep theirs (ShaperError on refusal, nothing changes)."""
        seq = _shaper_seq(ticks, amplitudes_q30)
        fn = declare("shaper_switch", ctypes.c_int, [ctypes.POINTER(ShaperState), ctypes.POINTER(ShaperSeq)])
        st = fn(ctypes.byref(self._s), ctypes.byref(seq))
        if st != 0:
            raise ShaperError(st)

    @property
    def parts(self):
        return int(self._s.n_parts)

    def rest_in(self):
        return declare("shaper_rest_in", ctypes.c_uint32, [ctypes.POINTER(ShaperState)])(ctypes.byref(self._s))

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


# ---------------------------------------------------------------- schedule (sched.h)

SCHED_MAX_POINTS = 8
SCHED_MODES = 3


class SchedTable(ctypes.Structure):
    _fields_ = [("points", ctypes.c_uint8), ("parts", ctypes.c_uint8),
                ("elbow_q27", ctypes.c_int32 * SCHED_MAX_POINTS),
                ("mode", (ShaperMode * SCHED_MODES) * SCHED_MAX_POINTS)]


def sched_table(elbows_rad, modes, parts=3):
    """SchedTable from elbow angles (rad) and per-breakpoint [(f, zeta)] per slot (raw as
    the node's parameters hold them: Q27, Q16, Q30)."""
    t = SchedTable()
    t.points, t.parts = len(elbows_rad), parts
    for k, (e, ms) in enumerate(zip(elbows_rad, modes)):
        t.elbow_q27[k] = int(round(e * 2**27))
        for s, (f, z) in enumerate(ms):
            t.mode[k][s].freq_q16 = int(round(f * 65536))
            t.mode[k][s].zeta_q30 = int(round(z * 2**30))
    return t


def sched_check(table):
    """sched_check status (0 ok, 1 points/parts, 2 order, 3 slots)."""
    return declare("sched_check", ctypes.c_int, [ctypes.POINTER(SchedTable)])(ctypes.byref(table))


def sched_modes_at(table, elbow_rad, mask=7):
    """The core's interpolated modes [(f Hz, zeta)] (as Q16 / Q30 values) at elbow_rad."""
    out = (ShaperMode * SCHED_MODES)()
    n = declare("sched_modes_at", ctypes.c_uint32, [ctypes.POINTER(SchedTable), ctypes.c_int32, ctypes.c_uint32,
                                                    ctypes.POINTER(ShaperMode)])(
        ctypes.byref(table), int(round(elbow_rad * 2**27)), mask, out)
    return [(out[i].freq_q16 / 65536, out[i].zeta_q30 / 2**30) for i in range(n)]


def sched_elbow(theta1_rad):
    raw = declare("sched_elbow", ctypes.c_int32, [ctypes.c_int32])(int(round(theta1_rad * 2**27)))
    return raw / 2**27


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
