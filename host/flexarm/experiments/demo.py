"""`make demo`: the two-link 45/90 deg move of Hillsley-Yurkovich 5.2 with the three controllers.

Feedback only (the paper's gains), shaping only (two-impulse 1.07 Hz/0.11 * 2.33 Hz/0.065)
and composite, then shaping only and composite with the shaper scheduled on the elbow angle
(ctl.shaper_schedule=auto, the hysched runs of flexarm.experiments.papers; not in the paper),
each run as a scenario (flexarm.experiments.scenario). Prints the metrics table
(flexarm.experiments.metrics) next to the paper's figures and writes two PNGs (flexarm.experiments.plots): the
forearm endpoint angle over time (like Fig. 10) and the joint angles.

--mode hil (the default of `make demo`): one HIL environment (flexarm.hil.env: native vcan0, or
the QEMU VM with Debian's stock kernel) in which each run is the firmware binary
(flexarm-fw) and the plant node (flexarm-plant run) in lockstep over SocketCAN
(flexarm.hil.scenario with the plan of flexarm.hil.plan), the three at once, each on a
vcan bus of its own (run_on_buses; fewer buses: the runs take turns); metrics and plots
from the plant's true-state traces. If no HIL path can be set up, the reason is printed and the
demo runs SIL, saying so. --mode sil: in-process (flexarm.sil.run, the node library).

Run: python -m flexarm.experiments.demo [--mode hil|sil] [--outdir DIR] [--duration S] [--json]
"""
import argparse
import subprocess
import sys
import threading
import time
from pathlib import Path

from flexarm.experiments import papers as experiments, metrics
from flexarm import sil
from flexarm_protocol.cli import print_json
from flexarm.experiments.tracefile import write_trace_csv
from flexarm import REPO_ROOT

DEFAULT_OUT = REPO_ROOT / "build" / "demo"
# The paper's three runs, then the scheduled-shaper runs of hysched under the demo's short labels.
SCHEDULED = {"hy52_shaped_scheduled": "shaped_sched", "hy52_composite_scheduled": "composite_sched"}
DEMO_RUNS = [*experiments.EXPERIMENTS["hy52"],
             *[(SCHEDULED[run[0]], *run[1:]) for run in experiments.EXPERIMENTS["hysched"] if run[0] in SCHEDULED]]
RUNS = tuple(run[0] for run in DEMO_RUNS)
PAPER = {**experiments.PAPER["hy52"], **{short: "not in the paper" for short in SCHEDULED.values()}}
# HIL runs at once (each a bus): more plant nodes starting together in the 2-vCPU TCG guest
# take minutes to import numpy/scipy; the others wait for a bus.
MAX_AT_ONCE = 3
# Scheduled runs dashed, in the colour of the fixed-shaper run they stand beside.
STYLES = {"feedback": {"color": "C0"}, "shaped": {"color": "C1"}, "composite": {"color": "C2"},
          "shaped_sched": {"color": "C1", "ls": "--"}, "composite_sched": {"color": "C2", "ls": "--"}}


def run_demo(outdir, duration=3.0, progress=None):
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    traces, table = {}, {}
    for label, plant, ctrl, move, _, sets in DEMO_RUNS:
        sc = experiments.make((label, plant, ctrl, move, duration, sets))
        t0 = time.monotonic()
        tr = sil.run(sc)
        wall = time.monotonic() - t0
        traces[label] = tr
        table[label] = dict(metrics.run_metrics(tr), sim_s_per_wall_s=round(sc.duration_s / wall, 2))
        write_trace_csv(outdir / f"hy52_{label}.csv", tr)
        if progress:
            progress(label, table[label])
    from flexarm.experiments import plots  # matplotlib: not in the HIL environment's process (start-up under TCG)
    endpoint_png = plots.plot_endpoint(traces, outdir / "hy52_endpoint.png", styles=STYLES)
    joints_png = plots.plot_joints(traces, outdir / "hy52_joints.png", styles=STYLES)
    return table, {"endpoint_png": str(endpoint_png), "joints_png": str(joints_png),
                   "traces": [str(outdir / f"hy52_{k}.csv") for k in traces]}


def _say(message):
    print(message, file=sys.stderr, flush=True)


