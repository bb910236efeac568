"""flexarm-fw as a real-time service (--realtime) over SocketCAN: 60 s of 1 ms timer ticks
beside the plant node (answering each SYNC as it comes, not in lockstep) and a CPU and memory
load (stress-ng), and what the node then reports.

Every tick that elapsed either ran or was counted as an overrun (ticks run + overruns = last
tick index + 1, from the firmware's exit line); every tick that ran is in the lateness
histogram once; a tick 1 ms late or more skipped at least one (overruns >= that bin, both or
neither zero); and the supervisor reacted as docs/faults.md's table says: an overrun is
latched (`overrun`) and reported only, the node is in its safe state exactly when a latching
fault (sensor loss after sup.miss_limit deadline misses) is latched, and then the plant's
drives got safe COMMANDs. The counters are read mid-run as a user reads them (`flexarm param
get 'diag.*'`, the console's `status`) and never exceed the final ones.

Then: what --realtime says when it is not granted SCHED_FIFO nor locked memory (one line).
The run lengths are durations of the run, never assertions on time."""
import json
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import flexarm_cli
from flexarm.client.node import Client
from flexarm_protocol import codec as protocol

ROOT = Path(__file__).resolve().parents[2]
FW = ROOT / "build" / "host" / "flexarm-fw"
RUN_S = 60.0
T = "60"    # answer timeout of the commands under a loaded TCG
EXIT = re.compile(
    r"stopped after (?P<ticks>\d+) ticks: faults 0x(?P<faults>[0-9a-f]{4}), .*deadline misses "
    r"(?P<deadline_miss>\d+), overruns (?P<overruns>\d+), last tick (?P<last>\d+), late max (?P<late_max>\d+) us, "
    r"busy max (?P<busy_max>\d+) us, late <50us (?P<h0>\d+) 50-100us (?P<h1>\d+) 100-200us (?P<h2>\d+) "
    r"200-500us (?P<h3>\d+) 500-1000us (?P<h4>\d+) >=1000us (?P<h5>\d+)")
BIT = {name: bit for bit, name in protocol.FAULT_BITS.items()}
OVERRUN = 1 << BIT["overrun"]
REPORTED_ONLY = {"overrun", "storage", "param_load"}     # docs/faults.md: no safe state


class Lines:
    """Collects a process's stderr lines in a thread (the firmware's start and exit lines)."""

    def __init__(self, stream):
        self.lines = []
        self.thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self.thread.start()

    def _read(self, stream):
        for line in stream:
            self.lines.append(line.rstrip("\n"))

    def text(self):
        self.thread.join(timeout=60)
        return "\n".join(self.lines)


