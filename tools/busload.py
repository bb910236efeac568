#!/usr/bin/env python3
"""Worst-case CAN bus load of the cyclic frames declared in protocol/flexarm.dbc.

A classical standard (11-bit) frame with n data bytes takes at most 55 + 10 n bits on
the wire with worst-case bit stuffing (44 + 8n frame bits, stuffed, plus interframe
space). A frame with cycle time T ms adds (55 + 10 n) / T bits per ms.

Sets: `joints` sensor frames SENSOR_J1.. (of the n joints), the other cyclic frames
(SYNC, COMMAND, HEARTBEAT), optional frames (FxOptional) only when asked: tachometer/strain
with --aux, the modal state SENSOR_MODAL_M1.. of --modal N modes (node.modal_enable,
inv.n_modes), the NBS link's end-point tracker SENSOR_TRACKER with --tracker (the NBS
set: --joints 2 --tracker). Prints a table and the load at --bitrate; --json prints one
object.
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


def cyclic_set(db, joints=2, aux=False, modal=0, tracker=False):
    """The cyclic messages of a node serving `joints` joints (and `modal` modal-state
    frames, the tracker frame), as (message, cycle_ms)."""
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
                out.append((m, cycle))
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


def bus_load(db, joints=2, aux=False, bitrate=1_000_000, modal=0, tracker=False):
    """Fraction of `bitrate` used by the cyclic set, and the per-frame rows."""
    rows = []
    bits_per_s = 0.0
    for m, cycle in cyclic_set(db, joints, aux, modal, tracker):
        b = frame_bits(m.length)
        rate = 1000.0 / cycle
        bits_per_s += b * rate
        rows.append({"name": m.name, "id": m.frame_id, "length": m.length, "cycle_ms": cycle,
                     "bits": b, "bits_per_s": b * rate})
    return bits_per_s / bitrate, rows


def main(argv=None):
    import cantools
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--joints", type=int, default=2)
    ap.add_argument("--aux", action="store_true", help="include the optional tachometer/strain frames")
    ap.add_argument("--modal", type=int, default=0, metavar="N",
                    help="include the modal-state frames of N modes (0..4)")
    ap.add_argument("--tracker", action="store_true",
                    help="include the NBS link's end-point tracker frame (SENSOR_TRACKER)")
    ap.add_argument("--bitrate", type=int, default=1_000_000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    db = cantools.database.load_file(str(DBC))
    if not 0 <= args.modal <= 4:
        ap.error(f"--modal {args.modal}: must be 0..4 (SENSOR_MODAL_M1..M4)")
    load, rows = bus_load(db, args.joints, args.aux, args.bitrate, args.modal, args.tracker)
    if args.json:
        print(json.dumps({"joints": args.joints, "aux": args.aux, "modal": args.modal,
                          "tracker": args.tracker, "bitrate": args.bitrate,
                          "load": load, "frames": rows}, sort_keys=True))
        return 0
    for r in rows:
        print(f"{r['name']:<16} 0x{r['id']:03X} {r['length']} B {r['cycle_ms']:>4} ms "
              f"{r['bits']:>4} bit {r['bits_per_s']:>9.0f} bit/s")
    print(f"bus load, {args.joints} joints{' + aux' if args.aux else ''}"
          f"{f' + {args.modal} modal' if args.modal else ''}"
          f"{' + tracker' if args.tracker else ''}: "
          f"{100 * load:.1f} % of {args.bitrate} bit/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
