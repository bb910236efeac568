"""The console against the real C firmware node and the plant node on a python-can virtual
bus (flexarm.sil.rig), through flexarm.client: scripted sessions, dump/restore, bad input
that changes nothing, motion and capture, bus recording (identify and the shaper:
test_console_identify.py)."""
import json
import math
import subprocess
import sys

import can
import numpy as np
import pytest

from flexarm.console import capture as console_capture, commands as console_commands, tune as console_tune, view as console_view  # noqa: F401
from flexarm_protocol import params as prm
from flexarm_protocol import codec as protocol
from flexarm.console.session import ConsoleError, Session
from flexarm.sil.rig import SilRig

_m = prm.lookup("ctl.mode.j1")
DEFAULT_MODE = _m.from_raw(_m.raw_default)


@pytest.fixture
def rig():
    r = SilRig("two_link", {"seed": 4}).start()
    yield r
    r.close()


@pytest.fixture
def session(rig):
    c = rig.client()
    c.discover()
    lines = []
    s = Session(c, out=lines.append, bus_factory=rig.bus)
    s.lines = lines
    yield s
    if getattr(s, "recording", None):
        s.execute("record stop")
    c.close()


def snapshot(c):
    return {p.name: c.get(p.name) for p in prm.PARAMS if not (p.ro or p.live)}


def test_set_diff_save_load_defaults(session):
    s, c = session, session.client
    s.execute("set ctl.kp.j1 25 ctl.ka=-0.5; diff")
    assert c.get("ctl.kp.j1") == 25 and c.get("ctl.ka.j3") == -0.5
    diff = s.results[-1]["differences"]
    assert set(diff) == {"ctl.kp.j1", "ctl.ka.j1", "ctl.ka.j2", "ctl.ka.j3"}
    s.execute("save; diff")
    assert s.results[-1]["differences"] == {} and s.results[-1]["against"] == "saved"
    s.execute("set ctl.kp.j2 7; load")
    assert c.get("ctl.kp.j2") == 20
    s.execute("defaults; diff ctl.kp")
    assert set(s.results[-1]["differences"]) == {"ctl.kp.j1"}
    assert c.get("ctl.kp.j1") == 20


def test_dump_restore_and_malformed_dumps_change_nothing(session, tmp_path):
    s, c = session, session.client
    s.execute(f"set ctl.kp.j1 31 shaper.f1_hz 1.5; dump {tmp_path / 'a.json'}")
    s.execute("defaults")
    s.execute(f"restore {tmp_path / 'a.json'}")
    assert c.get("ctl.kp.j1") == 31 and c.get("shaper.f1_hz") == 1.5
    good = json.loads((tmp_path / "a.json").read_text())
    before = snapshot(c)
    bad_docs = {
        "notjson.json": "{ nope",
        "wrongfmt.json": json.dumps({"format": "x", "params": {}}),
        "schema.json": json.dumps({**good, "schema_crc": "0x00000000"}),
        "unknown.json": json.dumps({**good, "params": {**good["params"], "ctl.nope": 1}}),
        "range.json": json.dumps({**good, "params": {**good["params"], "ctl.kp.j1": 1, "ctl.kp.j2": -3}}),
        "ro.json": json.dumps({**good, "params": {**good["params"], "node.schema_crc": 1}}),
        "type.json": json.dumps({**good, "params": {**good["params"], "ctl.mode.j1": "turbo"}}),
    }
    for name, text in bad_docs.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(ConsoleError) as exc:
            s.execute(f"restore {tmp_path / name}")
        assert "\n" not in str(exc.value)
        assert snapshot(c) == before, name
    with pytest.raises(ConsoleError, match="cannot read"):
        s.execute(f"restore {tmp_path / 'missing.json'}")


def test_bad_values_change_nothing_on_the_node(session):
    s, c = session, session.client
    before = snapshot(c)
    for line in ("set ctl.kp.j1 30 ctl.kp.j2 -1", "set ctl.kp.j1 30 nope 1", "mode 5 pd",
                 "move 400 0", "set shaper.z1 2"):
        with pytest.raises(ConsoleError):
            s.execute(line)
    assert snapshot(c) == before
    assert not any(c.status(fresh=True)["moving"])


