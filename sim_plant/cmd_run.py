"""`flexarm-plant run`: the emulated arm as CAN nodes (sensors answer SYNC, amplifiers
take COMMAND), until SIGINT/SIGTERM, --ticks or --idle-timeout."""
import signal

import sim_plant
from flexarm_protocol.cli import print_json
from flexarm_protocol.cli import UsageError

HELP = "run the emulated arm as CAN sensor and amplifier nodes (answers SYNC, applies COMMAND)"


def add_arguments(p):
    p.add_argument("--model", required=True, choices=sim_plant.MODELS, help="plant model")
    p.add_argument("--channel", required=True, help="CAN channel (vcan0, can0; any name on 'virtual')")
    p.add_argument("--interface", default="socketcan", help="python-can interface (socketcan, virtual)")
    p.add_argument("--lockstep", action="store_true",
                   help="one physics tick per SYNC, every SYNC answered (deterministic runs)")
    p.add_argument("--config", action="append", default=[], metavar="KEY=VALUE",
                   help="plant configuration (see flexarm-plant modes --help / sim_plant.parameters)")
    p.add_argument("--aux", action="store_true", help="also send SENSOR_AUX (tachometer, strain)")
    p.add_argument("--trace", metavar="CSV", help="write the true-state trace here on exit")
    p.add_argument("--ticks", type=int, default=0, help="stop after this many SYNCs (0 = no limit)")
    p.add_argument("--idle-timeout", type=float, default=0.0, metavar="S",
                   help="stop when no SYNC came for S seconds after the first (0 = never)")
    p.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help="inject a fault (repeatable), e.g. drop:joint=1,start=100,ticks=5 or "
                        "corrupt:where=crc,rate=0.01 (grammar: sim_plant/faults.py, docs/faults.md)")
    p.add_argument("--fault-control", metavar="PATH",
                   help="file of fault SPECs, one per line ('#' comments), re-read whenever it "
                        "changes while running: the active faults become exactly its lines")
    p.add_argument("--json", action="store_true", help="print the run statistics as one JSON object")


def open_bus(interface, channel):
    import can
    try:
        return can.Bus(interface=interface, channel=channel)
    except (OSError, can.CanError, ValueError) as exc:
        raise UsageError(f"cannot open CAN channel {channel} ({interface}): {exc}") from None


class FaultControl:
    """--fault-control: re-read the file when its mtime or size changes (checked at most
    every 20 ms); a malformed line is reported on stderr and the previous set stays."""

    def __init__(self, node, path):
        self.node, self.path, self.seen, self.next_check = node, path, None, 0.0

    def poll(self):
        import os
        import sys
        import time
        now = time.monotonic()
        if now < self.next_check:
            return
        self.next_check = now + 0.02
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            return
        key = (st.st_mtime_ns, st.st_size)
        if key == self.seen:
            return
        self.seen = key
        with open(self.path) as fh:
            lines = [ln.split("#", 1)[0].strip() for ln in fh]
        try:
            self.node.faults.replace([ln for ln in lines if ln], now=self.node.plant.tick)
        except ValueError as exc:
            sys.stderr.write(f"flexarm-plant: {self.path}: {exc}\n")


def run(args):
    from .faults import parse
    from .node import PlantNode
    for spec in args.fault:
        try:
            parse(spec)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    if args.ticks < 0:
        raise UsageError("--ticks must be >= 0")
    plant = sim_plant.make_plant(args.model, **sim_plant.parse_config(args.config))
    bus = open_bus(args.interface, args.channel)
    import sys
    sys.stderr.write(f"flexarm-plant: {args.model} ready on {args.channel}"
                     f"{' (lockstep)' if args.lockstep else ''}\n")
    sys.stderr.flush()
    stopping = []
    old = {s: signal.signal(s, lambda *_: stopping.append(1)) for s in (signal.SIGINT, signal.SIGTERM)}
    second = []
    try:
        node = PlantNode(plant, bus, lockstep=args.lockstep, aux=args.aux, faults=args.fault)
        if any(f.startswith("impostor") for f in args.fault) or args.fault_control:
            second.append(open_bus(args.interface, args.channel))  # the impostor's own node
            node.second_bus = second[0]
        control = FaultControl(node, args.fault_control) if args.fault_control else None

        def stop():
            if control is not None:
                control.poll()
            return bool(stopping)
        stats = node.run(max_ticks=args.ticks, idle_timeout=args.idle_timeout, stop=stop)
        stats["faults_injected"] = node.faults.counts()
        if args.trace:
            node.write_trace(args.trace)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        bus.shutdown()
        for b in second:
            b.shutdown()
    if args.json:
        print_json({"model": args.model, "channel": args.channel, "lockstep": args.lockstep,
                    "ticks": plant.tick, **stats})
    return 0
