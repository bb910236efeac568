"""flexarm.sil.rig: SilRig, the real C firmware node and the plant CAN node on one python-can
'virtual' channel, in lockstep, in this process (a flexarm.sil.wiring configuration:
NodeThread + PlantThread).

The console, `flexarm identify` and the tests use it where no SocketCAN exists
(`--sil two_link`): the host side talks to it through flexarm.client exactly as it
would to flexarm-fw and `flexarm-plant run` on vcan0; only the bus differs.
"""
from flexarm.sil.wiring import NodeThread, PlantThread, Wiring


class SilRig(Wiring):
    """SilRig(model, plant_config, timeout).start(): the plant with noise unless
    plant_config says otherwise; the node's device edge (joint count, encoder and
    accelerometer conversions, amplifier types) set as the plant is wired, before the first
    tick, as an installer would (without node.joints a one-link plant leaves the node
    waiting for a second sensor frame every tick). `timeout`: the clients' answer timeout."""
    label = "SIL rig"

    def __init__(self, model="two_link", plant_config=None, timeout=2.0):
        from flexarm.experiments.scenario import edge_params
        plant = PlantThread(model, {"noise": True, **(plant_config or {})})
        # lockstep: wait for the plant however long Python scheduling takes (no false sensor loss)
        firmware = NodeThread(lockstep_timeout=2.0, params=edge_params(plant.arm, {}))
        super().__init__(firmware, plant, client_timeout=timeout)
