"""A scenario over vcan: the firmware binary and the plant node in lockstep (inside the HIL env).

    python -m flexarm.hil.scenario --plant two_link --controller pd --move 45,90 \
        --duration 5 [--set plant.K=V|ctl.K=V ...] [--trace CSV] --result JSON

The scenario is flexarm.hil.plan.hil_plan (flexarm.experiments.scenario.make_scenario, exactly as
`flexarm sim` builds it): the node's parameters by name over CAN, the controller modes,
then a synchronised start of every joint's move at a future node tick T (MOVE_AT_REQ).
The trace (``--trace``) is the one `flexarm sim` writes (flexarm.experiments.tracefile, header
"name [unit]"), row 0 = node tick T - move_tick, built from the plant node's log and the
node's reference trace: given the same plant and configuration it equals the SIL trace
bit for bit (tests/hil/test_scenario_over_vcan.py).
"""
import argparse
import json
import sys
import tempfile
import time
import traceback
from pathlib import Path

from flexarm.hil.errors import EXIT_SETUP_FAILED, HilSetupError
from flexarm_protocol.cli import UsageError
from flexarm.hil.node import LiveNode
from flexarm.experiments.tracefile import write_trace_csv
from flexarm_protocol.generated import TICK_HZ

JOINT_COLUMNS = {"one_link": ("theta",), "two_link": ("theta1", "theta2"), "nbs_link": ("theta1", "theta2")}


def make_plan(args):
    """The scenario's plan; --move and --set are read by flexarm.experiments.scenario."""
    from flexarm.hil import plan as scenarios
    return scenarios.hil_plan(args.plant, args.controller, args.move, args.duration, args.set)


def run_scenario(args, progress=None):
    plan = make_plan(args)
    work = Path(tempfile.mkdtemp(prefix="hil-scenario-"))
    plant_log = work / "plant_log.csv"
    from contextlib import nullcontext

    from flexarm.client.node import Client
    from flexarm.hil.capture import BusCapture
    t0 = time.monotonic()
    capture = BusCapture(args.channel, args.capture) if args.capture else nullcontext()
    with capture, LiveNode(args.plant, args.channel, plant_config=plan.plant_config, plant_trace=plant_log,
                           progress=progress) as node:
        with Client(channel=args.channel, timeout=30.0) as client:
            faults = client.status(fresh=True, timeout=60.0)["faults"]
            if faults:   # a latched fault holds the safe state: every mode request would be busy
                raise HilSetupError(f"the node reports faults before the scenario's configuration: {faults}")
            plan.configure(client)
            start_tick = plan.start(client)          # synchronised start at this node tick
            first = start_tick - plan.sc.move_tick   # row 0 of the scenario trace
            end = first + plan.ticks
            t_run = time.monotonic()
            last_tick = client.status(fresh=True, timeout=60.0)["tick"]
            run_from = last_tick
            while last_tick < end:
                node.check()                         # HilSetupError if an end exited
                last_tick = client.status(fresh=True, timeout=60.0)["tick"]
                plan.drain(client)
                if progress:
                    progress(f"hil: tick {min(plan.ticks, max(0, last_tick - first))}/{plan.ticks}")   # the last heartbeat may be past the end
            wall = time.monotonic() - t_run
            reference = plan.reference(client)
            final = client.status(fresh=True, timeout=60.0)
    trace = plan.trace(plant_log, start_tick, reference)
    if args.trace:
        write_trace_csv(args.trace, trace)
    metrics = plan.metrics(trace)
    simulated = (last_tick - run_from) / TICK_HZ
    return {"plant": args.plant, "controller": args.controller, "move_deg": list(plan.sc.move_deg),
            "duration_s": plan.sc.duration_s, "metrics": metrics, "trace": str(args.trace) if args.trace else None,
            "capture": args.capture, "capture_frames": capture.frames if args.capture else None,
            "node_state": final["state"], "faults": final["faults"], "start_tick": start_tick,
            "sim_s_per_wall_s": round(simulated / wall, 4) if wall > 0 and simulated > 0 else None,
            "bringup_s": node.bringup_s, "total_wall_s": round(time.monotonic() - t0, 2),
            "plan": type(plan).__name__}


def add_scenario_arguments(p):
    p.add_argument("--plant", choices=tuple(JOINT_COLUMNS), help="plant model")
    p.add_argument("--controller", help="controller (a node mode: pd, pd_ff, feedback, shaped, composite, ...)")
    p.add_argument("--move", metavar="DEG[,DEG]",
                   help="target joint angles in degrees (not for nbs_link: its target is plant.target_*)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated run length (default as flexarm sim: one_link 4 s, two_link 5 s, nbs_link 8 s)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override plant.NAME (plant node config) or ctl.NAME (node parameter)")
    p.add_argument("--trace", metavar="CSV",
                   help="write the per-tick trace here (flexarm.experiments.tracefile: header name [unit], as flexarm sim)")
    p.add_argument("--capture", metavar="LOG",
                   help="record every bus frame of the run here (candump -L format, via python-can)")


def command(python, plant, controller, move, result, duration=None, sets=(), trace=None,
            capture=None, quiet=False):
    """The argv that runs one scenario with this module (main's options): python, the
    scenario (move as given to --move, sets as KEY=VALUE strings), the result JSON path,
    and optionally the trace CSV and bus capture paths; quiet: no progress lines."""
    argv = [python, "-m", "flexarm.hil.scenario", *(["-q"] if quiet else []), "--plant", plant,
            "--controller", controller, *(["--move", move] if move is not None else []), "--result", str(result)]
    if duration is not None:
        argv += ["--duration", str(duration)]
    for item in sets:
        argv += ["--set", item]
    if trace is not None:
        argv += ["--trace", str(trace)]
    if capture is not None:
        argv += ["--capture", str(capture)]
    return argv


def build_parser():
    """main's options: the scenario's (add_scenario_arguments), --channel, --result, -q."""
    p = argparse.ArgumentParser(prog="python -m flexarm.hil.scenario", description=__doc__.splitlines()[0])
    add_scenario_arguments(p)
    p.add_argument("--channel", default="vcan0")
    p.add_argument("--result", required=True, help="write the result JSON here")
    p.add_argument("-q", "--quiet", action="store_true")
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    say = None if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    try:
        result = run_scenario(args, say)
    except HilSetupError as exc:
        Path(args.result).write_text(json.dumps({"error": str(exc)}))
        print(f"flexarm hil: error: {exc}", file=sys.stderr)
        return EXIT_SETUP_FAILED
    except UsageError as exc:
        Path(args.result).write_text(json.dumps({"error": str(exc)}))
        print(f"flexarm hil: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - an internal error: where it broke must reach the host
        # the traceback on stderr (relayed from the VM like all of its stderr) and in the result
        tb = traceback.format_exc()
        Path(args.result).write_text(json.dumps({"error": f"{type(exc).__name__}: {exc}", "traceback": tb}))
        sys.stderr.write(tb)
        print(f"flexarm hil: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    Path(args.result).write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
