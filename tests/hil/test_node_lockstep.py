"""The real firmware binary and the plant node over SocketCAN vcan, in lockstep."""
import shutil
import subprocess
import time

import can
import pytest

from flexarm import protocol
from flexarm.client import Client

CAPTURE_FRAMES = 400
TICK_FRAMES = ("SYNC", "SENSOR_J0", "SENSOR_J1", "COMMAND")


@pytest.fixture
def client(live_node):
    with Client(channel=live_node.channel, timeout=30.0) as c:
        yield c


def wait_ticks(client, n, timeout_s=600.0):
    start = client.get("diag.ticks")
    deadline = time.monotonic() + timeout_s
    while client.get("diag.ticks") < start + n:
        assert time.monotonic() < deadline, f"node did not advance {n} ticks in {timeout_s} s"
        time.sleep(0.2)


def test_node_is_operational_and_lockstep_is_clean(live_node, client):
    info = client.discover()
    assert info.state == "operational" and info.faults == []
    wait_ticks(client, 200)
    ticks = client.get("diag.ticks")
    assert ticks >= 200
    assert client.get("diag.deadline_miss") == 0
    assert client.get("diag.e2e_wrong") == 0
    # two sensor frames (J0, J1) per tick, every one ok
    assert client.get("diag.e2e_ok") >= 2 * (ticks - 1)
    assert live_node.procs["fw"].poll() is None and live_node.procs["plant"].poll() is None


def test_bus_capture_decodes_with_the_dbc_in_tick_order(live_node, tmp_path):
    candump = shutil.which("candump")
    assert candump, "candump (can-utils) missing: make setup"
    log = tmp_path / "bus.log"
    with open(log, "wb") as out:
        proc = subprocess.run([candump, "-L", "-n", str(CAPTURE_FRAMES), live_node.channel],
                              stdout=out, timeout=600, check=False)
    assert proc.returncode == 0
    db = protocol.database()
    frames = list(can.LogReader(str(log)))
    assert len(frames) == CAPTURE_FRAMES
    names = []
    for msg in frames:
        message = db.get_message_by_frame_id(msg.arbitration_id)   # KeyError: not in the DBC
        decoded = message.decode(bytes(msg.data), decode_choices=False)
        names.append((message.name, decoded.get("Counter")))
    cyclic = [(n, c) for n, c in names if n in TICK_FRAMES]
    # align on the first SYNC, then every tick is SYNC(c), SENSOR_J0(c), SENSOR_J1(c), COMMAND(c)
    first = next(i for i, (n, _c) in enumerate(cyclic) if n == "SYNC")
    cyclic = cyclic[first:]
    ticks = len(cyclic) // 4
    assert ticks >= 50
    previous = None
    for k in range(ticks):
        group = cyclic[4 * k:4 * k + 4]
        assert [n for n, _c in group] == list(TICK_FRAMES), group
        counters = {c for _n, c in group}
        assert len(counters) == 1, group
        counter = counters.pop()
        if previous is not None:
            assert counter == (previous + 1) % 15   # E2E counter 0..14
        previous = counter


def test_move_over_vcan_reaches_target(live_node, client):
    target = 0.25
    samples, decimation = 250, 4          # 1000 ticks = 1 s of simulated time
    client.trace_arm(["move"], signals=[("tick",), ("angle", 0), ("reference", 0)], length=samples,
                     pretrigger=0, decimation=decimation)
    client.move(0, target, duration_s=0.2)
    status = client.trace_wait_done(timeout=600)
    assert status["samples"] == samples
    up = client.trace_upload(timeout=600)
    ticks, angle, reference = (up["data"][c] for c in range(3))
    assert ticks == list(range(ticks[0], ticks[0] + decimation * samples, decimation))
    assert abs(reference[-1] - round(target * 2**27)) <= 1
    # the joint angle measured by the firmware (Q27, from the plant's encoder frames over
    # vcan) starts away from the target and ends on it
    assert abs(angle[0] / 2**27 - target) > 0.2
    assert abs(angle[-1] / 2**27 - target) < 0.03, angle[-1] / 2**27
