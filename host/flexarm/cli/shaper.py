"""`flexarm shaper`: the impulse sequence the firmware core designs (C core via flexarm.binding.core)."""
from flexarm.binding import core
from flexarm.design.shaper_input import parse_mode
from flexarm_protocol.cli import number, print_json
from flexarm_protocol.cli import UsageError
from flexarm_protocol.generated import TICK_S

HELP = "design an input shaper in the firmware core and print its impulses"


def add_arguments(p):
    p.add_argument("--mode", action="append", required=True, metavar="F:ZETA",
                   help="undamped natural frequency in Hz and damping ratio; repeat for several modes (convolved)")
    p.add_argument("--impulses", required=True, metavar="N",
                   help="impulses per mode: N-impulse 2 (ZV), 3 (ZVD), ...; mzv and ei use 3")
    p.add_argument("--type", default="nimpulse", choices=sorted(core.SHAPER_TYPES), help="shaper type (default nimpulse)")
    p.add_argument("--dt", default=repr(TICK_S), metavar="S", help=f"sample period in seconds (default {TICK_S:g}, the tick)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def parse_dt(text):
    dt = number(text, "--dt")
    if dt <= 0:
        raise UsageError(f"--dt must be positive, got {text!r}")
    fs = round(1.0 / dt)
    if fs < 1 or abs(fs * dt - 1.0) > 1e-9:
        raise UsageError(f"--dt must be 1/n s for an integer rate n in Hz, got {text!r}")
    return fs


def run(args):
    try:
        n = int(args.impulses)
    except ValueError:
        raise UsageError(f"--impulses must be an integer, got {args.impulses!r}") from None
    fs = parse_dt(args.dt)
    modes = [parse_mode(m, fs) for m in args.mode]
    try:
        seq = core.shaper_design(modes, n, args.type, fs)
    except core.ShaperError as exc:
        raise UsageError(f"shaper refused (code {exc.code}): {exc}") from None
    out = {
        "type": args.type, "impulses_per_mode": n, "dt_s": 1.0 / fs,
        "modes": [{"frequency_hz": f, "damping_ratio": z} for f, z in modes],
        **seq,
    }
    if args.json:
        print_json(out)
        return 0
    print(f"{args.type} shaper, {n} impulses per mode, dt = {1.0 / fs:g} s, "
          f"{len(seq['ticks'])} impulses, duration {seq['duration_s']:.3f} s, centroid lag {seq['centroid_s']:.4f} s")
    print(f"{'tick':>6} {'time_s':>9} {'amplitude':>12} {'amplitude_q30':>14}")
    for t, ts, a, aq in zip(seq["ticks"], seq["times_s"], seq["amplitudes"], seq["amplitudes_q30"]):
        print(f"{t:>6} {ts:>9.3f} {a:>12.9f} {aq:>14}")
    return 0
