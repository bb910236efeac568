"""flexarm.console.commands: parameter, motion and status commands of the console.

Every command validates all of its input before it sends anything, so a bad line
changes nothing on the node.
"""
import fnmatch
import json
import math
from pathlib import Path

from flexarm_protocol import codec as protocol
from flexarm_protocol import params as prm
from flexarm_protocol.cli import UsageError, number
from flexarm.tuning import live as tuning
from flexarm.errors import NodeAbsent, NodeError, NodeTimeout
from flexarm.console.session import COMMANDS, ConsoleError, command

DUMP_FORMAT = "flexarm-params"
BUS_COUNTERS = ("diag.ticks", "diag.e2e_ok", "diag.e2e_repeated", "diag.e2e_lost_some",
                "diag.e2e_wrong", "diag.bad_crc", "diag.bad_length", "diag.unknown_id",
                "diag.deadline_miss", "diag.overruns", "diag.tx_dropped")
# requests the node refused: all of them, and those refused because a joint moved
REFUSAL_COUNTERS = ("diag.bad_request", "diag.param_busy")
# the real-time port's tick timing (hal.h hal_tick_timing): lateness histogram, in bin order
LATE_BINS = (("diag.late_lt50us", "<50us"), ("diag.late_lt100us", "<100us"),
             ("diag.late_lt200us", "<200us"), ("diag.late_lt500us", "<500us"),
             ("diag.late_lt1000us", "<1ms"), ("diag.late_overrun", ">=1 tick"))
TIMING_COUNTERS = tuple(n for n, _ in LATE_BINS) + ("diag.late_max_us", "diag.late_deadline_miss")


def fmt_value(p, v):
    if isinstance(v, float):
        s = f"{v:.6g}"
    else:
        s = str(v)
    return f"{p.name} = {s}" + (f" {p.unit}" if p.unit else "")


def resolve_names(patterns):
    """User names/patterns -> parameter names (exact, group prefix 'ctl.kp', glob 'ctl.*')."""
    names = []
    for pat in patterns:
        if any(ch in pat for ch in "*?["):
            hits = [p.name for p in prm.PARAMS if fnmatch.fnmatchcase(p.name, pat)]
            if not hits:
                raise ConsoleError(f"no parameter matches {pat!r}")
            names += hits
        else:
            names += prm.expand(pat)
    return names


def writable(p):
    return not p.ro and not p.live


# ---------------------------------------------------------------- help, status
def _help_setup(p):
    p.add_argument("topic", nargs="?", help="a command name")


@command("help", "list the commands, or show one command's usage", _help_setup, needs_node=False)
def cmd_help(s, a):
    if a.topic:
        cmd = COMMANDS.get(a.topic)
        if cmd is None:
            raise ConsoleError(f"unknown command {a.topic!r} (help lists the commands)")
        s.out(cmd.usage())
        return {"topic": a.topic}
    width = max(len(n) for n in COMMANDS)
    for name in sorted(COMMANDS):
        s.out(f"  {name:<{width}}  {COMMANDS[name].help}")
    s.out("commands separate with ';'; `help CMD` or `CMD -h` shows options")
    return {"commands": sorted(COMMANDS)}


def node_status(c):
    st = c.status()
    bus = {n.split(".", 1)[1]: c.get(n) for n in BUS_COUNTERS}
    return {"node_id": c.node_id, "schema_crc": f"0x{c.get('node.schema_crc'):08X}",
            "protocol_version": c.get("node.protocol_version"), "joints": c.get("node.joints"),
            "state": st["state"], "faults": st["faults"], "modes": st["modes"],
            "moving": st["moving"], "tick": st["tick"], "bus": bus,
            "refused": {n.split(".", 1)[1]: c.get(n) for n in REFUSAL_COUNTERS},
            "saved_record": c.get("diag.saves"), "can": can_controller(c),
            "timing": tick_timing({n: c.get(n) for n in TIMING_COUNTERS + ("diag.ticks", "diag.overruns")})}


