"""flexarm.binding.node: the firmware node in-process (ctypes, build/host/libflexarm_node.so).

The library holds the same firmware/core, firmware/app and protocol/gen/c sources as
build/host/flexarm-fw, with an in-memory HAL (firmware/port/sil/hal_sil.c). `SilNode.step`
is the transport-independent per-tick function node_step(): raw device values in
(encoder counts, accelerometer ADC), raw DAC codes out. The CAN firmware calls the very
same function, so a SIL run and a HIL run of one scenario can agree bit for bit.

Environment: FLEXARM_NODE_LIB overrides the library path. One node per process (the
SIL HAL's storage and transmit ring are process-global).
"""
import ctypes
import os
from pathlib import Path

from flexarm_protocol import params as prm
from flexarm_protocol import codec as protocol
from flexarm import REPO_ROOT
from flexarm.errors import FlexarmError

LIB_ENV = "FLEXARM_NODE_LIB"
DEFAULT_LIB = REPO_ROOT / "build" / "host" / "libflexarm_node.so"
JOINTS = 3

_lib = None


class NodeLibraryMissing(FlexarmError, RuntimeError):
    """libflexarm_node.so has not been built (run `make node-lib`)."""


MODES = 4            # node.h NODE_MODES
IN_MODAL = 1 << 8    # node.h NODE_IN_MODAL
IN_TRACKER = 1 << 9  # node.h NODE_IN_TRACKER


class Inputs(ctypes.Structure):
    _fields_ = [("encoder", ctypes.c_int32 * JOINTS), ("accel", ctypes.c_int16 * JOINTS),
                ("tach", ctypes.c_int16 * JOINTS), ("strain", ctypes.c_int16 * JOINTS),
                ("modal_delta", ctypes.c_int32 * MODES), ("modal_rate", ctypes.c_int32 * MODES),
                ("tracker", ctypes.c_int16 * 3),
                ("valid", ctypes.c_uint32)]


class Outputs(ctypes.Structure):
    _fields_ = [("dac", ctypes.c_int16 * JOINTS), ("flags", ctypes.c_uint8)]


class Frame(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint16), ("len", ctypes.c_uint8), ("data", ctypes.c_uint8 * 8)]


class CanStatus(ctypes.Structure):
    """hal.h hal_can_status_t: what the SIL HAL's hal_can_status reports."""
    _fields_ = [("tx_errors", ctypes.c_uint8), ("rx_errors", ctypes.c_uint8),
                ("state", ctypes.c_uint8), ("last_error", ctypes.c_uint8),
                ("bus_off_count", ctypes.c_uint32), ("bus_off_recoveries", ctypes.c_uint32),
                ("rx_overruns", ctypes.c_uint32)]


CAN_ST_WARNING, CAN_ST_PASSIVE, CAN_ST_BUS_OFF = 0x1, 0x2, 0x4   # hal.h HAL_CAN_ST_*

LATE_BINS = 6         # hal.h HAL_LATE_BINS
HAL_OK, HAL_ENODATA = 0, -4


class TickTiming(ctypes.Structure):
    """hal.h hal_tick_timing_t: what the SIL HAL's hal_tick_timing reports."""
    _fields_ = [("late", ctypes.c_uint32 * LATE_BINS), ("late_max_us", ctypes.c_uint32),
                ("deadline_miss", ctypes.c_uint32)]


