"""flexarm.client.node: the one host-side client of a flexarm firmware node on CAN.

    from flexarm.client.node import Client
    with Client(channel="vcan0") as c:          # interface="socketcan" (or "virtual")
        info = c.discover()                      # NodeAbsent if no heartbeat / no answer
        c.set("ctl.kp.j1", 25.0)                 # by name, SI units, range checked
        c.get("ctl.kp.j1"), c.describe("ctl.kp.j1")
        c.save(); c.load(); c.defaults(); c.get_saved("ctl.kp.j1")
        c.mode(0, "composite"); c.move(0, 0.5, duration_s=2.0); c.stop(); c.clear()
        c.move_at([0, 1], tick); c.move(0, ..); c.move(1, ..)   # both start at `tick`
        c.status()                               # state, faults, modes, moving, tick
        c.can_status()                           # CAN controller TEC/REC/passive/bus-off (1 s)
        c.trace_arm(["move"], signals=[("angle", 0), ("tip_acc", 0)])
        ...; c.trace_wait_done(); data = c.trace_upload()

        c.wait_idle(); c.set_mode(0, "pd")       # at rest: waits until no joint moves

Every request blocks until the node answers or `timeout` s pass: wall time, and while the
node's heartbeats come, also `timeout` s of its time (HEARTBEAT.Tick since the request;
_AnswerWait), so a slow lockstep node's answers are waited for. What the
node sends by itself (the heartbeat every node.hb_period_ms ticks, CAN_STATUS every 1000
ticks) and what it does in its ticks (a trace that fills, an upload, a move) is waited for
in the node's time, counted in its ticks (diag.ticks): a lockstep node runs as fast as its
plant, under the HIL VM's emulation a few hundred ticks per second or less, and the tools
work against it with their defaults (NodeDeadline). Errors (flexarm.errors):
NodeAbsent (the channel cannot be opened, no node answers discover), NodeTimeout (an
answer or a state did not come in time), NodeError (the node answered with a non-zero
status; .status, .status_name), ValueError (bad name/value before anything is sent).
python-can is the only CAN I/O: a can.Notifier feeds the client's listener; frames come
from the DBC (flexarm_protocol.codec). A frame with one of the node's ids that does not
decode is counted (Client.undecodable_frames), a receive error of the bus is kept
(Client.bus_error) and ends every wait at once with NodeAbsent.
"""
import queue
import threading
import time
from dataclasses import dataclass

import can

from flexarm.errors import AdapterError, MoveTooLate, NodeAbsent, NodeError, NodeTimeout
from flexarm_protocol import params as prm
from flexarm_protocol import codec as protocol
from flexarm_protocol.generated import CYCLE_MS, TICK_HZ

__all__ = ["AdapterError", "Client", "MoveTooLate", "NodeAbsent", "NodeDeadline", "NodeError", "NodeInfo",
           "NodeTimeout"]

# The node's time: TICK_HZ ticks a second; CAN_STATUS every CYCLE_MS of them (protocol/flexarm.dbc).
CAN_STATUS_PERIOD_TICKS = CYCLE_MS["CAN_STATUS"] * TICK_HZ // 1000


def tick_delta(now, then):
    """Ticks from `then` to `now` on the node's 32-bit counter."""
    return (now - then) & 0xFFFFFFFF


WAIT_SLICE_S = 0.1   # waits look at the bus error this often
# parameter ops whose answer echoes the request's ParamId (identify answers the parameter count)
PARAM_ID_ECHO = frozenset(op for op in protocol.OP if op != "identify")


class _Listener(can.Listener):
    """The client's receive side, called from the can.Notifier's thread."""

    def __init__(self, client):
        self.client = client

    def on_message_received(self, msg):
        self.client._on_frame(msg)

    def on_error(self, exc):
        # kept, so every wait ends with it; the notifier goes on receiving (a frame that
        # arrives clears it), after a pause: a broken bus raises on every recv
        self.client.bus_error = exc
        time.sleep(WAIT_SLICE_S)


