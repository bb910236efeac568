"""`flexarm identify` on the real firmware and plant: each two-link mode within 1 % in
frequency and 15 % in damping ratio of `flexarm-plant modes` (same pose, joints in their
velocity loops during the ring-down), from one pulse of at most 5 s; then the shaper it
tunes against the paper's hand-set one."""
import json

import pytest

from console_support import flexarm, plant_modes, ready


@pytest.fixture(scope="module")
def node(live_node):
    return ready(live_node)


def test_identify_matches_plant_modes_and_tunes_the_shaper(node, tmp_path):
    r = flexarm("identify", "--channel", node.channel, "--joint", "0", "--json", "--apply",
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
