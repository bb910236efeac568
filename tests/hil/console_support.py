"""Helpers of the console HIL tests: the flexarm CLI against the conftest's live node
(flexarm.hil.node: build/host/flexarm-fw + `flexarm-plant run`, lockstep, on the HIL
interface), and the emulator's reference modes."""
import json
import subprocess
import sys
from pathlib import Path

import flexarm_cli
import pytest

ROOT = Path(__file__).resolve().parents[2]
PLANT = ROOT / ".venv" / "bin" / "flexarm-plant"
FLEXARM = [sys.executable, "-m", "flexarm.cli"]


def _answer_timeout(args):
    # under TCG a lockstep tick takes ~10 ms and heartbeats come ~1 s apart: answer timeout 5 s
    return (*args, "--timeout", "5") if "--channel" in args and "--timeout" not in args else args


def flexarm(*args, timeout=900):
    args = _answer_timeout(args)
    return subprocess.run([*FLEXARM, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT)


def flexarm_in_process(*args):
    """flexarm(*args) in this process (flexarm_cli.in_process): for tests of many short commands."""
    return flexarm_cli.in_process(*_answer_timeout(args))


def ready(live_node):
    """The live node at rest, no latched faults, default parameters (the tests change them)."""
    r = flexarm("console", "--channel", live_node.channel, "-c", "stop; clear; defaults")
    if r.returncode != 0:
        pytest.fail(f"live node unusable: {r.stderr}")
    return live_node


def plant_modes(*config):
    cfg = []
    for kv in config:
        cfg += ["--config", kv]
    r = subprocess.run([str(PLANT), "modes", "--model", "two_link", *cfg, "--json"],
                       capture_output=True, text=True, check=True)
    return json.loads(r.stdout)