def run_on_buses(jobs, buses, say=_say, poll_s=0.2, quiet=False):
    """Run jobs [(label, argv)] as processes, at most one per bus at a time: each argv
    gets "--channel BUS" appended. Each stderr line is passed on prefixed by the job's
    label, and (unless quiet) each start. Returns {label: (exit status, bus)}; on an
    error or interrupt, terminates what still runs."""
    pending, free, running, done = list(jobs), list(buses), {}, {}

    def relay(label, stream):
        for line in stream:
            say(f"{label}: {line.rstrip()}")

    try:
        while pending or running:
            while pending and free:
                (label, argv), bus = pending.pop(0), free.pop(0)
                proc = subprocess.Popen([*argv, "--channel", bus], stdin=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE, text=True)
                reader = threading.Thread(target=relay, args=(label, proc.stderr), daemon=True)
                reader.start()
                running[label] = (proc, reader, bus)
                if not quiet:
                    say(f"{label}: started on {bus}")
            time.sleep(poll_s)
            for label, (proc, reader, bus) in list(running.items()):
                if proc.poll() is not None:
                    reader.join()
                    del running[label]
                    free.append(bus)
                    done[label] = (proc.returncode, bus)
    finally:
        for proc, _reader, _bus in running.values():
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return done


def _inside_hil(outdir, duration, quiet=False):
    """Inside the HIL environment: the runs at once, over vcan0 and a vcan bus of their own
    each (flexarm.hil.native.extra_channel; lockstep pairs mostly wait on each other, so
    three runs on two cores take less than two after one); results to
    outdir/hil_results.json. Exit status 0, or 1 when a run failed (its reason on stderr)."""
    import json
    from flexarm.hil import native as hil_native, scenario as hil_scenario
    from flexarm.hil.env import CAN_CHANNEL
    outdir = Path(outdir)
    jobs, result_files = [], {}
    for label, plant, ctrl, move, _, sets in DEMO_RUNS:
        result_files[label] = outdir / f"hy52_{label}_result.json"
        result_files[label].unlink(missing_ok=True)
        jobs.append((label, hil_scenario.command(sys.executable, plant, ctrl, move, result_files[label],
                                                 duration=duration, sets=[f"{k}={v}" for k, v in sets.items()],
                                                 trace=outdir / f"hy52_{label}_hil.csv", quiet=quiet)))
    extra = []
    for k in range(1, min(len(jobs), MAX_AT_ONCE)):
        vcan, why = hil_native.bring_up(hil_native.extra_channel(CAN_CHANNEL, k))
        if vcan is None:
            _say(f"demo: {len(extra) + 1} bus(es) only ({why}): the other runs wait for one")
            break
        extra.append(vcan)
    try:
        done = run_on_buses(jobs, [CAN_CHANNEL] + [v.channel for v in extra], quiet=quiet)
    finally:
        for vcan in extra:
            hil_native.tear_down(vcan)
    failed = [label for label, _argv in jobs if done.get(label, (1, None))[0] != 0]
    if failed:
        _say(f"demo: HIL run(s) failed: {', '.join(failed)}")
        return 1
    results = {label: json.loads(path.read_text()) if path.exists() else {} for label, path in result_files.items()}
    (outdir / "hil_results.json").write_text(json.dumps(results))
    return 0


def run_demo_hil(outdir, duration=3.0, progress=None):
    """The three runs in one HIL environment; (table, files, hil_path)."""
    import json
    from flexarm.hil import env as hil, plan as scenarios
    outdir = Path(outdir).resolve()
    outdir.mkdir(parents=True, exist_ok=True)
    res_path = outdir / "hil_results.json"
    if res_path.exists():
        res_path.unlink()
    say = progress or (lambda m: None)
    cmd = [sys.executable, "-m", "flexarm.experiments.demo", "--inside-hil", "--outdir", str(outdir), "--duration", str(duration),
           *([] if progress else ["--quiet"])]     # --json: errors only
    run = hil.run(cmd, cwd=str(REPO_ROOT), progress=say,
                  timeout_s=max(900.0, 400.0 * duration))
    status = getattr(run, "status", getattr(run, "returncode", 1))
    if status != 0 or not res_path.exists():
        from flexarm.hil.errors import HilSetupError
        raise HilSetupError(f"the HIL runs failed (status {status}); see the messages above")
    results = json.loads(res_path.read_text())
    traces, table = {}, {}
    for label, plant, ctrl, move, _, sets in DEMO_RUNS:
        sc = experiments.make((label, plant, ctrl, move, duration, sets))
        tr = scenarios.read_scenario_trace(outdir / f"hy52_{label}_hil.csv", sc)
        traces[label] = tr
        table[label] = dict(metrics.run_metrics(tr), sim_s_per_wall_s=results[label].get("sim_s_per_wall_s"))
    from flexarm.experiments import plots
    files = {"endpoint_png": str(plots.plot_endpoint(traces, outdir / "hy52_endpoint.png", styles=STYLES)),
             "joints_png": str(plots.plot_joints(traces, outdir / "hy52_joints.png", styles=STYLES)),
             "traces": [str(outdir / f"hy52_{k}_hil.csv") for k in traces]}
    return table, files, getattr(run, "path", None) or results[RUNS[0]].get("hil_path", "hil")


