"""`flexarm autotune`: auto-tune the shaper scheduled on the elbow angle on a node: identify the
modes at a list of elbow angles, write and save the mode table (shaper.schedule.*), verify with
a shaped move before and after (the console's `shaper tune`; flexarm.tuning.schedule)."""
from flexarm.cli.oneshot import run_commands
from flexarm.client.connect import add_connection_arguments
from flexarm.console import tune as console_tune

HELP = "identify the modes at several elbow angles, write the shaper's mode table, verify before/after"


def add_arguments(parser):
    parser.add_argument("--elbows", default=",".join(f"{e:g}" for e in console_tune.DEFAULT_ELBOWS),
                        help="elbow angles (deg between the links, 180 = extended), ascending")
    parser.add_argument("--joint", default="1", help="joint to excite, 1 (shoulder) or 2 (elbow); default 1")
    parser.add_argument("--modes", type=int, default=2, help="modes per breakpoint (1..3, default 2)")
    parser.add_argument("--type", default="nimpulse", help="shaper type of the table (default nimpulse)")
    parser.add_argument("--impulses", type=int, default=2, help="impulses per mode of nimpulse (default 2)")
    parser.add_argument("--parts", type=int, default=3, help="shaper.schedule.parts (default 3)")
    parser.add_argument("--move", default=None, help=f"verify move, deg per joint, relative (default "
                                                     f"{console_tune.DEFAULT_MOVE})")
    parser.add_argument("--time", type=float, default=1.0, help="verify move duration (s)")
    parser.add_argument("--png", default="flexarm-autotune.png", help="before/after runs (PNG)")
    parser.add_argument("--no-save", action="store_true", help="write the table without saving it")
    add_connection_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args):
    tok = ["shaper", "tune", "--elbows", args.elbows, "--joint", str(args.joint), "--modes", str(args.modes),
           "--type", args.type, "--impulses", str(args.impulses), "--parts", str(args.parts),
           "--time", str(args.time), "--png", args.png]
    if args.move:
        tok += ["--move", args.move]
    if args.no_save:
        tok.append("--no-save")
    return run_commands(args, [tok])
