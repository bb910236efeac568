#!/usr/bin/env python3
"""Soak: a long lockstep run of back-and-forth moves with random faults from the
fault table (docs/faults.md) injected, on the CAN path of the C firmware (libflexarm_node.so
through flexarm.sil.bus_node.lockstep_tick: the Linux port's tick loop, the same function the
in-process rigs run) and the plant node (sim_plant.node.PlantNode with sim_plant.faults),
frames passed in memory (MemBus: no bus, no timeouts; a missing frame simply is not there
when the tick ends).

Checks, failing the run (exit 1) when broken:
  - no crash (the C node runs in this process; a crash ends the run without a summary);
  - memory flat: the resident set after the warm-up grows by less than --rss-slack-mb
    (PlantNode.drop_logs trims the plant's instrumentation as the run goes);
  - no undetected fault: every injected latching fault latches its expected bit within
    its bound (N = sup.miss_limit ticks, stuck accelerometer 100 + N, id clash 2);
  - no false alarm: nothing latches without an injected cause, and sub-threshold faults
    (single losses, duplicates, noise) latch nothing;
  - every detected fault is logged with its tick (the log is printed / --log CSV).
Prints ticks, simulated minutes, faults injected/detected per kind, RSS figures.
Usage: soak.py [--minutes 30] [--seed 1] [--log CSV]
"""
import argparse
import csv
import random
import resource
import sys
import time

import sim_plant
from flexarm_protocol import codec as protocol
from flexarm_protocol.generated import TICK_HZ
from flexarm.binding.node import SilNode
from flexarm.sil.bus_node import lockstep_tick
from sim_plant.node import PlantNode

N = 3
TICKS_PER_MIN = 60 * TICK_HZ
F = protocol.FAULTS
BITS = {"drop": lambda j: F[f"sensor_j{j}"], "silent": lambda j: F["sensor_j1"] | F["sensor_j2"],
        "corrupt": lambda j: F[f"sensor_j{j}"], "delay": lambda j: F[f"sensor_j{j}"],
        "enc_jump": lambda j: F[f"enc_jump_j{j}"], "accel_sat": lambda j: F[f"accel_j{j}"],
        "impostor": lambda j: F["id_clash"]}
LIMIT = {"impostor": 2}
# (spec template, latching?, burst range)
TABLE = [("drop:joint={j}", True, (N, 12)), ("silent", True, (N, 8)),
         ("corrupt:joint={j},where=crc", True, (N, 10)),
         ("corrupt:joint={j},where=payload,bits=2", True, (N, 10)),
         ("delay:joint={j},by=2", True, (N, 8)), ("enc_jump:joint={j},counts=300000", True, (N, 10)),
         ("accel_sat:joint={j}", True, (N, 10)), ("impostor:id=command", True, (1, 5)),
         ("drop:joint={j}", False, (1, 2)), ("duplicate:joint={j}", False, (5, 50)),
         ("reorder:joint={j}", False, (1, 1)), ("accel_noise:joint={j},sigma=200", False, (50, 500))]


class MemBus:
    """python-can-like endpoint: send() hands the frame to the peers' inboxes."""

    def __init__(self):
        self.peers = []

    def send(self, msg):
        for p in self.peers:
            p.append((msg.arbitration_id, bytes(msg.data)))


class MemPort:
    """The firmware's end of the memory transport, as lockstep_tick uses it: a frame sent
    is handled by the plant node at once (then what the second bus sent the plant); recv
    pops what reached the firmware, never waiting."""

    def __init__(self, plant_node, fw_in, plant_in):
        self.pn, self.fw_in, self.plant_in = plant_node, fw_in, plant_in

    def send(self, fid, data):
        self.pn.handle(_Msg(fid, data))
        while self.plant_in:
            self.pn.handle(_Msg(*self.plant_in.pop(0)))

    def recv(self, _timeout):
        return self.fw_in.pop(0) if self.fw_in else None


class _Msg:
    __slots__ = ("arbitration_id", "data", "is_extended_id", "is_remote_frame", "is_error_frame")

    def __init__(self, fid, data):
        self.arbitration_id, self.data = fid, data
        self.is_extended_id = self.is_remote_frame = self.is_error_frame = False


