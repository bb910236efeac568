"""`make demo`: the two-link 45/90 deg move of Hillsley-Yurkovich 5.2 with the three controllers.

Feedback only (the paper's gains), shaping only (two-impulse 1.07 Hz/0.11 * 2.33 Hz/0.065)
and composite, each run as a scenario (flexarm.scenario) in lockstep: the firmware's C
controller core against the emulated arm (flexarm.silrun, SIL). Prints the metrics table
(flexarm.metrics) next to the paper's figures and writes two PNGs (flexarm.plots): the
forearm endpoint angle over time (like Fig. 10) and the joint angles.

NOTE: this runs SIL in-process. The HIL path (`flexarm hil`, firmware binary and plant
node on vcan0) takes over once the node runs the ctl.h controller (see README).

Run: python -m flexarm.demo [--outdir DIR] [--duration S] [--json]
"""
import argparse
import sys
import time
from pathlib import Path

from . import experiments, metrics, plots, silrun
from .cliutil import print_json
from .tracefile import write_trace_csv

DEFAULT_OUT = Path(__file__).resolve().parents[2] / "build" / "demo"
RUNS = ("feedback", "shaped", "composite")
PAPER = experiments.PAPER["hy52"]


def run_demo(outdir, duration=3.0, progress=None):
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    traces, table = {}, {}
    for label, plant, ctrl, move, _, sets in experiments.EXPERIMENTS["hy52"]:
        sc = experiments.make((label, plant, ctrl, move, duration, sets))
        t0 = time.monotonic()
        tr = silrun.run(sc)
        wall = time.monotonic() - t0
        traces[label] = tr
        table[label] = dict(metrics.run_metrics(tr), sim_s_per_wall_s=round(sc.duration_s / wall, 2))
        write_trace_csv(outdir / f"hy52_{label}.csv", tr)
        if progress:
            progress(label, table[label])
    endpoint_png = plots.plot_endpoint(traces, outdir / "hy52_endpoint.png")
    joints_png = plots.plot_joints(traces, outdir / "hy52_joints.png")
    return table, {"endpoint_png": str(endpoint_png), "joints_png": str(joints_png),
                   "traces": [str(outdir / f"hy52_{k}.csv") for k in traces]}


def _fmt(v, unit=""):
    return "     -" if v is None else f"{v:6.2f}{unit}"


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m flexarm.demo", description=__doc__.splitlines()[0])
    p.add_argument("--outdir", type=Path, default=DEFAULT_OUT, help=f"output directory (default {DEFAULT_OUT})")
    p.add_argument("--duration", type=float, default=3.0, help="seconds per run (default 3)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args(argv)
    if not a.json:
        print("flexarm demo: two-link arm, upper arm 45 deg + forearm 90 deg, ending extended "
              "(Hillsley-Yurkovich 5.2), SIL: C controller core in lockstep with the emulated arm")
    say = None if a.json else (lambda label, m: print(f"  ran {label:9s} ({m['sim_s_per_wall_s']} x real time)"))
    table, files = run_demo(a.outdir, a.duration, say)
    if a.json:
        print_json({"mode": "sil", "metrics": table, "paper": PAPER, **files})
        return 0
    print(f"\n  {'controller':10s} {'settling':>10s} {'undershoot':>11s} {'overshoot':>10s} {'residual pp':>12s}"
          f" {'final err':>10s}   paper")
    for label in RUNS:
        m = table[label]
        paper = PAPER.get(label, {})
        ps = ", ".join(f"{k.split('_')[0]} {v}" for k, v in paper.items())
        print(f"  {label:10s} {_fmt(m['settling_time_s'], ' s'):>10s} {_fmt(m['undershoot_deg'], ' deg'):>11s}"
              f" {_fmt(m['overshoot_deg'], ' deg'):>10s} {_fmt(m['residual_pp_deg'], ' deg'):>12s}"
              f" {_fmt(m['final_error_deg'], ' deg'):>10s}   {ps}")
    print("\n  settling: endpoint within +-1 deg of the target from then on; undershoot: deepest swing "
          "back short of the target after first arriving; residual: peak-to-peak over the last second")
    print(f"\nplots:  {files['endpoint_png']}\n        {files['joints_png']}")
    print(f"traces: {a.outdir}/hy52_*.csv")
    return 0


if __name__ == "__main__":
    sys.exit(main())
