"""docs/real-bench.md: every command of its "What you do with it" block is exercised; here
the ones that need no CAN (the builds, the flash script's refusal, the systemd unit, the
firmware's real-time options), in tests/hil/test_real_bench.py the ones on the bus.
Outside the HIL VM this kernel has no SocketCAN: flexarm-fw's option parsing is checked up
to the point where it opens the interface (exit 1, not the usage exit 2)."""
import configparser
import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
PAGE = ROOT / "docs" / "real-bench.md"
UNIT = ROOT / "tools" / "systemd" / "flexarm-node.service"
FW = ROOT / "build" / "host" / "flexarm-fw"

# every command of the page's first block -> the test that runs it
EXERCISED = {
    "make setup": "make setup itself (every tier depends on it; tools/setup.sh)",
    "make fw": "test_make_fw",
    "make target && make flash": "test_make_target_and_flash",
    "sudo ip link set can0 type can bitrate 1000000": "tests/hil/test_real_bench.py",
    "sudo ip link set can0 up": "tests/hil/test_real_bench.py",
    "build/host/flexarm-fw --can can0 --realtime --storage params.bin": "tests/hil/test_real_bench.py",
    "sudo systemctl enable --now flexarm-node": "test_systemd_unit_verifies",
    "flexarm param get node.schema_crc node.joints 'diag.*' --channel can0": "tests/hil/test_real_bench.py",
    'flexarm console --channel can0 -c "status"': "tests/hil/test_real_bench.py",
    "flexarm move 5 10 --time 0.5 --wait --channel can0": "tests/hil/test_real_bench.py",
}


def page_commands():
    """The commands of the first ```sh block after "## What you do with it" (comments cut)."""
    text = PAGE.read_text()
    section = text.split("## What you do with it", 1)[1]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    cmds = []
    for line in block.splitlines():
        cmd = line.split(" #", 1)[0].strip()
        if cmd:
            cmds.append(cmd)
    return cmds


def test_page_commands_are_all_exercised():
    assert PAGE.read_text().splitlines()[2] == "## What you do with it"
    assert page_commands() == list(EXERCISED), "a command of docs/real-bench.md without a test"
    readme = (ROOT / "docs" / "README.md").read_text()
    assert "[real-bench.md](real-bench.md)" in readme


def test_make_fw():
    r = subprocess.run(["make", "fw"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert FW.is_file() and os.access(FW, os.X_OK)


def test_make_target_and_flash(tmp_path):
    """make target + make flash as a dry run (the recipes resolve), and the flash script's
    one-line reason where there is no board (no ELF / no ST-LINK probe)."""
    r = subprocess.run(["make", "-n", "target", "flash"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "tools/target/flash.sh build/target/flexarm.elf" in r.stdout
    r = subprocess.run(["bash", "tools/target/flash.sh", str(tmp_path / "flexarm.elf")], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith("flash: ") and ("missing (run make target)" in r.stderr
                                              or "openocd not installed" in r.stderr), r.stderr


def unit_exec_start():
    cp = configparser.ConfigParser(strict=False, interpolation=None)
    cp.optionxform = str
    cp.read_string(UNIT.read_text())
    return cp, shlex.split(cp["Service"]["ExecStart"])


def test_systemd_unit_verifies(tmp_path):
    """The unit as installed (flexarm-fw in /usr/local/bin) with the binary this tree built:
    systemd-analyze verify where it exists; its keys in any case."""
    cp, argv = unit_exec_start()
    svc = cp["Service"]
    assert argv[0] == "/usr/local/bin/flexarm-fw"
    assert "--start-safe" in argv      # a restarted service does not move until CLEARed
    assert svc["LimitRTPRIO"] == "99" and svc["LimitMEMLOCK"] == "infinity" and svc["CPUAffinity"]
    assert "ip link set can0 type can bitrate 1000000" in UNIT.read_text()
    assert cp["Install"]["WantedBy"] == "multi-user.target"
    analyze = shutil.which("systemd-analyze")
    if analyze is None:
        return   # the flags are checked against the binary below
    text = UNIT.read_text().replace("/usr/local/bin/flexarm-fw", str(FW))
    ip = shutil.which("ip")
    assert ip, "iproute2 missing (make setup)"
    text = text.replace("/usr/sbin/ip", ip)
    unit = tmp_path / "flexarm-node.service"
    unit.write_text(text)
    r = subprocess.run([analyze, "verify", str(unit)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "flexarm-node.service" not in r.stderr, r.stderr


def test_unit_exec_start_flags_are_accepted():
    """ExecStart's options parse: the binary goes on to open the interface (exit 1 here,
    where the kernel has no SocketCAN or no can0), never the usage error (exit 2)."""
    _, argv = unit_exec_start()
    r = subprocess.run([str(FW), *argv[1:]], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1, r.stderr
    assert "SocketCAN" in r.stderr or "can0" in r.stderr, r.stderr


def test_realtime_options():
    r = subprocess.run([str(FW), "--help"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and "--realtime" in r.stdout and "--rt-priority P" in r.stdout
    for argv, why in ((["--realtime", "--lockstep"], "exclude each other"),
                      (["--realtime", "--rt-priority", "0"], "--rt-priority must be 1..99"),
                      (["--rt-priority", "100"], "--rt-priority must be 1..99")):
        r = subprocess.run([str(FW), "--can", "vcan0", *argv], capture_output=True, text=True, timeout=30)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and why in r.stderr, (argv, r.stderr)
