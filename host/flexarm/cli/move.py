"""`flexarm move A0 [A1 ...] [--time S] [--wait]`: move the joints to absolute targets (deg)."""
from flexarm.cli.oneshot import run_commands
from flexarm.client.connect import add_connection_arguments

HELP = "move joints to absolute targets (deg; --rad), optionally wait until they are at rest"


def add_arguments(parser):
    parser.add_argument("targets", nargs="+", help="target of joint 1, 2, ... ('-' keeps a joint)")
    parser.add_argument("--time", type=float, default=None, help="duration (s)")
    parser.add_argument("--rad", action="store_true", help="targets in rad")
    parser.add_argument("--relative", action="store_true", help="relative to the present angles")
    parser.add_argument("--wait", action="store_true", help="return when no joint moves")
    add_connection_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args):
    tok = ["move", *args.targets, "--no-trace"]
    if args.time is not None:
        tok += ["--time", str(args.time)]
    if args.rad:
        tok.append("--rad")
    if args.relative:
        tok.append("--relative")
    cmds = [tok] + ([["wait"]] if args.wait else [])
    return run_commands(args, cmds, result_key="results" if args.wait else None)
