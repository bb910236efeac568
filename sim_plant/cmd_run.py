"""`flexarm-plant run`: the emulated arm as CAN nodes (sensors answer SYNC, amplifiers
take COMMAND), until SIGINT/SIGTERM, --ticks or --idle-timeout."""
import signal

import sim_plant
from flexarm.cliutil import print_json
from flexarm.errors import UsageError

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
    p.add_argument("--json", action="store_true", help="print the run statistics as one JSON object")


def open_bus(interface, channel):
    import can
    try:
        return can.Bus(interface=interface, channel=channel)
    except (OSError, can.CanError, ValueError) as exc:
        raise UsageError(f"cannot open CAN channel {channel} ({interface}): {exc}") from None


def run(args):
    from .node import PlantNode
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
    try:
        node = PlantNode(plant, bus, lockstep=args.lockstep, aux=args.aux)
        stats = node.run(max_ticks=args.ticks, idle_timeout=args.idle_timeout, stop=lambda: bool(stopping))
        if args.trace:
            node.write_trace(args.trace)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        bus.shutdown()
    if args.json:
        print_json({"model": args.model, "channel": args.channel, "lockstep": args.lockstep,
                    "ticks": plant.tick, **stats})
    return 0
