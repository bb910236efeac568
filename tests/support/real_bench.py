"""The commands of docs/real-bench.md (every line of its ```sh blocks), for the test that runs
them over vcan (tests/hil/test_real_bench_doc.py) and the quick check that the page and that
test agree (tests/python/hil/test_real_bench_page.py): a command added to the page without
being exercised, or changed, fails the python tier."""
from pathlib import Path

PAGE = Path(__file__).resolve().parents[2] / "docs" / "real-bench.md"

# How each command runs over vcan in the HIL VM (QEMU TCG, no systemd as PID 1). Every
# command is run; the notes say what the test changes and why.
COMMANDS = {
    "make setup": "as is",
    "make fw": "as is",
    "sudo ip link set can0 down": "on the test's vcan; sudo dropped (the VM runs as root)",
    "sudo ip link set can0 type can bitrate 1000000 restart-ms 100":
        "on the test's vcan, where the kernel refuses it: vcan has no bit timing (checked: the "
        "refusal names the missing can link type, not a syntax error)",
    "sudo ip link set can0 up": "on the test's vcan",
    "ip -details link show can0": "on the test's vcan",
    "flexarm-plant run --model two_link --channel can0":
        "with --lockstep: under TCG the emulator cannot answer a SYNC within 800 us",
    "sudo build/host/flexarm-fw --can can0 --realtime --storage ~/flexarm-params.bin":
        "with --lockstep instead of --realtime (the emulator above); --realtime itself runs in "
        "step 6 and in tests/hil/test_realtime.py",
    "flexarm console --channel can0 -c status": "with --timeout 60 (TCG)",
    "flexarm param get node.joints 'diag.*' --channel can0": "with --timeout 60",
    "flexarm param set node.joints=2 ctl.pos_min.j1=-1.5 ctl.pos_max.j1=1.5 --channel can0": "with --timeout 60",
    "flexarm param save --channel can0": "with --timeout 60; the storage file is checked",
    "flexarm move 10 0 --time 2 --wait --channel can0": "with --timeout 60",
    "flexarm move 0 0 --time 2 --wait --channel can0": "with --timeout 60",
    "sudo install -m 0755 build/host/flexarm-fw /usr/local/bin/flexarm-fw": "into a scratch root",
    "sudo install -m 0644 firmware/port/linux/flexarm-fw@.service /etc/systemd/system/": "into a scratch root",
    "systemd-analyze verify /etc/systemd/system/flexarm-fw@can0.service":
        "on the scratch root's unit, its ExecStart pointed at the scratch root's binary",
    "sudo systemctl daemon-reload": "no systemd in the VM: the unit's ExecStart is run as the unit "
                                    "runs it (user nobody, LimitRTPRIO=80, LimitMEMLOCK=infinity, "
                                    "the StateDirectory)",
    "sudo systemctl enable --now flexarm-fw@can0": "as daemon-reload",
    "journalctl -u flexarm-fw@can0 -b": "the service's stderr, what the journal gets",
    "printf '[default]\\ninterface = socketcan\\nchannel = can0\\n' > ~/.canrc": "HOME of the test's laptop",
    "flexarm console -c status": "with --timeout 60",
    "flexarm move 10 0 --time 2 --wait": "with --timeout 60",
    "flexarm param dump bench-params.json": "with --timeout 60; the file is checked",
    "stress-ng --cpu 2 --vm 1 --vm-bytes 128M --timeout 60s": "with --timeout 10s (the tier's time)",
    "flexarm param get 'diag.late*' diag.busy_max_us diag.overruns diag.deadline_miss --channel can0":
        "with --timeout 60",
}


def page_commands(path=PAGE):
    """Every non-empty line of the page's ```sh blocks, in order."""
    out, inside = [], False
    for line in Path(path).read_text().splitlines():
        if line.startswith("```"):
            inside = not inside and line.strip() == "```sh"
            continue
        if inside and line.strip():
            out.append(line.strip())
    return out
