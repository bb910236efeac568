"""Faults of the real processes over SocketCAN: the flexarm-fw binary and the plant node
killed with SIGKILL, and what comes back.

- flexarm-fw killed at random points of a parameter save, ROUNDS times: the restarted node
  has the old set or the new one, all of it, never a mix or defaults, and says which
  (diag.boot_record: the record it loaded; the console's `status`).
- flexarm-fw killed in the middle of a move: the plant's drives go to 0 V on their own
  watchdog (no COMMAND for 3 tick periods, sim_plant PlantNode drive_watchdog_s); the
  restarted node comes up with the `restart` fault latched, every joint idle (references
  following the arm), refuses moves until CLEAR, then holds where the arm is; the
  interactive console says the node was lost, reconnects by itself and says so.
- the plant node killed and restarted under a running firmware: sensor loss latches after
  exactly sup.miss_limit ticks without frames (the node's own fault trace), CLEAR recovers,
  and nothing else changed (parameters, other faults, the firmware process, its record).

Figures (kills survived, time to the drives' 0 V, latch ticks) are printed (pytest -s) and
recorded in docs/faults.md."""
import json
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

import flexarm_cli
from console_pty import PtySession
from flexarm.client.node import Client, NodeAbsent, NodeError
from flexarm.sil.fault_rig import Rig
from flexarm_protocol import codec as protocol
from flexarm_protocol import params as prm

ROOT = Path(__file__).resolve().parents[2]
FW = ROOT / "build" / "host" / "flexarm-fw"
ROUNDS = 110
# the parameters of a generation (as the reset harness's set, none of them live or read-only)
GEN_SET = ["ctl.move_ms.j1", "ctl.move_ms.j2", "ctl.move_ms.j3", "sup.miss_limit", "sup.follow_ticks",
           "trace.decimation", "conv.acc_offset.j1", "amp.dac_limit.j2"]
RESTART = "restart"


def gen_raw(name, k, g):
    """Raw value of GEN_SET[k] in generation g >= 1: distinct between neighbouring
    generations, never the default, inside the table's range."""
    p = prm.lookup(name)
    span = p.raw_max - p.raw_min + 1
    v = p.raw_min + (g * 7 + k * 3) % span
    if v == p.raw_default:
        v = v + 1 if v + 1 <= p.raw_max else p.raw_min
    return v


def raw_of(c, name):
    p = prm.lookup(name)
    raw = c._param("get", p.id, what=f"get {name}")
    return raw if p.raw_min >= 0 or raw < (1 << 31) else raw - (1 << 32)


def generation(c):
    """The generation every GEN_SET value belongs to; 0 = defaults; -1 = a mix."""
    raws = [raw_of(c, n) for n in GEN_SET]
    if all(r == prm.lookup(n).raw_default for r, n in zip(raws, GEN_SET)):
        return 0
    for g in range(1, 5000):
        if all(r == gen_raw(n, k, g) for k, (r, n) in enumerate(zip(raws, GEN_SET))):
            return g
    return -1


def send_save(c):
    """A SAVE request on the bus, without waiting for its answer."""
    fid, data = protocol.encode("PARAM_REQ", {"Op": protocol.OP["save"], "ParamId": 0, "Value": 0,
                                              "Seq": c._next_seq()}, node_id=c.node_id)
    c.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))


