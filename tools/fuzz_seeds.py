#!/usr/bin/env python3
"""Seed corpora of the libFuzzer targets (tests/fuzz/) from a real capture.

Runs the SIL firmware (libflexarm_node.so on a python-can virtual bus, the tick loop of
the Linux port), the plant node and the client in lockstep, does what a user does (set,
save, load, defaults, bad requests, mode, moves, stop, trace, clear) and records every
frame on the bus. Those frames become the seed records of each target, in the formats
their headers define:
  fuzz_frames  12-byte records [ctl][id hi][id lo][len][data 8]; ctl bit 0 ends the tick
               after the last sensor frame of a SYNC
  fuzz_params  8-byte records [op][id lo][id hi][value LE 4][ctl] from PARAM_REQ frames
  fuzz_cmds    8-byte records from MOVE/MODE/STOP/CLEAR/TRACE requests and the sensor
               values of the ticks between them
  fuzz_pstore  [ctl][record 0][record 1]: the parameter records the captured SAVEs wrote
               (the on-flash format 2 of pstore.h: the stored, not live, parameters only;
               CRC-32 as crc_32 = zlib.crc32), and a record of the old format 1
Usage: fuzz_seeds.py OUTDIR
"""
import struct
import sys
import threading
import zlib
from pathlib import Path

import can

import sim_plant
from flexarm_protocol import params as prm
from flexarm_protocol import codec as protocol
from flexarm.client.node import Client, NodeError
from flexarm.sil.bus_node import SilBusFirmware
from sim_plant.node import PlantNode

PST_MAGIC = 0x32505846     # 'FXP2': pstore.h record format 2
PST_MAGIC_V1 = 0x31505846  # 'FXP1': format 1 (every parameter), refused by the firmware


def capture(channel="fuzz-seeds"):
    stop = threading.Event()
    buses = [can.Bus(interface="virtual", channel=channel, receive_own_messages=False) for _ in range(4)]
    fw = SilBusFirmware(buses[0], lockstep_timeout=0.05)
    plant = sim_plant.make_plant("two_link", noise=True)
    pn = PlantNode(plant, buses[1], lockstep=True)
    threads = [threading.Thread(target=fw.run, kwargs={"stop": stop.is_set}, daemon=True),
               threading.Thread(target=pn.run, kwargs={"stop": stop.is_set}, daemon=True)]
    log = []
    tap = buses[3]

    def record():
        while not stop.is_set():
            m = tap.recv(timeout=0.05)
            if m is not None:
                log.append((m.arbitration_id, bytes(m.data)))
    threads.append(threading.Thread(target=record, daemon=True))
    for t in threads:
        t.start()
    c = Client(bus=buses[2], timeout=2.0)
    try:
        c.discover()
        c.set("ctl.kp.j1", 12.5)
        c.set("sup.miss_limit", 4)
        c.save()
        c.set("ctl.kp.j2", 15)
        c.save()
        for bad in (lambda: c.set("diag.ticks", 3), lambda: c._param("set", 0x7777, 1),
                    lambda: c.get_saved("ctl.kp.j3")):
            try:
                bad()
            except (NodeError, ValueError):
                pass
        c.load()
        c.get("diag.e2e_ok")
        c.describe("sup.miss_limit")
        c.mode(0, "pd")
        c.trace_arm(["move"], signals=[("tick",), ("angle", 0), ("dac", 0)], length=64, pretrigger=8)
        c.move(0, 0.2, duration_s=0.05)
        c.move(1, -0.1, duration_s=0.05)
        c.trace_wait_done(timeout=20)
        c.trace_upload()
        c.stop()
        c.clear()
        c.defaults()
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=5)
        c.close()
        for b in buses:
            b.shutdown()
    return log


def pst_record(seq, values, magic=PST_MAGIC):
    """A record of pstore.h from the values of every parameter (table order): format 2
    holds the stored ones (not live), format 1 (magic PST_MAGIC_V1) all of them."""
    if magic == PST_MAGIC:
        values = [v for p, v in zip(prm.PARAMS, values) if not p.live]
    body = struct.pack("<IIII", magic, prm.SCHEMA_CRC, seq, len(values))
    body += struct.pack(f"<{len(values)}i", *values)
    return body + struct.pack("<I", zlib.crc32(body))


