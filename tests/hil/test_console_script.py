"""The console scripted (-c, FILE, --json) and its non-interactive equivalents against the
real firmware binary and the plant node on the HIL vcan interface."""
import json

import pytest

from console_support import flexarm, ready


@pytest.fixture(scope="module")
def node(live_node):
    return ready(live_node)


def snapshot(node, tmp_path, name):
    r = flexarm("param", "dump", str(tmp_path / name), "--channel", node.channel, "--json")
    assert r.returncode == 0, r.stderr
    return json.loads((tmp_path / name).read_text())["params"]


def test_scripted_session(node, tmp_path):
    r = flexarm("console", "--channel", node.channel, "--json", "-c",
                f"status; set ctl.kp.j0 25; get ctl.kp.j0; diff; move 5 10 --time 0.5; wait; "
                f"capture --csv {tmp_path / 'c.csv'}; plot {tmp_path / 'p.png'}; defaults")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    cmds = [x["command"] for x in out["results"]]
    assert cmds == ["status", "set", "get", "diff", "move", "wait", "capture", "plot", "defaults"]
    status = out["results"][0]
    assert status["state"] == "operational" and status["faults"] == []
    assert out["results"][2]["values"]["ctl.kp.j0"] == 25
    assert "ctl.kp.j0" in out["results"][3]["differences"]
    cap = out["results"][6]
    assert abs(cap["final_angles_deg"]["angle.j0"] - 5) < 0.3
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"


def test_script_file_and_record(node, tmp_path):
    script = tmp_path / "session.txt"
    script.write_text(f"# bus log while moving\nrecord {tmp_path / 'bus.log'}\nmove 0 0 --time 0.4; wait\n"
                      "record stop\n")
    r = flexarm("console", "--channel", node.channel, str(script), "--json")
    assert r.returncode == 0, r.stderr
    rec = json.loads(r.stdout)["results"][-1]
    assert rec["frames"] > 100
    lines = (tmp_path / "bus.log").read_text().splitlines()
    assert len(lines) == rec["frames"] and lines[0].startswith("(")   # candump -L


def test_bad_input_one_line_and_nothing_changes(node, tmp_path):
    before = snapshot(node, tmp_path, "before.json")
    bad = tmp_path / "bad.json"
    doc = json.loads((tmp_path / "before.json").read_text())
    doc["params"]["ctl.kp.j1"] = -7
    bad.write_text(json.dumps(doc))
    for args in (["console", "-c", "set ctl.kp.j0 30 ctl.kp.j1 -1"],
                 ["console", "-c", "frobnicate"],
                 ["console", "-c", "get ctl.nope"],
                 ["param", "set", "ctl.kp.j0", "99999999"],
                 ["param", "restore", str(bad)],
                 ["move", "500"]):
        r = flexarm(*args, "--channel", node.channel)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert r.stderr.count("\n") == 1, r.stderr
    assert snapshot(node, tmp_path, "after.json") == before


def test_node_absent_is_one_line(node):
    r = flexarm("param", "get", "ctl.kp.j0", "--channel", node.channel, "--node-id", "7",
                "--timeout", "0.5")
    assert r.returncode == 2 and "node absent" in r.stderr and r.stderr.count("\n") == 1
    r = flexarm("console", "--channel", "vcan9", "-c", "status")
    assert r.returncode == 2 and r.stderr.count("\n") == 1