def tick_timing(v):
    """The diag.late_* readings (and diag.ticks, diag.overruns) -> the status' timing dict:
    histogram {label: ticks}, max_us, deadline_miss (ticks that ended past the next tick's
    deadline), overruns (ticks skipped), measured (False: a port without deadlines, as
    lockstep and SIL, reports zeros), ticks_run."""
    hist = {label: v[n] for n, label in LATE_BINS}
    return {"histogram": hist, "max_us": v["diag.late_max_us"],
            "deadline_miss": v["diag.late_deadline_miss"], "overruns": v["diag.overruns"],
            "ticks_run": v["diag.ticks"], "measured": sum(hist.values()) > 0}


def fmt_tick_timing(t):
    if not t["measured"]:
        return "tick timing: not measured (lockstep or SIL: no deadlines)"
    return ("tick late " + "  ".join(f"{k} {n}" for k, n in t["histogram"].items())
            + f"  max {t['max_us']} us  past deadline {t['deadline_miss']}  overruns {t['overruns']}")


def can_controller(c):
    """The newest CAN_STATUS already received (sent every 1 s), None before the first."""
    try:
        return c.can_status(timeout=0)
    except (NodeAbsent, NodeTimeout):
        return None


def fmt_can_controller(can):
    if can is None:
        return "can controller: no CAN_STATUS yet (sent every 1 s)"
    return (f"can controller {can['state']}  tec {can['tec']}  rec {can['rec']}  "
            f"last error {can['last_error']}  bus-off {can['bus_off_count']}  "
            f"recoveries {can['bus_off_recoveries']}  rx overruns {can['rx_overruns']}")


@command("status", "node identity, state, faults, modes and bus statistics")
def cmd_status(s, a):
    info = node_status(s.node())
    n = info["joints"]
    s.out(f"node {info['node_id']}  schema {info['schema_crc']}  protocol v{info['protocol_version']}  "
          f"joints {n}  tick {info['tick']}")
    s.out(f"state {info['state']}  faults {', '.join(info['faults']) or 'none'}  "
          f"modes {' '.join(info['modes'][:n])}  moving {' '.join(str(int(m)) for m in info['moving'][:n])}")
    s.out("bus " + "  ".join(f"{k} {v}" for k, v in info["bus"].items()))
    s.out(f"refused requests {info['refused']['bad_request']}  "
          f"of them while a joint moved {info['refused']['param_busy']}")
    # diag.saves: the record loaded at start, or written by the last save since
    s.out(f"saved parameters: record {info['saved_record']}" if info["saved_record"]
          else "saved parameters: none")
    s.out(fmt_can_controller(info["can"]))
    s.out(fmt_tick_timing(info["timing"]))
    return info


# ---------------------------------------------------------------- parameters
def _get_setup(p):
    p.add_argument("names", nargs="+", help="parameter names, group prefixes (ctl.kp) or globs (ctl.*)")
    p.add_argument("--saved", action="store_true", help="the saved (flash) value instead of RAM")
    p.add_argument("--describe", action="store_true", help="unit, range and default too")


@command("get", "read parameters (RAM) by name", _get_setup)
def cmd_get(s, a):
    names = resolve_names(a.names)
    c = s.node()
    values = {}
    for n in names:
        p = prm.lookup(n)
        if a.describe:
            d = c.describe(n)
            values[n] = d
            s.out(f"{fmt_value(p, d['value'])}   [{d['min']}, {d['max']}] default {d['default']}"
                  f"{'  read-only' if p.ro else ''}  {p.help}")
        else:
            v = c.get_saved(n) if a.saved else c.get(n)
            values[n] = v
            s.out(fmt_value(p, v))
    return {"values": values}


def parse_assignments(tokens):
    """['a', '1', 'b=2'] -> [(Param, value)] validated (range, read-only); nothing sent."""
    pairs, i = [], 0
    while i < len(tokens):
        tok = tokens[i]
        if "=" in tok:
            name, value = tok.split("=", 1)
            i += 1
        else:
            if i + 1 >= len(tokens):
                raise ConsoleError(f"set: {tok}: missing value")
            name, value = tok, tokens[i + 1]
            i += 2
        try:
            targets = prm.expand(name)
        except ValueError as exc:
            raise ConsoleError(f"set: {exc}") from None
        for n in targets:
            p = prm.lookup(n)
            if not writable(p):
                raise ConsoleError(f"set: {n} is read-only")
            try:
                p.to_raw(value)
            except ValueError as exc:
                raise ConsoleError(f"set: {exc}") from None
            pairs.append((p, value))
    if not pairs:
        raise ConsoleError("set: nothing to set (set NAME VALUE [NAME VALUE ...])")
    return pairs


