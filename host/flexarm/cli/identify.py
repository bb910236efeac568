"""`flexarm identify --joint J`: excite joint J (1 = shoulder, 2 = elbow), identify the arm's modes (frequency,
damping ratio, uncertainties) from the tip accelerations; table or JSON, spectrum PNG."""
from flexarm.cli.oneshot import run_commands
from flexarm.client.connect import add_connection_arguments
from flexarm_protocol.cli import UsageError

HELP = "identify the modes (frequency, damping, uncertainty) from one short joint pulse"


def add_arguments(parser):
    parser.add_argument("--joint", type=int, default=1, help="joint to excite: 1 (shoulder, default) or 2 (elbow)")
    parser.add_argument("--amplitude", type=float, default=None, help="pulse amplitude (rad)")
    parser.add_argument("--duration", type=float, default=None, help="pulse duration (s, <= 5)")
    parser.add_argument("--png", default="flexarm-identify.png", help="spectrum with the identified peaks")
    parser.add_argument("--apply", action="store_true", help="then write the shaper parameters (shaper apply)")
    parser.add_argument("--impulses", type=int, default=2, help="with --apply: impulses per mode")
    add_connection_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def check_joint(joint):
    """Joints are numbered from 1 (the papers' numbering): refused before the bus is opened."""
    if joint < 1:
        raise UsageError(f"--joint {joint}: joints are numbered from 1 (1 = shoulder, 2 = elbow)")


def run(args):
    check_joint(args.joint)
    tok = ["identify", "--joint", str(args.joint), "--png", args.png]
    if args.amplitude is not None:
        tok += ["--amplitude", str(args.amplitude)]
    if args.duration is not None:
        tok += ["--duration", str(args.duration)]
    cmds = [tok]
    if args.apply:
        cmds.append(["shaper", "apply", "--impulses", str(args.impulses)])
    def combine(results):
        out = dict(results[0])
        if len(results) > 1:
            out["shaper"] = results[1]["values"]
        return out
    return run_commands(args, cmds, combine=combine)
