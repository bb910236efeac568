"""Fault injection for the plant CAN node (sim_plant.node.PlantNode): what a bad bus, a bad
sensor, a bad amplifier or a second node do to the firmware.

A fault is given as one SPEC string (`flexarm-plant run --fault SPEC`, repeatable; a
control file re-read while running, `--fault-control PATH`; or `PlantNode.add_fault(SPEC)`
from a test):

    SPEC := KIND [ ":" KEY "=" VALUE { "," KEY "=" VALUE } ]

Keys every kind takes:
    joint=J|all   joint(s) hit, 1 .. 3 (joint 1 = the shoulder; default all)
    start=T       first plant tick affected (default: the tick after the fault is added;
                  plant tick k = the tick of SYNC(k) answered = the firmware's tick k)
    ticks=N       burst length in ticks (default: until removed)
    rate=P        probability in (0, 1] per frame (per tick for value faults) (default 1)
    seed=S        seed of this fault's random draws (default 0): runs are repeatable

Kinds, on the sensor frames SENSOR_J<j>:
    drop                         the frame is not sent
    delay:by=D                   the frame is sent D >= 1 ticks later, unchanged (stale)
    duplicate                    the frame is sent twice
    reorder                      the frame is held back and sent after the next tick's frame
    corrupt:where=payload|crc,bits=B
                                 B (default 1) distinct bits flipped in bytes 1..7 (payload,
                                 counter included) or in byte 0 (the CRC)
    silent                       the node sends nothing at all (every joint; as after bus-off)
on the sensor values (device units, before framing):
    accel_stuck[:value=C]        the accelerometer reports C (default: its code when hit)
    accel_sat[:sign=1|-1]        the accelerometer sits at its rail (+32767 / -32768)
    accel_noise:sigma=C          Gaussian noise of C ADC counts rms is added
    enc_jump:counts=N            the encoder count reads N higher (a glitch for `ticks`)
    enc_wrap[:offset=N]          the encoder counter is offset by N (default 2**31 - 1000)
                                 so it wraps int32 during moves (not a fault: a counter
                                 property; set conv.enc_offset to the same N)
on the amplifiers (COMMAND):
    amp_sat:limit=C              applied DAC codes clipped to +-C (an amplifier at its limit)
    amp_ignore                   commands are not applied (the amplifier output stays 0 V)
    cmd_corrupt[:bits=B]         the COMMAND frame as received has B bit flips (the drive's
                                 E2E check must refuse it)
on the bus:
    impostor[:id=command|sync]   a second node sends a frame with the firmware's id each
                                 tick (COMMAND: current counter, DAC codes +-4000, valid CRC;
                                 SYNC: the next counter, valid CRC)

`FaultSet.log` lists what was injected: (tick, kind, joint) per affected frame/tick.
"""
import random
from dataclasses import dataclass, field

from flexarm_protocol import codec as protocol

SENSOR_KINDS = ("drop", "delay", "duplicate", "reorder", "corrupt", "silent")
VALUE_KINDS = ("accel_stuck", "accel_sat", "accel_noise", "enc_jump", "enc_wrap")
AMP_KINDS = ("amp_sat", "amp_ignore", "cmd_corrupt")
BUS_KINDS = ("impostor",)
KINDS = SENSOR_KINDS + VALUE_KINDS + AMP_KINDS + BUS_KINDS

_KEYS = {"drop": (), "delay": ("by",), "duplicate": (), "reorder": (), "corrupt": ("where", "bits"),
         "silent": (), "accel_stuck": ("value",), "accel_sat": ("sign",), "accel_noise": ("sigma",),
         "enc_jump": ("counts",), "enc_wrap": ("offset",), "amp_sat": ("limit",), "amp_ignore": (),
         "cmd_corrupt": ("bits",), "impostor": ("id",)}
_COMMON = ("joint", "start", "ticks", "rate", "seed")
ACCEL_MAX, ACCEL_MIN = 32767, -32768
COUNTER_MOD = 15   # E2E counter 0..14 (e2e.h)


@dataclass
class Fault:
    kind: str
    joints: tuple = None          # None = all joints
    start: int = None             # None = resolved when added
    ticks: int = None             # None = forever
    rate: float = 1.0
    seed: int = 0
    args: dict = field(default_factory=dict)
    spec: str = ""

    def __post_init__(self):
        self.rng = random.Random(self.seed)
        self.held = {}            # stuck value per joint

    def active(self, tick):
        return tick >= self.start and (self.ticks is None or tick < self.start + self.ticks)

    def hits(self, tick, joint=None):
        if not self.active(tick):
            return False
        if joint is not None and self.joints is not None and joint not in self.joints:
            return False
        return self.rate >= 1.0 or self.rng.random() < self.rate