def lib():
    global _lib
    if _lib is None:
        path = Path(os.environ.get(LIB_ENV, DEFAULT_LIB))
        if not path.exists():
            raise NodeLibraryMissing(f"{path} not found; run `make node-lib`")
        L = ctypes.CDLL(str(path))
        P = ctypes.c_void_p
        sig = {
            "node_sizeof": (ctypes.c_size_t, []),
            "node_init": (None, [P, ctypes.c_uint8]),
            "node_step": (None, [P, ctypes.c_uint32, ctypes.POINTER(Inputs), ctypes.POINTER(Outputs)]),
            "node_param": (ctypes.c_int, [P, ctypes.c_uint8, ctypes.c_uint16, ctypes.c_int32,
                                          ctypes.POINTER(ctypes.c_int32)]),
            "node_move": (ctypes.c_int, [P, ctypes.c_uint8, ctypes.c_int32, ctypes.c_uint16, ctypes.c_uint8]),
            "node_set_mode": (ctypes.c_int, [P, ctypes.c_uint8, ctypes.c_uint8]),
            "node_move_at": (ctypes.c_int, [P, ctypes.c_uint8, ctypes.c_uint32, ctypes.POINTER(ctypes.c_uint32)]),
            "node_stop": (ctypes.c_int, [P, ctypes.c_uint8]),
            "node_clear": (ctypes.c_int, [P, ctypes.c_uint16]),
            "node_trace": (ctypes.c_int, [P, ctypes.c_uint8, ctypes.c_uint16, ctypes.POINTER(ctypes.c_int32)]),
            "node_faults": (ctypes.c_uint16, [P]),
            "node_state": (ctypes.c_uint8, [P]),
            "node_moving": (ctypes.c_bool, [P]),
            "node_signal": (ctypes.c_int32, [P, ctypes.c_uint32]),
            "node_on_frame": (None, [P, ctypes.POINTER(Frame)]),
            "node_tick_begin": (None, [P, ctypes.c_uint32]),
            "node_tick_end": (None, [P]),
            "node_tick_complete": (ctypes.c_bool, [P]),
            "node_trace_count": (ctypes.c_uint32, [P]),
            "node_trace_value": (ctypes.c_int32, [P, ctypes.c_uint32, ctypes.c_uint32]),
            "sil_tx_pop": (ctypes.c_int, [ctypes.POINTER(Frame)]),
            "sil_tx_clear": (None, []),
            "sil_storage_erase_all": (None, []),
            "sil_can_status_set": (None, [ctypes.POINTER(CanStatus)]),
            "sil_tick_timing_set": (None, [ctypes.POINTER(TickTiming), ctypes.c_int]),
            "sil_abi_sizes": (ctypes.c_uint, [ctypes.POINTER(ctypes.c_uint32), ctypes.c_uint]),
        }
        for name, (res, args) in sig.items():
            fn = getattr(L, name)
            fn.restype = res
            fn.argtypes = args
        check_abi(L)
        _lib = L
    return _lib


ABI_STRUCTS = (Inputs, Outputs, Frame, CanStatus, TickTiming)   # the order of sil_abi_sizes


def check_abi(L):
    """The ctypes mirrors have the sizes the C library reports (sil_abi_sizes); a struct
    changed on one side only fails here, before any call passes a wrong layout."""
    sizes = (ctypes.c_uint32 * len(ABI_STRUCTS))()
    n = L.sil_abi_sizes(sizes, len(ABI_STRUCTS))
    if n != len(ABI_STRUCTS):
        raise RuntimeError(f"ABI mismatch: the node library reports {n} struct sizes, "
                           f"flexarm.binding.node mirrors {len(ABI_STRUCTS)}")
    for cls, c_size in zip(ABI_STRUCTS, sizes):
        if ctypes.sizeof(cls) != c_size:
            raise RuntimeError(f"ABI mismatch for {cls.__name__}: python {ctypes.sizeof(cls)}, C {c_size}")


