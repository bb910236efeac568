"""`flexarm capture`: record the node's trace (optionally around a move) to CSV/PNG."""
from flexarm.cli.oneshot import run_commands
from flexarm.client.connect import add_connection_arguments

HELP = "capture joint angles and tip accelerations through the trace buffer (CSV, PNG)"


def add_arguments(parser):
    parser.add_argument("--move", metavar="DEG[,DEG]", help="start this move (absolute, deg) and capture it")
    parser.add_argument("--time", type=float, default=None, help="move duration (s)")
    parser.add_argument("--length", type=int, default=None, help="samples when not moving (16..2048)")
    parser.add_argument("--csv", help="write the samples here")
    parser.add_argument("--png", help="plot them here")
    add_connection_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args):
    cmds = []
    if args.move:
        mv = ["move", *args.move.split(",")]
        if args.time is not None:
            mv += ["--time", str(args.time)]
        cmds += [mv, ["wait"]]
    cap = ["capture"] + (["--csv", args.csv] if args.csv else []) + \
          (["--length", str(args.length)] if args.length is not None else [])
    cmds.append(cap)
    if args.png:
        cmds.append(["plot", args.png])
    return run_commands(args, cmds, result_key="results" if len(cmds) > 1 else None)