def _int(key, text, lo=None, hi=None):
    try:
        v = int(text, 0)
    except ValueError:
        raise ValueError(f"fault: {key}={text!r} is not an integer") from None
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError(f"fault: {key}={v} outside [{lo}, {hi}]")
    return v


def parse(spec):
    """One SPEC string -> Fault (ValueError with a one-line reason when malformed)."""
    text = spec.strip()
    kind, _, rest = text.partition(":")
    kind = kind.strip()
    if kind not in KINDS:
        raise ValueError(f"fault: unknown kind {kind!r} (one of {', '.join(KINDS)})")
    f = Fault(kind=kind, spec=text)
    args = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, val = item.partition("=")
        key, val = key.strip(), val.strip()
        if not eq or not val:
            raise ValueError(f"fault: {item!r} is not KEY=VALUE")
        if key == "joint":
            f.joints = None if val == "all" else (_int(key, val, 1, 3) - 1,)
        elif key == "start":
            f.start = _int(key, val, 0)
        elif key == "ticks":
            f.ticks = _int(key, val, 1)
        elif key == "rate":
            try:
                f.rate = float(val)
            except ValueError:
                raise ValueError(f"fault: rate={val!r} is not a number") from None
            if not 0.0 < f.rate <= 1.0:
                raise ValueError(f"fault: rate={val} outside (0, 1]")
        elif key == "seed":
            f.seed = _int(key, val, 0)
        elif key in _KEYS[kind]:
            args[key] = val
        else:
            raise ValueError(f"fault: {kind} takes no key {key!r} "
                             f"(keys: {', '.join(_COMMON + _KEYS[kind])})")
    if kind == "delay":
        args["by"] = _int("by", args.get("by", "1"), 1, 1000)
    elif kind == "corrupt":
        if args.get("where", "payload") not in ("payload", "crc"):
            raise ValueError("fault: corrupt where= must be payload or crc")
        args["where"] = args.get("where", "payload")
        args["bits"] = _int("bits", args.get("bits", "1"), 1, 8)
    elif kind == "accel_stuck" and "value" in args:
        args["value"] = _int("value", args["value"], ACCEL_MIN, ACCEL_MAX)
    elif kind == "accel_sat":
        args["sign"] = _int("sign", args.get("sign", "1"), -1, 1)
        if args["sign"] == 0:
            raise ValueError("fault: accel_sat sign= must be 1 or -1")
    elif kind == "accel_noise":
        try:
            args["sigma"] = float(args.get("sigma", "100"))
        except ValueError:
            raise ValueError("fault: accel_noise sigma= is not a number") from None
    elif kind == "enc_jump":
        args["counts"] = _int("counts", args.get("counts", "100000"))
    elif kind == "enc_wrap":
        args["offset"] = _int("offset", args.get("offset", str(2**31 - 1000)))
    elif kind == "amp_sat":
        args["limit"] = _int("limit", args.get("limit", "8000"), 0, 32767)
    elif kind == "cmd_corrupt":
        args["bits"] = _int("bits", args.get("bits", "1"), 1, 8)
    elif kind == "impostor":
        args["id"] = args.get("id", "command")
        if args["id"] not in ("command", "sync"):
            raise ValueError("fault: impostor id= must be command or sync")
    f.args = args
    f.rng = random.Random(f.seed)
    return f


