"""identify through the console against the real C firmware node and the plant node on a
python-can virtual bus (flexarm.sil.rig): one identification (a ring-down costs seconds of
firmware ticks) shared by the tests that check it, then shaper apply/verify on it. A module
of its own so that its rig is gone before other modules start theirs."""
import json
import subprocess
import sys

import numpy as np
import pytest

from flexarm.console import capture as console_capture, commands as console_commands, tune as console_tune, view as console_view  # noqa: F401
from flexarm_protocol import params as prm
from flexarm.console.session import Session
from flexarm.sil.rig import SilRig

_m = prm.lookup("ctl.mode.j1")
DEFAULT_MODE = _m.from_raw(_m.raw_default)


def cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "flexarm.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """One identification shared by the identify tests (a ring-down costs seconds of
    firmware ticks): the console's `identify --joint 1` (what `flexarm identify` runs)
    on a rig whose elbow stands at 90 deg. Yields the rig, the session, the result as the
    console returns it and where its spectrum PNG went."""
    r = SilRig("two_link", {"seed": 4, "elbow_deg": 90.0}).start()
    c = r.client()
    c.discover()
    lines = []
    s = Session(c, out=lines.append, bus_factory=r.bus)
    png = tmp_path_factory.mktemp("identify") / "id.png"
    s.execute(f"identify --joint 1 --png {png}")
    yield {"rig": r, "session": s, "client": c, "result": s.results[-1], "png": png}
    c.close()
    r.close()


def test_identify_finds_the_plant_modes_at_its_pose(identified):
    """identify_node through the node: the pose of the ring-down (elbow near 90 deg) and
    the modes of the plant linearised there."""
    r = identified["result"]
    elbow = 180.0 - r["pose_deg"][1]
    assert 80 < elbow < 100
    f, z = identified["rig"].plant.arm.modes(joints="servo", elbow_deg=elbow)
    assert len(r["modes"]) == 2
    for m, ft, zt in zip(r["modes"], f, z):
        assert abs(m["frequency_hz"] / ft - 1) < 0.01 and abs(m["damping_ratio"] / zt - 1) < 0.15


def test_identify_json_matches_plant_cli_modes(identified):
    """The result as `flexarm identify --json` prints it (cli.oneshot: the console result,
    made JSON-able) against `flexarm-plant modes` at the pose of the ring-down."""
    from flexarm.cli.console import _jsonable
    out = json.loads(json.dumps(_jsonable(identified["result"])))
    modes = out["modes"]
    elbow = 180.0 - out["pose_deg"][1]
    ref = subprocess.run([sys.executable, "-m", "sim_plant.cli", "modes", "--model", "two_link",
                          "--config", f"elbow_deg={elbow}", "--config", "joints=servo", "--json"],
                         capture_output=True, text=True)
    truth = json.loads(ref.stdout)
    assert out["excitation"]["duration_s"] <= 5.0
    assert len(modes) == 2
    for m, f, z in zip(modes, truth["frequencies_hz"], truth["damping_ratios"]):
        assert abs(m["frequency_hz"] / f - 1) < 0.01
        assert abs(m["damping_ratio"] / z - 1) < 0.15
        assert m["frequency_hz_std"] > 0 and m["damping_ratio_std"] > 0


def test_identify_then_shaper_apply_and_verify(identified, tmp_path):
    """After the shared identification (last of its users: it writes the shaper)."""
    s, c = identified["session"], identified["client"]
    modes = s.results[-1]["modes"]
    # the rig's plant, linearised where the ring-down happened (joint 1 displaced only)
    true_f, true_z = identified["rig"].plant.arm.modes(joints="servo")
    assert len(modes) == 2
    for m, f, z in zip(modes, true_f, true_z):
        assert abs(m["frequency_hz"] / f - 1) < 0.01 and abs(m["damping_ratio"] / z - 1) < 0.15
    assert identified["png"].read_bytes()[:4] == b"\x89PNG"
    assert c.get("ctl.kp.j1") == 20 and c.get("ctl.mode.j1") == DEFAULT_MODE      # restored
    s.execute(f"shaper apply; shaper design --png {tmp_path / 'v.png'}")
    assert abs(c.get("shaper.f1_hz") - modes[0]["frequency_hz"]) < 1e-3
    assert abs(c.get("shaper.z2") - modes[1]["damping_ratio"]) < 1e-3
    assert max(v for _, v in s.results[-1]["predicted"]) < 0.01
    s.execute(f"shaper verify --move 10,20 --time 0.8 --png {tmp_path / 'verify.png'}")
    r = s.results[-1]
    assert len(r["measured"]) == 2 and all(np.isfinite(m) for _, m in r["measured"])
    assert (tmp_path / "verify.png").read_bytes()[:4] == b"\x89PNG"
    assert c.get("ctl.mode.j1") == DEFAULT_MODE


def test_cli_identify_refuses_a_joint_not_served():
    """`flexarm identify` is wired to the console command (the identification itself is
    the shared one above): a joint the node does not serve is one line, status 2."""
    p = cli("identify", "--sil", "two_link", "--plant", "elbow_deg=135", "--joint", "3", "--json",
            "--png", "/dev/null")
    assert p.returncode == 2 and p.stderr.count("\n") == 1
    assert "joint 3 not served (1..2)" in p.stderr
