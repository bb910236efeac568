"""flexarm.sil.wiring: a firmware node and a plant node wired on one CAN channel, in lockstep.

The one abstraction the host side's rigs are built from, as python-can's BusABC is for
buses. A `Wiring` has two ends and a python-can interface/channel:

  firmware end  NodeThread                         the C node in this process
                                                   (libflexarm_node.so, flexarm.sil.bus_node:
                                                   the Linux port's tick loop) in a thread
                flexarm.hil.node.FirmwareProcess   build/host/flexarm-fw as a process
  plant end     PlantThread                        sim_plant.node.PlantNode in a thread
                                                   (`.node`: fault injection, logs)
                flexarm.hil.node.PlantProcess      `flexarm-plant run --lockstep` as a process
                None                               nobody answers SYNC (sensor-loss tests)
  interface     "virtual" (python-can, this process only; the default) or "socketcan"
                (vcan0, a real adapter); a process end needs "socketcan"

`start()` brings the plant up first (it must be listening before the first SYNC), then the
firmware (the SYNC producer), and returns once the firmware answers identify (`info`);
`close()` stops the firmware first, then the plant, closes the clients and buses it made,
and returns the ends' exit statuses ({"fw": ..., "plant": ...}, None for a thread). It is a
context manager. `bus()` opens a new python-can Bus on the channel, `client()` a new
flexarm.client.Client; `plant_node` is the plant's PlantNode where it runs in this process.

The configurations: flexarm.sil.rig.SilRig (console, identify, client tests),
flexarm.sil.fault_rig.FaultRig (the fault table, either firmware end), flexarm.hil.node.LiveNode
(both ends as processes on vcan0: `flexarm hil`).
"""
import itertools
import os
import tempfile
import threading
import time
import traceback
from abc import ABC, abstractmethod
from pathlib import Path

import can

from flexarm.errors import FlexarmError, NodeAbsent, NodeError, NodeTimeout

_channels = itertools.count()
IDENTIFY_TRY_S = 2.0      # one identify attempt during bring-up (retried until ready_timeout)


class WiringError(FlexarmError, RuntimeError):
    """A rig could not be brought up, or one of its ends stopped; the message says why."""


class End(ABC):
    """One node of a wiring: how it runs. `role` keys its log and exit status."""
    role = ""
    in_process = False      # True: runs in a thread of this process (any interface)

    @abstractmethod
    def start(self, wiring, deadline):
        """Bring the end up on `wiring`'s channel (wiring.bus(), wiring.log_path(role));
        return when it receives frames. Fail with wiring.fail(reason) by time.monotonic()
        `deadline`."""

    @abstractmethod
    def stop(self):
        """Stop the end (idempotent); its exit status, None for a thread."""

    def failure(self):
        """Why the end is no longer running (None while it runs or before it started)."""
        return None

    def log_tail(self):
        """The end of its log where it writes one, else None."""
        return None


class FirmwareEnd(End):
    role = "fw"


class PlantEnd(End):
    role = "plant"
    model = ""        # the plant model's name (sim_plant.MODELS)
    node = None       # sim_plant.node.PlantNode where the plant runs in this process


class _ThreadEnd:
    """Mixin: the end is served by a daemon thread of this process, `target(stop=...)`,
    until stop(); failure() says why it ended by itself (the exception and where)."""
    in_process = True
    what = "thread"
    _thread = None
    _error = None

    def _serve(self, target, **kwargs):
        self._stop_event = threading.Event()

        def run():
            try:
                target(stop=self._stop_event.is_set, **kwargs)
            except Exception as exc:  # noqa: BLE001 - the thread ends; check() reports it
                where = traceback.extract_tb(exc.__traceback__)[-1]
                self._error = f"{exc!r} at {where.filename}:{where.lineno}"
        self._thread = threading.Thread(target=run, name=f"wiring-{self.role}", daemon=True)
        self._thread.start()

    def stop(self):
        if self._thread is not None:
            self._stop_event.set()
            self._thread.join(timeout=5.0)
        return None

    def failure(self):
        return f"the {self.what} stopped: {self._error}" if self._error else None