def _flip(data, positions, rng, bits):
    b = bytearray(data)
    for bit in rng.sample([8 * p + i for p in positions for i in range(8)], bits):
        b[bit // 8] ^= 1 << (bit % 8)
    return bytes(b)


class FaultSet:
    """The active faults of one plant node and the frames they hold back."""

    def __init__(self):
        self.faults = []
        self.pending = []         # (release tick, order, fid, data) of delayed/reordered frames
        self.log = []             # (tick, kind, joint or None)
        self._order = 0
        self.now = 0              # the plant tick last served

    # ---- management ----
    def add(self, spec, now=None):
        f = spec if isinstance(spec, Fault) else parse(spec)
        if f.start is None:
            f.start = (self.now if now is None else now) + 1
        self.faults.append(f)
        return f

    def clear(self):
        self.faults = []

    def replace(self, specs, now=None):
        new = [parse(s) for s in specs]
        self.clear()
        for f in new:
            self.add(f, now)

    def __bool__(self):
        return bool(self.faults) or bool(self.pending)

    def _of(self, kinds):
        return [f for f in self.faults if f.kind in kinds]

    def _note(self, tick, kind, joint):
        self.log.append((tick, kind, joint))

    # ---- hooks called by PlantNode ----
    def silent(self, tick):
        for f in self._of(("silent",)):
            if f.hits(tick):
                self._note(tick, "silent", None)
                return True
        return False

    def sensor_values(self, tick, joint, encoder, accel):
        """Encoder count (unwrapped int) and accelerometer code of joint at tick, faulted."""
        for f in self._of(VALUE_KINDS):
            if f.kind == "enc_wrap":
                if f.active(tick) and (f.joints is None or joint in f.joints):
                    encoder += f.args["offset"]  # a counter property, not a random fault
                continue
            if f.kind == "accel_stuck" and not f.active(tick):
                f.held.pop(joint, None)
            if not f.hits(tick, joint):
                continue
            if f.kind == "accel_stuck":
                accel = f.held.setdefault(joint, f.args.get("value", accel))
            elif f.kind == "accel_sat":
                accel = ACCEL_MAX if f.args["sign"] > 0 else ACCEL_MIN
            elif f.kind == "accel_noise":
                accel = int(round(accel + f.rng.gauss(0.0, f.args["sigma"])))
                accel = max(ACCEL_MIN, min(ACCEL_MAX, accel))
            elif f.kind == "enc_jump":
                encoder += f.args["counts"]
            self._note(tick, f.kind, joint)
        return encoder, accel

    def sensor_frame(self, tick, joint, fid, data):
        """The frames to send now in place of SENSOR_J<joint>(tick): list of (fid, data)."""
        out = [(fid, data)]
        for f in self._of(("drop", "delay", "duplicate", "reorder", "corrupt")):
            if not out or not f.hits(tick, joint):
                continue
            self._note(tick, f.kind, joint)
            if f.kind == "drop":
                out = []
            elif f.kind == "delay":
                self._hold(tick + f.args["by"], out)
                out = []
            elif f.kind == "reorder":
                self._hold(tick + 1, out, after=True)
                out = []
            elif f.kind == "duplicate":
                out = out + out
            elif f.kind == "corrupt":
                pos = [0] if f.args["where"] == "crc" else list(range(1, len(data)))
                out = [(i, _flip(d, pos, f.rng, f.args["bits"])) for i, d in out]
        return out

    def _hold(self, release, frames, after=False):
        for fid, data in frames:
            self._order += 1
            self.pending.append((release, 1 if after else 0, self._order, fid, data))

    def released(self, tick, after):
        """Held frames due at tick: before (after=False) or after (True) this tick's frames."""
        due = sorted(p for p in self.pending if p[0] <= tick and p[1] == (1 if after else 0))
        self.pending = [p for p in self.pending if p not in due]
        return [(fid, data) for _r, _a, _o, fid, data in due]

    def command_in(self, tick, data):
        """The COMMAND payload as the drive receives it."""
        for f in self._of(("cmd_corrupt",)):
            if f.hits(tick):
                self._note(tick, "cmd_corrupt", None)
                data = _flip(data, list(range(len(data))), f.rng, f.args["bits"])
        return data

    def amplifier(self, tick, dacs):
        """DAC codes the amplifiers actually apply."""
        out = list(dacs)
        for f in self._of(("amp_sat", "amp_ignore")):
            for j in range(len(out)):
                if f.hits(tick, j):
                    self._note(tick, f.kind, j)
                    if f.kind == "amp_ignore":
                        out[j] = 0
                    else:
                        lim = f.args["limit"]
                        out[j] = max(-lim, min(lim, out[j]))
        return out

    def extra_frames(self, tick, sync_counter):
        """Frames the impostor sends at tick (after the plant's answer)."""
        out = []
        for f in self._of(("impostor",)):
            if not f.hits(tick):
                continue
            self._note(tick, "impostor", None)
            if f.args["id"] == "command":
                out.append(protocol.encode("COMMAND", {"Flags": 0, "Dac1": 4000, "Dac2": -4000},
                                           counter=sync_counter))
            else:
                out.append(protocol.encode("SYNC", {}, counter=(sync_counter + 1) % COUNTER_MOD))
        return out

    def counts(self):
        """Injected events per kind."""
        c = {}
        for _t, kind, _j in self.log:
            c[kind] = c.get(kind, 0) + 1
        return c
