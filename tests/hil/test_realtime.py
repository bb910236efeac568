"""Real-time mode as a service (issue 20): `flexarm-fw --realtime` (SCHED_FIFO + mlockall,
the 1 ms absolute-deadline timer) beside a CPU and memory load (stress-ng), in the HIL VM.

What it checks, from the bus and the node's own counters (no wall-clock assertion, except
that the run lasts at least 60 s of node time = 60 000 tick indices):
  - every overrun is counted: every tick index 0..K (K the last one) either went out as a
    SYNC frame (seen by candump, which reports its own drops) or is counted in
    diag.overruns; each HEARTBEAT's tick is the tick of the SYNC before it;
  - the lateness histogram (diag.late_*) adds up to the ticks run (= SYNCs on the bus);
  - the supervisor reacts as docs/faults.md says: `overrun` (bit 9) from the first
    heartbeat after the first skipped tick on, never before; sensor loss (no sensor node
    here: sensor_j1/j2 from tick N = 3 on); a lasting overrun (the node stopped for 0.3 s
    with SIGSTOP half way) counted tick for tick like any other;
  - `flexarm param get 'diag.*'` over the bus while the node runs (half way).
  - the one-line report of what real-time mode got, as root and as an unprivileged user.
Run alone: tools/with-vcan --cpus 1 --timeout 1800 .venv/bin/python -m pytest tests/hil/test_realtime.py -q
"""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flexarm_protocol import codec as protocol

ROOT = Path(__file__).resolve().parents[2]
FW = ROOT / "build" / "host" / "flexarm-fw"
RUN_TICKS = 60_000          # node time of the loaded run: 60 s of 1 ms ticks
SYNC_ID = protocol.can_id("SYNC")
HB_ID = protocol.can_id("HEARTBEAT", 1)
SUMMARY = re.compile(
    r"stopped after (\d+) ticks: faults 0x([0-9a-f]{4}).*deadline misses (\d+), overruns (\d+), "
    r"late ticks <50us (\d+) <100us (\d+) <200us (\d+) <500us (\d+) <1ms (\d+) >=1 tick (\d+), "
    r"max lateness (\d+) us, ticks past their deadline (\d+), last tick index (\d+)")


def fault_bit(name):
    return 1 << {n: b for b, n in protocol.FAULT_BITS.items()}[name]


def need(tool):
    path = shutil.which(tool)
    if path is None:
        pytest.fail(f"{tool} not installed (make setup installs it: tools/setup.sh)")
    return path


def parse_candump(text):
    """candump -L lines -> [(id, bytes)] in bus order; fails on a drop report."""
    frames = []
    for line in text.splitlines():
        if "DROPCOUNT" in line or "dropped" in line:
            pytest.fail(f"candump lost frames, the observation is incomplete: {line}")
        parts = line.split()
        if len(parts) != 3 or "#" not in parts[2]:
            continue
        ident, data = parts[2].split("#", 1)
        frames.append((int(ident, 16), bytes.fromhex(data)))
    return frames


class HeartbeatTail:
    """The newest heartbeat tick in a growing candump -L file (reads only what is new)."""

    def __init__(self, path):
        self.path, self.offset, self.rest, self.tick = path, 0, "", 0

    def poll(self):
        with open(self.path) as f:
            f.seek(self.offset)
            chunk = f.read()
            self.offset = f.tell()
        lines = (self.rest + chunk).split("\n")
        self.rest = lines.pop()
        for ident, data in parse_candump("\n".join(lines)):
            if ident == HB_ID:
                self.tick = protocol.decode("HEARTBEAT", data)["Tick"]
        return self.tick


def summary_of(err):
    m = SUMMARY.search(err)
    assert m, f"no summary line from flexarm-fw:\n{err[-2000:]}"
    v = [int(x, 16) if i == 1 else int(x) for i, x in enumerate(m.groups())]
    keys = ("ticks", "faults", "deadline_miss", "overruns", "lt50", "lt100", "lt200", "lt500",
            "lt1000", "overrun_bin", "late_max_us", "late_deadline_miss", "last_tick")
    return dict(zip(keys, v))


