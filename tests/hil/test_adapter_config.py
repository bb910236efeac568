"""The node commands on a real SocketCAN interface configured the way python-can users
configure one: the environment (CAN_INTERFACE, CAN_CHANNEL), python-can's configuration
file (~/.canrc, --can-config FILE), or the options; an adapter that cannot be opened is one
line naming it. Against the conftest's live node (flexarm-fw + the plant on the HIL vcan).
The in-process commands (tests/support/flexarm_cli.py) save a Python start-up each; one
runs as the installed command, with its own environment."""
import json
import os
import subprocess

import pytest

import flexarm_cli
from console_support import FLEXARM, ROOT

CAN_ENV = ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG")


# A heartbeat comes every 1000 lockstep ticks: under a loaded TCG several seconds apart.
T = "60"


@pytest.fixture(scope="module")
def node(live_node):
    r = flexarm_cli.in_process("console", "--channel", live_node.channel, "--timeout", T,
                               "-c", "stop; clear; defaults")
    if r.returncode != 0:
        pytest.fail(f"live node unusable: {r.stderr}")
    return live_node


@pytest.fixture
def home(monkeypatch, tmp_path):
    """No python-can configuration but the test's own (HOME in tmp_path, no CAN_* variables)."""
    for k in CAN_ENV:
        monkeypatch.delenv(k, raising=False)
    h = tmp_path / "home"
    h.mkdir()
    monkeypatch.setenv("HOME", str(h))
    return h


def get_version(*extra):
    return flexarm_cli.in_process("param", "get", "node.protocol_version", "--timeout", T, "--json", *extra)


def test_environment_variables(node, home, monkeypatch):
    monkeypatch.setenv("CAN_INTERFACE", "socketcan")
    monkeypatch.setenv("CAN_CHANNEL", node.channel)
    r = get_version()
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == {"node.protocol_version": node.info.protocol_version}
    # the installed command, with nothing but the environment naming the bus
    r = subprocess.run([*FLEXARM, "console", "--timeout", T, "-c", "status", "--json"],
                       capture_output=True, text=True, env=dict(os.environ), cwd=ROOT, timeout=900)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["results"][0]["state"] == "operational"


def test_canrc_and_can_config_file(node, home, tmp_path):
    (home / ".canrc").write_text(f"[default]\ninterface = socketcan\nchannel = {node.channel}\n")
    r = get_version()
    assert r.returncode == 0, r.stderr
    (home / ".canrc").write_text("[default]\ninterface = socketcan\nchannel = vcan9\n")
    ini = tmp_path / "bench.ini"
    ini.write_text(f"[default]\ninterface = socketcan\nchannel = {node.channel}\nbitrate = 1000000\n")
    r = get_version("--can-config", str(ini))
    assert r.returncode == 0, r.stderr
    r = flexarm_cli.in_process("move", "1", "-", "--time", "0.3", "--wait", "--timeout", T,
                               "--can-config", str(ini), "--json")
    assert r.returncode == 0, r.stderr
    r = flexarm_cli.in_process("move", "0", "-", "--time", "0.3", "--wait", "--timeout", T,
                               "--interface", "socketcan", "--channel", node.channel, "--json")
    assert r.returncode == 0, r.stderr


def test_adapter_that_cannot_be_opened(node, home, monkeypatch):
    for cmd in (["param", "get", "ctl.kp.j1"], ["console", "-c", "status"], ["capture"]):
        r = flexarm_cli.in_process(*cmd, "--interface", "socketcan", "--channel", "can9")
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert r.stderr.startswith(f"flexarm {cmd[0]}: error: cannot open CAN adapter socketcan can9: ")
    # the same from the environment: the adapter is named as python-can's configuration gave it
    monkeypatch.setenv("CAN_CHANNEL", "can9")
    r = get_version()
    assert r.returncode == 2 and "cannot open CAN adapter socketcan can9: " in r.stderr
