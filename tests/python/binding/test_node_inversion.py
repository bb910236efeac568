"""The node serving the one-link arm with the inversion law (De Luca-Siciliano), model
parameters computed on the host and written through the parameter service."""
import sim_plant
from flexarm.design import ctl_model, node_params
from flexarm.binding.node import SilNode, run_with_plant


def configured_node(plant, eta=0.0):
    node = SilNode()
    values = node_params.one_link_inversion(plant, eta=eta)
    # node.joints first (the table must stay consistent at every write)
    for name in ["node.joints"] + [n for n in values if n != "node.joints"]:
        assert node.set_raw(name, values[name]) == 0, name
    assert node.set("ctl.out_limit.j1", 20) == 0
    return node


def test_inversion_modes_need_enable_torque_and_model():
    plant = sim_plant.make_plant("one_link", noise=False)
    node = configured_node(plant)
    assert node.set_mode(0, "inversion_ol") == 2        # not enabled yet: out of range
    assert node.set("inv.enable", 1) == 0
    assert node.set_mode(0, "inversion_ol") == 0
    # a velocity amplifier cannot run it: refused, and nothing changed
    assert node.set("amp.type.j1", "velocity") == 2
    assert node.get("amp.type.j1") == "torque"
    # eta beyond the zero of Gamma(eta) is refused by the core (CTL_ERR_GAMMA)
    star = sim_plant.gamma_samples()["eta_star_m"]
    far = node_params.inversion_params(ctl_model.inversion_model(plant, eta=min(star * 1.05, plant.length * 0.99)))
    assert node.set_mode(0, "hold") == 0
    assert node.set("inv.enable", 0) == 0
    for name, raw in far.items():
        assert node.set_raw(name, raw) == 0, name
    assert node.set("inv.enable", 1) == 2
    assert node.get("inv.enable") is False


def test_inversion_ol_move_tracks():
    plant = sim_plant.make_plant("one_link", noise=False)
    node = configured_node(plant)
    assert node.set("inv.enable", 1) == 0
    assert node.set_mode(0, "inversion_ol") == 0
    assert node.set("ctl.profile.j1", "cycloid") == 0

    def mover(k, n):
        if k == 10:
            assert n.move(0, 0.5, 2000) == 0

    run_with_plant(node, plant, 3000, after_step=mover)
    theta = plant.true_state()["theta"][0]
    assert abs(theta - 0.5) < 0.01, theta
    assert node.faults == 0
