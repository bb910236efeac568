"""The firmware binary (build/host/flexarm-fw) and the plant node (flexarm-plant run) over
a real SocketCAN vcan, in lockstep: frame sequence on the wire, counters, the client, the
storage file, and the HIL trace equal to the SIL trace bit for bit."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cantools
import pytest

from flexarm_protocol import e2e, codec as protocol
from flexarm.client.node import Client
from flexarm.binding.node import sil_move_trace

ROOT = Path(__file__).resolve().parents[2]
FW = ROOT / "build" / "host" / "flexarm-fw"
PLANT = [str(ROOT / ".venv" / "bin" / "flexarm-plant"), "run"]
TIMEOUT_MS = "20000"   # lockstep wait for sensor frames: generous under TCG


def start_plant(channel, *extra):
    p = subprocess.Popen(PLANT + ["--model", "two_link", "--channel", channel, "--lockstep",
                                  "--config", "noise=false", *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stderr.readline()  # "flexarm-plant: two_link ready on vcan0 (lockstep)"
    assert "ready on" in line, line + p.stderr.read()
    return p


def start_fw(channel, *extra):
    assert FW.exists(), f"{FW} missing: run make fw"
    return subprocess.Popen([str(FW), "--can", channel, "--lockstep",
                             "--lockstep-timeout-ms", TIMEOUT_MS, *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop(p, timeout=60):
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def test_fw_exits_with_reason_when_interface_missing_or_down(can_channel):
    r = subprocess.run([str(FW), "--can", "nosuchcan0", "--lockstep"], capture_output=True, text=True,
                       timeout=30)
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "CAN interface nosuchcan0 not found" in r.stderr
    subprocess.run(["ip", "link", "add", "dev", "vcandown", "type", "vcan"], check=True)
    try:
        r = subprocess.run([str(FW), "--can", "vcandown"], capture_output=True, text=True, timeout=30)
        assert r.returncode == 1
        assert "CAN interface vcandown is down" in r.stderr
    finally:
        subprocess.run(["ip", "link", "del", "dev", "vcandown"], check=False)


def test_lockstep_exchange_on_the_wire(can_channel, tmp_path):
    ticks = 150
    log = tmp_path / "bus.log"
    dump = subprocess.Popen(["candump", "-L", can_channel], stdout=open(log, "w"))
    try:
        time.sleep(0.5)
        plant = start_plant(can_channel, "--ticks", str(ticks), "--json", "--trace", str(tmp_path / "t.csv"))
        fw = start_fw(can_channel, "--ticks", str(ticks))
        rc_fw, _, err_fw = stop_wait(fw)
        rc_pl, out_pl, err_pl = stop_wait(plant)
        time.sleep(0.5)
    finally:
        dump.send_signal(signal.SIGINT)
        dump.wait(timeout=10)
    assert rc_fw == 0, err_fw
    assert rc_pl == 0, err_pl
    summary = err_fw.strip().splitlines()[-1]
    assert f"stopped after {ticks} ticks: faults 0x0000" in summary, summary
    assert "deadline misses 0" in summary and "wrong 0" in summary
    stats = json.loads(out_pl)
    assert stats["syncs"] == ticks and stats["commands_bad"] == 0 and stats["commands_missing"] == 0
    assert stats["commands_applied"] >= ticks - 1
    # the wire, in order: SYNC(k), SENSOR_J1(k), SENSOR_J2(k), COMMAND(k), (heartbeat)
    db = protocol.database()
    frames = []
    for line in log.read_text().splitlines():
        _ts, _chan, frame = line.split()
        fid, data = frame.split("#")
        frames.append((int(fid, 16), bytes.fromhex(data)))
    sync, s0, s1, cmd = (protocol.can_id(n) for n in ("SYNC", "SENSOR_J1", "SENSOR_J2", "COMMAND"))
    seq = [f for f in frames if f[0] in (sync, s0, s1, cmd)]
    assert len(seq) >= 4 * ticks - 1
    for k in range(ticks - 1):
        ids = [f[0] for f in seq[4 * k: 4 * k + 4]]
        assert ids[0] == sync and ids[3] == cmd and sorted(ids[1:3]) == [s0, s1], (k, ids)
        for fid, data in seq[4 * k: 4 * k + 4]:
            msg = db.get_message_by_frame_id(fid)
            v = msg.decode(data, scaling=False)
            assert v["Counter"] == k % 15
            assert data[0] == e2e.frame_crc(fid, data)
    assert sum(1 for f in frames if f[0] == protocol.can_id("HEARTBEAT")) == (ticks + 99) // 100
    rows = (tmp_path / "t.csv").read_text().splitlines()
    assert len(rows) == 1 + ticks


def stop_wait(p, timeout=300):
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
        pytest.fail(f"process did not finish: {err}")
    return p.returncode, out, err


def test_client_move_trace_equals_sil_and_storage_persists(can_channel, tmp_path):
    signals = [("angle", 0), ("dac", 0), ("reference", 0), ("tip_acc", 0)]
    length, target, ms = 200, 0.2, 120
    expected = sil_move_trace(signals=signals, target_rad=target, duration_ms=ms, length=length)
    storage = tmp_path / "params.bin"
    plant = start_plant(can_channel, "--idle-timeout", "30")
    fw = start_fw(can_channel, "--storage", str(storage))
    try:
        with Client(channel=can_channel, timeout=20.0) as c:
            info = c.discover()
            assert info.state == "operational" and info.schema_crc == protocol.gen.SCHEMA_CRC
            c.trace_arm(["move"], signals=signals, length=length, pretrigger=0)
            c.move(0, target, duration_s=ms / 1000)
            c.trace_wait_done(timeout=240, poll=0.2)
            got = c.trace_upload(timeout=240)["data"]
            assert got == expected
            assert c.get("diag.deadline_miss") == 0
            c.set("ctl.kp.j2", 17.25)
            assert c.save() >= 1
        rc, _, err = stop(fw)
        assert rc == 0, err
        assert storage.stat().st_size == 2048 and not Path(str(storage) + ".tmp").exists()
        fw = start_fw(can_channel, "--storage", str(storage))
        with Client(channel=can_channel, timeout=20.0) as c:
            c.discover()
            assert c.get("ctl.kp.j2") == 17.25
            assert c.get_saved("ctl.kp.j2") == 17.25
    finally:
        rc, _, err = stop(fw)
        stop(plant)
    assert rc == 0, err


def test_realtime_tick_latches_sensor_loss_and_clears(can_channel):
    """Real-time mode (absolute-deadline timerfd): no sensor node on the bus -> the
    supervisor latches sensor loss, the node keeps ticking and answering, clear works."""
    fw = subprocess.Popen([str(FW), "--can", can_channel], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
    try:
        with Client(channel=can_channel, timeout=20.0) as c:
            c.discover()
            c.set("node.hb_period_ms", 10)
            sensor_loss = {"sensor_j1", "sensor_j2"}
            first = c.status(fresh=True)
            second = c.status(fresh=True)
            # 'overrun' may be reported too: under emulation the 1 ms deadlines are missed.
            assert first["state"] == "fault" and sensor_loss <= set(first["faults"])
            assert second["tick"] > first["tick"]
            assert c.get("diag.deadline_miss") >= 6
            assert c.get("diag.e2e_ok") == 0
            left = c.clear()
            assert left & 0x3 in (0, 0x3)  # cleared; re-latched after 3 more ticks without sensors
            # The latch comes back within a few ticks of the clear; heartbeats are counted,
            # not timed (a heartbeat sent before the third tick may still show it cleared).
            for _ in range(20):
                if sensor_loss <= set(c.status(fresh=True)["faults"]):
                    break
            else:
                pytest.fail("sensor loss did not latch again after clear without sensors")
    finally:
        rc, _, err = stop(fw)
    assert rc == 0, err
    assert "real-time 1 ms" in err and "stopped after" in err


def test_can_status_carries_socketcan_error_state(can_channel):
    """CAN_STATUS from the Linux port: zeros on vcan (no controller), then the state of
    SocketCAN error frames put on the bus (as a controller's driver would send them):
    TX passive with TEC 130 / REC 2, then bus off and restart."""
    import can
    plant = start_plant(can_channel, "--idle-timeout", "60")
    fw = start_fw(can_channel)
    err = lambda cls, data: can.Message(arbitration_id=cls, data=data, is_error_frame=True,  # noqa: E731
                                        is_extended_id=False, dlc=8)
    try:
        with Client(channel=can_channel, timeout=20.0) as c, \
                can.Bus(interface="socketcan", channel=can_channel) as bus:
            c.discover()
            first = c.can_status(timeout=240)
            assert first["state"] == "error_active" and first["tec"] == 0 and first["bus_off_count"] == 0
            bus.send(err(0x004 | 0x200, bytes([0, 0x20, 0, 0, 0, 0, 130, 2])))   # CRTL TX passive + CNT
            bus.send(err(0x008, bytes([0, 0, 0x04, 0, 0, 0, 0, 0])))             # PROT stuff error
            for _ in range(3):       # the next CAN_STATUS after the injection (1 s apart)
                st = c.can_status(timeout=240, fresh=True)
                if st["tec"] == 130:
                    break
            assert (st["tec"], st["rec"], st["state"], st["last_error"]) == (130, 2, "error_passive", "stuff")
            bus.send(err(0x040, bytes(8)))                                       # BUSOFF
            bus.send(err(0x100, bytes(8)))                                       # RESTARTED
            for _ in range(3):
                st = c.can_status(timeout=240, fresh=True)
                if st["bus_off_count"] == 1:
                    break
            assert st["bus_off_count"] == 1 and st["bus_off_recoveries"] == 1
            assert st["state"] == "error_active" and st["tec"] == 0
    finally:
        rc, _, e = stop(fw)
        stop(plant)
    assert rc == 0, e