def _set_setup(p):
    p.add_argument("assignments", nargs="+", metavar="NAME VALUE | NAME=VALUE",
                   help="SI values; a group prefix (ctl.kp) sets every joint")


def write_params(c, pairs, what="set"):
    """Write validated (Param, value) pairs. The parameters writable only at rest (idle:
    limits, supervisor thresholds, amplifier, sensor edge, controller configuration) go
    first, so that when the node refuses one because a joint moves (status busy, counted
    in diag.param_busy) nothing has been written; trace.length before a pretrigger that
    needs it."""
    def order(pair):
        p, v = pair
        if p.idle:
            return 0
        if p.name == "trace.length":
            return 1 if float(v) > c.get("trace.length") else 3
        return 2
    written = {}
    for p, v in sorted(pairs, key=order):
        try:
            written[p.name] = c.set(p.name, v)
        except NodeError as exc:
            if exc.status != protocol.STATUS_BUSY:
                raise
            done = f"{len(written)} written before it" if written else "nothing written"
            raise ConsoleError(f"{what}: {p.name} refused while a joint moves (busy, status "
                               f"{exc.status}): it changes only at rest; {done}") from None
    return written


@command("set", "write parameters in RAM (validated first; `save` makes them permanent)", _set_setup)
def cmd_set(s, a):
    pairs = parse_assignments(a.assignments)
    c = s.node()
    written = write_params(c, pairs)
    for n, v in written.items():
        s.out(fmt_value(prm.lookup(n), v))
    return {"values": written}


@command("save", "save the RAM parameters (flash record)")
def cmd_save(s, a):
    seq = s.node().save()
    s.out(f"saved (record {seq})")
    return {"record": seq}


@command("load", "load the saved parameters into RAM")
def cmd_load(s, a):
    rec = s.node().load()
    s.out("loaded the saved record into RAM")
    return {"record": rec}


@command("defaults", "reset the RAM parameters to their defaults (not saved)")
def cmd_defaults(s, a):
    s.node().defaults()
    s.out("RAM parameters set to defaults (save to keep them)")
    return {"defaults": True}


def _diff_setup(p):
    p.add_argument("names", nargs="*", help="limit to these names/patterns")


@command("diff", "parameters whose RAM value differs from the saved one", _diff_setup)
def cmd_diff(s, a):
    names = resolve_names(a.names) if a.names else [p.name for p in prm.PARAMS if writable(p)]
    c = s.node()
    diffs, against = {}, "saved"
    for n in names:
        p = prm.lookup(n)
        if not writable(p):
            continue
        ram = c.get(n)
        try:
            ref = c.get_saved(n)
        except NodeError as exc:
            if exc.status != 7:
                raise
            against = "defaults (no saved record)"
            ref = p.from_raw(p.raw_default)
        if ram != ref:
            diffs[n] = {"ram": ram, "saved": ref}
    for n, d in diffs.items():
        p = prm.lookup(n)
        s.out(f"{n}: RAM {d['ram']} vs {against.split()[0]} {d['saved']} {p.unit}".rstrip())
    s.out(f"{len(diffs)} parameter(s) differ from {against}")
    return {"against": against, "differences": diffs}


def _dump_setup(p):
    p.add_argument("file", help="JSON file to write")


@command("dump", "write every writable parameter (RAM) and the diag.* readings to a JSON file",
         _dump_setup)
def cmd_dump(s, a):
    c = s.node()
    values = {p.name: c.get(p.name) for p in prm.PARAMS if writable(p)}
    # the diagnostics at the time of the dump (read-only: restore leaves them alone)
    diag = {p.name: c.get(p.name) for p in prm.PARAMS if p.name.startswith("diag.")}
    doc = {"format": DUMP_FORMAT, "schema_crc": f"0x{prm.SCHEMA_CRC:08X}", "node_id": c.node_id,
           "params": values, "diag": diag}
    Path(a.file).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    s.out(f"{len(values)} parameters written to {a.file} (and {len(diag)} diag.* readings)")
    return {"file": a.file, "count": len(values), "diag": diag}


