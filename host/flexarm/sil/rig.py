"""flexarm.sil.rig: the real C firmware node (flexarm.sil.bus_node) and the plant CAN node
(sim_plant.node) on one python-can 'virtual' channel, in lockstep, in this process.

The console, `flexarm identify` and the tests use it where no SocketCAN exists
(`--sil two_link`): the host side talks to it through flexarm.client exactly as it
would to flexarm-fw and `flexarm-plant run` on vcan0; only the bus differs.
"""
import itertools
import threading

import can

import sim_plant

from flexarm.client.node import Client
from flexarm.sil.bus_node import SilBusFirmware

_channels = itertools.count()


class SilRig:
    def __init__(self, model="two_link", plant_config=None, timeout=2.0):
        from sim_plant.node import PlantNode
        self.channel = f"flexarm-sil-{next(_channels)}"
        self.stop_event = threading.Event()          # firmware first, then the plant
        self.plant_stop = threading.Event()
        self.buses = []
        # lockstep: wait for the plant however long Python scheduling takes (no false sensor loss)
        self.firmware = SilBusFirmware(self._bus(), lockstep_timeout=2.0)
        cfg = {"noise": True}
        cfg.update(plant_config or {})
        self.plant = sim_plant.make_plant(model, **cfg)
        self.plant_node = PlantNode(self.plant, self._bus(), lockstep=True)
        self._wire_node_to_plant()
        self.threads = [
            threading.Thread(target=self.firmware.run, kwargs={"stop": self.stop_event.is_set},
                             name="sil-firmware", daemon=True),
            threading.Thread(target=self.plant_node.run, kwargs={"stop": self.plant_stop.is_set},
                             name="sil-plant", daemon=True)]
        for t in self.threads:
            t.start()
        self.timeout = timeout

    def _wire_node_to_plant(self):
        """The node's device edge as the plant is wired (joint count, encoder and accelerometer
        conversions, amplifier types), as an installer would set them before the first run:
        without node.joints a one-link plant leaves the node waiting for a second sensor frame
        every tick."""
        from flexarm.experiments.scenario import edge_params
        for name, value in edge_params(self.plant, {}).items():
            st = self.firmware.node.set(name, value)
            if st:
                raise RuntimeError(f"SIL rig: node refused {name} = {value} (status {st})")

    def _bus(self):
        b = can.Bus(interface="virtual", channel=self.channel)
        self.buses.append(b)
        return b

    def client(self):
        """A new flexarm.client.Client on the rig's bus (close it before the rig)."""
        return Client(bus=self._bus(), timeout=self.timeout)

    def close(self):
        self.stop_event.set()
        self.threads[0].join(timeout=5)
        self.plant_stop.set()
        self.threads[1].join(timeout=5)
        for b in self.buses:
            try:
                b.shutdown()
            except Exception:  # noqa: BLE001 - already shut down by its client
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