class NodeDeadline:
    """`seconds` of the node's time from now (TICK_HZ ticks per second): expired() once
    both that much wall time and that many of the node's ticks (diag.ticks) have passed.
    On a real-time node the two pass together; a lockstep node slower than real time (the
    HIL VM) gets its ticks; a node that stops answering makes expired() raise NodeTimeout
    (the request's own wall timeout). The node's counter is read once at the start and,
    when the wall time is up, at most every `check_s` seconds."""

    def __init__(self, client, seconds, check_s=0.25):
        self.client, self.seconds, self.check_s = client, float(seconds), check_s
        self.start_tick = client.node_ticks()
        self.ticks = round(self.seconds * TICK_HZ)
        self._next_check = time.monotonic() + self.seconds

    def elapsed_ticks(self):
        return tick_delta(self.client.node_ticks(), self.start_tick)

    def expired(self):
        now = time.monotonic()
        if now < self._next_check:
            return False
        self._next_check = now + self.check_s
        return self.elapsed_ticks() >= self.ticks

    def left_s(self):
        """Wall seconds until the next expired() that may be true."""
        return max(0.0, self._next_check - time.monotonic())


HB_TICK_MASK = 0xFFFFFF   # HEARTBEAT.Tick: the node's tick counter, 24 bits (ms)


FIRST_HEARTBEAT_WAIT_S = 5.0   # past the wall timeout, how long a first heartbeat is waited for


class _AnswerWait:
    """The wait for one answer: `seconds` of wall time, then, while the node's heartbeats
    keep coming, until `seconds` of the node's time have passed: HEARTBEAT.Tick counted from
    the first heartbeat after the request, and as many ticks run (heartbeats received times
    their period: a real-time node starved of CPU skips ticks, and their heartbeats, while its
    counter follows real time). A real-time node has passed both with the wall time, a
    lockstep node slower than real time (the HIL VM) gets its ticks. Over when the heartbeats
    stopped (none for `seconds` nor for 3 of their last interval; none at all for
    FIRST_HEARTBEAT_WAIT_S). Heartbeats, not the node's SYNCs: a client reading 1000 SYNCs a
    second in Python falls behind under emulation and its socket drops frames, the answers
    among them."""

    def __init__(self, client, seconds):
        self.client, self.seconds = client, float(seconds)
        self.start_count = self.last_count = client.heartbeats
        self.first_tick = None
        now = time.monotonic()
        self.end, self.last_change = now + self.seconds, now
        self.ticks = round(self.seconds * TICK_HZ)

    def elapsed_ticks(self):
        """The node's ticks from the first heartbeat after the request to the newest one."""
        if self.first_tick is None:
            return 0
        return (self.client.heartbeat_tick - self.first_tick) & HB_TICK_MASK

    def run_ticks(self):
        """Ticks the node ran since the request: heartbeats received times their period."""
        return (self.client.heartbeats - self.start_count) * (self.client.heartbeat_period_ticks or 0)

    def _look(self, now):
        count = self.client.heartbeats
        if count != self.last_count:
            if self.first_tick is None:
                self.first_tick = self.client.heartbeat_tick_first_after(self.start_count)
            self.last_count, self.last_change = count, now

    def left_s(self):
        now = time.monotonic()
        self._look(now)
        if now < self.end:
            return self.end - now
        if self.elapsed_ticks() >= self.ticks and self.run_ticks() >= self.ticks:
            return 0.0                                  # the node's time is up too
        interval = self.client.heartbeat_interval_s
        stall = max(self.seconds, 3.0 * interval if interval else FIRST_HEARTBEAT_WAIT_S)
        if now - self.last_change >= stall:
            return 0.0                                  # no heartbeat (or they stopped)
        return WAIT_SLICE_S

    def node_time_note(self):
        n = self.elapsed_ticks()
        return f", {n} node ticks" if n else ""


@dataclass
class NodeInfo:
    node_id: int
    state: str
    faults: list
    schema_crc: int
    param_count: int
    protocol_version: int