def load_dump(path):
    """Read and completely validate a dump: [(Param, value)]; raises ConsoleError."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConsoleError(f"restore: cannot read {path}: {exc.strerror}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConsoleError(f"restore: {path} is not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict) or doc.get("format") != DUMP_FORMAT or not isinstance(doc.get("params"), dict):
        raise ConsoleError(f"restore: {path} is not a flexarm parameter dump")
    if doc.get("schema_crc") != f"0x{prm.SCHEMA_CRC:08X}":
        raise ConsoleError(f"restore: {path} has schema {doc.get('schema_crc')}, this table is "
                           f"0x{prm.SCHEMA_CRC:08X}")
    pairs = []
    for name, value in doc["params"].items():
        if name not in prm.BY_NAME:
            raise ConsoleError(f"restore: unknown parameter {name!r} in {path}")
        p = prm.BY_NAME[name]
        if not writable(p):
            raise ConsoleError(f"restore: {name} is read-only")
        if isinstance(value, (dict, list)) or value is None:
            raise ConsoleError(f"restore: {name}: bad value {value!r}")
        try:
            p.to_raw(value)
        except (ValueError, TypeError) as exc:
            raise ConsoleError(f"restore: {exc}") from None
        pairs.append((p, value))
    return pairs


def _restore_setup(p):
    p.add_argument("file", help="JSON file written by dump")


@command("restore", "write the parameters of a dump file (validated completely first)", _restore_setup)
def cmd_restore(s, a):
    pairs = load_dump(a.file)
    c = s.node()
    changed = [(p, v) for p, v in pairs if p.from_raw(p.to_raw(v)) != c.get(p.name)]
    written = write_params(c, changed, what="restore")
    s.out(f"{len(written)} of {len(pairs)} parameters changed")
    return {"file": a.file, "changed": written, "count": len(pairs)}


# ---------------------------------------------------------------- motion
def parse_joint(text, n_joints=3, allow_all=True):
    """A joint as the user names it, 1..n_joints (the papers' numbering: 1 = shoulder), or
    "all"; returns the 0-based index the client takes (or "all")."""
    if allow_all and text == "all":
        return "all"
    try:
        number = int(text)
    except ValueError:
        raise ConsoleError(f"bad joint {text!r} (1..{n_joints}{' or all' if allow_all else ''})") from None
    if not 1 <= number <= n_joints:
        raise ConsoleError(f"joint {number} not served (1..{n_joints})")
    return number - 1


def joint_label(j):
    """The number the user sees for 0-based joint index j (parse_joint's inverse)."""
    return "all" if j == "all" else j + 1


def _mode_setup(p):
    p.add_argument("joint", help="joint number or all")
    p.add_argument("mode", help="|".join(prm.lookup("ctl.mode.j1").choices))


@command("mode", "set a joint's control mode", _mode_setup)
def cmd_mode(s, a):
    choices = prm.lookup("ctl.mode.j1").choices
    if a.mode not in choices:
        raise ConsoleError(f"mode: {a.mode!r} is not one of {', '.join(choices)}")
    c = s.node()
    j = parse_joint(a.joint, c.get("node.joints"))
    if any(c.status(fresh=True)["moving"]):
        raise ConsoleError("mode: a joint is moving (wait first)")
    c.mode(j, a.mode)
    s.out(f"joint {joint_label(j)}: mode {a.mode}")
    return {"joint": joint_label(j), "mode": a.mode}


def _move_setup(p):
    p.add_argument("targets", nargs="+", help="absolute target of joint 1, 2, ... (deg; '-' keeps a joint)")
    p.add_argument("--time", type=float, default=None, help="move duration (s; default ctl.move_ms)")
    p.add_argument("--rad", action="store_true", help="targets in rad")
    p.add_argument("--relative", action="store_true", help="targets relative to the present angles")
    p.add_argument("--no-trace", action="store_true", help="do not arm the trace for `capture`")
    p.add_argument("--record-s", type=float, default=None,
                   help="seconds the trace should cover at least (default: move + 2 s; the whole "
                        "2048-sample ring at the finest decimation that covers them)")


def parse_targets(tokens, rad, n):
    """The move command's targets: one per joint from joint 1, deg (rad with `rad`), '-' or
    '_' keeps a joint (None); numbers as every tool reads them (flexarm_protocol.cli.number)."""
    if len(tokens) > n:
        raise ConsoleError(f"move: {len(tokens)} targets for {n} joints")
    out = []
    for j, t in enumerate(tokens):
        if t in ("-", "_"):
            out.append(None)
            continue
        try:
            v = number(t, f"target of joint {joint_label(j)}")
        except UsageError as exc:
            raise ConsoleError(f"move: {exc}") from None
        out.append(v if rad else math.radians(v))
    return out


# the longest record: the ring less the pre-trigger at the largest decimation (trace.decimation)
MOVE_RECORD_MAX_S = (tuning.TRACE_LEN - tuning.PRE) * prm.lookup("trace.decimation").max / tuning.FS


def arm_move_trace(s, c, seconds):
    n = min(c.get("node.joints"), 2)
    dec = max(1, math.ceil(seconds * tuning.FS / (tuning.TRACE_LEN - tuning.PRE)))
    sigs = [("angle", j) for j in range(n)] + [("tip_acc", j) for j in range(n)]
    c.trace_arm(["move"], signals=sigs, length=tuning.TRACE_LEN, pretrigger=tuning.PRE // dec,
                decimation=dec)
    s.armed_move_trace = {"decimation": dec, "pre": tuning.PRE // dec}


@command("move", "move joints to absolute targets (deg), e.g. `move 45 90 --time 1.5`", _move_setup)
def cmd_move(s, a):
    if a.time is not None and not 0 < a.time <= 65.535:
        raise ConsoleError("move: --time must be in (0, 65.535] s")
    if a.record_s is not None and not 0 < a.record_s <= MOVE_RECORD_MAX_S:
        raise ConsoleError(f"move: --record-s must be in (0, {MOVE_RECORD_MAX_S:g}] s")
    parse_targets(a.targets, a.rad, 3)
    c = s.node()
    n = c.get("node.joints")
    targets = parse_targets(a.targets, a.rad, n)
    if a.relative:
        now = tuning.read_angles(c, n)
        targets = [None if t is None else now[j] + t for j, t in enumerate(targets)]
    lo, hi = None, None
    for j, t in enumerate(targets):
        if t is None:
            continue
        lo, hi = c.get(f"ctl.pos_min.j{j + 1}"), c.get(f"ctl.pos_max.j{j + 1}")
        if not lo <= t <= hi:
            raise ConsoleError(f"move: joint {joint_label(j)} target {math.degrees(t):.2f} deg outside "
                               f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg (ctl.pos_min/max)")
    st = c.status()
    if st["state"] != "operational":
        raise ConsoleError(f"move: node is {st['state']} (faults: {', '.join(st['faults']) or 'none'}; clear?)")
    dur = a.time if a.time is not None else c.get("ctl.move_ms.j1") / 1000.0
    if not a.no_trace:
        arm_move_trace(s, c, a.record_s if a.record_s is not None else dur + 2.0)
    moved = {}
    for j, t in enumerate(targets):
        if t is not None:
            c.move(j, t, a.time)
            moved[j] = t
    s.out("move " + "  ".join(f"j{j} -> {math.degrees(t):.3f} deg" for j, t in moved.items()) +
          (f" in {a.time} s" if a.time else ""))
    return {"targets_rad": {str(j): t for j, t in moved.items()}, "duration_s": dur}


def _wait_setup(p):
    p.add_argument("--timeout", type=float, default=60.0, help="seconds (default 60)")


@command("wait", "wait until no joint is moving", _wait_setup)
def cmd_wait(s, a):
    st = s.node().wait_idle(a.timeout)
    s.out(f"idle (state {st['state']})")
    return {"state": st["state"]}


@command("stop", "stop every joint now (hold where it is)")
def cmd_stop(s, a):
    s.node().stop()
    s.out("stopped")
    return {"stopped": True}


@command("clear", "clear latched faults")
def cmd_clear(s, a):
    left = s.node().clear()
    s.out(f"faults cleared; still latched: 0x{left & 0xFFFF:04X}")
    return {"still_latched": left}
