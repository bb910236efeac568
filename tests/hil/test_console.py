"""The console against the real firmware binary and the plant node on the HIL vcan
interface, all on one live node (one bring-up: each costs 20-40 s under TCG): scripted
sessions (-c, FILE, --json) and the non-interactive equivalents, bad input, node absence,
`flexarm identify` against `flexarm-plant modes`, and an interactive pseudo-terminal session.
The bad-input commands and the parameter snapshots run flexarm.cli.main in this process
(tests/support/flexarm_cli.py): nine Python start-ups fewer, about 90 s under TCG.

identify: each two-link mode within 1 % in frequency and 15 % in damping ratio of
`flexarm-plant modes` (same pose, joints in their velocity loops during the ring-down),
from one pulse of at most 5 s; then the shaper it tunes is applied."""
import json

import pytest

from console_pty import PtySession
from console_support import ROOT, flexarm, flexarm_in_process, plant_modes, ready


@pytest.fixture(scope="module")
def node(live_node):
    return ready(live_node)


def snapshot(node, tmp_path, name):
    r = flexarm_in_process("param", "dump", str(tmp_path / name), "--channel", node.channel, "--json")
    assert r.returncode == 0, r.stderr
    return json.loads((tmp_path / name).read_text())["params"]


def test_scripted_session(node, tmp_path):
    r = flexarm("console", "--channel", node.channel, "--json", "-c",
                f"status; set ctl.kp.j1 25; get ctl.kp.j1; diff; move 5 10 --time 0.5 --record-s 1.5; wait; "
                f"capture --csv {tmp_path / 'c.csv'}; plot {tmp_path / 'p.png'}; defaults")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    cmds = [x["command"] for x in out["results"]]
    assert cmds == ["status", "set", "get", "diff", "move", "wait", "capture", "plot", "defaults"]
    status = out["results"][0]
    assert status["state"] == "operational" and status["faults"] == []
    assert out["results"][2]["values"]["ctl.kp.j1"] == 25
    assert "ctl.kp.j1" in out["results"][3]["differences"]
    cap = out["results"][6]
    assert abs(cap["final_angles_deg"]["angle.j1"] - 5) < 0.3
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
    doc["params"]["ctl.kp.j2"] = -7
    bad.write_text(json.dumps(doc))
    (tmp_path / "notjson.json").write_text("{ not json")
    for args in (["console", "-c", "set ctl.kp.j1 30 ctl.kp.j2 -1"],
                 ["console", "-c", "frobnicate"],
                 ["console", "-c", "get ctl.nope"],
                 ["param", "set", "ctl.kp.j1", "99999999"],
                 ["param", "restore", str(bad)],
                 ["param", "restore", str(tmp_path / "notjson.json")],
                 ["move", "500"]):
        r = flexarm_in_process(*args, "--channel", node.channel)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert r.stderr.count("\n") == 1, r.stderr
    assert snapshot(node, tmp_path, "after.json") == before


def test_node_absent_is_one_line(node):
    r = flexarm("param", "get", "ctl.kp.j1", "--channel", node.channel, "--node-id", "7",
                "--timeout", "0.5")
    assert r.returncode == 2 and "node absent" in r.stderr and r.stderr.count("\n") == 1
    r = flexarm("console", "--channel", "vcan9", "-c", "status")
    assert r.returncode == 2 and r.stderr.count("\n") == 1


def test_identify_matches_plant_modes_and_tunes_the_shaper(node, tmp_path):
    r = flexarm("identify", "--channel", node.channel, "--joint", "1", "--json", "--apply",
                "--png", str(tmp_path / "id.png"))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    # the modes of the pose the arm rang down in (the node's start-up hold may have moved it)
    truth = plant_modes(f"elbow_deg={180.0 - out['pose_deg'][1]}", "joints=servo")
    values = out["shaper"]
    res = out
    assert res["excitation"]["duration_s"] <= 5.0
    assert len(res["modes"]) == len(truth["frequencies_hz"]) == 2
    for m, f, z in zip(res["modes"], truth["frequencies_hz"], truth["damping_ratios"]):
        assert abs(m["frequency_hz"] / f - 1) < 0.01, (m, f)
        assert abs(m["damping_ratio"] / z - 1) < 0.15, (m, z)
        assert m["frequency_hz_std"] >= 0 and m["damping_ratio_std"] >= 0
    assert abs(values["shaper.f1_hz"] - res["modes"][0]["frequency_hz"]) < 0.01
    assert abs(values["shaper.f2_hz"] - res["modes"][1]["frequency_hz"]) < 0.01


def test_autotune_matches_plant_modes_over_elbow_angles(node, tmp_path):
    """`flexarm autotune` over vcan: the identified table within 1 % in frequency and 15 % in
    damping of `flexarm-plant modes` at the tuned angles (the poses measured during the
    ring-downs), the interpolated modes between breakpoints within 2 % in frequency; the
    table is written and saved, the before/after runs plotted."""
    import math
    png = tmp_path / "autotune.png"
    # three identifications, moves and a verify at 30-45 lockstep ticks per second: a guard, not a speed check
    r = flexarm("autotune", "--channel", node.channel, "--elbows", "90,135,180", "--png", str(png), "--json",
                timeout=2400)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["saved"] and png.read_bytes()[:4] == b"\x89PNG"
    for e, modes in out["rows"]:
        truth = plant_modes(f"elbow_deg={e}", "joints=servo")
        for (f, z), ft, zt in zip(modes, truth["frequencies_hz"], truth["damping_ratios"]):
            assert abs(f / ft - 1) < 0.01 and abs(z / zt - 1) < 0.15, (e, f, ft, z, zt)
    from flexarm.binding import core
    rows = out["rows"]
    table = core.sched_table([math.radians(e) for e, _ in rows], [m for _, m in rows])
    for e in (112.5, 157.5):
        truth = plant_modes(f"elbow_deg={e}", "joints=servo")
        for (f, _z), ft in zip(core.sched_modes_at(table, math.radians(e)), truth["frequencies_hz"]):
            assert abs(f / ft - 1) < 0.02, (e, f, ft)
    assert set(out["residual"]) == {"tip_acc.j1", "tip_acc.j2"}
    r = flexarm_in_process("param", "--channel", node.channel, "--json", "get", "shaper.schedule.points")
    assert r.returncode == 0 and json.loads(r.stdout)["shaper.schedule.points"] == 3


def test_interactive_console(node, tmp_path):
    s = PtySession(["console", "--channel", node.channel, "--timeout", "5"],
                   env={"FLEXARM_CONSOLE_HISTORY": str(tmp_path / "hist")}, cwd=ROOT)
    try:
        s.expect(r"state operational", timeout=120)
        s.expect(r"flexarm>")
        s.send("get ctl.mode.j\t")
        s.send("1\r")
        s.expect(r"ctl\.mode\.j1 = \w+", timeout=60)
        s.send("set ctl.kp.j1 -1\r")
        s.expect(r"error: set: ctl\.kp\.j1: -1 outside", timeout=60)
        s.send("move 3 --time 0.3; wait\r")
        s.expect(r"idle \(state operational\)", timeout=120)
        s.send("status\r")
        s.expect(r"bus ticks \d+", timeout=60)
        s.expect(r"flexarm>")
        s.send("\x04")
        assert s.close(timeout=60) == 0
    finally:
        if s.proc.poll() is None:
            s.proc.terminate()
