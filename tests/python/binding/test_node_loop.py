"""The C firmware node (in-process, libflexarm_node.so), the plant node and the client on
a python-can 'virtual' bus, in lockstep (flexarm.sil.wiring: NodeThread + PlantThread):
frames, parameters, motion, faults, trace."""
import threading

import can
import pytest

from flexarm_protocol import params
from flexarm.client.node import Client, NodeAbsent, NodeError
from flexarm.sil.wiring import NodeThread, PlantThread, Wiring


def make_rig(plant=True, aux=False):
    """Started wiring; rig.host: its client. With a plant, the firmware waits long enough that
    a busy machine never misses a frame; without one, every tick waits the timeout out."""
    rig = Wiring(NodeThread(lockstep_timeout=1.0 if plant else 0.05),
                 PlantThread("two_link", {"noise": False}, aux=aux) if plant else None).start()
    rig.host = rig.client()
    return rig


def wait_ticks(rig, n):
    start = rig.firmware.tick
    ev = threading.Event()
    while rig.firmware.tick < start + n:
        ev.wait(0.01)


@pytest.fixture
def rig():
    r = make_rig()
    yield r
    r.close()


def test_lockstep_exchange_and_discovery(rig):
    info = rig.host.discover()
    assert info.state == "operational" and info.faults == []
    wait_ticks(rig, 300)
    assert rig.host.get("diag.deadline_miss") == 0
    ticks = rig.host.get("diag.ticks")
    assert rig.host.get("diag.e2e_ok") >= 2 * (ticks - 1)
    assert rig.host.get("diag.e2e_wrong") == 0
    assert rig.plant_node.stats["commands_bad"] == 0
    assert rig.plant_node.stats["commands_missing"] == 0
    st = rig.host.status(fresh=True)
    assert st["modes"][:2] == ["hold", "hold"] and st["tick"] > 0


def test_parameters_by_name_and_errors(rig):
    c = rig.host
    assert c.set("ctl.kp.j1", 12.5) == 12.5
    assert c.get("ctl.kp.j1") == 12.5
    d = c.describe("sup.miss_limit")
    assert (d["min"], d["max"], d["default"], d["unit"]) == (1, 100, 3, "tick")
    with pytest.raises(ValueError):
        c.set("ctl.kp.j1", -5)        # refused by the host table before sending
    with pytest.raises(NodeError) as e:
        c._param("set", 0x7777, 1)    # unknown id
    assert e.value.status == 1 and e.value.status_name == "unknown id"
    with pytest.raises(NodeError) as e:
        c.set("diag.ticks", 3)
    assert e.value.status_name == "read-only"
    with pytest.raises(NodeError) as e:
        c.get_saved("ctl.kp.j1")
    assert e.value.status_name == "no saved record"
    assert c.save() == 1
    c.set("ctl.kp.j1", 30)
    assert c.get_saved("ctl.kp.j1") == 12.5
    c.load()
    assert c.get("ctl.kp.j1") == 12.5
    c.defaults()
    assert c.get("ctl.kp.j1") == 20


def test_move_reaches_target_and_trace_upload(rig):
    c = rig.host
    c.set("trace.pretrigger", 50)
    c.trace_arm(["move"], signals=[("tick",), ("angle", 0), ("dac", 0), ("reference", 0)],
                length=400, pretrigger=50)
    c.move(0, 0.3, duration_s=0.3)
    with pytest.raises(NodeError) as e:
        c.set("amp.type.j1", "torque")  # idle-only while moving
    assert e.value.status_name == "busy"
    st = c.trace_wait_done(timeout=30)
    assert st["samples"] == 400
    wait_ticks(rig, 600)
    theta = rig.plant.arm.true_state()["theta"][0]
    assert abs(theta - 0.3) < 0.02, theta
    up = c.trace_upload()
    ticks = up["data"][0]
    assert ticks == list(range(ticks[0], ticks[0] + 400))
    ref = up["data"][3]
    assert ref[0] == 0 and abs(ref[-1] - round(0.3 * 2**27)) <= 1
    assert max(up["data"][2]) > 0


def test_fault_latch_and_clear_over_the_bus():
    r = make_rig(plant=False)  # nobody answers SYNC
    try:
        c = r.host
        c.set("node.hb_period_ms", 10)  # ticks are slow here: each waits out the deadline
        wait_ticks(r, 5)
        st = c.status(fresh=True)
        assert st["state"] == "fault"
        assert st["faults"] == ["sensor_j1", "sensor_j2"]
        with pytest.raises(NodeError) as e:
            c.move(0, 0.1)
        assert e.value.status_name == "busy"
        left = c.clear()
        assert left in (0, 3)  # re-latches after 3 more ticks without sensors
    finally:
        r.close()


def test_node_absent():
    bus = can.Bus(interface="virtual", channel="nobody-here")
    with Client(bus=bus, timeout=0.2) as c:
        with pytest.raises(NodeAbsent):
            c.discover()
    bus.shutdown()


def test_tachometer_frames_feed_the_controller():
    r = make_rig(aux=True)
    try:
        c = r.host
        c.set("node.aux_enable", True)
        c.trace_arm(["move"], signals=[("tach", 0), ("rate", 0), ("angle", 0)], length=200, pretrigger=0)
        c.move(0, 0.3, duration_s=0.2)
        c.trace_wait_done(timeout=30)
        up = c.trace_upload()["data"]
        k = c.set_raw("conv.tach_per_count.j1", params.lookup("conv.tach_per_count.j1").raw_default)
        assert max(abs(v) for v in up[0]) > 100          # the shaft turned
        # the controller used the tachometer: rate = tach * k (Q24), not a differentiated angle
        assert up[1] == [v * k for v in up[0]]
        assert c.get("diag.deadline_miss") == 0
        assert c.get("diag.e2e_wrong") == 0
    finally:
        r.close()


def test_stop_and_request_triggered_capture(rig):
    c = rig.host
    c.trace_arm([], signals=[("tick",), ("reference", 0)], length=50, pretrigger=10)
    assert c.trace_status()["state"] == "armed"
    c.move(0, 0.5, duration_s=5.0)
    wait_ticks(rig, 100)
    assert c.trace_status()["state"] == "armed"      # move start not enabled as a trigger
    c.stop([0])
    st = c.status(fresh=True)
    assert st["moving"][0] is False and st["modes"][0] == "hold"
    assert c.get("ctl.mode.j1") == "hold"
    c.trace_trigger()
    c.trace_wait_done(timeout=30)
    up = c.trace_upload()
    ticks, ref = up["data"][0], up["data"][1]
    assert up["samples"] == 50 and ticks == list(range(ticks[0], ticks[0] + 50))
    assert len(set(ref)) == 1 and 0 < ref[0] < round(0.5 * 2**27)  # frozen part-way