def start_plant(channel, *extra):
    p = subprocess.Popen([sys.executable, "-m", "sim_plant.cli", "run", "--model", "two_link",
                          "--channel", channel, "--json", *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stderr.readline()
    assert "ready on" in line, line + p.stderr.read()
    return p


def stop(p, timeout=120):
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def exit_figures(text):
    m = EXIT.search(text)
    assert m, f"no exit line in:\n{text}"
    d = {k: int(v, 16) if k == "faults" else int(v) for k, v in m.groupdict().items()}
    d["hist"] = [d.pop(f"h{i}") for i in range(6)]
    return d


def test_realtime_under_load_counts_every_overrun_and_the_supervisor_reacts(can_channel, tmp_path):
    assert FW.exists(), f"{FW} missing: run make fw"
    stress = subprocess.Popen(["stress-ng", "--cpu", "2", "--vm", "1", "--vm-bytes", "128M",
                               "--timeout", f"{int(RUN_S) + 600}s", "--quiet"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    plant = fw = None
    try:
        plant = start_plant(can_channel)
        fw = subprocess.Popen([str(FW), "--can", can_channel, "--realtime", "--storage",
                               str(tmp_path / "params.bin")],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        fw_err = Lines(fw.stderr)
        with Client(channel=can_channel, timeout=float(T)) as c:
            c.discover(timeout=float(T))
            start = time.monotonic()
            mid = flexarm_cli.in_process("param", "get", "diag.*", "--channel", can_channel,
                                         "--timeout", T, "--json")
            assert mid.returncode == 0, mid.stderr
            mid = json.loads(mid.stdout)
            time.sleep(max(0.0, RUN_S - (time.monotonic() - start)))
            status = flexarm_cli.in_process("console", "--channel", can_channel, "--timeout", T,
                                            "-c", "status", "--json")
            assert status.returncode == 0, status.stderr
            status = json.loads(status.stdout)["results"][0]
            text_status = flexarm_cli.in_process("console", "--channel", can_channel, "--timeout", T,
                                                 "-c", "status")
            assert text_status.returncode == 0, text_status.stderr
        fw.send_signal(signal.SIGTERM)
        rc = fw.wait(timeout=120)
        err = fw_err.text()
        assert rc == 0, err
    finally:
        if fw is not None and fw.poll() is None:
            fw.kill()
        stress.kill()
        stress.wait()
        plant_rc, plant_out, plant_err = stop(plant) if plant is not None else (None, "", "")
    assert plant_rc == 0, plant_err
    plant_stats = json.loads(plant_out)
    fig = exit_figures(err)
    print(f"real-time run: {fig}; plant {plant_stats}")
    # the start line says what the service got (root in the VM: everything)
    rt = status["timing"]["rt"]
    assert "timer" in rt
    if {"SCHED_FIFO", "memory locked"} <= set(rt):
        assert "real-time 1 ms (SCHED_FIFO, memory locked) tick" in err and "not granted" not in err
    else:
        assert sum("real-time: not granted:" in line for line in err.splitlines()) == 1
    # every elapsed tick ran or was counted; every run tick is in the histogram once
    assert fig["ticks"] + fig["overruns"] == fig["last"] + 1
    assert sum(fig["hist"]) == fig["ticks"]
    assert fig["overruns"] >= fig["hist"][5]
    assert (fig["overruns"] > 0) == (fig["hist"][5] > 0)
    assert fig["late_max"] >= (1000 if fig["overruns"] else 0)
    # the supervisor: overrun latched exactly when ticks were skipped, reported only
    assert bool(fig["faults"] & OVERRUN) == (fig["overruns"] > 0)
    latching = set(status["faults"]) - REPORTED_ONLY
    assert (status["state"] == "fault") == bool(latching), status
    sensor = {f for f in status["faults"] if f.startswith("sensor_")}
    if sensor:
        assert fig["deadline_miss"] >= 3           # sup.miss_limit bad ticks in a row, at least
    if latching:
        assert plant_stats["safe_ticks"] > 0      # the drives got the safe state
    # what a user reads mid-run never exceeds the end, and the status line shows it
    for key, name in (("ticks", "diag.ticks"), ("overruns", "diag.overruns"),
                      ("deadline_miss", "diag.deadline_miss"), ("late_max", "diag.late_max_us")):
        assert mid[name] <= fig[key], (name, mid[name], fig[key])
    assert mid["diag.rt_state"] == status["timing"]["rt_state"]
    assert status["timing"]["overruns"] <= fig["overruns"]
    assert sum(status["timing"]["late_hist"].values()) <= fig["ticks"]
    assert "tick real-time 1 ms (" in text_status.stdout and "late max" in text_status.stdout


def test_realtime_not_granted_is_one_line(can_channel, tmp_path):
    """Without CAP_SYS_NICE / CAP_IPC_LOCK and with RLIMIT_RTPRIO = RLIMIT_MEMLOCK = 0, as an
    unprivileged service would be: one line says what was not granted and what it means,
    the node runs at normal priority and reports it (diag.rt_state = timer only)."""
    line = (f"ulimit -r 0; ulimit -l 0; exec setpriv --bounding-set -sys_nice,-ipc_lock "
            f"{FW} --can {can_channel} --realtime --ticks 3000")
    r = subprocess.run(["sh", "-c", line], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    told = [ln for ln in lines if "not granted" in ln]
    assert len(told) == 1, r.stderr
    assert told[0].startswith("flexarm-fw: real-time: not granted: SCHED_FIFO priority 80 (")
    assert "memory lock (mlockall: " in told[0]
    assert "expect late ticks, overruns and sensor deadline misses under load" in told[0]
    assert "real-time 1 ms (normal priority, memory not locked) tick" in r.stderr