def rss_mb():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize() / 2**20


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="simulated minutes (default 30)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--log", help="write the fault log (tick, event, kind, bits) here")
    ap.add_argument("--rss-slack-mb", type=float, default=16.0)
    a = ap.parse_args(argv)
    ticks = int(a.minutes * TICKS_PER_MIN)
    rng = random.Random(a.seed)
    fw = SilNode()
    fw_in, plant_in = [], []
    bus, second = MemBus(), MemBus()
    bus.peers = [fw_in]                 # the plant node's frames reach the firmware
    second.peers = [fw_in, plant_in]    # the impostor's reach both
    plant = sim_plant.make_plant("two_link", noise=True)
    pn = PlantNode(plant, bus, lockstep=True, second_bus=second)
    port = MemPort(pn, fw_in, plant_in)
    joints = 2
    log = []                  # (tick, event, kind, bits)
    injected, detected, missed, false_alarms = {}, {}, [], []
    active = None             # (kind, spec, start, end, latching, expected bits, limit)
    next_fault = 3000
    next_move, target = 500, 0.3
    prev_faults = 0
    rss0 = None
    rss_max = 0.0
    t_wall = time.monotonic()
    for k in range(ticks):
        # ---- schedule ----
        if active is None and k >= next_fault:
            tmpl, latching, (lo, hi) = rng.choice(TABLE)
            j = rng.randrange(joints)
            burst = rng.randint(lo, hi)
            kind = tmpl.split(":")[0]
            spec = tmpl.format(j=j + 1) + ("," if ":" in tmpl else ":") + f"ticks={burst},seed={rng.randrange(1 << 16)}"
            pn.add_fault(spec, start=k + 1)
            bits = BITS[kind](j + 1) if latching else 0
            active = (kind, spec, k + 1, k + 1 + burst, latching, bits, LIMIT.get(kind, N))
            injected[kind] = injected.get(kind, 0) + 1
            log.append((k + 1, "inject", spec, bits))
        if k == next_move:
            if fw.move(0, target, 1500) == 0:
                fw.move(1, -target / 2, 1500)
                target = -target
            next_move = k + 3000
        # ---- one tick on the CAN path ----
        lockstep_tick(fw, k, port.send, port.recv, 0.0)
        # ---- observe ----
        f = fw.faults
        if f & ~prev_faults:
            log.append((k, "latched", "", f & ~prev_faults))
            if active is None or not active[4] or not (f & ~prev_faults) & active[5]:
                false_alarms.append((k, f & ~prev_faults, active[1] if active else None))
        prev_faults = f
        if active is not None:
            kind, spec, start, end, latching, bits, limit = active
            if latching and k == start + limit - 1 + (1 if kind == "impostor" else 0):
                if f & bits:
                    detected[kind] = detected.get(kind, 0) + 1
                elif end - start >= limit:
                    missed.append((k, spec, f))
            if k >= max(end, start + limit) + 5:
                pn.clear_faults()
                if f:
                    fw.clear()
                    log.append((k, "cleared", kind, f))
                    prev_faults = fw.faults
                active = None
                next_fault = k + rng.randint(1000, 5000)
        # ---- memory: trim the plant's instrumentation, watch RSS ----
        if k % 10000 == 0:
            pn.drop_logs()
            r = rss_mb()
            rss_max = max(rss_max, r)
            if k == TICKS_PER_MIN or (rss0 is None and k >= ticks // 10):
                rss0 = r
            if k % 300000 == 0:
                print(f"soak: tick {k} ({k / TICKS_PER_MIN:.1f} min simulated), rss {r:.1f} MB, "
                      f"faults injected {sum(injected.values())}, {time.monotonic() - t_wall:.0f} s", flush=True)
    rss_end = rss_mb()
    wall = time.monotonic() - t_wall
    if a.log:
        with open(a.log, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["tick", "event", "what", "bits"])
            w.writerows(log)
    latched = [e for e in log if e[1] == "latched"]
    print(f"soak: {ticks} ticks = {ticks / TICKS_PER_MIN:.1f} simulated min in {wall:.0f} s wall "
          f"({ticks / max(wall, 1e-9):.0f} ticks/s)")
    print(f"soak: faults injected per kind {dict(sorted(injected.items()))}")
    print(f"soak: latching faults detected in bound {dict(sorted(detected.items()))}; "
          f"latch events logged with their tick: {len(latched)}")
    print(f"soak: undetected {len(missed)}, false alarms {len(false_alarms)}")
    growth = rss_end - (rss0 if rss0 is not None else rss_end)
    print(f"soak: rss after warm-up {rss0 if rss0 else rss_end:.1f} MB, at end {rss_end:.1f} MB "
          f"(growth {growth:+.1f} MB, max {rss_max:.1f} MB)")
    print(f"soak: firmware diag: ticks {fw.get('diag.ticks')}, e2e wrong {fw.get('diag.e2e_wrong')}, "
          f"repeated {fw.get('diag.e2e_repeated')}, bad crc {fw.get('diag.bad_crc')}, "
          f"deadline misses {fw.get('diag.deadline_miss')}")
    for m in missed[:10]:
        print(f"soak: UNDETECTED at tick {m[0]}: {m[1]} (faults {m[2]:#06x})")
    for fa in false_alarms[:10]:
        print(f"soak: FALSE ALARM at tick {fa[0]}: bits {fa[1]:#06x} during {fa[2]}")
    ok = not missed and not false_alarms and growth < a.rss_slack_mb and sum(injected.values()) > 0
    print("soak: " + ("PASS" if ok else "FAIL"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