def test_move_wait_capture_plot_record(session, tmp_path):
    s = session
    log = tmp_path / "bus.log"
    s.execute(f"record {log}; move 10 -20 --time 0.8; wait; capture --label a --csv {tmp_path / 'a.csv'}")
    s.execute(f"move 0 0 --time 0.8; wait; capture --label b; record stop; plot {tmp_path / 'r.png'}")
    cap = [r for r in s.results if r["command"] == "capture"]
    assert abs(cap[0]["final_angles_deg"]["angle.j1"] - 10) < 0.3
    assert abs(cap[0]["final_angles_deg"]["angle.j2"] + 20) < 0.6
    assert abs(cap[1]["final_angles_deg"]["angle.j1"]) < 0.3
    assert cap[0]["peak_tip_acc"]["tip_acc.j2"] > 0.1
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"
    rows = (tmp_path / "a.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,angle.j1 (rad)") and len(rows) == 2049
    rec = [r for r in s.results if r["command"] == "record"][-1]
    frames = list(can.LogReader(str(log)))
    assert len(frames) == rec["frames"] > 1000
    ids = {f.arbitration_id for f in frames}
    assert protocol.can_id("SYNC") in ids and protocol.can_id("COMMAND") in ids
    # decodes with the DBC
    sync = next(f for f in frames if f.arbitration_id == protocol.can_id("SYNC"))
    protocol.decode("SYNC", sync.data)


def test_record_blf(session, tmp_path):
    s = session
    s.execute(f"record {tmp_path / 'b.blf'} --seconds 0.3")
    frames = list(can.BLFReader(str(tmp_path / "b.blf")))
    assert len(frames) == s.results[-1]["frames"] > 10


def test_monitor_runs_within_bus_budget(session):
    from rich.console import Console
    import io
    buf = io.StringIO()
    session.rich_console = Console(file=buf, width=140, force_terminal=False)
    session.execute("monitor --count 3 --rate 2")     # refreshes counted, not timed: any node speed
    r = session.results[-1]
    assert r["refreshes"] == 3
    assert 0 < r["bus_load_fraction"] < 0.05
    assert "angle deg" in buf.getvalue() and "operational" in buf.getvalue()
    assert set(r["last"]["values"]) >= {"angle.j1", "tip_acc.j2", "command.j1", "reference.j2"}


def cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "flexarm.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_cli_scripted_console_and_file(tmp_path):
    script = tmp_path / "s.txt"
    script.write_text("# a session\nset ctl.kp.j1 22\nget ctl.kp.j1; move 5 --time 0.5\nwait\ncapture\n")
    p = cli("console", "--sil", "two_link", str(script), "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["ok"] and [r["command"] for r in out["results"]] == ["set", "get", "move", "wait", "capture"]
    assert out["results"][1]["values"]["ctl.kp.j1"] == 22
    p = cli("console", "--sil", "two_link", "-c", "get ctl.kp.j1; get ctl.nope; get ctl.kp.j2")
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "unknown parameter 'ctl.nope'" in p.stderr
    assert "ctl.kp.j1 = 20" in p.stdout and "ctl.kp.j2" not in p.stdout


def test_cli_param_and_node_absent():
    p = cli("param", "get", "ctl.kp.j1", "ctl.mode.j2", "--sil", "two_link", "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == {"ctl.kp.j1": 20.0, "ctl.mode.j2": DEFAULT_MODE}
    p = cli("param", "set", "ctl.kp.j1", "-4", "--sil", "two_link")
    assert p.returncode == 2 and "outside" in p.stderr and p.stderr.count("\n") == 1
    p = cli("param", "get", "ctl.kp.j1", "--channel", "nobody-here", "--interface", "virtual",
            "--timeout", "0.3")
    assert p.returncode == 2 and "node absent" in p.stderr and p.stderr.count("\n") == 1
    p = cli("move", "10", "--channel", "nobody-here", "--interface", "virtual", "--timeout", "0.3")
    assert p.returncode == 2 and "node absent" in p.stderr


def test_cli_move_and_capture(tmp_path):
    p = cli("capture", "--sil", "two_link", "--move", "8,4", "--time", "0.6", "--csv",
            str(tmp_path / "c.csv"), "--png", str(tmp_path / "c.png"), "--json")
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)["results"]
    assert abs(res[2]["final_angles_deg"]["angle.j1"] - 8) < 0.3
    assert (tmp_path / "c.png").exists() and (tmp_path / "c.csv").exists()
    p = cli("move", "3", "-", "--time", "0.4", "--wait", "--sil", "two_link", "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["results"][0]["targets_rad"] == {"0": math.radians(3)}


def test_node_stops_answering_mid_session_is_one_line_and_changes_nothing(rig):
    """The node goes silent after discovery (firmware loop stopped): each command that needs
    it fails with one line naming the timeout; the node's RAM values are as before."""
    c = rig.client()
    c.discover()
    c.timeout = 0.3
    s = Session(c, out=lambda *_: None, bus_factory=rig.bus)
    s.execute("get ctl.kp.j1")
    rig.firmware.stop()                           # firmware loop ends; the node object stays
    node = rig.firmware.node
    before = {n: node.get(n) for n in ("ctl.kp.j1", "ctl.mode.j2", "shaper.f1_hz")}
    for line in ("set ctl.kp.j1 33", "mode 1 pd", "defaults", "status", "move 5 5"):
        with pytest.raises(ConsoleError) as exc:
            s.execute(line)
        msg = str(exc.value)
        assert "\n" not in msg and ("not answering" in msg or "absent" in msg), (line, msg)
    assert {n: node.get(n) for n in before} == before
    c.close()


def test_shaper_verify_default_move_from_rest(session, tmp_path):
    """`shaper verify` with its default move from the default pose: each run starts with the
    arm at rest (tip vibration below --rest-acc, waited for), or says it is not."""
    s, c = session, session.client
    s.execute(f"shaper verify --png {tmp_path / 'verify.png'}")
    r = s.results[-1]
    assert len(r["measured"]) == 2 and all(np.isfinite(m) for _, m in r["measured"])
    assert [line for line in s.lines if "at rest (tip vibration" in line][:2]
    assert c.get("ctl.mode.j1") == DEFAULT_MODE
    with pytest.raises(ConsoleError, match="not at rest: tip vibration .* above 1e-06 m/s\\^2"):
        s.execute("shaper verify --rest-acc 1e-6")


def test_shaper_tune_over_elbow_angles(rig, session, tmp_path):
    """`shaper tune`: identify at each elbow angle, write and save the table, verify before
    and after. The identified table within 1 % in frequency and 15 % in damping of the
    emulated arm's modes at the tuned angles (joints in their velocity loops, at the pose
    measured during each ring-down); the firmware's interpolation between breakpoints within
    2 % in frequency; the pose and the modes restored."""
    s, c = session, session.client
    plant = rig.plant.arm                         # the session's rig: the emulated arm itself
    start = [c.get(f"ctl.mode.j{j + 1}") for j in range(2)]
    s.execute(f"shaper tune --elbows 90,135,180 --png {tmp_path / 'tune.png'}")
    r = s.results[-1]
    assert r["saved"] and (tmp_path / "tune.png").read_bytes()[:4] == b"\x89PNG"
    assert any(line.startswith("[3/3] elbow") for line in s.lines)          # progress shown
    for e, modes in r["rows"]:
        f_true, z_true = plant.modes(joints="servo", elbow_deg=e)
        for (f, z), ft, zt in zip(modes, f_true, z_true):
            assert abs(f / ft - 1) < 0.01 and abs(z / zt - 1) < 0.15, (e, f, ft, z, zt)
    assert c.get("shaper.schedule.points") == 3 and c.get_saved("shaper.schedule.points") == 3
    assert abs(math.degrees(c.get("shaper.schedule.elbow.k1")) - r["rows"][1][0]) < 1e-3
    from flexarm.binding import core
    from flexarm.design import schedule
    values = {n: c.get(n) for n in schedule.param_names()}
    rows = schedule.table_from_params(values)
    table = core.sched_table([math.radians(e) for e, _ in rows], [m for _, m in rows])
    for e in (112.5, 157.5):
        f_true, _ = plant.modes(joints="servo", elbow_deg=e)
        for (f, _z), ft in zip(core.sched_modes_at(table, math.radians(e)), f_true):
            assert abs(f / ft - 1) < 0.02, (e, f, ft)
    assert set(r["residual"]) == {"tip_acc.j1", "tip_acc.j2"}
    assert [c.get(f"ctl.mode.j{j + 1}") for j in range(2)] == start


def test_shaper_tune_failed_identification_keeps_the_table(session):
    s, c = session, session.client
    before = {n: c.get(n) for n in prm.BY_NAME if n.startswith("shaper.")}
    with pytest.raises(ConsoleError, match="identification failed at elbow 90 deg: 2 mode\\(s\\) found, 3 needed; "
                                           "the table is unchanged"):
        s.execute("shaper tune --elbows 90,180 --modes 3")
    assert {n: c.get(n) for n in before} == before


def test_cli_autotune_failure_is_one_line_naming_the_angle():
    """`flexarm autotune` (the console's `shaper tune`): a failed identification at one angle
    is one line naming it; nothing was written."""
    p = cli("autotune", "--sil", "two_link", "--elbows", "135,180", "--modes", "3", "--png", "/dev/null",
            timeout=600)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "identification failed at elbow 135 deg" in p.stderr
    assert "the table is unchanged" in p.stderr
