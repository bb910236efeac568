"""`flexarm param`: the node's parameters by name over CAN (flexarm.client)."""
from .cliutil import print_json
from .errors import UsageError

HELP = "list, get, set, save, load or reset the firmware node's parameters over CAN"


def add_arguments(p):
    p.add_argument("action", choices=["list", "get", "set", "describe", "save", "load", "defaults"])
    p.add_argument("items", nargs="*", metavar="NAME[=VALUE]",
                   help="parameter names (a per-joint base name such as ctl.kp means every joint); "
                        "set takes NAME=VALUE (SI units, enum by name); list takes a name prefix")
    p.add_argument("--channel", default="vcan0", help="CAN channel (default vcan0)")
    p.add_argument("--interface", default="socketcan", help="python-can interface (default socketcan)")
    p.add_argument("--node-id", type=int, default=1, help="firmware node id 1..15 (default 1)")
    p.add_argument("--timeout", type=float, default=1.0, help="seconds to wait for each answer")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _names(items):
    from . import params
    out = []
    for item in items:
        out += params.expand(item)
    if not out:
        raise UsageError("give at least one parameter name")
    return out


def run(args):
    from . import params
    from .client import Client, NodeAbsent, NodeError
    if not 1 <= args.node_id <= 15:
        raise UsageError("--node-id must be 1..15")
    if args.action == "list":
        rows = [p for p in params.PARAMS if not args.items or any(p.name.startswith(i) for i in args.items)]
        if args.json:
            print_json({"parameters": [{"name": p.name, "id": p.id, "type": p.type, "unit": p.unit,
                                        "min": p.min, "max": p.max, "default": p.default,
                                        "read_only": p.ro, "choices": list(p.choices), "help": p.help}
                                       for p in rows]})
        else:
            for p in rows:
                rng = "|".join(p.choices) if p.choices else f"[{p.min}, {p.max}]"
                print(f"{p.name:<28} {p.default!s:>12} {p.unit:<14} {rng:<24} {p.help}")
        return 0
    result = {}
    try:
        with Client(channel=args.channel, interface=args.interface, node_id=args.node_id,
                    timeout=args.timeout) as c:
            c.discover()
            if args.action == "get":
                result = {n: c.get(n) for n in _names(args.items)}
            elif args.action == "describe":
                result = {n: c.describe(n) for n in _names(args.items)}
            elif args.action == "set":
                pairs = []
                for item in args.items:
                    if "=" not in item:
                        raise UsageError(f"set {item!r}: expected NAME=VALUE")
                    k, v = item.split("=", 1)
                    pairs += [(n, v) for n in params.expand(k.strip())]
                if not pairs:
                    raise UsageError("set: give NAME=VALUE")
                for n, v in pairs:
                    p = params.lookup(n)
                    value = v if p.type in ("enum", "bool") else float(v)
                    result[n] = c.set(n, value)
            elif args.action == "save":
                result = {"record": c.save()}
            elif args.action == "load":
                result = {"record": c.load()}
            else:
                c.defaults()
                result = {"defaults": True}
    except NodeAbsent as exc:
        raise UsageError(str(exc)) from None
    except NodeError as exc:
        if args.json:
            print_json({"error": str(exc), "status": exc.status, "status_name": exc.status_name})
        else:
            import sys
            sys.stderr.write(f"flexarm param: {exc}\n")
        return 1
    if args.json:
        print_json(result)
    else:
        for k, v in result.items():
            print(f"{k} = {v}")
    return 0
