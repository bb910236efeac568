"""flexarm.console.capture: capture (trace upload), plot and record (bus log) commands."""
import csv
import math
import time
from pathlib import Path

import can

from flexarm.tuning import live as tuning
from flexarm.console.session import ConsoleError, command
from flexarm_protocol.generated import TICK_HZ


def capture_record(s, c, label=None, length=None, timeout=120.0):
    """Upload the record of the move trace armed by `move`, or record `length` samples
    now (request trigger). Returns the run dict stored in the session."""
    st = c.trace_status()["state"]
    if s.armed_move_trace and st in ("armed", "triggered", "done"):
        info = s.armed_move_trace
        if st == "armed":
            raise ConsoleError("capture: the trace is armed but no move started it (move first)")
    else:
        n = min(c.get("node.joints"), 2)
        sigs = [("angle", j) for j in range(n)] + [("tip_acc", j) for j in range(n)]
        c.trace_arm(["request"], signals=sigs, length=length or tuning.TRACE_LEN, pretrigger=0,
                    decimation=1)
        c.trace_trigger()
        info = {"decimation": 1, "pre": 0}
    c.trace_wait_done(timeout=timeout)
    rec = c.trace_upload(timeout=timeout)
    s.armed_move_trace = False
    si = tuning.record_to_si(c, rec, info["decimation"], info["pre"])
    run = {"label": label or f"run {len(s.runs) + 1}", "t": si["t"], "signals": si["signals"],
           "units": si["units"], "decimation": info["decimation"]}
    s.runs.append(run)
    return run


def run_for_plot(run):
    from flexarm.experiments import plots
    ang = {k: plots.deg(v) for k, v in run["signals"].items() if k.startswith(("angle", "reference"))}
    acc = {k: v for k, v in run["signals"].items() if k.startswith("tip_acc")}
    return {"label": run["label"], "t": run["t"], "angles_deg": ang, "tip_acc": acc,
            "endpoint_deg": run.get("endpoint_deg", {})}


def write_csv(run, path):
    names = list(run["signals"])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s"] + [f"{n} ({run['units'][n]})" for n in names])
        for i, t in enumerate(run["t"]):
            w.writerow([f"{t:.4f}"] + [f"{run['signals'][n][i]:.9g}" for n in names])


def _capture_setup(p):
    p.add_argument("--label", help="name of the run in plots")
    p.add_argument("--csv", help="also write the run to this CSV file")
    p.add_argument("--length", type=int, default=None, help="samples when recording now (16..2048)")


@command("capture", "upload the trace of the last move (or record 2 s now) as a run", _capture_setup)
def cmd_capture(s, a):
    if a.length is not None and not 16 <= a.length <= tuning.TRACE_LEN:
        raise ConsoleError(f"capture: --length must be 16..{tuning.TRACE_LEN}")
    c = s.node()
    run = capture_record(s, c, a.label, a.length)
    if a.csv:
        write_csv(run, a.csv)
    peaks = {k: float(max(abs(x) for x in v)) for k, v in run["signals"].items() if k.startswith("tip_acc")}
    s.out(f"{run['label']}: {len(run['t'])} samples over {run['t'][-1] - run['t'][0]:.3f} s "
          f"(every {run['decimation']} ms); peak tip acceleration " +
          ", ".join(f"{k} {v:.3f} m/s^2" for k, v in peaks.items()))
    final = {k: math.degrees(float(v[-1])) for k, v in run["signals"].items() if k.startswith("angle")}
    return {"label": run["label"], "samples": len(run["t"]), "signals": list(run["signals"]),
            "final_angles_deg": final, "peak_tip_acc": peaks, "csv": a.csv}


def _plot_setup(p):
    p.add_argument("file", nargs="?", default="flexarm-runs.png", help="PNG file")
    p.add_argument("--spectrum", action="store_true", help="spectra of the tip accelerations instead")
    p.add_argument("--last", type=int, default=None, help="only the last N runs")


@command("plot", "plot the captured runs (angles and tip accelerations vs time) to a PNG",
         _plot_setup, needs_node=False)
def cmd_plot(s, a):
    import numpy as np

    from flexarm.tuning import ident
    from flexarm.experiments import plots
    runs = s.runs[-a.last:] if a.last else s.runs
    if not runs:
        raise ConsoleError("plot: no runs captured yet (move ...; wait; capture)")
    if a.spectrum:
        names, cols = [], []
        n = min(len(r["t"]) for r in runs)
        for r in runs:
            for k, v in r["signals"].items():
                if k.startswith("tip_acc"):
                    names.append(f"{r['label']}: {k}")
                    cols.append(np.asarray(v[:n]))
        if not cols:
            raise ConsoleError("plot: the runs have no tip accelerations")
        fs = TICK_HZ / runs[0]["decimation"]
        f, mag = ident.spectrum(np.column_stack(cols), fs)
        modes = s.identification["modes"] if s.identification else []
        path = plots.spectrum(f, mag, modes, a.file, names)
    else:
        path = plots.runs([run_for_plot(r) for r in runs], a.file, title="flexarm runs")
    s.out(f"wrote {path}")
    return {"file": path, "runs": len(runs)}


def _record_setup(p):
    p.add_argument("file", help="log file: .log (candump -L) or .blf; or `stop`")
    p.add_argument("--seconds", type=float, default=None,
                   help="record this long, then return (default: until `record stop`)")


def _open_writer(path):
    suffix = Path(path).suffix.lower()
    if suffix == ".log":
        return can.CanutilsLogWriter(path, channel="can0")
    if suffix == ".blf":
        return can.BLFWriter(path)
    raise ConsoleError("record: file must end in .log (candump -L) or .blf")


@command("record", "log every bus frame to a candump -L (.log) or BLF (.blf) file", _record_setup)
def cmd_record(s, a):
    active = getattr(s, "recording", None)
    if a.file == "stop":
        if not active:
            raise ConsoleError("record: not recording")
        return _stop(s)
    if active:
        raise ConsoleError(f"record: already recording to {active['file']} (record stop)")
    if a.seconds is not None and not 0 < a.seconds <= 3600:
        raise ConsoleError("record: --seconds must be in (0, 3600]")
    if s.bus_factory is None:
        raise ConsoleError("record: no bus to listen on")
    writer = _open_writer(a.file)
    bus = s.bus_factory()
    counter = {"frames": 0}

    def count(_msg):
        counter["frames"] += 1
    notifier = can.Notifier(bus, [writer, count], timeout=0.05)
    s.recording = {"file": a.file, "bus": bus, "notifier": notifier, "writer": writer,
                   "counter": counter, "start": time.monotonic()}
    if a.seconds is None:
        s.out(f"recording to {a.file} (record stop ends it)")
        return {"file": a.file, "recording": True}
    time.sleep(a.seconds)
    return _stop(s)


def _stop(s):
    r = s.recording
    r["notifier"].stop()          # also stops (flushes and closes) the writer
    r["bus"].shutdown()
    s.recording = None
    secs = time.monotonic() - r["start"]
    n = r["counter"]["frames"]
    s.out(f"recorded {n} frames in {secs:.2f} s to {r['file']} "
          f"({n / secs if secs > 0 else math.nan:.0f} frames/s)")
    return {"file": r["file"], "frames": n, "seconds": secs}
