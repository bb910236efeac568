"""docs/real-bench.md over vcan: the page's bus commands with can0 replaced by the HIL VM's
interface and without sudo (the VM runs as root); the others are in
tests/python/cli/test_real_bench_page.py.

Under QEMU TCG the Python plant cannot answer a 1 kHz real-time tick, so the node started
with the page's command line (--realtime) serves `param get` and `console -c status`, and
for the move the node runs with the same options in --lockstep (the plant sets the pace).
The CLI runs at SCHED_FIFO 85 beside the real-time node (chrt): in the VM's one slow CPU an
ordinary process gets only what real-time throttling leaves.
"""
import json
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python" / "cli"))
from test_real_bench_page import page_commands  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = ROOT / ".venv" / "bin"


def page(cmd_start, channel):
    """The page's command that starts with cmd_start, can0 -> channel, sudo dropped."""
    hits = [c for c in page_commands() if c.startswith(cmd_start)]
    assert len(hits) == 1, (cmd_start, page_commands())
    argv = shlex.split(hits[0].replace("can0", channel))
    if argv[0] == "sudo":
        argv = argv[1:]
    if argv[0] == "flexarm":
        argv[0] = str(VENV_BIN / "flexarm")
    return argv


def fifo(argv):
    return [shutil.which("chrt") or "chrt", "-f", "85", *argv]


def stop(p, timeout=60):
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def test_ip_link_lines(can_channel):
    r = subprocess.run(page("sudo ip link set can0 type can bitrate", can_channel), capture_output=True,
                       text=True, timeout=60)
    # vcan has no bit timing: the kernel refuses the request, the syntax is accepted
    assert r.returncode != 0 and "Operation not supported" in r.stderr, r.stderr
    assert "Error: either" not in r.stderr and "Usage" not in r.stderr, r.stderr
    r = subprocess.run(page("sudo ip link set can0 up", can_channel), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "UP" in (Path("/sys/class/net") / can_channel / "operstate").read_text().upper() or \
        "UP" in subprocess.run(["ip", "link", "show", can_channel], capture_output=True, text=True).stdout


def test_node_by_hand_param_get_console_move(can_channel, tmp_path):
    fw_argv = page("build/host/flexarm-fw", can_channel)
    assert "--realtime" in fw_argv
    # the page's paths are relative to the repository; --storage params.bin in a scratch directory
    fw_argv = [str(ROOT / fw_argv[0]), *fw_argv[1:]]
    fw = subprocess.Popen(fw_argv, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(2.0)
        assert fw.poll() is None, fw.stderr.read()
        r = subprocess.run(fifo(page("flexarm param get", can_channel) + ["--json", "--timeout", "20"]),
                           capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stderr
        got = json.loads(r.stdout)
        assert got["node.joints"] == 2 and {"diag.late_lt50us", "diag.late_max_us"} <= set(got)
        late = [got[n] for n in ("diag.late_lt50us", "diag.late_lt100us", "diag.late_lt200us",
                                 "diag.late_lt500us", "diag.late_lt1000us", "diag.late_overrun")]
        assert sum(late) > 0, got            # the real-time port measures
        r = subprocess.run(fifo(page("flexarm console", can_channel)), capture_output=True, text=True,
                           timeout=900)
        assert r.returncode == 0, r.stderr
        assert [ln for ln in r.stdout.splitlines() if ln.startswith("tick late <50us ")], r.stdout
    finally:
        rc, _, err = stop(fw)
    assert rc == 0, err
    assert "storage params.bin" in err, err
    assert len([ln for ln in err.splitlines() if "realtime:" in ln]) == 1, err

    # the move: the arm is the emulated one, so lockstep
    plant = subprocess.Popen([str(VENV_BIN / "flexarm-plant"), "run", "--model", "two_link", "--channel",
                              can_channel, "--lockstep", "--config", "noise=false"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    fw = None
    try:
        line = plant.stderr.readline()
        assert "ready on" in line, line + plant.stderr.read()
        lock_argv = [a for a in fw_argv if a != "--realtime"] + ["--lockstep", "--lockstep-timeout-ms", "20000"]
        fw = subprocess.Popen(lock_argv, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        r = subprocess.run(page("flexarm move", can_channel) + ["--timeout", "60", "--json"],
                           capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stderr
        res = json.loads(r.stdout)
        assert res, r.stdout
    finally:
        if fw is not None:
            rc, _, err = stop(fw)
            assert rc == 0, err
        stop(plant)
