"""The node commands' connection options (flexarm.client.connect) take python-can's
configuration as python-can does: --interface/--channel/--bitrate/--bus-kwargs given, else
CAN_INTERFACE/CAN_CHANNEL/CAN_BITRATE/CAN_CONFIG, else python-can's configuration file
(~/.canrc, or --can-config FILE); an adapter that cannot be opened is one line naming it.
Over python-can's `virtual` interface, with the C firmware node (and the plant for moves)
in this process."""
import argparse
import json

import pytest

from flexarm.client.connect import add_connection_arguments, bus_config
from flexarm.sil.rig import SilRig
from flexarm_protocol import params as prm
from flexarm_protocol.cli import UsageError
from flexarm_cli import in_process

CAN_ENV = ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG")
PV = prm.lookup("node.protocol_version")


@pytest.fixture(autouse=True)
def no_can_config(monkeypatch, tmp_path):
    """No python-can configuration but the test's own: empty environment, HOME in tmp_path
    (python-can reads ~/can.conf, ~/.can and ~/.canrc there)."""
    for k in CAN_ENV:
        monkeypatch.delenv(k, raising=False)
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    return home


@pytest.fixture(scope="module")
def rig():
    r = SilRig("two_link", {"seed": 2}).start()
    yield r
    r.close()


def config_of(argv, default_channel=None):
    p = argparse.ArgumentParser()
    add_connection_arguments(p, default_channel=default_channel)
    return bus_config(p.parse_args(argv))


def test_given_options_win_over_environment_and_file(monkeypatch, no_can_config):
    (no_can_config / ".canrc").write_text("[default]\ninterface = virtual\nchannel = from-file\n"
                                          "bitrate = 250000\n")
    monkeypatch.setenv("CAN_CHANNEL", "from-env")
    assert config_of([]) == {"interface": "virtual", "channel": "from-env", "bitrate": 250000}
    monkeypatch.setenv("CAN_BITRATE", "500000")
    monkeypatch.setenv("CAN_INTERFACE", "socketcan")
    assert config_of([]) == {"interface": "socketcan", "channel": "from-env", "bitrate": 500000}
    cfg = config_of(["--interface", "virtual", "--channel", "given", "--bitrate", "1000000",
                     "--bus-kwargs", "receive_own_messages=True", "rx_queue_size=8"])
    assert cfg == {"interface": "virtual", "channel": "given", "bitrate": 1000000,
                   "receive_own_messages": True, "rx_queue_size": 8}


def test_defaults_when_nothing_is_configured():
    assert config_of(["--channel", "can0"]) == {"interface": "socketcan", "channel": "can0"}
    assert config_of([], default_channel="vcan0") == {"interface": "socketcan", "channel": "vcan0"}
    with pytest.raises(UsageError, match="no CAN channel: give --channel"):
        config_of([])


def test_bad_configuration_is_one_line(monkeypatch, tmp_path):
    with pytest.raises(UsageError, match="unknown python-can interface 'nosuch'"):
        config_of(["--interface", "nosuch", "--channel", "x"])
    monkeypatch.setenv("CAN_INTERFACE", "nosuch2")
    with pytest.raises(UsageError, match="unknown python-can interface 'nosuch2' in python-can's"):
        config_of(["--channel", "x"])
    with pytest.raises(UsageError, match="--can-config .*missing.ini: No such file"):
        config_of(["--can-config", str(tmp_path / "missing.ini")])
    with pytest.raises(UsageError, match="--bus-kwargs 'novalue': expected KEY=VALUE"):
        config_of(["--channel", "x", "--bus-kwargs", "novalue"])


def test_param_through_environment_file_and_can_config(rig, monkeypatch, no_can_config, tmp_path):
    want = {"node.protocol_version": PV.from_raw(PV.raw_default)}
    # CAN_INTERFACE / CAN_CHANNEL
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", rig.channel)
    p = in_process("param", "get", "node.protocol_version", "--timeout", "2", "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == want
    # ~/.canrc
    monkeypatch.delenv("CAN_INTERFACE")
    monkeypatch.delenv("CAN_CHANNEL")
    (no_can_config / ".canrc").write_text(f"[default]\ninterface = virtual\nchannel = {rig.channel}\n")
    p = in_process("param", "get", "node.protocol_version", "--timeout", "2", "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == want
    # --can-config FILE instead of ~/.canrc (which now names a channel nobody is on)
    (no_can_config / ".canrc").write_text("[default]\ninterface = virtual\nchannel = nobody\n")
    ini = tmp_path / "bench.ini"
    ini.write_text(f"[default]\ninterface = virtual\nchannel = {rig.channel}\nbitrate = 1000000\n")
    p = in_process("param", "get", "node.protocol_version", "--timeout", "2", "--can-config", ini, "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == want


def test_every_node_command_takes_the_configuration(rig, monkeypatch, tmp_path):
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", rig.channel)
    p = in_process("console", "--timeout", "2", "-c", "status", "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["ok"] is True
    p = in_process("move", "2", "-", "--time", "0.3", "--wait", "--timeout", "2", "--json")
    assert p.returncode == 0, p.stderr
    p = in_process("capture", "--length", "32", "--csv", tmp_path / "c.csv", "--timeout", "2", "--json")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "c.csv").exists()


@pytest.mark.parametrize("command", [["console", "-c", "status"], ["param", "get", "ctl.kp.j1"],
                                     ["move", "1"], ["capture"], ["identify", "--joint", "1"]])
def test_adapter_that_cannot_be_opened_is_one_line_naming_it(command):
    # socketcan on an interface that does not exist (and, on a kernel without CAN, a socket
    # family that does not): python-can cannot open it
    p = in_process(*command, "--interface", "socketcan", "--channel", "can9", "--bitrate", "500000")
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1, p.stderr
    assert f"flexarm {command[0]}: error: cannot open CAN adapter socketcan can9 at 500000 bit/s: " in p.stderr
    assert p.stdout == ""


def test_sil_and_a_bus_together_are_refused():
    p = in_process("param", "get", "ctl.kp.j1", "--sil", "two_link", "--interface", "virtual")
    assert p.returncode == 2 and p.stderr.count("\n") == 1
    assert "give --sil MODEL or --interface, not both" in p.stderr
