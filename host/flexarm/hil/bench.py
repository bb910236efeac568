"""`make bench` part of the HIL environment: boot time and CAN round-trip latency.

On the host: boots the VM BOOTS times (medians, since the machine is shared), the last
boot runs the in-environment part (and so does the native path where this kernel has
vcan; where it has not, the reason is printed), which measures a round trip
on vcan0 (frame out on one socket, echoed from a second socket, back on the first):
with python-can (interface socketcan) and with raw AF_CAN sockets, median of N; then
the lockstep speed of the firmware binary with the two_link plant node.
Prints one line per figure, or one JSON object with --json.
"""
import argparse
import json
import os
import socket
import statistics
import struct
import sys
import tempfile
import time
from pathlib import Path

from flexarm.hil import env as hil, kernel as hil_kernel
from flexarm_protocol.generated import TICK_HZ

CAN_FRAME = struct.Struct("=IB3x8s")   # struct can_frame: id, dlc, pad, data


def python_can_round_trip(channel, count):
    import can
    samples = []
    with can.Bus(interface="socketcan", channel=channel) as ping, \
         can.Bus(interface="socketcan", channel=channel) as pong:
        for i in range(count + 20):
            start = time.perf_counter()
            ping.send(can.Message(arbitration_id=0x100, is_extended_id=False, data=struct.pack("<I", i)))
            got = pong.recv(timeout=5.0)
            if got is None:
                raise RuntimeError("python-can: frame lost on the way out")
            pong.send(can.Message(arbitration_id=0x101, is_extended_id=False, data=got.data))
            back = ping.recv(timeout=5.0)
            if back is None or bytes(back.data) != struct.pack("<I", i):
                raise RuntimeError("python-can: echo lost or wrong")
            if i >= 20:       # warm-up excluded
                samples.append(time.perf_counter() - start)
    return samples


def raw_socket_round_trip(channel, count):
    samples = []
    socks = []
    try:
        for _ in range(2):
            s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
            s.bind((channel,))
            s.settimeout(5.0)
            socks.append(s)
        ping, pong = socks
        for i in range(count + 20):
            payload = struct.pack("<I4x", i)
            start = time.perf_counter()
            ping.send(CAN_FRAME.pack(0x100, 8, payload))
            _cid, _dlc, data = CAN_FRAME.unpack(pong.recv(16))
            pong.send(CAN_FRAME.pack(0x101, 8, data))
            _cid, _dlc, back = CAN_FRAME.unpack(ping.recv(16))
            if back != payload:
                raise RuntimeError("raw socket: echo wrong")
            if i >= 20:
                samples.append(time.perf_counter() - start)
    finally:
        for s in socks:
            s.close()
    return samples


def lockstep_speed(channel, window_s):
    """Simulated seconds per wall second of flexarm-fw + the two_link plant node in lockstep."""
    from flexarm.client.node import Client
    from flexarm.hil.node import LiveNode, check_pieces
    if check_pieces():
        return {"lockstep_missing": "; ".join(check_pieces())}
    with LiveNode("two_link", channel) as node, Client(channel=channel, timeout=30.0) as client:
        first = client.get("diag.ticks")
        t0 = time.perf_counter()
        time.sleep(window_s)
        last = client.get("diag.ticks")
        wall = time.perf_counter() - t0
        misses = client.get("diag.deadline_miss")
        bringup = sum(node.bringup_s.values())
    return {"lockstep_sim_s_per_wall_s": round((last - first) / TICK_HZ / wall, 4),
            "lockstep_ticks_per_s": round((last - first) / wall, 1),
            "lockstep_deadline_misses": misses, "node_bringup_s": round(bringup, 2)}


def inside(channel, count, window_s):
    pc = python_can_round_trip(channel, count)
    raw = raw_socket_round_trip(channel, count)
    speed = lockstep_speed(channel, window_s) if window_s > 0 else {}
    return {**speed,
        "path": os.environ.get("FLEXARM_HIL_PATH", "unknown"),
        "round_trips": count,
        "python_can_round_trip_median_ms": round(statistics.median(pc) * 1e3, 4),
        "raw_socket_round_trip_median_us": round(statistics.median(raw) * 1e6, 2),
    }


