"""The flexarm CAN protocol on the Python side: the DBC (cantools), node-relative ids,
E2E-protected encode/decode, status codes. Tables come from generated.py, which
tools/gen_protocol.py (`make gen`) generates from protocol/flexarm.dbc and protocol/params.toml.
"""
import functools

import cantools

from flexarm_protocol import e2e
from flexarm_protocol import generated as gen

def _by_name(table):
    return {name: value for value, name in table.items()}


# The DBC's value tables (generated from protocol/flexarm.dbc) and the bits and codes
# params.toml declares in [const.*]: nothing here is typed out again.
STATUS_NAMES = dict(gen.CHOICES["PARAM_RSP.Status"])          # PARAM_RSP / CMD_RSP Status
STATUS = _by_name(STATUS_NAMES)                               # name -> code
OP = _by_name(gen.CHOICES["PARAM_REQ.Op"])
REQ = _by_name(gen.CHOICES["CMD_RSP.Req"])
STATUS_BUSY = STATUS["busy"]   # not now: a joint moves, or the safe state
STATUS_LATE = STATUS["late"]   # node commands: start tick passed
TRACE_OP = _by_name(gen.CHOICES["TRACE_REQ.Op"])
TRIGGER = {name: 1 << bit for name, bit in gen.FLAGS["trigger"].items()}
TRACE_STATES = _by_name(gen.CODES["trace_state"])
NODE_STATES = dict(gen.CHOICES["HEARTBEAT.State"])
FAULT_BITS = _by_name(gen.FLAGS["fault"])                     # bit -> name
FAULTS = {name: 1 << bit for name, bit in gen.FLAGS["fault"].items()}   # name -> mask
ALL_JOINTS = _by_name(gen.CHOICES["MOVE_REQ.Joint"])["all"]
CMD_SAFE = 1 << gen.FLAGS["command"]["safe"]
SIG_KINDS = {name: v for name, v in gen.CODES["signal"].items() if name != "tick"}
SIG_TICK = gen.CODES["signal"]["tick"]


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
