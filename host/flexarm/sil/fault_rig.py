"""flexarm.sil.fault_rig: FaultRig, the firmware, the plant node in this process and a client
on one bus, in lockstep, for the fault-table tests (tests/support/fault_cases.py), with the
measurements they take. A flexarm.sil.wiring configuration; the firmware end is the choice:

  - NodeThread: the C firmware in-process (libflexarm_node.so, flexarm.sil.bus_node, the tick
    loop of the Linux port) on a python-can 'virtual' bus: no kernel CAN needed (test-py)
  - flexarm.hil.node.FirmwareProcess: the real build/host/flexarm-fw binary on SocketCAN
    (vcan0 in the HIL VM; interface="socketcan", channel=...)
The plant node (sim_plant.node.PlantNode) runs in a thread of this process either way,
so tests inject faults with `rig.plant_node.add_fault(SPEC, start=TICK)`; `rig.host` is the
rig's client.

Measurements, all in ticks (plant tick k = firmware tick k in lockstep):
  reaction_tick(after)   first tick >= after whose COMMAND (as the drives applied it)
                         carried the SAFE flag, from the plant's command log
  detection()            the firmware's own record: a trace armed on the fault trigger
                         (signals tick and latched faults), first sample with faults != 0
"""
import time

from flexarm_protocol import codec as protocol
from flexarm.sil.wiring import PlantThread, Wiring


class FaultRig(Wiring):
    label = "fault rig"

    def __init__(self, firmware, interface="virtual", channel=None, model="two_link", noise=False,
                 plant_config=None, client_timeout=5.0):
        plant = PlantThread(model, {"noise": noise, **(plant_config or {})}, impostor_bus=True, poll=0.01)
        super().__init__(firmware, plant, interface=interface, channel=channel, client_timeout=client_timeout)
        self.host = None

    def start(self):
        super().start()
        if self.host is None:
            self.host = self.client()
        return self

    # ---- time ----
    @property
    def tick(self):
        return self.plant.arm.tick

    def wait_tick(self, k, timeout=600.0):
        end = time.monotonic() + timeout
        while self.plant.arm.tick < k:
            if time.monotonic() > end:
                raise TimeoutError(f"tick {k} not reached (at {self.plant.arm.tick})")
            self.check()
            time.sleep(0.002)

    def wait_ticks(self, n):
        self.wait_tick(self.plant.arm.tick + n)

    # ---- measurements ----
    def safe_ticks(self):
        return [k for k, _d, flags in list(self.plant_node.command_log) if flags & protocol.CMD_SAFE]

    def reaction_tick(self, after):
        for k, _d, flags in list(self.plant_node.command_log):
            if k >= after and flags & protocol.CMD_SAFE:
                return k
        return None

    def safe_at(self, k):
        for kk, _d, flags in reversed(list(self.plant_node.command_log)):
            if kk == k:
                return bool(flags & protocol.CMD_SAFE)
        return None

    def arm_fault_trace(self, length=16, pretrigger=8):
        self.host.trace_arm(["fault"], signals=[("tick",), ("faults", 0)], length=length,
                            pretrigger=pretrigger)

    def detection(self, timeout=120.0):
        """(tick, fault bits) of the first traced sample with a latched fault."""
        self.host.trace_wait_done(timeout=timeout, poll=0.05)
        data = self.host.trace_upload(timeout=timeout)["data"]
        for t, f in zip(data[0], data[1]):
            if f:
                return t, f
        return None, 0

    def faults(self):
        """Latched fault bits now (CLEAR with an empty mask answers them)."""
        return self.host.clear(0)

    def theta(self, joint=0):
        trace = self.plant.arm.trace
        i = trace.columns.index(f"theta{joint + 1}")
        return [row[i] for row in list(trace.rows)]
