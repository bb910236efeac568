"""A scenario over vcan: the firmware binary and the plant node in lockstep (inside the HIL env).

    python -m flexarm.hil_scenario --plant two_link --controller pd --move 45,90 \
        --duration 5 [--set plant.K=V|ctl.K=V ...] [--trace CSV] --result JSON

The scenario definition comes from ``flexarm.scenarios`` when that module exists (the
scenarios shared with ``flexarm sim``; contract below). Until it does, the scenario is
run directly with the node's own controller modes: every joint in mode CONTROLLER,
``ctl.*`` overrides set by name over CAN, ``plant.*`` overrides given to the plant
node, one move per joint to its target over the move time (``--move-time``).

Contract of ``flexarm.scenarios.hil_plan(plant, controller, move_deg, duration_s, sets)``:
an object with ``plant_config`` (list of KEY=VALUE for ``flexarm-plant run --config``),
``configure(client)`` and ``start(client)`` (over flexarm.client), ``ticks`` (run
length) and ``metrics(trace_csv_path) -> dict``.

The trace is the plant's true-state trace (row k = state at t_k, one row per tick).
"""
import argparse
import csv
import importlib.util
import json
import math
import sys
import tempfile
import time
from pathlib import Path

from .hil_errors import EXIT_SETUP_FAILED, HilSetupError
from .hil_node import LiveNode

JOINT_COLUMNS = {"one_link": ("theta",), "two_link": ("theta1", "theta2")}
SETTLE_BAND_DEG = 1.0


def parse_move(text):
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--move {text!r}: expected DEG[,DEG]") from None


