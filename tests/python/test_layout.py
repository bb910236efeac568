"""tools/check_layout.py (`make check-layout`): passes on this tree and names each kind of violation."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CHECK = ROOT / "tools" / "check_layout.py"


def run(root):
    return subprocess.run([sys.executable, str(CHECK), "--root", str(root)], capture_output=True, text=True)


def test_this_tree_keeps_the_layout():
    r = run(ROOT)
    assert r.returncode == 0, r.stderr


def write(root, rel, text):
    p = root / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)


def test_each_violation_is_one_line_naming_the_file(tmp_path):
    write(tmp_path, "sim_plant/model.py", "import numpy\nfrom flexarm.client import Client\n")
    write(tmp_path, "protocol/flexarm_protocol/codec.py", "import sim_plant\n")
    write(tmp_path, "firmware/core/fx.h", "#include <stdint.h>\n")
    write(tmp_path, "firmware/core/ctl.c", '#include "fx.h"\n#include <stdio.h>\n#include "hal.h"\n')
    write(tmp_path, "firmware/port/linux/port_can.h", "\n")
    write(tmp_path, "firmware/app/node.c", '#include "hal.h"\n#include "port_can.h"\n')
    for i in range(11):
        write(tmp_path, f"host/flexarm/m{i}.py", "")
    write(tmp_path, "host/flexarm/sil/__init__.py", "from x import y\n")
    r = run(tmp_path)
    assert r.returncode == 1
    lines = r.stderr.splitlines()
    expected = ["sim_plant/model.py:2: imports flexarm.client", "flexarm_protocol/codec.py:1: imports sim_plant",
                "firmware/core/ctl.c:2: includes <stdio.h>", 'firmware/core/ctl.c:3: includes "hal.h"',
                "firmware/app/node.c:2: includes the port header port_can.h", "11 top-level modules",
                "host/flexarm/sil: no __init__.py docstring"]
    for e in expected:
        assert sum(e in line for line in lines) == 1, (e, lines)
    assert len(lines) == len(expected), lines