def _fmt(v, unit=""):
    return "     -" if v is None else f"{v:6.2f}{unit}"


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m flexarm.experiments.demo", description=__doc__.splitlines()[0])
    p.add_argument("--outdir", type=Path, default=DEFAULT_OUT, help=f"output directory (default {DEFAULT_OUT})")
    p.add_argument("--duration", type=float, default=3.0, help="seconds per run (default 3)")
    p.add_argument("--mode", choices=("hil", "sil"), default="hil",
                   help="hil: firmware binary + plant node on vcan0 (default); sil: in-process")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--inside-hil", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.inside_hil:
        return _inside_hil(a.outdir, a.duration, a.quiet)
    head = ("flexarm demo: two-link arm, upper arm 45 deg + forearm 90 deg, ending extended "
            "(Hillsley-Yurkovich 5.2)")
    mode, why = a.mode, None
    if mode == "hil":
        from flexarm.hil.errors import HilSetupError, HilTimeout
        if not a.json:
            print(head + ", HIL: flexarm-fw and flexarm-plant in lockstep on vcan0 (first run: kernel fetch, VM boot)")
        say = None if a.json else (lambda m: print(f"  {m}", file=sys.stderr, flush=True))
        try:
            table, files, path = run_demo_hil(a.outdir, a.duration, say)
            mode = f"hil ({path})"
        except (HilSetupError, HilTimeout, OSError) as exc:
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            print(f"flexarm demo: HIL environment not available: {why}", file=sys.stderr)
            print("flexarm demo: running the same scenarios in SIL instead", file=sys.stderr)
            mode = "sil (HIL unavailable)"
    if not mode.startswith("hil"):
        if not a.json and a.mode == "sil":
            print(head + ", SIL: the firmware node library in lockstep with the emulated arm")
        say = None if a.json else (lambda label, m: print(f"  ran {label:15s} ({m['sim_s_per_wall_s']} x real time)"))
        table, files = run_demo(a.outdir, a.duration, say)
    if a.json:
        print_json({"mode": mode, "hil_unavailable": why, "metrics": table, "paper": PAPER, **files})
        return 0
    print(f"\n  ({mode})")
    print(f"\n  {'controller':15s} {'settling':>10s} {'undershoot':>11s} {'overshoot':>10s} {'residual pp':>12s}"
          f" {'final err':>10s}   paper")
    for label in RUNS:
        m = table[label]
        paper = PAPER.get(label, {})
        ps = paper if isinstance(paper, str) else ", ".join(f"{k.split('_')[0]} {v}" for k, v in paper.items())
        print(f"  {label:15s} {_fmt(m['settling_time_s'], ' s'):>10s} {_fmt(m['undershoot_deg'], ' deg'):>11s}"
              f" {_fmt(m['overshoot_deg'], ' deg'):>10s} {_fmt(m['residual_pp_deg'], ' deg'):>12s}"
              f" {_fmt(m['final_error_deg'], ' deg'):>10s}   {ps}")
    print("\n  *_sched: the shaper scheduled on the elbow angle (the arm's own modes at 45, 90, 135, 180 deg;"
          " docs/shapers.md)")
    print("  settling: endpoint within +-1 deg of the target from then on; undershoot: deepest swing "
          "back short of the target after first arriving; residual: peak-to-peak over the last second")
    print(f"\nplots:  {files['endpoint_png']}\n        {files['joints_png']}")
    print("traces: " + " ".join(files["traces"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