class NodeThread(_ThreadEnd, FirmwareEnd):
    """The C firmware node in this process: flexarm.sil.bus_node.SilBusFirmware (the Linux
    port's tick loop) in a thread. `params` (name: SI value) are set on the node before its
    first tick, as an installer would before the first run. One per process (the SIL HAL's
    storage and transmit ring are process-global)."""
    what = "firmware thread"

    def __init__(self, lockstep_timeout=0.2, params=None, node_id=1):
        self.lockstep_timeout = lockstep_timeout
        self.params = dict(params or {})
        self.node_id = node_id
        self.loop = None

    def start(self, wiring, deadline):
        from flexarm.sil.bus_node import SilBusFirmware
        self.loop = SilBusFirmware(wiring.bus(), node_id=self.node_id, lockstep_timeout=self.lockstep_timeout)
        for name, value in self.params.items():
            st = self.loop.node.set(name, value)
            if st:
                wiring.fail(f"the node refused {name} = {value} (status {st})")
        self._serve(self.loop.run)

    @property
    def node(self):
        """The flexarm.binding.node.SilNode (after start)."""
        return self.loop.node if self.loop else None

    @property
    def tick(self):
        """Ticks the firmware has run."""
        return self.loop.tick if self.loop else 0


class PlantThread(_ThreadEnd, PlantEnd):
    """sim_plant.node.PlantNode in a thread of this process, in lockstep. `arm` is the
    emulated plant (sim_plant.make_plant(model, **config)), `node` its CAN node (after
    start; `node.add_fault(...)` injects faults). impostor_bus: the node gets a second bus
    of its own (the impostor fault sends from it)."""
    what = "plant thread"

    def __init__(self, model="two_link", config=None, aux=False, impostor_bus=False, poll=0.05):
        import sim_plant
        self.model = model
        self.arm = sim_plant.make_plant(model, **(config or {}))
        self.aux = aux
        self.impostor_bus = impostor_bus
        self.poll = poll

    def start(self, wiring, deadline):
        from sim_plant.node import PlantNode
        self.node = PlantNode(self.arm, wiring.bus(), lockstep=True, aux=self.aux,
                              second_bus=wiring.bus() if self.impostor_bus else None)
        self._serve(self.node.run, poll=self.poll)


