#!/usr/bin/env python3
"""Worst-case CAN bus load of the cyclic frames declared in protocol/flexarm.dbc.

A classical standard (11-bit) frame with n data bytes takes at most 55 + 10 n bits on
the wire with worst-case bit stuffing (44 + 8n frame bits, stuffed, plus interframe
space). A frame with cycle time T ms adds (55 + 10 n) / T bits per ms.

Sets: `joints` sensor frames SENSOR_J1.. (of the n joints), the other cyclic frames
(SYNC, COMMAND, HEARTBEAT), optional frames (FxOptional) only when asked: tachometer/strain
with --aux, the modal state SENSOR_MODAL_M1.. of --modal N modes (node.modal_enable,
inv.n_modes), the NBS link's end-point tracker SENSOR_TRACKER with --tracker (the NBS
set: --joints 2 --tracker) at its DBC cycle or every --tracker-period-ms N (the NBS scenario
sends it every ctl.period_ticks: at Delta t = 1 ms every tick), and a sustained trace upload
of --trace-frames-per-tick F TRACE_DATA frames per 1 ms tick (a streamed record of C channels
sampled every D ticks needs C / D: `flexarm hil` streams 4 channels every tick). Prints a
table and the load at --bitrate; --json prints one object.

--capture LOG measures instead: the load of a recorded run (candump -L, e.g. `flexarm hil
... --capture LOG`), every frame counted with worst-case stuffing, over the run's ticks (the
SYNC frames in it, one per 1 ms tick: a lockstep run's wall time says nothing), per frame.
"""
import argparse
import json
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
DBC = ROOT / "protocol" / "flexarm.dbc"


def frame_bits(length):
    """Worst-case bits of a standard frame with `length` data bytes."""
    return 55 + 10 * length


def cyclic_set(db, joints=2, aux=False, modal=0, tracker=False, tracker_period_ms=None):
    """The cyclic messages of a node serving `joints` joints (and `modal` modal-state
    frames, the tracker frame: every tracker_period_ms, default its DBC cycle), as
    (message, cycle_ms)."""
    out = []
    for m in db.messages:
        cycle = m.cycle_time or 0
        if cycle <= 0:
            continue
        per_joint = re.search(r"_J(\d)$", m.name)
        if per_joint and int(per_joint.group(1)) > joints:
            continue
        if m.name == "SENSOR_TRACKER":
            if tracker:
                out.append((m, tracker_period_ms or cycle))
            continue
        per_mode = re.search(r"^SENSOR_MODAL_M(\d)$", m.name)
        if per_mode:
            if int(per_mode.group(1)) <= modal:
                out.append((m, cycle))
            continue
        optional = m.dbc is not None and "FxOptional" in m.dbc.attributes and \
            int(m.dbc.attributes["FxOptional"].value) == 1
        if optional and not aux:
            continue
        out.append((m, cycle))
    return out


def bus_load(db, joints=2, aux=False, bitrate=1_000_000, modal=0, tracker=False, tracker_period_ms=None,
             trace_frames_per_tick=0.0):
    """Fraction of `bitrate` used by the cyclic set (and a sustained trace upload of
    trace_frames_per_tick TRACE_DATA frames per 1 ms tick), and the per-frame rows."""
    rows = []
    bits_per_s = 0.0
    sets = [(m, cycle, 1000.0 / cycle) for m, cycle in cyclic_set(db, joints, aux, modal, tracker, tracker_period_ms)]
    if trace_frames_per_tick:
        m = db.get_message_by_name("TRACE_DATA")
        sets.append((m, 1.0 / trace_frames_per_tick, 1000.0 * trace_frames_per_tick))
    for m, cycle, rate in sets:
        b = frame_bits(m.length)
        bits_per_s += b * rate
        rows.append({"name": m.name, "id": m.frame_id, "length": m.length, "cycle_ms": cycle,
                     "bits": b, "bits_per_s": b * rate})
    return bits_per_s / bitrate, rows


