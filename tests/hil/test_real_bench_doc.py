"""Every command of docs/real-bench.md, run in the page's steps over the HIL vcan (can0 ->
this worker's interface). What the test changes for vcan and the VM, and why, is next to each
command in tests/support/real_bench.py (e.g. the node in lockstep, because under TCG the
emulator cannot answer a SYNC in 800 us; no systemd as PID 1, so the unit's ExecStart runs as
the unit would run it). The laptop's commands run with a HOME of their own (~/.canrc)."""
import json
import os
import re
import shlex
import signal
import subprocess
import tempfile
from pathlib import Path

import real_bench
from flexarm.client.node import Client

ROOT = Path(__file__).resolve().parents[2]
T = ["--timeout", "60"]
NOBODY = 65534


def cmds():
    c = list(real_bench.COMMANDS)
    assert real_bench.page_commands() == c, "docs/real-bench.md and tests/support/real_bench.py differ"
    return iter(c)


class Runner:
    def __init__(self, channel, home, cwd=ROOT):
        self.channel, self.cwd = channel, cwd
        self.env = {k: v for k, v in os.environ.items() if not k.startswith("CAN_")}
        self.env["HOME"] = str(home)
        self.env["PATH"] = f"{ROOT / '.venv' / 'bin'}:{self.env.get('PATH', '')}"

    def line(self, cmd):
        cmd = cmd.replace("can0", self.channel)
        return cmd[len("sudo "):] if cmd.startswith("sudo ") else cmd

    def run(self, cmd, extra=(), check=True, timeout=1800, cwd=None):
        line = self.line(cmd) + "".join(f" {shlex.quote(x)}" for x in extra)
        r = subprocess.run(["sh", "-c", line], cwd=cwd or self.cwd, env=self.env, capture_output=True,
                           text=True, timeout=timeout)
        if check:
            assert r.returncode == 0, f"{line}: exit {r.returncode}\n{r.stdout}\n{r.stderr}"
        return r

    def start(self, cmd, cwd=None):
        return subprocess.Popen(["sh", "-c", "exec " + self.line(cmd)], cwd=cwd or self.cwd, env=self.env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop(p, timeout=120):
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def test_the_pages_commands_over_vcan(can_channel, tmp_path):
    page = cmds()
    bench = Runner(can_channel, tmp_path / "box")
    (tmp_path / "box").mkdir()
    # 1. build
    bench.run(next(page))                                  # make setup
    bench.run(next(page))                                  # make fw
    # 2. the adapter
    bench.run(next(page))                                  # ip link set can0 down
    r = bench.run(next(page), check=False)                 # ... type can bitrate 1000000 restart-ms 100
    assert r.returncode != 0 and "Usage" not in r.stderr and "Garbage" not in r.stderr, r.stderr
    print(f"bitrate on vcan: {r.stderr.strip()}")
    bench.run(next(page))                                  # ip link set can0 up
    show = bench.run(next(page))                           # ip -details link show can0
    assert "vcan" in show.stdout and "UP" in show.stdout
    # 3. first start by hand: the emulator and the node (lockstep: see real_bench.COMMANDS)
    plant = bench.start(next(page) + " --lockstep")
    fw = None
    try:
        line = plant.stderr.readline()
        assert "ready on" in line, line
        fw_cmd = next(page).replace("--realtime", "--lockstep --lockstep-timeout-ms 3000")
        fw = bench.start(fw_cmd)
        with Client(channel=can_channel, timeout=60.0) as c:
            c.discover(timeout=120.0)
        # 4. check and configure
        r = bench.run(next(page), T)                       # console -c status
        assert "state operational" in r.stdout, r.stdout
        r = bench.run(next(page), T)                       # param get node.joints 'diag.*'
        assert "node.joints = 2" in r.stdout and "diag.late_max_us" in r.stdout
        bench.run(next(page), T)                           # param set ...
        bench.run(next(page), T)                           # param save
        assert (tmp_path / "box" / "flexarm-params.bin").stat().st_size > 0
        # 5. the first move and back
        bench.run(next(page), T)
        bench.run(next(page), T)
        # 7. (before 6: the node started by hand is stopped there) the laptop, its own HOME
        service = [next(page) for _ in range(6)]
        laptop_home = tmp_path / "laptop"
        laptop_home.mkdir()
        laptop = Runner(can_channel, laptop_home, cwd=laptop_home)
        laptop.run(next(page))                             # printf ... > ~/.canrc
        assert f"channel = {can_channel}" in (laptop_home / ".canrc").read_text()
        r = laptop.run(next(page), T)                      # console -c status
        assert "state operational" in r.stdout
        laptop.run(next(page), T)                          # move 10 0 --wait
        laptop.run(next(page), T)                          # param dump bench-params.json
        dump = json.loads((laptop_home / "bench-params.json").read_text())
        assert dump["params"]["ctl.pos_max.j1"] == 1.5 and "diag.overruns" in dump["diagnostics"]
        # 8. load, then the counters
        bench.run(next(page).replace("--timeout 60s", "--timeout 10s"))
        r = bench.run(next(page), T)
        assert "diag.late_max_us" in r.stdout and "diag.overruns" in r.stdout
    finally:
        fw_rc = stop(fw) if fw is not None else None
        stop(plant)
    assert fw_rc[0] == 0, fw_rc[2]
    # 6. the service, into a scratch root; no systemd in the VM: run ExecStart as the unit does
    scratch = Path(tempfile.mkdtemp(prefix="flexarm-root-", dir="/tmp"))
    try:
        _service(bench, service, scratch, can_channel)
    finally:
        subprocess.run(["rm", "-rf", str(scratch)], check=False)


def _service(bench, service, scratch, channel):
    os.chmod(scratch, 0o755)
    for d in ("usr/local/bin", "etc/systemd/system", "var/lib/flexarm-fw"):
        (scratch / d).mkdir(parents=True)
    for cmd in service[:2]:                                # the two installs
        bench.run(cmd.replace(" /usr/local/bin/", f" {scratch}/usr/local/bin/")
                     .replace(" /etc/systemd/system/", f" {scratch}/etc/systemd/system/"))
    unit = scratch / "etc/systemd/system/flexarm-fw@.service"
    text = unit.read_text().replace("/usr/local/bin/flexarm-fw", f"{scratch}/usr/local/bin/flexarm-fw")
    unit.write_text(text)
    verify = service[2].replace("/etc/systemd/system/", f"{scratch}/etc/systemd/system/")
    r = bench.run(verify + " --man=no")
    assert r.stdout.strip() == "" and r.stderr.strip() == "", r.stdout + r.stderr
    # daemon-reload + enable --now: what systemd would start, as it would start it
    exec_start = re.search(r"^ExecStart=(.*)$", text, re.M).group(1)
    state = scratch / "var/lib/flexarm-fw"                 # StateDirectory=flexarm-fw
    os.chown(state, NOBODY, NOBODY)
    argv = shlex.split(exec_start.replace("%i", channel).replace("/var/lib/flexarm-fw", str(state)))
    limits = {k: v for k, v in re.findall(r"^Limit(RTPRIO|MEMLOCK)=(\S+)$", text, re.M)}
    assert limits == {"RTPRIO": "80", "MEMLOCK": "infinity"}
    unit_argv = ["prlimit", "--rtprio=80:80", "--memlock=unlimited:unlimited", "setpriv",
                 f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups", "--", *argv]
    fw = subprocess.Popen(unit_argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with Client(channel=channel, timeout=60.0) as c:
            c.discover(timeout=120.0)
            c.save()
    finally:
        rc, _, journal = stop(fw)                          # journalctl -u flexarm-fw@can0: its stderr
    print(f"service journal:\n{journal}")
    assert rc == 0, journal
    assert "real-time 1 ms (SCHED_FIFO, memory locked) tick" in journal and "not granted" not in journal
    saved = state / f"{channel}.params"
    assert saved.stat().st_size > 0 and saved.stat().st_uid == NOBODY
