"""flexarm.sil.rig wires the node's device edge to the plant it runs (as an installer sets
node.joints, conversions and amplifier types before the first run): a one-link rig must
not leave the node waiting for, and then faulting on, a second joint's sensor frames."""
import time

import pytest

from flexarm.experiments.scenario import edge_params
from flexarm.sil.rig import SilRig


@pytest.mark.parametrize("model", ["one_link", "two_link"])
def test_rig_node_matches_its_plant(model):
    rig = SilRig(model, {"noise": False}).start()
    try:
        node = rig.firmware.node
        deadline = time.monotonic() + 120.0       # a guard against a hang, not a speed check
        while rig.firmware.tick < 50 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert rig.firmware.tick >= 50
        assert node.get("node.joints") == rig.plant.arm.joint_count
        for name, value in edge_params(rig.plant.arm, {}).items():
            if isinstance(value, float):
                assert node.get(name) == pytest.approx(value, rel=1e-6), name
        assert node.faults == 0, f"{model}: faults {node.faults:#x} with the node wired to the plant"
    finally:
        rig.close()