def start_fw(channel, *extra):
    return subprocess.Popen([str(FW), "--can", channel, *extra], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def discover(c, proc, timeout=120.0):
    end = time.monotonic() + timeout
    while True:
        if proc.poll() is not None:
            pytest.fail(f"flexarm-fw exited {proc.returncode}: {proc.stderr.read()}")
        try:
            return c.discover(timeout=5.0)
        except NodeAbsent:
            if time.monotonic() > end:
                raise


def test_sigkill_during_save_keeps_the_old_or_the_new_set(can_channel, tmp_path):
    assert FW.exists(), f"{FW} missing: run make fw"
    store = tmp_path / "params.bin"
    fw = start_fw(can_channel, "--storage", str(store))     # timer ticks, no plant: safe state
    rng = random.Random(11)
    outcomes = {"old": 0, "new": 0}
    with Client(channel=can_channel, timeout=20.0) as c:
        try:
            discover(c, fw)
            for k, n in enumerate(GEN_SET):
                c.set_raw(n, gen_raw(n, k, 1))
            seq = c.save()
            # one save's round trip here (the erase and the write: two fsync'ed renames each)
            t0 = time.monotonic()
            for _ in range(3):
                seq = c.save()
            save_s = (time.monotonic() - t0) / 3
            gen = 1
            for rnd in range(ROUNDS):
                g = gen + 1
                for k, n in enumerate(GEN_SET):
                    c.set_raw(n, gen_raw(n, k, g))
                send_save(c)
                time.sleep(rng.uniform(0.0, 2.0 * save_s))
                fw.send_signal(signal.SIGKILL)
                fw.wait(timeout=30)
                fw = start_fw(can_channel, "--storage", str(store))
                info = discover(c, fw)
                got = generation(c)
                record = c.get("diag.boot_record")
                assert got in (gen, g), f"round {rnd}: generation {got} (old {gen}, new {g}): a mix or defaults"
                assert record == (seq if got == gen else seq + 1), f"round {rnd}: record {record}, seq {seq}"
                assert RESTART in info.faults and "param_load" not in info.faults and "storage" not in info.faults
                outcomes["old" if got == gen else "new"] += 1
                gen, seq = got, record
            # the status says which record the node started from
            r = flexarm_cli.in_process("console", "--channel", can_channel, "--timeout", "30", "-c", "status")
            assert r.returncode == 0, r.stderr
            assert f"parameters at start: saved record {seq}" in r.stdout, r.stdout
        finally:
            fw.kill()
            fw.wait()
    print(f"SIGKILL during save: {ROUNDS} kills survived: {outcomes} (save round trip {save_s * 1e3:.0f} ms)")
    assert outcomes["old"] > 0 and outcomes["new"] > 0   # kills landed on both sides of the commit


def test_sigkill_mid_move_drives_to_zero_restart_idle_until_clear(can_channel, tmp_path):
    store = tmp_path / "params.bin"
    rig = Rig("hil", channel=can_channel, lockstep_timeout=3.0, storage=store, drive_watchdog_s=0.003)
    console = None
    try:
        c = rig.client
        c.timeout = 60.0
        console = PtySession(["console", "--channel", can_channel, "--timeout", "30"],
                             env={"FLEXARM_CONSOLE_HISTORY": str(tmp_path / "hist")}, cwd=ROOT)
        console.expect(r"flexarm>", timeout=300)
        c.move(0, 0.5, duration_s=5.0)
        rig.wait_ticks(400)
        assert c.status(fresh=True)["moving"][0]
        pn = rig.plant_node
        assert any(pn.command), pn.command
        tick_at_kill = rig.tick
        rig.fw_proc.send_signal(signal.SIGKILL)
        rig.fw_proc.wait(timeout=30)
        end = time.monotonic() + 60
        while any(pn.command) and time.monotonic() < end:
            time.sleep(0.001)
        assert not any(pn.command), "drives still driven after the firmware died"
        zero_after_s = pn.watchdog_trip_time - pn.last_command_time
        assert rig.tick == tick_at_kill            # no SYNC since: not a tick passed
        theta = rig.theta(0)[-1]
        assert abs(theta) > 0.05                  # the arm was on its way
        console.expect(r"node 1 lost: no heartbeat", timeout=120)
        # restart: the same storage, as the service would restart it
        rig.start_fw()
        info = discover(c, rig.fw_proc)
        assert info.state == "fault" and RESTART in info.faults, info
        st = c.status(fresh=True)
        assert st["modes"][:2] == ["idle", "idle"] and not any(st["moving"])
        with pytest.raises(NodeError) as refused:
            c.move(0, 0.0, duration_s=1.0)
        assert refused.value.status == protocol.STATUS_BUSY
        console.expect(r"node 1 (back|restarted)[^\n]*reconnected: state fault, faults [^\n]*restart", timeout=300)
        console.send("move 5\r")
        console.expect(r"error: move: node refused", timeout=120)
        assert c.clear() == 0
        st = c.status(fresh=True)
        assert st["state"] == "operational" and st["modes"][:2] == ["hold", "hold"]
        held_from = rig.tick
        rig.wait_ticks(300)
        moved = max(abs(x - theta) for x in rig.theta(0)[held_from - rig.plant.trace.first_tick:])
        assert moved < 0.01, f"the hold after clear moved the arm by {moved} rad"
        console.send("\x04")
        console.close(timeout=60)
        print(f"SIGKILL mid-move: drives at 0 V {zero_after_s * 1e3:.1f} ms after the last COMMAND "
              f"(watchdog 3 ms), 0 plant ticks; restart: {info.faults}, arm held within {moved:.2e} rad")
    finally:
        if console is not None and console.proc.poll() is None:
            console.proc.kill()
        rig.close()


def test_plant_killed_and_restarted_latches_sensor_loss_then_clears(can_channel, tmp_path):
    plant_cmd = [sys.executable, "-m", "sim_plant.cli", "run", "--model", "two_link", "--channel",
                 can_channel, "--lockstep"]

    def start_plant():
        p = subprocess.Popen(plant_cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        line = p.stderr.readline()
        assert "ready on" in line, line
        return p

    plant = start_plant()
    fw = start_fw(can_channel, "--lockstep", "--lockstep-timeout-ms", "600", "--storage", str(tmp_path / "p.bin"))
    try:
        with Client(channel=can_channel, timeout=60.0) as c:
            discover(c, fw)
            assert c.status(fresh=True)["faults"] == []
            before = flexarm_cli.in_process("param", "dump", str(tmp_path / "before.json"), "--channel",
                                            can_channel, "--timeout", "60")
            assert before.returncode == 0, before.stderr
            record = c.get("diag.boot_record")
            ticks_before = c.get("diag.ticks")
            miss_limit = int(c.get("sup.miss_limit"))
            c.trace_arm(["fault"], signals=[("tick",), ("valid",), ("faults", 0)], length=32, pretrigger=16)
            plant.send_signal(signal.SIGKILL)
            plant.wait(timeout=30)
            c.trace_wait_done(timeout=300, poll=0.2)
            data = c.trace_upload(timeout=300)["data"]
            rows = list(zip(data[0], data[1], data[2]))
            latch = next(i for i, (_t, _v, f) in enumerate(rows) if f)
            last_good = max(i for i, (_t, v, _f) in enumerate(rows[:latch]) if v & 0x3 == 0x3)
            latch_ticks = rows[latch][0] - rows[last_good][0]
            assert latch_ticks == miss_limit, rows
            assert protocol.fault_names(rows[latch][2]) == ["sensor_j0", "sensor_j1"], rows[latch]
            st = c.status(fresh=True)
            assert st["state"] == "fault"
            plant = start_plant()
            end = time.monotonic() + 300
            while c.clear() != 0:
                assert time.monotonic() < end, "sensor loss did not clear with the plant back"
                time.sleep(1.0)
            st = c.status(fresh=True)
            assert st["state"] == "operational" and st["faults"] == []
            after = flexarm_cli.in_process("param", "dump", str(tmp_path / "after.json"), "--channel",
                                           can_channel, "--timeout", "60")
            assert after.returncode == 0, after.stderr
            assert (json.loads((tmp_path / "after.json").read_text())["params"]
                    == json.loads((tmp_path / "before.json").read_text())["params"])
            assert c.get("diag.boot_record") == record and c.get("diag.ticks") > ticks_before
            assert fw.poll() is None                   # the same firmware process throughout
        print(f"plant killed: sensor loss latched {latch_ticks} ticks after its last frames "
              f"(sup.miss_limit {miss_limit}); cleared with the plant back")
    finally:
        for p in (fw, plant):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    p.kill()
