"""The flexarm CAN protocol on the Python side: the DBC (cantools), node-relative ids,
E2E-protected encode/decode, status codes. Tables come from generated.py, which
tools/gen_protocol.py (`make gen`) generates from protocol/flexarm.dbc and protocol/params.toml.
"""
import functools

import cantools

from flexarm_protocol import e2e
from flexarm_protocol import generated as gen

STATUS_NAMES = {
    0: "ok", 1: "unknown id", 2: "out of range", 3: "read-only", 4: "busy",
    5: "bad request", 6: "storage error", 7: "no saved record", 8: "late (start tick passed)",
}
OP = {"get": 1, "set": 2, "save": 3, "load": 4, "defaults": 5, "get_saved": 6,
      "get_min": 7, "get_max": 8, "get_default": 9, "identify": 10}
REQ = {"stop": 1, "move": 2, "mode": 3, "clear": 4, "trace": 5, "move_at": 6}
STATUS_BUSY = 4   # not now: a joint moves, or the safe state (firmware/app/params.h PAR_EBUSY)
STATUS_LATE = 8   # node commands: start tick passed (firmware/app/params.h PAR_ELATE)
TRACE_OP = {"arm": 1, "trigger": 2, "upload": 3, "abort": 4, "status": 5}
TRIGGER = {"move": 1, "fault": 2, "request": 4}
TRACE_STATES = {0: "idle", 1: "armed", 2: "triggered", 3: "done"}
NODE_STATES = {0: "boot", 4: "stopped", 5: "operational", 127: "preoperational", 128: "fault"}
FAULT_BITS = {0: "sensor_j0", 1: "sensor_j1", 2: "sensor_j2", 8: "storage", 9: "overrun",
              10: "param_load",
              # issue 9 (superv.h): plausibility, following error, id clash
              3: "enc_jump_j0", 4: "enc_jump_j1", 5: "enc_jump_j2", 6: "following",
              11: "accel_j0", 12: "accel_j1", 13: "accel_j2", 14: "id_clash"}
ALL_JOINTS = 15
CMD_SAFE = 0x1
SIG_KINDS = {"encoder": 1, "accel": 2, "dac": 3, "angle": 4, "tip_acc": 5, "command": 6,
             "faults": 7, "reference": 8, "shaped_reference": 9, "acc_filtered": 10, "rate": 11,
             "ctl_flags": 12, "tach": 13}
SIG_TICK = 0xF0


@functools.lru_cache(maxsize=1)
def database():
    """The DBC as a cantools database (from the generated copy of protocol/flexarm.dbc)."""
    return cantools.database.load_string(gen.DBC_TEXT, database_format="dbc")


def can_id(name, node_id=1):
    """CAN id of message `name` for node `node_id` (node-relative ids shift by node_id-1)."""
    base = gen.FRAME_IDS[name]
    return base + node_id - 1 if name in gen.NODE_RELATIVE else base


def message_for_id(frame_id, node_id=1):
    """The DBC message a received id stands for (None if not ours)."""
    for name in gen.FRAME_IDS:
        if can_id(name, node_id) == frame_id:
            return database().get_message_by_name(name)
    return None


def encode(name, signals, node_id=1, counter=None):
    """(id, payload) of message `name`; E2E frames need counter (CRC/counter written)."""
    msg = database().get_message_by_name(name)
    values = {s.name: 0 for s in msg.signals}
    values.update(signals)
    data = msg.encode(values, scaling=False, strict=True)
    fid = can_id(name, node_id)
    if name in gen.E2E_FRAMES:
        if counter is None:
            raise ValueError(f"{name} is E2E protected: give a counter")
        data = e2e.protect(fid, data, counter)
    return fid, bytes(data)


def decode(name, data):
    """Raw signal values of message `name` (no scaling: raw integers as on the wire)."""
    return database().get_message_by_name(name).decode(bytes(data), scaling=False,
                                                        decode_choices=False)


def sig_id(kind, joint=0):
    """Trace signal id: 16 * joint + kind, or SIG_TICK for 'tick'."""
    if kind == "tick":
        return SIG_TICK
    return 16 * joint + SIG_KINDS[kind]


def fault_names(bits):
    return [n for b, n in FAULT_BITS.items() if bits >> b & 1]


def can_status_fields(values):
    """CAN_STATUS raw signals -> the controller's error state, names from the DBC:
    tec, rec (0..255), state (error_active / error_warning / error_passive / bus_off),
    the three flags, last_error (DBC choice name), bus_off_count, bus_off_recoveries,
    rx_overruns (counts since the node started, saturated at the signal maximum)."""
    lec = database().get_message_by_name("CAN_STATUS").get_signal_by_name("LastError")
    if values["BusOff"]:
        state = "bus_off"
    elif values["ErrorPassive"]:
        state = "error_passive"
    elif values["ErrorWarning"]:
        state = "error_warning"
    else:
        state = "error_active"
    return {"tec": values["Tec"], "rec": values["Rec"], "state": state,
            "error_warning": bool(values["ErrorWarning"]), "error_passive": bool(values["ErrorPassive"]),
            "bus_off": bool(values["BusOff"]),
            "last_error": str(lec.choices.get(values["LastError"], values["LastError"])),
            "bus_off_count": values["BusOffCount"], "bus_off_recoveries": values["BusOffRecoveries"],
            "rx_overruns": values["RxOverruns"]}
