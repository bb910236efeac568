"""Public API of sim_plant: construction, errors, stepping contract, determinism."""
import pytest

import sim_plant


@pytest.mark.parametrize("name,n", [("one_link", 1), ("two_link", 2)])
def test_make_plant_and_step(name, n):
    p = sim_plant.make_plant(name, noise=False)
    assert p.joint_count == n
    r0 = p.sample()
    assert r0.tick == 0 and len(r0.encoder) == n and len(r0.accel) == n
    r1 = p.advance([3000] * n)
    assert r1.tick == 1 and p.tick == 1
    assert len(p.trace) == 2
    assert p.sample() is r1


def test_unknown_model_and_key():
    with pytest.raises(ValueError, match="unknown plant model"):
        sim_plant.make_plant("three_link")
    with pytest.raises(ValueError, match="unknown config key"):
        sim_plant.make_plant("one_link", bogus=1)
    with pytest.raises(ValueError, match="must be"):
        sim_plant.make_plant("two_link", length_1=-1)