def test_realtime_line_when_refused(can_channel):
    """Unprivileged, without RLIMIT_RTPRIO and RLIMIT_MEMLOCK: one line names both refusals
    and what they mean; the node runs anyway."""
    setpriv, prlimit = need("setpriv"), need("prlimit")
    r = subprocess.run([setpriv, "--reuid=65534", "--regid=65534", "--clear-groups", "--inh-caps=-all",
                        prlimit, "--rtprio=0:0", "--memlock=0:0", str(FW), "--can", can_channel,
                        "--realtime", "--rt-priority", "70", "--ticks", "200"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "realtime:" in ln]
    assert len(lines) == 1, r.stderr
    line = lines[0]
    assert "SCHED_FIFO 70 refused (EPERM" in line and "ticks may start late under CPU load" in line, line
    assert "memory not locked (mlockall E" in line and "page faults may delay ticks" in line, line
    assert "stopped after 200 ticks" in r.stderr


def test_realtime_under_load_counts_every_overrun(can_channel, tmp_path):
    if os.geteuid() != 0:
        pytest.fail("the HIL VM runs this as root (SCHED_FIFO for the observer); uid is not 0")
    stress, candump, chrt = need("stress-ng"), need("candump"), need("chrt")
    assert FW.exists(), f"{FW} missing: run make fw"
    # this process (the test's polling, the CLI it starts) above the firmware's 80 and below
    # candump's 90: a SCHED_OTHER task gets only what real-time throttling leaves (5 %)
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(85))
    try:
        run_under_load(stress, candump, chrt, can_channel, tmp_path)
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def run_under_load(stress, candump, chrt, can_channel, tmp_path):
    # the observer: above the firmware's priority, a large socket buffer, drops reported
    dump = tmp_path / "bus.log"
    obs = subprocess.Popen([chrt, "-f", "90", candump, "-L", "-d", "-r", "8388608",
                            f"{can_channel},{SYNC_ID:03X}:7FF,{HB_ID:03X}:7FF"],
                           stdout=open(dump, "w"), stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)
    cpus = os.cpu_count() or 1
    load = subprocess.Popen([chrt, "-o", "0", stress, "--cpu", str(cpus), "--vm", "1", "--vm-bytes", "64M", "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    fw = None
    try:
        time.sleep(2.0)
        assert load.poll() is None, f"stress-ng exited: {load.stderr.read()}"
        fw = subprocess.Popen([str(FW), "--can", can_channel, "--realtime"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # node time, read from the firmware's own heartbeats through the observer's log:
        # stop once the tick index passed RUN_TICKS; a 0.3 s stop (SIGSTOP) half way
        stalled = False
        diag_mid = None
        tail = HeartbeatTail(dump)
        while True:
            time.sleep(2.0)
            assert fw.poll() is None, f"flexarm-fw exited early: {fw.stderr.read()}"
            last = tail.poll()
            if not stalled and last > RUN_TICKS // 2:
                os.kill(fw.pid, signal.SIGSTOP)
                time.sleep(0.3)
                os.kill(fw.pid, signal.SIGCONT)
                stalled = True
                # the diag.* parameters over CAN while the node runs (the CLI, as a user would)
                r = subprocess.run([sys.executable, "-m", "flexarm.cli", "param", "--channel", can_channel,
                                    "--timeout", "20", "--json", "get", "diag.*"],
                                   capture_output=True, text=True, timeout=600)
                assert r.returncode == 0, r.stderr
                diag_mid = json.loads(r.stdout)
            if last >= RUN_TICKS + 100:
                break
    finally:
        if fw is not None and fw.poll() is None:
            fw.send_signal(signal.SIGTERM)
        os.killpg(load.pid, signal.SIGTERM)
        load.wait(timeout=60)
    _, err = fw.communicate(timeout=120)
    assert fw.returncode == 0, err
    time.sleep(1.0)
    obs.send_signal(signal.SIGINT)
    obs.wait(timeout=30)
    frames = parse_candump(dump.read_text())
    s = summary_of(err)

    # the one line of real-time mode: as root it got both
    rt = [ln for ln in err.splitlines() if "realtime:" in ln]
    assert rt == ["flexarm-fw: realtime: SCHED_FIFO 80; memory locked"], err

    # >= 60 s of node time
    assert s["last_tick"] >= RUN_TICKS, s
    # every tick index is a SYNC on the bus or a counted overrun
    syncs = [d for i, d in frames if i == SYNC_ID]
    assert len(syncs) == s["ticks"], (len(syncs), s)
    assert s["last_tick"] + 1 == s["ticks"] + s["overruns"], s
    hist = s["lt50"] + s["lt100"] + s["lt200"] + s["lt500"] + s["lt1000"] + s["overrun_bin"]
    assert hist == s["ticks"], s
    assert s["overrun_bin"] <= s["overruns"] and (s["overrun_bin"] > 0) == (s["overruns"] > 0), s
    assert (s["late_max_us"] >= 1000) == (s["overruns"] > 0), s   # an overrun: a start >= 1 tick late
    assert protocol.decode("SYNC", syncs[0])["Counter"] == 0
    assert protocol.decode("SYNC", syncs[-1])["Counter"] == s["last_tick"] % 15
    # each heartbeat: the tick of the SYNC before it; the SYNCs up to it are the ticks run
    # up to it, the rest of the indices up to it overruns; `overrun` from the first gap on
    n_sync = 0
    prev_sync = None
    skipped_seen = 0
    overrun, sensor = fault_bit("overrun"), fault_bit("sensor_j1") | fault_bit("sensor_j2")
    heartbeats = 0
    for ident, data in frames:
        if ident == SYNC_ID:
            n_sync += 1
            prev_sync = protocol.decode("SYNC", data)["Counter"]
            continue
        hb = protocol.decode("HEARTBEAT", data)
        k = hb["Tick"]
        heartbeats += 1
        assert prev_sync == k % 15, f"heartbeat of tick {k} after SYNC counter {prev_sync}"
        skipped_seen = k + 1 - n_sync
        assert skipped_seen >= 0, f"more SYNCs ({n_sync}) than tick indices up to {k}"
        assert bool(hb["Faults"] & overrun) == (skipped_seen > 0), (k, skipped_seen, hb["Faults"])
        if k >= 3:    # no sensor node: sensor loss of both joints within N = 3 ticks, safe state
            assert hb["Faults"] & sensor == sensor, (k, hb["Faults"])
    assert heartbeats >= 10, heartbeats
    assert s["last_tick"] + 1 - n_sync == s["overruns"]
    assert s["faults"] & overrun and s["faults"] & sensor == sensor, s
    # the diag.* parameters read half way: the same counters, consistent at their reading
    late = [diag_mid[n] for n in ("diag.late_lt50us", "diag.late_lt100us", "diag.late_lt200us",
                                  "diag.late_lt500us", "diag.late_lt1000us", "diag.late_overrun")]
    assert 0 < sum(late) <= s["ticks"] and diag_mid["diag.ticks"] <= s["ticks"], diag_mid
    assert diag_mid["diag.late_max_us"] <= s["late_max_us"], diag_mid
    assert 0 < diag_mid["diag.overruns"] <= s["overruns"], diag_mid
    print(f"\nrealtime run: {s['last_tick'] + 1} tick indices, {s['ticks']} ticks run, "
          f"{s['overruns']} skipped ({s['overrun_bin']} overrun starts), histogram "
          f"<50us {s['lt50']} <100us {s['lt100']} <200us {s['lt200']} <500us {s['lt500']} "
          f"<1ms {s['lt1000']} >=1 tick {s['overrun_bin']}, max {s['late_max_us']} us, "
          f"past deadline {s['late_deadline_miss']}, {heartbeats} heartbeats, {len(syncs)} SYNCs seen")