def split_sets(items):
    plant, ctl = [], {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE")
        if key.startswith("plant."):
            plant.append(f"{key[len('plant.'):]}={value}")
        elif key.startswith("ctl.") or "." in key:
            ctl[key] = value
        else:
            raise ValueError(f"--set {item!r}: KEY must start with plant. or ctl.")
    return plant, ctl


def _number(value):
    try:
        return int(value)
    except ValueError:
        try:
            return float(value)
        except ValueError:
            return value


class DirectPlan:
    """The node's own controller modes, one move per joint (used without flexarm.scenarios)."""

    def __init__(self, plant, controller, move_deg, duration_s, sets, move_time_s):
        self.plant = plant
        self.controller = controller
        self.targets_deg = move_deg
        joints = len(JOINT_COLUMNS[plant])
        if len(move_deg) != joints:
            raise ValueError(f"--move: {plant} has {joints} joint(s), got {len(move_deg)} angle(s)")
        self.plant_config, self.ctl_sets = split_sets(sets)
        self.move_time_s = move_time_s
        self.ticks = int(round(duration_s * 1000))
        if self.ticks <= 0:
            raise ValueError("--duration must be > 0")

    def configure(self, client):
        for name, value in self.ctl_sets.items():
            client.set(name, _number(value))
        for joint in range(len(self.targets_deg)):
            client.mode(joint, self.controller)

    def start(self, client):
        for joint, deg in enumerate(self.targets_deg):
            client.move(joint, math.radians(deg), duration_s=self.move_time_s)

    def metrics(self, trace_csv):
        with open(trace_csv, newline="") as fh:
            rows = list(csv.DictReader(fh))
        if not rows:
            raise HilSetupError("plant trace is empty")
        out = {"final_error_deg": [], "settling_time_s": []}
        for column, target in zip(JOINT_COLUMNS[self.plant], self.targets_deg):
            angles = [math.degrees(float(r[column])) for r in rows]
            times = [float(r["t"]) for r in rows]
            out["final_error_deg"].append(round(angles[-1] - target, 6))
            settled = None
            for t, a in zip(reversed(times), reversed(angles)):
                if abs(a - target) > SETTLE_BAND_DEG:
                    break
                settled = t
            out["settling_time_s"].append(settled)
        return out


def make_plan(args):
    if importlib.util.find_spec("flexarm.scenarios") is not None:
        from . import scenarios
        if hasattr(scenarios, "hil_plan"):
            return scenarios.hil_plan(args.plant, args.controller, parse_move(args.move), args.duration, args.set)
    return DirectPlan(args.plant, args.controller, parse_move(args.move), args.duration, args.set,
                      args.move_time)


def run_scenario(args, progress=None):
    plan = make_plan(args)
    trace = Path(args.trace) if args.trace else Path(tempfile.mkdtemp(prefix="hil-trace-")) / "trace.csv"
    from contextlib import nullcontext

    from .client import Client
    from .hil_capture import BusCapture
    t0 = time.monotonic()
    capture = BusCapture(args.channel, args.capture) if args.capture else nullcontext()
    with capture, LiveNode(args.plant, args.channel, plant_config=plan.plant_config, plant_trace=trace,
                           progress=progress) as node:
        with Client(channel=args.channel, timeout=30.0) as client:
            plan.configure(client)
            start_tick = client.status(fresh=True)["tick"]
            plan.start(client)
            t_run = time.monotonic()
            last_tick = start_tick
            while last_tick < start_tick + plan.ticks:
                for name, proc in node.procs.items():
                    if proc.poll() is not None:
                        raise HilSetupError(f"{name} exited with {proc.returncode} during the scenario")
                st = client.status(fresh=True, timeout=60.0)
                last_tick = st["tick"]
                if progress:
                    progress(f"hil: tick {last_tick - start_tick}/{plan.ticks}")
            wall = time.monotonic() - t_run
            final = client.status(fresh=True, timeout=60.0)
    metrics = plan.metrics(trace)
    simulated = (last_tick - start_tick) / 1000.0
    return {"plant": args.plant, "controller": args.controller, "move_deg": parse_move(args.move),
            "duration_s": args.duration, "metrics": metrics, "trace": str(trace) if args.trace else None,
            "capture": args.capture, "capture_frames": capture.frames if args.capture else None,
            "node_state": final["state"], "faults": final["faults"],
            "sim_s_per_wall_s": round(simulated / wall, 4) if wall > 0 else None,
            "bringup_s": node.bringup_s, "total_wall_s": round(time.monotonic() - t0, 2),
            "plan": type(plan).__name__}


def add_scenario_arguments(p):
    p.add_argument("--plant", choices=tuple(JOINT_COLUMNS), help="plant model")
    p.add_argument("--controller", help="controller (a node mode: pd, pd_ff, feedback, shaped, composite, ...)")
    p.add_argument("--move", metavar="DEG[,DEG]", help="target joint angles in degrees")
    p.add_argument("--duration", type=float, default=5.0, metavar="S", help="simulated run length (default 5 s)")
    p.add_argument("--move-time", type=float, default=1.0, metavar="S",
                   help="move duration handed to the node (default 1 s; DirectPlan only)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override plant.NAME (plant node config) or ctl.NAME (node parameter)")
    p.add_argument("--trace", metavar="CSV", help="write the plant's per-tick true-state trace here")
    p.add_argument("--capture", metavar="LOG",
                   help="record every bus frame of the run here (candump -L format, via python-can)")


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m flexarm.hil_scenario", description=__doc__.splitlines()[0])
    add_scenario_arguments(p)
    p.add_argument("--channel", default="vcan0")
    p.add_argument("--result", required=True, help="write the result JSON here")
    p.add_argument("-q", "--quiet", action="store_true")
    args = p.parse_args(argv)
    say = None if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    try:
        result = run_scenario(args, say)
    except HilSetupError as exc:
        Path(args.result).write_text(json.dumps({"error": str(exc)}))
        print(f"flexarm hil: error: {exc}", file=sys.stderr)
        return EXIT_SETUP_FAILED
    except Exception as exc:  # noqa: BLE001 - the reason must reach the host as one line
        Path(args.result).write_text(json.dumps({"error": f"{type(exc).__name__}: {exc}"}))
        print(f"flexarm hil: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    Path(args.result).write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
