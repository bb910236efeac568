"""The plant CAN node on python-can 'virtual': SYNC answers, command checks, trace file."""
import csv
import itertools

import can
import pytest

import sim_plant
from flexarm_protocol import e2e, codec as protocol
from sim_plant.node import PlantNode

_chan = itertools.count()


@pytest.fixture
def rig():
    name = f"plant-test-{next(_chan)}"
    host = can.Bus(interface="virtual", channel=name)
    pbus = can.Bus(interface="virtual", channel=name)
    plant = sim_plant.make_plant("two_link", noise=False)
    node = PlantNode(plant, pbus, lockstep=True)
    yield host, node, plant
    host.shutdown()
    pbus.shutdown()


def sync(host, node, k):
    fid, data = protocol.encode("SYNC", {}, counter=k)
    host.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
    node.handle(node.bus.recv(timeout=1))
    out = {}
    for _ in range(node.joints):
        m = host.recv(timeout=1)
        out[m.arbitration_id] = m
    return out


def command(host, node, k, dacs, counter=None, mutate=None, flags=0):
    fid, data = protocol.encode("COMMAND", {"Dac1": dacs[0], "Dac2": dacs[1], "Flags": flags},
                                counter=k if counter is None else counter)
    if mutate:
        data = mutate(bytearray(data))
    host.send(can.Message(arbitration_id=fid, data=bytes(data), is_extended_id=False))
    node.handle(node.bus.recv(timeout=1))


def run_ticks(host, node, ticks, dac0_per_tick):
    """SYNC and a COMMAND (joint 0 at dac0_per_tick * k, joint 1 at 0) for each tick k."""
    for k in ticks:
        sync(host, node, k)
        command(host, node, k, [dac0_per_tick * k, 0])


def test_answers_each_sync_with_samples_at_that_instant(rig):
    host, node, plant = rig
    rx = {j: e2e.E2EReceiver() for j in range(2)}
    for k in range(20):
        frames = sync(host, node, k)
        assert sorted(frames) == [0x181, 0x182]
        for j in range(2):
            m = frames[0x181 + j]
            assert rx[j].check(m.arbitration_id, bytes(m.data), 8) == e2e.E2EClass.OK
            assert e2e.counter_of(m.data) == k % 15
            v = protocol.decode(f"SENSOR_J{j + 1}", m.data)
            assert v["Encoder"] == plant.sample().encoder[j]
            assert v["Accel"] == plant.sample().accel[j]
        assert plant.tick == k  # SYNC(k) answered at t_k
        command(host, node, k, [3000, -2000])
    assert node.stats["commands_applied"] == 20
    assert node.stats["commands_bad"] == 0
    assert plant.sample().encoder[0] > 0 and plant.sample().encoder[1] < 0


@pytest.mark.parametrize("kind", ["crc", "counter", "length", "range", "twice"])
def test_bad_commands_not_applied(rig, kind):
    host, node, plant = rig
    sync(host, node, 0)
    command(host, node, 0, [1000, 1000])
    sync(host, node, 1)
    if kind == "crc":
        command(host, node, 1, [9000, 9000], mutate=lambda d: d[:3] + bytes([d[3] ^ 1]) + d[4:])
    elif kind == "counter":
        command(host, node, 1, [9000, 9000], counter=5)
    elif kind == "length":
        command(host, node, 1, [9000, 9000], mutate=lambda d: d[:7])
    elif kind == "range":
        def minus_32768(d):
            d[2], d[3] = 0x00, 0x80  # Dac1 = -32768, outside the DBC's -32767..32767
            return bytearray(e2e.protect(0x201, d, 1))
        command(host, node, 1, [9000, 9000], mutate=minus_32768)
    elif kind == "twice":
        command(host, node, 1, [2000, 2000])
        command(host, node, 1, [9000, 9000], counter=1)
    assert node.command == ([2000, 2000] if kind == "twice" else [1000, 1000])
    assert node.stats["commands_bad"] == 1


def test_safe_state_disable_bits_zero_the_drive(rig):
    host, node, plant = rig
    sync(host, node, 0)
    command(host, node, 0, [1000, 1000], flags=protocol.CMD_SAFE | 0x4)  # joint 1 disabled
    assert node.command == [1000, 0]
    assert node.flags == protocol.CMD_SAFE | 0x4


def test_trace_csv(rig, tmp_path):
    host, node, plant = rig
    run_ticks(host, node, range(5), 100)
    path = tmp_path / "t.csv"
    node.write_trace(path)
    rows = list(csv.DictReader(open(path)))
    assert len(rows) == 5
    assert [int(r["dac_j1 [count]"]) for r in rows[:4]] == [0, 100, 200, 300]
    assert float(rows[4]["theta1 [rad]"]) > 0
    assert [int(r["sync_counter [1]"]) for r in rows] == [0, 1, 2, 3, 4]
    assert all(int(r["encoder_j2 [count]"]) == plant.sample().encoder[1] for r in rows[:1])
    assert all(h.endswith("]") and " [" in h for h in rows[0])   # every column named with its unit


def test_drop_logs_keeps_memory_flat_and_the_trace_aligned(rig, tmp_path):
    """A long run (the soak) drops the instrumentation as it goes; what is written after
    that starts at the tick of the drop, each row still paired with its own readings."""
    host, node, plant = rig
    run_ticks(host, node, range(50), 10)
    full = tmp_path / "full.csv"
    node.write_trace(full)
    node.drop_logs()
    assert len(plant.trace) == 1 and len(node.readings_log) == 1 and node.command_log == []
    run_ticks(host, node, range(50, 60), 10)
    assert len(plant.trace) == 11 and len(node.readings_log) == 11 and len(node.command_log) == 10
    tail = tmp_path / "tail.csv"
    node.write_trace(tail)
    rows = list(csv.DictReader(open(tail)))
    assert [int(r["tick [tick]"]) for r in rows] == list(range(49, 60))
    assert int(rows[0]["dac_j1 [count]"]) == 490      # the code held over [t_49, t_50)
    assert [int(r["sync_counter [1]"]) for r in rows] == [k % e2e.COUNTER_MOD for k in range(49, 60)]
    before = list(csv.DictReader(open(full)))[-1]     # tick 49 as written before the drop
    assert {c: before[c] for c in before if c != "dac_j1 [count]"} == \
        {c: rows[0][c] for c in rows[0] if c != "dac_j1 [count]"}


def test_realtime_backlog_advances_every_sync_answers_newest():
    name = f"plant-test-{next(_chan)}"
    host = can.Bus(interface="virtual", channel=name)
    pbus = can.Bus(interface="virtual", channel=name)
    plant = sim_plant.make_plant("two_link", noise=False)
    node = PlantNode(plant, pbus, lockstep=False)
    try:
        for k in range(3):  # the plant fell behind: three SYNCs queued
            fid, data = protocol.encode("SYNC", {}, counter=k)
            host.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        stats = node.run(max_ticks=3, poll=0.2)
        assert stats["syncs"] == 3 and stats["syncs_skipped"] == 2
        assert plant.tick == 2                      # physics advanced for every SYNC
        answers = []
        m = host.recv(timeout=0.5)
        while m is not None:
            answers.append(m)
            m = host.recv(timeout=0.1)
        assert [a.arbitration_id for a in answers] == [0x181, 0x182]
        assert all(e2e.counter_of(a.data) == 2 for a in answers)
        assert stats["commands_missing"] == 2       # no COMMAND came between the SYNCs
    finally:
        host.shutdown()
        pbus.shutdown()