def main(argv):
    out = Path(argv[1])
    log = capture()
    if len(log) < 100:
        raise SystemExit(f"fuzz_seeds: capture too short ({len(log)} frames)")
    sensor_ids = {protocol.can_id(f"SENSOR_J{j}") for j in (1, 2, 3)}
    req_ids = {protocol.can_id(n): n for n in ("PARAM_REQ", "MOVE_REQ", "MODE_REQ", "STOP_REQ",
                                                "CLEAR_REQ", "TRACE_REQ")}
    seeds = {"fuzz_frames": [], "fuzz_params": [], "fuzz_cmds": [], "fuzz_pstore": []}
    # frames: chunks of the capture (what the node receives), tick ends after sensor sets
    recs = []
    for i, (fid, data) in enumerate(log):
        nxt_is_sensor = i + 1 < len(log) and log[i + 1][0] in sensor_ids
        end = 1 if fid in sensor_ids and not nxt_is_sensor else 0
        recs.append(struct.pack(">BHB", end, fid, len(data)) + data.ljust(8, b"\0"))
    for k in range(0, len(recs), 40):
        seeds["fuzz_frames"].append(b"".join(recs[k:k + 40]))
    # params + cmds from the requests
    prm_recs, cmd_recs = [], []
    for fid, data in log:
        name = req_ids.get(fid)
        if name is None:
            if fid in sensor_ids and fid == protocol.can_id("SENSOR_J1"):
                v = protocol.decode("SENSOR_J1", data)
                cmd_recs.append(struct.pack("<BBiH", 5, 0, v["Encoder"], v["Accel"] & 0xFFFF))
            continue
        v = protocol.decode(name, data)
        if name == "PARAM_REQ":
            prm_recs.append(struct.pack("<BHiB", v["Op"], v["ParamId"], v["Value"], 2))
        elif name == "MOVE_REQ":
            cmd_recs.append(struct.pack("<BBiH", 0, v["Joint"], v["Target"], v["DurationMs"]))
        elif name == "MODE_REQ":
            cmd_recs.append(struct.pack("<BBiH", 1, v["Joint"], v["Mode"], 0))
        elif name == "STOP_REQ":
            cmd_recs.append(struct.pack("<BBiH", 2, v["JointMask"], 0, 0))
        elif name == "CLEAR_REQ":
            cmd_recs.append(struct.pack("<BBiH", 3, 0, 0, v["FaultMask"]))
        elif name == "TRACE_REQ":
            cmd_recs.append(struct.pack("<BBiH", 4, v["Op"], 0, v["Arg"]))
    for k in range(0, len(prm_recs), 8):
        seeds["fuzz_params"].append(b"".join(prm_recs[k:k + 8]))
    for k in range(0, len(cmd_recs), 60):
        seeds["fuzz_cmds"].append(b"".join(cmd_recs[k:k + 60]))
    # pstore: records of the values the captured SETs produced (defaults + the sets)
    values = [p.raw_default for p in prm.PARAMS]
    r1 = pst_record(1, values)
    kp = prm.lookup("ctl.kp.j1")
    values2 = list(values)
    values2[list(prm.PARAMS).index(kp)] = kp.to_raw(12.5)
    r2 = pst_record(2, values2)
    blank = b"\xff" * len(r1)
    old = pst_record(3, values2, magic=PST_MAGIC_V1)[:len(r1)]   # what fits one record slot
    for ctl, a, b in ((0, r1, blank), (0, r1, r2), (0, r2, r1), (0, blank, r2), (3, r1, r2),
                      (0, r1[:-1] + b"\0", r2), (0, old, blank), (0, old, r2)):
        seeds["fuzz_pstore"].append(bytes([ctl]) + a + b)
    for target, items in seeds.items():
        d = out / target
        d.mkdir(parents=True, exist_ok=True)
        for old in d.glob("seed-*"):
            old.unlink()
        for i, blob in enumerate(items):
            (d / f"seed-{i:03d}").write_bytes(blob)
        print(f"fuzz_seeds: {target}: {len(items)} seeds from {len(log)} captured frames")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
