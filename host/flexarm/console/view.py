"""flexarm.console.view: the console's live view (`monitor`) and banner.

monitor reads the node through short request-triggered trace records (decimated):
each refresh uploads two records of DEPTH samples x 4 channels (8 * DEPTH TRACE_DATA
frames) plus about 40 request/answer frames. At the default 2 refreshes/s and DEPTH 16
(the trace's shortest record) that is about 340 frames/s of 135 bits (worst-case
stuffing), about 4.6 % of a 1 Mbit/s bus, beside the cyclic set's < 50 %; the load is
computed and shown.
Two alternating records (angles + tip accelerations, commands + references) cover
joint angles, commands and tip accelerations; the heartbeat gives state and faults;
diag.* counters the fault and bus statistics; the node's CAN_STATUS frame (every 1 s,
no request needed) the CAN controller's error counters and state.
"""
import math
import time

from flexarm.tuning import live as tuning
from flexarm.console.commands import can_controller
from flexarm.console.session import ConsoleError, command

DEPTH = 16
FRAME_BITS = 55 + 10 * 8          # worst-case stuffed 8-byte standard frame (DESIGN.md)
FAULT_COUNTERS = ("diag.e2e_lost_some", "diag.e2e_wrong", "diag.bad_crc", "diag.deadline_miss",
                  "diag.overruns", "diag.tx_dropped")


def sample(c, sigs, decimation):
    c.trace_arm(["request"], signals=sigs, length=DEPTH, pretrigger=0, decimation=decimation)
    c.trace_trigger()
    c.trace_wait_done(timeout=5.0)
    rec = c.trace_upload(timeout=10.0)
    si = tuning.record_to_si(c, rec, decimation, 0)
    return {k: float(v[-1]) for k, v in si["signals"].items()}


def snapshot(c, n, decimation=5):
    """One refresh: newest angles, tip accelerations, commands, references; status; counters.
    Returns (values, frames used)."""
    vals = {}
    a = [("angle", j) for j in range(n)] + [("tip_acc", j) for j in range(n)]
    b = [("command", j) for j in range(n)] + [("reference", j) for j in range(n)]
    vals.update(sample(c, a[:4], decimation))
    vals.update(sample(c, b[:4], decimation))
    st = c.status()
    counters = {k.split(".", 1)[1]: c.get(k) for k in FAULT_COUNTERS}
    frames = 2 * 4 * DEPTH + 2 * 14 + 2 * len(FAULT_COUNTERS)
    return {"values": vals, "status": st, "counters": counters, "can": can_controller(c)}, frames


def render(snap, n, bus_load):
    from rich.console import Group     # rich only for the live view (CLI start-up time)
    from rich.table import Table
    t = Table(title=f"flexarm node  state {snap['status']['state']}  tick {snap['status']['tick']}")
    t.add_column("joint")
    for col in ("angle deg", "reference deg", "command", "tip acc m/s^2", "mode", "moving"):
        t.add_column(col, justify="right")
    v = snap["values"]
    for j in range(n):
        def g(k, scale=1.0, fmt="{:.3f}"):
            x = v.get(f"{k}.j{j + 1}")
            return "-" if x is None else fmt.format(x * scale)
        t.add_row(str(j), g("angle", 180 / math.pi), g("reference", 180 / math.pi), g("command"),
                  g("tip_acc"), str(snap["status"]["modes"][j]), str(snap["status"]["moving"][j]))
    f = Table(title="faults and counters")
    f.add_column("faults")
    for k in snap["counters"]:
        f.add_column(k, justify="right")
    f.add_column("monitor bus load", justify="right")
    f.add_row(", ".join(snap["status"]["faults"]) or "none",
              *[str(x) for x in snap["counters"].values()], f"{100 * bus_load:.2f} %")
    can = snap.get("can")
    b = Table(title="CAN controller (CAN_STATUS, every 1 s)")
    for col in ("state", "tec", "rec", "last error", "bus-off", "recoveries", "rx overruns"):
        b.add_column(col, justify="right")
    if can is None:
        b.add_row("no CAN_STATUS yet", *["-"] * 6)
    else:
        b.add_row(can["state"], str(can["tec"]), str(can["rec"]), can["last_error"],
                  str(can["bus_off_count"]), str(can["bus_off_recoveries"]), str(can["rx_overruns"]))
    return Group(t, f, b)


def _monitor_setup(p):
    p.add_argument("--seconds", type=float, default=None, help="stop after this long (default: Ctrl-C)")
    p.add_argument("--rate", type=float, default=2.0, help="refreshes per second (0.5..4)")
    p.add_argument("--count", type=int, default=None, help="stop after this many refreshes (default: Ctrl-C)")


@command("monitor", "live view: joint angles, commands, tip accelerations, state, fault counters",
         _monitor_setup)
def cmd_monitor(s, a):
    if not 0.5 <= a.rate <= 4:
        raise ConsoleError("monitor: --rate must be 0.5..4 per second (bus budget)")
    if a.count is not None and a.count < 1:
        raise ConsoleError("monitor: --count must be at least 1")
    c = s.node()
    n = min(c.get("node.joints"), 2)
    end = None if a.seconds is None else time.monotonic() + a.seconds
    refreshes, snap, load = 0, None, 0.0
    start = time.monotonic()
    saved = [(k, c.get(k)) for k in tuning._trace_names()]
    from rich.live import Live
    try:
        with Live(console=getattr(s, "rich_console", None), refresh_per_second=a.rate,
                  transient=False) as live:
            while (end is None or time.monotonic() < end) and (a.count is None or refreshes < a.count):
                t0 = time.monotonic()
                snap, frames = snapshot(c, n)
                refreshes += 1
                load = frames * FRAME_BITS * a.rate / 1e6
                live.update(render(snap, n, load))
                time.sleep(max(0.0, 1.0 / a.rate - (time.monotonic() - t0)))
    except KeyboardInterrupt:
        pass
    finally:
        tuning._restore(c, saved)
    return {"refreshes": refreshes, "seconds": time.monotonic() - start,
            "bus_load_fraction": load, "last": snap}