class SilNode:
    """One firmware node in this process. Raw values in and out; parameters by name."""

    def __init__(self, node_id=1, erase_storage=True):
        L = lib()
        if erase_storage:
            L.sil_storage_erase_all()
        L.sil_tx_clear()
        L.sil_can_status_set(ctypes.byref(CanStatus()))   # no error states, as vcan
        L.sil_tick_timing_set(ctypes.byref(TickTiming()), HAL_ENODATA)   # no deadlines, as lockstep
        self._buf = ctypes.create_string_buffer(L.node_sizeof())
        self._p = ctypes.cast(self._buf, ctypes.c_void_p)
        self.node_id = node_id
        L.node_init(self._p, node_id)

    # ---- per tick ----
    def step(self, tick, encoder, accel, valid=None, tach=(0, 0, 0), strain=(0, 0, 0), modal=None, tracker=None):
        """node_step: raw sensors of tick k -> (dac codes [3], command flags). modal: joint
        0's modal state as the SENSOR_MODAL frames carry it, [(delta raw, rate raw), ...]
        (sets NODE_IN_MODAL); tracker: the SENSOR_TRACKER counts (x, y, z) of this tick
        (sets NODE_IN_TRACKER)."""
        inp = Inputs()
        for j in range(JOINTS):
            inp.encoder[j] = encoder[j] if j < len(encoder) else 0
            inp.accel[j] = accel[j] if j < len(accel) else 0
            inp.tach[j] = tach[j] if j < len(tach) else 0
            inp.strain[j] = strain[j] if j < len(strain) else 0
        inp.valid = (1 << JOINTS) - 1 if valid is None else valid
        if modal is not None:
            for i, (d, r) in enumerate(modal[:MODES]):
                inp.modal_delta[i], inp.modal_rate[i] = d, r
            inp.valid |= IN_MODAL
        if tracker is not None:
            for i in range(3):
                inp.tracker[i] = int(tracker[i])
            inp.valid |= IN_TRACKER
        out = Outputs()
        lib().node_step(self._p, tick, ctypes.byref(inp), ctypes.byref(out))
        return list(out.dac), out.flags

    # ---- services (same functions the CAN requests call) ----
    def param_op(self, op, pid=0, value=0):
        res = ctypes.c_int32(0)
        st = lib().node_param(self._p, protocol.OP[op], pid, value, ctypes.byref(res))
        return st, res.value

    def set(self, name, value):
        """Write a parameter by name (SI value); returns the status code (0 = ok)."""
        p = prm.lookup(name)
        st, _ = self.param_op("set", p.id, p.wire(p.to_raw(value)))
        return st

    def set_raw(self, name, raw):
        """Write a raw value (as the table's Q format holds it); returns the status."""
        p = prm.lookup(name)
        st, _ = self.param_op("set", p.id, p.wire(raw))
        return st

    def get(self, name):
        p = prm.lookup(name)
        st, raw = self.param_op("get", p.id)
        if st:
            raise RuntimeError(f"get {name}: {protocol.STATUS_NAMES.get(st, st)}")
        return p.from_raw(raw)

    def move(self, joint, target_rad, duration_ms=0, profile=0):
        """node_move; profile 0 = the joint's ctl.profile, else CTL_PROFILE_* + 1."""
        return lib().node_move(self._p, joint, round(target_rad * (1 << 27)), duration_ms, profile)

    def move_at(self, joint_mask, start_tick):
        """node_move_at: arm a synchronised start -> (status, earliest acceptable tick)."""
        earliest = ctypes.c_uint32(0)
        st = lib().node_move_at(self._p, joint_mask, start_tick & 0xFFFFFFFF, ctypes.byref(earliest))
        return st, earliest.value

    def set_mode(self, joint, mode):
        m = prm.lookup("ctl.mode.j1").choices.index(mode) if isinstance(mode, str) else mode
        return lib().node_set_mode(self._p, joint, m)

    def stop(self, mask=0x7):
        return lib().node_stop(self._p, mask)

    def clear(self, mask=0xFFFF):
        return lib().node_clear(self._p, mask)

    def trace(self, op, arg=0):
        res = ctypes.c_int32(0)
        st = lib().node_trace(self._p, protocol.TRACE_OP[op], arg, ctypes.byref(res))
        return st, res.value

    @property
    def faults(self):
        return lib().node_faults(self._p)

    @property
    def state(self):
        return lib().node_state(self._p)

    @property
    def moving(self):
        return bool(lib().node_moving(self._p))

    def trace_data(self):
        """The recorded trace: {channel: [values]} for the channels with a signal."""
        n = lib().node_trace_count(self._p)
        sig = [self.get(f"trace.sig{c}") for c in range(4)]
        return {c: [lib().node_trace_value(self._p, i, c) for i in range(n)] for c in range(4) if sig[c]}

    def signal(self, sig):
        return lib().node_signal(self._p, sig)

    # ---- frame level (CAN path without a bus) ----
    def tick_begin(self, tick):
        lib().node_tick_begin(self._p, tick)

    def tick_end(self):
        lib().node_tick_end(self._p)

    def tick_complete(self):
        return bool(lib().node_tick_complete(self._p))

    def on_frame(self, can_id, data):
        f = Frame()
        f.id = can_id
        f.len = len(data)
        for i, b in enumerate(data):
            f.data[i] = b
        lib().node_on_frame(self._p, ctypes.byref(f))

    def set_can_status(self, **fields):
        """What the node's hal_can_status reports from now on (CanStatus field names;
        the SIL bus itself has no error states: all zero unless set here)."""
        lib().sil_can_status_set(ctypes.byref(CanStatus(**fields)))

    def set_tick_timing(self, late=(0,) * LATE_BINS, late_max_us=0, deadline_miss=0, measured=True):
        """What the node's hal_tick_timing reports from now on (hal.h hal_tick_timing_t):
        `late` the six lateness bins (<50, <100, <200, <500, <1000 us, >= 1 tick), as a
        real-time port measures them (measured=False: a port without deadlines)."""
        if len(late) != LATE_BINS:
            raise ValueError(f"late: {LATE_BINS} bins, got {len(late)}")
        t = TickTiming((ctypes.c_uint32 * LATE_BINS)(*late), late_max_us, deadline_miss)
        lib().sil_tick_timing_set(ctypes.byref(t), HAL_OK if measured else HAL_ENODATA)

    def sent(self):
        """Frames the node sent since the last call: list of (id, bytes)."""
        out = []
        f = Frame()
        while lib().sil_tx_pop(ctypes.byref(f)):
            out.append((f.id, bytes(f.data[: f.len])))
        return out


