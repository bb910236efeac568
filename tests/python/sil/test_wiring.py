"""flexarm.sil.wiring: the in-process configurations answer identify, tick in lockstep,
close cleanly and leave no threads; wrong wirings are refused with one line; a dead end
is reported; the tick loop collects without waiting on a transport that never waits."""
import threading
import time

import pytest

from flexarm_protocol import codec as protocol
from flexarm.binding.node import SilNode
from flexarm.sil.bus_node import lockstep_tick
from flexarm.sil.fault_rig import FaultRig
from flexarm.sil.rig import SilRig
from flexarm.sil.wiring import NodeThread, PlantThread, Wiring, WiringError

TICKS = 200


def _threads():
    return {t for t in threading.enumerate() if t is not threading.main_thread()}


def _wait_plant_tick(rig, k):
    deadline = time.monotonic() + 120.0     # a guard against a hang, not a speed check
    while rig.plant.arm.tick < k:
        assert time.monotonic() < deadline, f"plant at tick {rig.plant.arm.tick}"
        rig.check()
        time.sleep(0.01)


CONFIGS = {
    "SilRig": lambda: SilRig("two_link", {"noise": False}),
    "FaultRig": lambda: FaultRig(NodeThread(lockstep_timeout=1.0)),   # generous: no deadline miss under load
    "Wiring": lambda: Wiring(NodeThread(lockstep_timeout=1.0), PlantThread("two_link", {"noise": False}),
                             ready_timeout=60.0),
}


@pytest.mark.parametrize("name", CONFIGS)
def test_in_process_wiring_identifies_ticks_and_closes(name):
    before = _threads()
    rig = CONFIGS[name]()
    assert not rig.started and rig.plant_node is None      # nothing runs before start()
    with rig:
        assert rig.info.state == "operational"
        assert set(rig.bringup_s) == {"plant", "fw"}
        assert rig.plant_node is rig.plant.node and rig.plant_node is not None
        k0 = rig.plant.arm.tick
        _wait_plant_tick(rig, k0 + TICKS)
        with rig.client() as c:
            ticks = c.get("diag.ticks")
            assert ticks >= k0 + TICKS
            assert c.get("diag.deadline_miss") == 0
            assert c.status(fresh=True)["faults"] == []
        assert rig.plant_node.stats["commands_bad"] == 0
        bus = rig.bus()
        assert bus.channel_info and rig.interface == "virtual"
    assert rig.close() == {"fw": None, "plant": None}        # idempotent; threads have no status
    assert rig.buses == [] and rig.clients == []
    assert _threads() <= before, f"left running: {_threads() - before}"


def test_no_plant_nobody_answers_sync():
    before = _threads()
    with Wiring(NodeThread(lockstep_timeout=0.02), None) as rig:
        assert rig.plant_node is None and "plant" not in rig.bringup_s
        deadline = time.monotonic() + 60.0
        while rig.firmware.node.faults == 0:
            assert time.monotonic() < deadline
            time.sleep(0.01)
    assert rig.status == {"fw": None}
    assert _threads() <= before


def test_process_end_on_a_virtual_bus_is_refused():
    from flexarm.hil.node import FirmwareProcess, PlantProcess
    with pytest.raises(ValueError, match="needs a SocketCAN channel"):
        Wiring(FirmwareProcess(), PlantThread("two_link"))
    with pytest.raises(ValueError, match="needs a SocketCAN channel"):
        Wiring(NodeThread(), PlantProcess("two_link"))
    with pytest.raises(ValueError, match="needs a channel"):
        Wiring(NodeThread(), None, interface="socketcan")


def test_ends_are_typed():
    with pytest.raises(TypeError, match="FirmwareEnd"):
        Wiring(PlantThread("two_link"), None)
    with pytest.raises(TypeError, match="PlantEnd"):
        Wiring(NodeThread(), NodeThread())


def test_refused_parameter_fails_start_and_stops_everything():
    before = _threads()
    rig = Wiring(NodeThread(params={"diag.ticks": 5}), PlantThread("two_link", {"noise": False}))
    with pytest.raises(WiringError, match=r"^rig: the node refused diag.ticks = 5"):
        rig.start()
    assert rig.status == {"fw": None, "plant": None}
    assert _threads() <= before


def test_a_dead_end_is_reported():
    with Wiring(NodeThread(lockstep_timeout=1.0), PlantThread("two_link", {"noise": False})) as rig:
        rig.plant.node.handle = None            # the plant thread dies at the next frame
        deadline = time.monotonic() + 60.0
        with pytest.raises(WiringError, match="the plant thread stopped"):
            while time.monotonic() < deadline:
                rig.check()
                time.sleep(0.01)


def test_lockstep_tick_without_waiting_on_a_memory_transport():
    """timeout 0: the tick takes what has arrived and ends (the soak's memory transport):
    with nothing arriving, five ticks run (a hang here would be a loop waiting for frames)."""
    node = SilNode()
    out, inbox = [], []

    def recv(_timeout):
        return inbox.pop(0) if inbox else None

    for k in range(5):
        lockstep_tick(node, k, lambda fid, data: out.append((k, fid)), recv, 0.0)
    assert node.get("diag.ticks") == 5
    syncs = [k for k, fid in out if fid == protocol.can_id("SYNC")]
    assert syncs == list(range(5)), out
