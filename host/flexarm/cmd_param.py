"""`flexarm param get|set|save|load|defaults|diff|dump|restore`: the node's parameters by name."""
from .cmd_oneshot import run_commands
from .node_connect import add_connection_arguments

HELP = "node parameters by name: get, set (RAM), save, load, defaults, diff, dump, restore"


def add_arguments(parser):
    parser.add_argument("action", choices=["get", "set", "save", "load", "defaults", "diff", "dump", "restore"])
    parser.add_argument("items", nargs="*",
                        help="get/diff: names or patterns; set: NAME VALUE ... or NAME=VALUE; dump/restore: FILE")
    parser.add_argument("--saved", action="store_true", help="get: the saved value")
    add_connection_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args):
    tokens = [args.action] + list(args.items)
    if args.saved:
        tokens.append("--saved")
    return run_commands(args, [tokens])