def _inside_run(mode, count, window_s, tmp, progress):
    out = Path(tmp) / f"inside-{mode}.json"
    command = [sys.executable, "-m", "flexarm.hil.bench", "--inside", "--count", str(count),
               "--window", str(window_s), "--out", str(out)]
    result = hil.run(command, mode=mode, timeout_s=600, progress=progress)
    if result.status != 0:
        raise RuntimeError(f"bench command failed in the HIL environment ({mode}, exit {result.status})")
    return result, json.loads(out.read_text())


def run_bench(boots, count, window_s, progress=None):
    """VM path always (BOOTS boots, the last one measures), the native path too where this
    kernel has vcan; else the reason it has not (report["native_unavailable"])."""
    from flexarm.hil import native as hil_native
    boot_times = []
    hil_kernel.cache_root().mkdir(parents=True, exist_ok=True)
    report = {"boots": boots}
    with tempfile.TemporaryDirectory(prefix="hil-bench-", dir=hil_kernel.cache_root()) as tmp:
        vcan, reason = hil_native.bring_up(hil.CAN_CHANNEL)
        if vcan is not None:
            hil_native.tear_down(vcan)
            _, native = _inside_run("native", count, window_s, tmp, progress)
            report["native"] = {k: v for k, v in native.items() if k != "path"}
        else:
            report["native_unavailable"] = reason
        for _ in range(boots - 1):
            result = hil.run(["true"], mode="vm", timeout_s=600, progress=progress)
            if result.status != 0:
                raise RuntimeError(f"VM boot for the bench failed (exit {result.status})")
            boot_times.append(result.boot_s)
        result, figures = _inside_run("vm", count, window_s, tmp, progress)
        boot_times.append(result.boot_s)
    report.update({"path": "vm", "boot_s": [round(b, 2) for b in boot_times],
                   "vm_boot_median_s": round(statistics.median(boot_times), 2)})
    report.update({k: v for k, v in figures.items() if k != "path"})
    return report


def _lockstep_line(figures, where):
    if "lockstep_sim_s_per_wall_s" in figures:
        return (f"bench-hil: lockstep flexarm-fw + two_link plant node over vcan0 ({where}): "
                f"{figures['lockstep_sim_s_per_wall_s']:.3f} simulated s per wall s "
                f"({figures['lockstep_ticks_per_s']:.0f} ticks/s, {figures['lockstep_deadline_misses']} deadline "
                f"misses, node up in {figures['node_bringup_s']:.1f} s)")
    return f"bench-hil: lockstep speed ({where}) not measured: {figures.get('lockstep_missing', 'window 0')}"


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m flexarm.hil.bench", description=__doc__.splitlines()[0])
    p.add_argument("--boots", type=int, default=3, help="environment bring-ups (median), default 3")
    p.add_argument("--count", type=int, default=300, help="round trips per median, default 300")
    p.add_argument("--window", type=float, default=20.0, metavar="S",
                   help="wall seconds of lockstep firmware + plant measured (0: skip), default 20")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--out", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.inside:
        figures = inside(os.environ.get("FLEXARM_HIL_CAN", "vcan0"), args.count, args.window)
        Path(args.out).write_text(json.dumps(figures))
        return 0
    report = run_bench(args.boots, args.count, args.window, progress=None if args.json else
                       (lambda m: print(m, file=sys.stderr)))
    if args.json:
        print(json.dumps(report, sort_keys=True))
        return 0
    print(f"bench-hil: VM boot to vcan0 up (TCG): median {report['vm_boot_median_s']:.2f} s "
          f"of {report['boots']} {report['boot_s']}")
    print(f"bench-hil: python-can round trip on vcan0 (vm): median "
          f"{report['python_can_round_trip_median_ms']:.3f} ms of {report['round_trips']}")
    print(f"bench-hil: raw AF_CAN socket round trip on vcan0 (vm): median "
          f"{report['raw_socket_round_trip_median_us']:.1f} us of {report['round_trips']}")
    print(_lockstep_line(report, "VM HIL"))
    if "native" in report:
        print(_lockstep_line(report["native"], "native HIL"))
    else:
        print(f"bench-hil: lockstep speed (native HIL): unavailable here: {report['native_unavailable']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
