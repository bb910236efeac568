"""flexarm.sil.fault_rig: the firmware, the plant node and the client on one bus, in lockstep,
for fault-injection tests and the soak (issue 9).

Two transports, one interface:
  - "sil": the C firmware in-process (libflexarm_node.so, flexarm.sil.bus_node, the tick loop
    of the Linux port) on a python-can 'virtual' bus: no kernel CAN needed (test-py, soak)
  - "hil": the real build/host/flexarm-fw binary on SocketCAN (vcan0 in the HIL VM)
The plant node (sim_plant.node.PlantNode) runs in a thread of this process either way,
so tests inject faults with `rig.plant_node.add_fault(SPEC, start=TICK)`.

Measurements, all in ticks (plant tick k = firmware tick k in lockstep):
  reaction_tick(after)   first tick >= after whose COMMAND (as the drives applied it)
                         carried the SAFE flag, from the plant's command log
  detection_tick()       the firmware's own record: a trace armed on the fault trigger
                         (signals tick and latched faults), first sample with faults != 0
"""
import itertools
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import can

import sim_plant
from sim_plant.node import PlantNode

from flexarm_protocol import codec as protocol
from flexarm.client.node import Client
from flexarm import REPO_ROOT

ROOT = REPO_ROOT
FW = ROOT / "build" / "host" / "flexarm-fw"
_names = itertools.count()


class Rig:
    def __init__(self, transport="sil", channel=None, model="two_link", noise=False,
                 lockstep_timeout=0.05, plant_config=None, storage=None, drive_watchdog_s=None):
        """drive_watchdog_s: the plant's drives also zero after this long (wall time)
        without a good COMMAND (sim_plant PlantNode), e.g. for a firmware that dies."""
        self.transport = transport
        self.stop_event = threading.Event()
        self.buses = []
        self.threads = []
        self.fw_proc = None
        self.fw = None
        if transport == "sil":
            from flexarm.sil.bus_node import SilBusFirmware
            self.channel = channel or f"faults-{os.getpid()}-{next(_names)}"
            self.interface = "virtual"
            self.fw = SilBusFirmware(self._bus(), lockstep_timeout=lockstep_timeout)
            self.threads.append(threading.Thread(target=self.fw.run,
                                                 kwargs={"stop": self.stop_event.is_set}, daemon=True))
        elif transport == "hil":
            if not FW.exists():
                raise RuntimeError(f"{FW} missing: run make fw")
            self.channel = channel
            self.interface = "socketcan"
        else:
            raise ValueError(f"transport {transport!r}: sil or hil")
        self.plant = sim_plant.make_plant(model, noise=noise, **(plant_config or {}))
        self.plant_node = PlantNode(self.plant, self._bus(), lockstep=True, second_bus=self._bus(),
                                    drive_watchdog_s=drive_watchdog_s)
        self.threads.append(threading.Thread(target=self.plant_node.run,
                                             kwargs={"stop": self.stop_event.is_set, "poll": 0.01},
                                             daemon=True))
        self.client = Client(bus=self._bus(), timeout=20.0 if transport == "hil" else 5.0)
        for t in self.threads:
            t.start()
        if transport == "hil":
            self._fw_cmd = [str(FW), "--can", channel, "--lockstep",
                            "--lockstep-timeout-ms", str(int(lockstep_timeout * 1000))]
            if storage:
                self._fw_cmd += ["--storage", str(storage)]
            self.start_fw()
        self.client.discover()

    def start_fw(self):
        """(hil) Start the flexarm-fw process (again, after it was killed: same options)."""
        self.fw_proc = subprocess.Popen(self._fw_cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        return self.fw_proc

    def _bus(self):
        b = can.Bus(interface=self.interface, channel=self.channel)
        self.buses.append(b)
        return b

    # ---- time ----
    @property
    def tick(self):
        return self.plant.tick

    def wait_tick(self, k, timeout=600.0):
        end = time.monotonic() + timeout
        while self.plant.tick < k:
            if time.monotonic() > end:
                raise TimeoutError(f"tick {k} not reached (at {self.plant.tick})")
            if self.fw_proc is not None and self.fw_proc.poll() is not None:
                raise RuntimeError(f"flexarm-fw exited: {self.fw_proc.stderr.read()}")
            time.sleep(0.002)

    def wait_ticks(self, n):
        self.wait_tick(self.plant.tick + n)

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
        self.client.trace_arm(["fault"], signals=[("tick",), ("faults", 0)], length=length,
                              pretrigger=pretrigger)

    def detection(self, timeout=120.0):
        """(tick, fault bits) of the first traced sample with a latched fault."""
        self.client.trace_wait_done(timeout=timeout, poll=0.05)
        data = self.client.trace_upload(timeout=timeout)["data"]
        for t, f in zip(data[0], data[1]):
            if f:
                return t, f
        return None, 0

    def faults(self):
        """Latched fault bits now (CLEAR with an empty mask answers them)."""
        return self.client.clear(0)

    def theta(self, joint=0):
        i = self.plant.trace.columns.index(f"theta{joint + 1}")
        return [row[i] for row in list(self.plant.trace.rows)]

    def close(self):
        self.stop_event.set()
        if self.fw_proc is not None and self.fw_proc.poll() is None:
            self.fw_proc.send_signal(signal.SIGTERM)
            try:
                self.fw_proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                self.fw_proc.kill()
                self.fw_proc.communicate()
        for t in self.threads:
            t.join(timeout=10)
        self.client.close()
        for b in self.buses:
            b.shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
