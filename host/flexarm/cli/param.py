"""`flexarm param list|get|describe|set|save|load|defaults|diff|dump|restore`: the node's
parameters by name over CAN (flexarm.client), the console's parameter commands.

--json: get/set print {name: value}; describe {name: {unit, min, max, default, value}};
save/load {"record": n}; diff/dump/restore the console command's result. A value the
node refuses (or a read-only name) prints {"error", "status", "status_name"}, exit 1;
bad input (unknown name, out of range, malformed dump) is one line, exit 2, nothing sent.
"""
from flexarm_protocol import params
from flexarm_protocol import codec as protocol
from flexarm_protocol.cli import print_json
from flexarm.cli.oneshot import run_commands
from flexarm_protocol.cli import UsageError
from flexarm.client.connect import add_connection_arguments

HELP = "list, get, set, save, load, reset, diff, dump or restore the node's parameters over CAN"
ACTIONS = ["list", "get", "describe", "set", "save", "load", "defaults", "diff", "dump", "restore"]


def add_arguments(parser):
    parser.add_argument("action", choices=ACTIONS)
    parser.add_argument("items", nargs="*", metavar="NAME[=VALUE]",
                        help="get/describe/diff: names (ctl.kp = every joint) or globs; set: NAME=VALUE "
                             "or NAME VALUE (SI units, enum by name); list: name prefixes; dump/restore: FILE")
    parser.add_argument("--saved", action="store_true", help="get: the saved value")
    add_connection_arguments(parser, default_channel="vcan0")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _list(args):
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


def _read_only_refusal(args):
    """set of a read-only name: refused as the node would (status read-only), nothing sent."""
    for item in args.items:
        name = item.split("=", 1)[0].strip()
        try:
            targets = params.expand(name)
        except ValueError:
            continue
        for n in targets:
            if params.lookup(n).ro or params.lookup(n).live:
                st = protocol.STATUS["read-only"]
                msg = f"set {n}: {protocol.STATUS_NAMES[st]} (status {st})"
                if args.json:
                    print_json({"error": msg, "status": st, "status_name": protocol.STATUS_NAMES[st]})
                else:
                    import sys
                    sys.stderr.write(f"flexarm param: {msg}\n")
                return 1
    return None


def run(args):
    if not 1 <= args.node_id <= 15:
        raise UsageError("--node-id must be 1..15")
    if args.action == "list":
        return _list(args)
    if args.action in ("get", "describe", "set") and not args.items:
        raise UsageError(f"{args.action}: give at least one parameter name")
    if args.action == "set":
        rc = _read_only_refusal(args)
        if rc is not None:
            return rc
    tokens = ["get" if args.action == "describe" else args.action] + list(args.items)
    if args.action == "describe":
        tokens.append("--describe")
    if args.saved:
        tokens.append("--saved")

    def combine(results):
        r = results[-1]
        if args.action in ("get", "set", "describe"):
            return r["values"]
        return r
    return run_commands(args, [tokens], combine=combine)