class Wiring:
    """A firmware end and a plant end (or None) on one python-can interface/channel, in
    lockstep (module docstring). Subclasses name a configuration and may add `configure`."""
    label = "rig"            # prefix of errors and progress messages
    error = WiringError      # raised by fail()

    def __init__(self, firmware, plant, interface="virtual", channel=None, client_timeout=2.0,
                 ready_timeout=120.0, log_dir=None, progress=None):
        if not isinstance(firmware, FirmwareEnd):
            raise TypeError(f"firmware: a FirmwareEnd, not {type(firmware).__name__}")
        if plant is not None and not isinstance(plant, PlantEnd):
            raise TypeError(f"plant: a PlantEnd or None, not {type(plant).__name__}")
        for end in (firmware, plant):
            if end is not None and not end.in_process and interface == "virtual":
                raise ValueError(f"{type(end).__name__} runs as a process: it needs a SocketCAN "
                                 "channel (interface='socketcan'), not python-can 'virtual'")
        if channel is None:
            if interface != "virtual":
                raise ValueError(f"interface {interface!r} needs a channel")
            channel = f"flexarm-wiring-{os.getpid()}-{next(_channels)}"
        self.firmware = firmware
        self.plant = plant
        self.interface = interface
        self.channel = channel
        self.client_timeout = client_timeout
        self.ready_timeout = ready_timeout
        self.log_dir = Path(log_dir) if log_dir else None
        self.say = progress or (lambda _m: None)
        self.buses = []
        self.clients = []
        self.info = None          # the firmware's identify answer (flexarm.client NodeInfo)
        self.bringup_s = {}       # seconds each end took to come up
        self.started = False
        self.status = None        # close()'s result

    @property
    def plant_node(self):
        """The plant's sim_plant.node.PlantNode where it runs in this process, else None."""
        return self.plant.node if self.plant is not None else None

    def ends(self):
        """The ends in teardown order: the firmware (the SYNC producer) first."""
        return [e for e in (self.firmware, self.plant) if e is not None]

    # ---- the channel ----
    def bus(self, **kwargs):
        """A new python-can Bus on the wiring's channel (shut down by close())."""
        b = can.Bus(interface=self.interface, channel=self.channel, **kwargs)
        self.buses.append(b)
        return b

    def client(self, timeout=None):
        """A new flexarm.client.Client on the channel (closed by close() unless closed before)."""
        from flexarm.client.node import Client
        c = Client(channel=self.channel, interface=self.interface,
                   timeout=self.client_timeout if timeout is None else timeout)
        self.clients.append(c)
        return c

    def log_path(self, role):
        """Where the end `role` writes its log (a temporary directory unless log_dir was given)."""
        if self.log_dir is None:
            self.log_dir = Path(tempfile.mkdtemp(prefix="flexarm-wiring-"))
        return self.log_dir / f"{role}.log"

    # ---- life ----
    def start(self):
        """Plant, then firmware, then wait for identify and configure(); returns self.
        On failure everything started is stopped and self.error raised."""
        if self.started:
            return self
        self.started = True
        try:
            t0 = time.monotonic()
            deadline = t0 + self.ready_timeout
            if self.plant is not None:
                self.say(f"{self.label}: starting plant node ({self.plant.model}) on {self.channel}")
                self.plant.start(self, deadline)
                self.bringup_s["plant"] = round(time.monotonic() - t0, 3)
                self.say(f"{self.label}: plant node up in {self.bringup_s['plant']:.1f} s; "
                         f"starting the firmware ({type(self.firmware).__name__})")
            t1 = time.monotonic()
            deadline = t1 + self.ready_timeout      # each end has ready_timeout of its own
            self.firmware.start(self, deadline)
            self._identify(deadline)
            self.bringup_s["fw"] = round(time.monotonic() - t1, 3)
            self.say(f"{self.label}: node live (state {self.info.state}) after {time.monotonic() - t0:.1f} s")
        except BaseException:
            self.close()
            raise
        return self

    def _identify(self, deadline):
        c = self.client(timeout=IDENTIFY_TRY_S)
        try:
            while True:
                self.check()
                try:
                    self.info = c.discover()
                    break
                except (NodeAbsent, NodeTimeout):
                    if time.monotonic() > deadline:
                        self.fail(f"firmware did not answer identify within {self.ready_timeout:.0f} s")
                except NodeError as exc:
                    self.fail(f"firmware refused identify: {exc}")
            self.configure(c)
        finally:
            c.close()
            self.clients.remove(c)

    def configure(self, client):
        """After the first identify, before start() returns: tell the node what start-up
        could not (a subclass hook; nothing here)."""

    def check(self):
        """Raise self.error if an end stopped by itself."""
        for end in self.ends():
            why = end.failure()
            if why:
                self.fail(why)

    def fail(self, reason):
        """Raise self.error with the reason and the ends' log tails."""
        logs = "".join(f"\n--- {e.role}.log\n{t}" for e in self.ends() if (t := e.log_tail()) is not None)
        raise self.error(f"{self.label}: {reason}{logs}")

    def close(self):
        """Stop the firmware, then the plant; close clients and buses. {role: exit status}."""
        if self.status is not None:
            return self.status
        status = {e.role: e.stop() for e in self.ends()}
        for c in self.clients:
            c.close()
        for b in self.buses:
            b.shutdown()
        self.clients, self.buses = [], []
        self.status = status
        return status

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()
        return False