class Client:
    def __init__(self, channel="vcan0", interface="socketcan", node_id=1, timeout=1.0, bus=None,
                 bus_opener=None):
        """A bus: `bus` (not closed by close()), or bus_opener(can_filters=...) -> can.Bus
        (flexarm.client.connect.open_bus: any python-can configuration), or socketcan/virtual
        `interface` and `channel`. AdapterError when it cannot be opened."""
        self.node_id = node_id
        self.timeout = timeout
        ids = {n: protocol.can_id(n, node_id) for n in ("PARAM_RSP", "CMD_RSP", "TRACE_DATA", "HEARTBEAT",
                                                         "CAN_STATUS")}
        self._ids = {v: k for k, v in ids.items()}
        filters = [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids.values()]
        self._own_bus = bus is None
        if bus is not None:
            self.bus = bus
        elif bus_opener is not None:
            self.bus = bus_opener(can_filters=filters)
        else:
            try:
                self.bus = can.Bus(interface=interface, channel=channel, can_filters=filters)
            except (OSError, can.CanError, ValueError) as exc:
                raise AdapterError(f"cannot open CAN adapter {interface} {channel}: {exc}") from None
        self._seq = 0
        self._lock = threading.Lock()
        self._answers = {"PARAM_RSP": queue.Queue(), "CMD_RSP": queue.Queue()}
        self._trace = queue.Queue()
        self.heartbeat = None        # decoded signals of the newest heartbeat
        self.heartbeat_time = None
        self.heartbeats = 0            # heartbeats received (answers are waited for in their ticks)
        self.heartbeat_tick = 0        # HEARTBEAT.Tick of the newest (24 bits, ms)
        self.heartbeat_interval_s = None   # wall seconds between the newest two
        self.heartbeat_period_ticks = None  # the smallest Tick step between two of them
        self._hb_ticks = {}            # heartbeat number -> its Tick, the last few (_AnswerWait)
        self._hb_event = threading.Event()
        self.can_status_values = None  # decoded signals of the newest CAN_STATUS
        self.can_status_time = None
        self._cs_event = threading.Event()
        self.undecodable_frames = 0    # frames with one of the node's ids that did not decode
        self.bus_error = None          # the newest receive error of the bus (a good frame clears it)
        self._listener = _Listener(self)
        self._notifier = can.Notifier(self.bus, [self._listener], timeout=0.05)

    # ---- plumbing ----
    def close(self):
        self._notifier.stop(timeout=1.0)
        if self._own_bus:
            self.bus.shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _on_frame(self, msg):
        """One received frame (the notifier's thread): answers, heartbeat, trace data."""
        if msg.is_extended_id or msg.is_error_frame:
            return
        kind = self._ids.get(msg.arbitration_id)
        if kind is None:
            return
        try:
            values = protocol.decode(kind, bytes(msg.data))
        except Exception:  # noqa: BLE001 - a malformed frame is counted, not ours to crash on
            self.undecodable_frames += 1
            return
        self.bus_error = None
        if kind == "HEARTBEAT":
            now = time.monotonic()
            if self.heartbeat_time is not None:
                self.heartbeat_interval_s = now - self.heartbeat_time
            self.heartbeat, self.heartbeat_time = values, now
            n = self.heartbeats + 1
            with self._lock:
                self._hb_ticks[n] = values["Tick"]
                self._hb_ticks.pop(n - 64, None)
            if n > 1:
                step = (values["Tick"] - self.heartbeat_tick) & HB_TICK_MASK
                if step and (self.heartbeat_period_ticks is None or step < self.heartbeat_period_ticks):
                    self.heartbeat_period_ticks = step
            self.heartbeat_tick = values["Tick"]
            self.heartbeats = n                      # last: a waiter that sees n sees its Tick
            self._hb_event.set()
        elif kind == "CAN_STATUS":
            self.can_status_values = values
            self.can_status_time = time.monotonic()
            self._cs_event.set()
        elif kind == "TRACE_DATA":
            self._trace.put(values)
        else:
            self._answers[kind].put(values)

    def _check_bus(self):
        if self.bus_error is not None:
            raise NodeAbsent(f"CAN bus error on receive: {self.bus_error}")

    def _wait(self, event, timeout):
        """event.wait(timeout) that ends with NodeAbsent at a bus error."""
        end = time.monotonic() + timeout
        while True:
            self._check_bus()
            left = end - time.monotonic()
            if event.wait(max(0.0, min(left, WAIT_SLICE_S))):
                return True
            if left <= WAIT_SLICE_S:
                return False

    def _get(self, q, left):
        """q.get for up to `left` s (at most one slice, so a bus error is seen); None if empty."""
        self._check_bus()
        try:
            return q.get(timeout=max(0.0, min(left, WAIT_SLICE_S)))
        except queue.Empty:
            return None

    def heartbeat_tick_first_after(self, count):
        """HEARTBEAT.Tick of heartbeat number count + 1 (the first after a wait began with
        `count` received); the oldest kept if that one is gone."""
        with self._lock:
            kept = self._hb_ticks.get(count + 1)
            return kept if kept is not None else self._hb_ticks[min(self._hb_ticks)]

    def _next_seq(self):
        with self._lock:
            self._seq = (self._seq + 1) & 0xFF
            return self._seq

    def _request(self, name, signals, answer, what, timeout=None, echo=()):
        """Send `name` and wait for its answer: the frame on `answer` with this request's Seq
        and the request's values of the `echo` signals (another client on the bus counts its
        own Seq: an answer to it may carry ours)."""
        seq = self._next_seq()
        fid, data = protocol.encode(name, {**signals, "Seq": seq}, node_id=self.node_id)
        q = self._answers[answer]
        t = self.timeout if timeout is None else timeout
        wait = _AnswerWait(self, t)
        self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        while True:
            left = wait.left_s()
            if left <= 0:
                raise NodeTimeout(f"{what}: node {self.node_id} not answering (no answer within "
                                  f"{t} s{wait.node_time_note()})")
            r = self._get(q, left)
            if r is not None and r["Seq"] == seq and all(r[k] == signals[k] for k in echo):
                if r["Status"] != 0:
                    if r["Status"] == protocol.STATUS_LATE:
                        raise MoveTooLate(what, r.get("Value") if name == "MOVE_AT_REQ" else None)
                    raise NodeError(what, r["Status"], r.get("Value"))
                return r

    def _param(self, op, pid=0, value=0, what=None, timeout=None):
        # PARAM_RSP echoes Op, and the ParamId of the requests about one parameter
        echo = ("Op", "ParamId") if op in PARAM_ID_ECHO else ("Op",)
        r = self._request("PARAM_REQ", {"Op": protocol.OP[op], "ParamId": pid, "Value": value},
                          "PARAM_RSP", what or op, timeout, echo)
        return r["Value"]

    def _cmd(self, name, signals, what, timeout=None):
        return self._request(name, signals, "CMD_RSP", what, timeout)

    # ---- discovery and status ----
    def discover(self, timeout=None):
        """Identify the node: schema CRC must match this host's parameter table."""
        t = self.timeout if timeout is None else timeout
        wait = _AnswerWait(self, t)      # the node's time while its heartbeats come (as each request)
        while True:  # the node may still be starting: ask again until the timeout
            try:
                crc = self._param("identify", what="identify", timeout=min(0.5, t)) & 0xFFFFFFFF
                break
            except NodeTimeout:
                if wait.left_s() <= 0:
                    raise NodeAbsent(f"discover: no node {self.node_id} answered within {t} s"
                                     f"{wait.node_time_note()}") from None
        if crc != prm.SCHEMA_CRC:
            raise NodeError(f"identify: node schema 0x{crc:08X} != host 0x{prm.SCHEMA_CRC:08X}", 1)
        version = self.get("node.protocol_version")
        st = self.status(timeout=max(t, 0.3))
        return NodeInfo(self.node_id, st["state"], st["faults"], crc, len(prm.PARAMS), version)

    def node_ticks(self, timeout=None):
        """The node's tick counter now (diag.ticks: ticks run since it started)."""
        return self._param("get", prm.lookup("diag.ticks").id, what="get diag.ticks",
                           timeout=timeout) & 0xFFFFFFFF

    def _wait_sent(self, event, timeout, period_ticks, what):
        """Wait for a frame the node sends every `period_ticks` of its ticks (event set by
        the listener): `timeout` wall seconds, then, while the node answers requests, until
        period_ticks + timeout * TICK_HZ of its ticks have passed without one. timeout 0:
        only what is already here. NodeTimeout when none came."""
        if event.is_set() or (timeout > 0 and self._wait(event, timeout)):
            return
        if timeout <= 0:
            raise NodeTimeout(f"node {self.node_id}: no {what} received yet")
        start = self.node_ticks()           # NodeTimeout if the node does not answer either
        period = period_ticks() if callable(period_ticks) else period_ticks
        budget = period + round(timeout * TICK_HZ)
        while not self._wait(event, max(timeout, WAIT_SLICE_S)):
            if tick_delta(self.node_ticks(), start) >= budget:
                raise NodeTimeout(f"node {self.node_id} not sending: no {what} within {budget} of its "
                                  f"ticks (it answers requests)")

    def status(self, timeout=None, fresh=False):
        """Newest heartbeat: state, faults (names and bits), modes, moving joints, tick.
        fresh: one sent after this call. Waits `timeout` s, then as long as the node takes
        for one heartbeat period and `timeout` s of its time (counted in its ticks: a
        lockstep node may run slower than real time)."""
        t = self.timeout if timeout is None else timeout
        if fresh:
            self._hb_event.clear()
        if fresh or self.heartbeat is None:
            self._wait_sent(self._hb_event, t, lambda: int(self.get("node.hb_period_ms")), "heartbeat")
        hb = self.heartbeat
        modes = prm.lookup("ctl.mode.j1").choices
        return {"state": protocol.NODE_STATES.get(hb["State"], hb["State"]),
                "fault_bits": hb["Faults"], "faults": protocol.fault_names(hb["Faults"]),
                "modes": [modes[hb[f"ModeJ{j + 1}"]] if hb[f"ModeJ{j + 1}"] < len(modes) else hb[f"ModeJ{j + 1}"]
                          for j in range(3)],
                "moving": [bool(hb["Moving"] >> j & 1) for j in range(3)],
                "trace_done": bool(hb["TraceState"]), "tick": hb["Tick"]}

    def can_status(self, timeout=None, fresh=False):
        """Newest CAN_STATUS (sent every 1000 ticks, 1 s in real time): the node's CAN
        controller error state as protocol.can_status_fields gives it, plus age_s (seconds
        since it arrived). NodeTimeout when none arrived within timeout (0 = only what is
        already here), counted as status() counts it."""
        t = self.timeout if timeout is None else timeout
        if fresh:
            self._cs_event.clear()
        if fresh or self.can_status_values is None:
            self._wait_sent(self._cs_event, t, CAN_STATUS_PERIOD_TICKS, "CAN_STATUS")
        out = protocol.can_status_fields(self.can_status_values)
        out["age_s"] = time.monotonic() - self.can_status_time
        return out

    # ---- parameters ----
    @staticmethod
    def parameters():
        """The parameter table (flexarm_protocol.params.Param): names, units, ranges, help."""
        return prm.PARAMS

    def get(self, name):
        p = prm.lookup(name)
        return p.from_raw(self._param("get", p.id, what=f"get {name}"))

    def set(self, name, value):
        """Write name = value (SI; enum by choice name); returns the value now in RAM."""
        p = prm.lookup(name)
        raw = p.to_raw(value)
        return p.from_raw(self._param("set", p.id, p.wire(raw), what=f"set {name}"))

    def set_raw(self, name, raw):
        """Write a raw value (Q format of the table) as it goes on the wire; returns raw now in RAM."""
        p = prm.lookup(name)
        if not p.raw_min <= raw <= p.raw_max:
            raise ValueError(f"{name}: raw {raw} outside [{p.raw_min}, {p.raw_max}]")
        return self._param("set", p.id, p.wire(raw), what=f"set {name}")

    def set_word(self, param_id, raw):
        """Write a raw int32 word at a parameter id outside the named table: a word of a
        RAM-only block (params.toml [block.*], ids from flexarm_protocol.generated.BLOCKS);
        returns the word now in RAM. NodeError (status) when the node refuses it."""
        return self._param("set", int(param_id), int(raw), what=f"set word {int(param_id):#06x}")

    def get_saved(self, name):
        p = prm.lookup(name)
        return p.from_raw(self._param("get_saved", p.id, what=f"get saved {name}"))

    def describe(self, name):
        """Unit, range and default of a parameter as the node reports them."""
        p = prm.lookup(name)
        return {"name": name, "unit": p.unit, "help": p.help, "read_only": p.ro,
                "min": p.from_raw(self._param("get_min", p.id, what=f"min {name}")),
                "max": p.from_raw(self._param("get_max", p.id, what=f"max {name}")),
                "default": p.from_raw(self._param("get_default", p.id, what=f"default {name}")),
                "value": self.get(name)}

    def save(self):
        """Save RAM values (returns the record sequence number)."""
        return self._param("save", what="save")

    def load(self):
        return self._param("load", what="load")

    def defaults(self):
        return self._param("defaults", what="defaults")

    # ---- motion ----
    @staticmethod
    def _joint(joint):
        return protocol.ALL_JOINTS if joint in (None, "all") else int(joint)

    def move(self, joint, target_rad, duration_s=None):
        ms = 0 if duration_s is None else round(duration_s * 1000)
        if not 0 <= ms <= 65535:
            raise ValueError("move: duration must be 0..65.535 s")
        target = round(target_rad * (1 << 27))
        if not -(1 << 31) <= target < (1 << 31):
            raise ValueError("move: target outside +-16 rad")
        self._cmd("MOVE_REQ", {"Joint": self._joint(joint), "DurationMs": ms, "Target": target},
                  f"move joint {joint}")

    def move_at(self, joints, start_tick):
        """Arm a synchronised start (MOVE_AT_REQ): the next move() of each joint in `joints`
        is staged and all start with the node step of tick `start_tick`. Returns start_tick;
        raises MoveTooLate (.earliest = the earliest tick the node still accepts) when the
        tick has passed, NodeError otherwise. joints=() cancels."""
        mask = sum(1 << int(j) for j in joints)
        self._cmd("MOVE_AT_REQ", {"JointMask": mask, "StartTick": int(start_tick) & 0xFFFFFFFF},
                  f"move at tick {start_tick}")
        return start_tick

    def mode(self, joint, mode):
        choices = prm.lookup("ctl.mode.j1").choices
        m = choices.index(mode) if isinstance(mode, str) and mode in choices else mode
        if not isinstance(m, int):
            raise ValueError(f"mode {mode!r}: one of {', '.join(choices)}")
        self._cmd("MODE_REQ", {"Joint": self._joint(joint), "Mode": m}, f"mode joint {joint}")

    def wait_idle(self, timeout=30.0, poll=0.05):
        """Block until no joint is moving (fresh heartbeats); returns that status.
        NodeTimeout when joints still move after `timeout` s of the node's time."""
        deadline = NodeDeadline(self, timeout)
        while not deadline.expired():
            # a heartbeat sent after this call: an older one may predate a move just requested
            st = self.status(fresh=True, timeout=max(1.0, self.timeout))
            if not any(st["moving"]):
                return st
            time.sleep(poll)
        raise NodeTimeout(f"wait: joints still moving after {timeout} s")

    def set_mode(self, joint, mode, timeout=30.0):
        """Change a joint's mode at rest: the node refuses mode changes while any joint moves
        (a shaped mode may also settle its reference after the change: wait for that too)."""
        self.wait_idle(timeout)
        self.mode(joint, mode)
        self.wait_idle(timeout)

    def stop(self, joints=None):
        mask = 0x7 if joints is None else sum(1 << j for j in joints)
        self._cmd("STOP_REQ", {"JointMask": mask}, "stop")

    def clear(self, mask=0xFFFF):
        """Clear latched faults; returns the faults still latched."""
        return self._cmd("CLEAR_REQ", {"FaultMask": mask}, "clear")["Value"]

    # ---- trace ----
    def trace_arm(self, triggers=("move",), signals=None, length=None, pretrigger=None, decimation=None):
        """Configure and arm the recorder. signals: up to 4 (kind, joint) or raw ids."""
        if signals is not None:
            if len(signals) > 4:
                raise ValueError("trace: at most 4 signals")
            ids = [s if isinstance(s, int) else protocol.sig_id(*s) if isinstance(s, tuple)
                   else protocol.sig_id(s) for s in signals]
            ids += [0] * (4 - len(ids))
            for c, sid in enumerate(ids):
                self.set(f"trace.sig{c}", sid)
        if pretrigger is not None and length is not None and pretrigger >= self.get("trace.length"):
            self.set("trace.length", length)
            length = None
        if pretrigger is not None:
            self.set("trace.pretrigger", pretrigger)
        if length is not None:
            self.set("trace.length", length)
        if decimation is not None:
            self.set("trace.decimation", decimation)
        mask = sum(protocol.TRIGGER[t] for t in triggers)
        return self._trace_op("arm", mask)

    def _trace_op(self, op, arg=0, timeout=None):
        r = self._cmd("TRACE_REQ", {"Op": protocol.TRACE_OP[op], "Arg": arg}, f"trace {op}", timeout)
        return {"state": protocol.TRACE_STATES.get(r["Value"] & 0xFF, r["Value"] & 0xFF),
                "samples": r["Value"] >> 8}

    def trace_trigger(self):
        return self._trace_op("trigger")

    def trace_status(self):
        return self._trace_op("status")

    def trace_abort(self):
        return self._trace_op("abort")

    def trace_wait_done(self, timeout=10.0, poll=0.05):
        """Poll the recorder until its record is complete, for `timeout` s of the node's
        time (NodeDeadline: a lockstep node slower than real time gets its ticks)."""
        deadline = NodeDeadline(self, timeout)
        while True:
            st = self.trace_status()
            if st["state"] == "done":
                return st
            if deadline.expired():
                raise NodeTimeout(f"trace not complete within {timeout} s of the node's time")
            time.sleep(poll)

    def trace_upload(self, timeout=30.0, start=0):
        """Upload a record from its sample `start` to the node's count at the request:
        {'signals': [ids], 'first': start, 'samples': n, 'data': {channel: [n values]}}.
        A complete record (state done) from 0 by default; a streaming one (trace.stream)
        also while it grows, chunk after chunk from first + samples, each start still held
        by the node's ring (trace.length samples back), else NodeError (status range).
        timeout: seconds of the node's time (it sends trace.upload_per_tick frames a tick)."""
        while not self._trace.empty():
            self._trace.get_nowait()
        sig = [self.get(f"trace.sig{c}") for c in range(4)]
        st = self._trace_op("upload", start & 0xFFFF)   # the wire carries the index mod 2^16
        n = st["samples"] - start
        data = {c: [None] * n for c in range(4) if sig[c]}
        deadline = NodeDeadline(self, timeout)
        while True:
            if deadline.expired():
                raise NodeTimeout(f"trace upload incomplete after {timeout} s of the node's time")
            f = self._get(self._trace, max(WAIT_SLICE_S, deadline.left_s()))
            if f is None:
                continue
            i = (f["Sample"] - start) & 0xFFFF
            if f["Channel"] in data and i < n:
                data[f["Channel"]][i] = f["Value"]
            if f["Last"]:
                break
        missing = sum(v is None for col in data.values() for v in col)
        if missing:
            raise NodeError(f"trace upload: {missing} values lost", 5)
        return {"signals": sig, "first": start, "samples": n, "data": data}