def run_with_plant(node, plant, ticks, before_step=None, after_step=None):
    """Lockstep SIL: tick k reads the plant at t_k, node.step(k), plant.advance(command(k)).
    before_step/after_step(k, node) may issue requests (moves, modes) at exact ticks.
    Returns the DAC codes of every tick."""
    joints = plant.joint_count
    out = []
    r = plant.sample()
    for k in range(ticks):
        if before_step:
            before_step(k, node)
        dac, flags = node.step(k, list(r.encoder), list(r.accel))
        if after_step:
            after_step(k, node)
        codes = [0 if flags >> (j + 1) & 1 else dac[j] for j in range(joints)]
        out.append(codes)
        r = plant.advance(codes)
    return out


def sil_move_trace(model="two_link", signals=(("angle", 0),), joint=0, target_rad=0.2,
                   duration_ms=150, length=300, move_tick=20, plant_config=None, params=None):
    """Reference trace of one move, SIL: a trace armed on move start (no pre-trigger) of
    `signals` ((kind, joint) pairs), the move requested after step `move_tick`.
    Returns {channel: [values]} as a CAN trace upload of the same scenario gives it."""
    import sim_plant
    plant = sim_plant.make_plant(model, **(plant_config or {"noise": False}))
    node = SilNode()
    for name, value in (params or {}).items():
        if node.set(name, value):
            raise ValueError(f"sil_move_trace: {name}={value} refused")
    for c in range(4):
        sid = protocol.sig_id(*signals[c]) if c < len(signals) else 0
        if node.set(f"trace.sig{c}", sid):
            raise ValueError("sil_move_trace: bad signal")
    node.set("trace.pretrigger", 0)
    node.set("trace.length", length)
    node.trace("arm", protocol.TRIGGER["move"])

    def mover(k, n):
        if k == move_tick and n.move(joint, target_rad, duration_ms):
            raise ValueError("sil_move_trace: move refused")

    run_with_plant(node, plant, move_tick + length + 2, after_step=mover)
    return node.trace_data()