def measured_load(db, log, bitrate=1_000_000, tick_s=0.001):
    """The load of a recorded run (candump -L lines "(time) iface ID#DATA"): every frame's
    worst-case bits over the run's ticks = the SYNC frames in the log (one per tick, frame
    id of SYNC in the DBC). Returns (fraction of bitrate, ticks, per-id rows)."""
    sync = db.get_message_by_name("SYNC").frame_id
    names = {m.frame_id: m.name for m in db.messages}
    counts, bits = {}, {}
    for line in pathlib.Path(log).read_text().splitlines():
        parts = line.split()
        if len(parts) < 3 or "#" not in parts[2]:
            continue
        fid, data = parts[2].split("#", 1)
        fid = int(fid, 16)
        counts[fid] = counts.get(fid, 0) + 1
        bits[fid] = bits.get(fid, 0) + frame_bits(len(data) // 2)
    ticks = counts.get(sync, 0)
    if ticks == 0:
        raise ValueError(f"{log}: no SYNC frame (id 0x{sync:03X}): not a capture of a running node")
    seconds = ticks * tick_s
    rows = [{"name": names.get(fid, f"0x{fid:03X}"), "id": fid, "frames": counts[fid],
             "per_tick": counts[fid] / ticks, "bits_per_s": bits[fid] / seconds} for fid in sorted(counts)]
    return sum(bits.values()) / seconds / bitrate, ticks, rows


def main(argv=None):
    import cantools
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--joints", type=int, default=2)
    ap.add_argument("--aux", action="store_true", help="include the optional tachometer/strain frames")
    ap.add_argument("--modal", type=int, default=0, metavar="N",
                    help="include the modal-state frames of N modes (0..4)")
    ap.add_argument("--tracker", action="store_true",
                    help="include the NBS link's end-point tracker frame (SENSOR_TRACKER)")
    ap.add_argument("--tracker-period-ms", type=int, default=None, metavar="N",
                    help="the tracker frame every N ms instead of its DBC cycle (with --tracker)")
    ap.add_argument("--trace-frames-per-tick", type=float, default=0.0, metavar="F",
                    help="add a sustained trace upload of F TRACE_DATA frames per 1 ms tick")
    ap.add_argument("--capture", metavar="LOG", help="measure the load of a recorded run (candump -L) instead")
    ap.add_argument("--bitrate", type=int, default=1_000_000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    db = cantools.database.load_file(str(DBC))
    if not 0 <= args.modal <= 4:
        ap.error(f"--modal {args.modal}: must be 0..4 (SENSOR_MODAL_M1..M4)")
    if args.tracker_period_ms is not None and (not args.tracker or args.tracker_period_ms < 1):
        ap.error(f"--tracker-period-ms {args.tracker_period_ms}: needs --tracker and N >= 1")
    if args.trace_frames_per_tick < 0:
        ap.error(f"--trace-frames-per-tick {args.trace_frames_per_tick}: must be >= 0")
    if args.capture:
        try:
            load, ticks, rows = measured_load(db, args.capture, args.bitrate)
        except (OSError, ValueError) as exc:
            print(f"busload: error: {exc}", file=sys.stderr)
            return 2
        if args.json:
            print(json.dumps({"capture": args.capture, "ticks": ticks, "bitrate": args.bitrate,
                              "load": load, "frames": rows}, sort_keys=True))
            return 0
        for r in rows:
            print(f"{r['name']:<16} 0x{r['id']:03X} {r['frames']:>8} frames {r['per_tick']:>7.3f}/tick "
                  f"{r['bits_per_s']:>9.0f} bit/s")
        print(f"measured bus load of {args.capture} over {ticks} ticks: {100 * load:.1f} % of {args.bitrate} bit/s")
        return 0
    load, rows = bus_load(db, args.joints, args.aux, args.bitrate, args.modal, args.tracker,
                          args.tracker_period_ms, args.trace_frames_per_tick)
    if args.json:
        print(json.dumps({"joints": args.joints, "aux": args.aux, "modal": args.modal,
                          "tracker": args.tracker, "tracker_period_ms": args.tracker_period_ms,
                          "trace_frames_per_tick": args.trace_frames_per_tick, "bitrate": args.bitrate,
                          "load": load, "frames": rows}, sort_keys=True))
        return 0
    for r in rows:
        print(f"{r['name']:<16} 0x{r['id']:03X} {r['length']} B {r['cycle_ms']:>5g} ms "
              f"{r['bits']:>4} bit {r['bits_per_s']:>9.0f} bit/s")
    tracker = ""
    if args.tracker:
        tracker = f" + tracker every {args.tracker_period_ms} ms" if args.tracker_period_ms else " + tracker"
    print(f"bus load, {args.joints} joints{' + aux' if args.aux else ''}"
          f"{f' + {args.modal} modal' if args.modal else ''}{tracker}"
          f"{f' + trace {args.trace_frames_per_tick:g} frames/tick' if args.trace_frames_per_tick else ''}: "
          f"{100 * load:.1f} % of {args.bitrate} bit/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
