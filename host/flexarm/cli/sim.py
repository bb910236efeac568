"""`flexarm sim`: software in the loop, the C core stepped against the plant in-process.

Same scenario options as `flexarm hil` (flexarm.experiments.scenario); the metrics are
flexarm.experiments.metrics.run_metrics of the trace; `--trace` writes the trace CSV
(flexarm.experiments.tracefile). Bad input, or a controller configuration the firmware refuses,
exits 2 with one line.
"""
import sys

from flexarm.experiments import metrics, scenario
from flexarm import sil
from flexarm_protocol.cli import print_json
from flexarm_protocol.generated import TICK_HZ
from flexarm.experiments.tracefile import write_trace_csv

HELP = "run a scenario in-process (SIL): C controller core against the emulated arm"


def add_scenario_arguments(p):
    """The scenario options, shared with `flexarm hil`."""
    p.add_argument("--plant", required=True, help=f"arm: {' | '.join(scenario.PLANTS)}")
    p.add_argument("--controller", required=True, help=f"controller: {' | '.join(scenario.CONTROLLERS)}")
    p.add_argument("--move", default=None, metavar="DEG[,DEG]",
                   help="slew per joint in degrees (two_link starts at theta2 = -forearm slew, ending extended); "
                        "required except for nbs_link, whose target is plant.target_*")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated seconds (default one_link 4, two_link 5, nbs_link 8)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override plant.NAME (sim_plant config) or ctl.NAME (parameter table); repeatable")
    p.add_argument("--trace", metavar="CSV", help="write the per-tick trace (header: name [unit])")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def add_arguments(p):
    add_scenario_arguments(p)


def scenario_from_args(args):
    return scenario.make_scenario(args.plant, args.controller, args.move, args.duration,
                                  scenario.parse_sets(args.set))


def report(sc, trace, m, args, extra=None):
    out = {"scenario": sc.describe(), "metrics": m, "ticks": len(trace)}
    if args.trace:
        out["trace"] = args.trace
    out.update(extra or {})
    if args.json:
        print_json(out)
    else:
        move = f"move {','.join(f'{v:g}' for v in sc.move_deg)} deg" if sc.move_deg else "to the plant's target"
        print(f"{sc.plant} / {sc.controller} / {move}, {sc.duration_s:g} s")
        for k, v in m.items():
            print(f"  {k:24s} {'-' if v is None else (f'{v:.6g}' if isinstance(v, float) else v)}")
        if args.trace:
            print(f"  trace: {args.trace}")


def run(args):
    sc = scenario_from_args(args)
    tty = sys.stderr.isatty() and not args.json
    progress = (lambda k, n: sys.stderr.write(f"\r  sim {k / TICK_HZ:.1f}/{n / TICK_HZ:.1f} s")) if tty else None
    trace = sil.run(sc, progress)
    if tty:
        sys.stderr.write("\r" + " " * 30 + "\r")
    if args.trace:
        write_trace_csv(args.trace, trace)
    report(sc, trace, metrics.run_metrics(trace), args)
    return 0
