"""HIL: faults of the real process (issue 20, item 1): the flexarm-fw binary itself SIGKILLed
on vcan -- during a parameter save, in the middle of a move -- and the plant node killed and
restarted under a running firmware. Figures: docs/faults.md, "Reliability".

Kill during save: flexarm-fw in real-time mode (1 ms timer ticks) with its storage file in
pytest's tmp_path (the VM's tmpfs, TMPDIR=/dev/shm: a SIGKILL leaves the page cache as
it is, so what counts is where between the save's system calls the process dies; a
file on the 9p root added 100-300 ms of host fsyncs to every save), no
plant (the parameter service does not need one). Each cycle writes the next set of eight
parameters (process_support.set_values), sends SAVE, SIGKILLs the process after a seeded
random delay spread over 0 .. 0.3 x the measured save answer time (SPREAD), starts it again and
reads what it loaded: diag.saves (the sequence number of the record it loaded, 0 = none)
says which set, and all eight values must be exactly that set's -- the old one (the save
was lost) or the new one (it was committed), never a mix or the defaults, never a storage
or load fault. Where the kill landed is read from the storage file: untouched (before
the save's first write), a temporary file left or the file changed while the old set
came back (inside the save: temp write, erase commit, before the write commit), or the new
record loaded (after the commit point).
"""
import random
import statistics
import time
from pathlib import Path

import can

from flexarm_protocol import codec as protocol

import process_support as ps

KILLS = 100
SEED = 20
CALIBRATION_SAVES = 6
# Kill delays: uniform over 0 .. SPREAD x the median SAVE answer time. The save itself lies
# in the first third of the answer time (the rest is the answer's way to this process);
# over 0 .. 1.25 x, 18 % of the kills landed inside it, over 0 .. 0.6 x about twice as many.
SPREAD = 0.3


def _save_frame(node_id=1):
    fid, data = protocol.encode("PARAM_REQ", {"Op": protocol.OP["save"], "Seq": 0xEE, "ParamId": 0,
                                              "Value": 0}, node_id=node_id)
    return can.Message(arbitration_id=fid, data=data, is_extended_id=False)


def _loaded(c, batch):
    """(raw values of SAVE_SET, latched fault names) of the node now."""
    values = batch.read(ps.SAVE_SET)
    faults = protocol.fault_names(c.clear(0))
    return values, faults


def test_kill_during_save_loads_old_or_new_set(can_channel, tmp_path):
    store = tmp_path / "params.bin"
    tmp_file = Path(str(store) + ".tmp")
    fw = ps.FwProcess(can_channel, store, tmp_path / "fw.log")
    c = ps.client(can_channel)
    batch = ps.ParamBatch(can_channel)
    rng = random.Random(SEED)
    outcomes = {"old": 0, "new": 0}
    where = {"before": 0, "inside": 0, "after": 0}
    t_start = time.monotonic()
    try:
        fw.start()
        assert ps.wait_answer(c, fw) == 0, "a fresh storage file must load nothing"
        # calibration: the SAVE answer time on this bus and disk (request to answer)
        answer_s = []
        for seq in range(1, CALIBRATION_SAVES + 1):
            batch.write(ps.set_values(seq))
            t0 = time.monotonic()
            assert c.save() == seq
            answer_s.append(time.monotonic() - t0)
        save_s = statistics.median(answer_s)
        seq = CALIBRATION_SAVES
        frame = _save_frame()
        for cycle in range(KILLS):
            batch.write(ps.set_values(seq + 1))
            before = store.read_bytes()
            tmp_file.unlink(missing_ok=True)
            delay = rng.uniform(0.0, SPREAD * save_s)
            c.bus.send(frame)
            time.sleep(delay)
            status = fw.kill()
            assert status == -9, f"cycle {cycle}: flexarm-fw ended with {status} before the kill"
            after = store.read_bytes() if store.exists() else b""
            tmp_left = tmp_file.exists()
            fw.start()
            loaded_seq = ps.wait_answer(c, fw)
            values, faults = _loaded(c, batch)
            assert loaded_seq in (seq, seq + 1), \
                f"cycle {cycle}: loaded record {loaded_seq}, expected {seq} (old) or {seq + 1} (new)"
            assert values == ps.set_values(loaded_seq), \
                f"cycle {cycle}: record {loaded_seq} loaded, but the values are not its set: {values}"
            assert not {"storage", "param_load"} & set(faults), f"cycle {cycle}: faults {faults}"
            if loaded_seq == seq:
                outcomes["old"] += 1
                where["inside" if (tmp_left or after != before) else "before"] += 1
            else:
                outcomes["new"] += 1
                where["after"] += 1
            seq = loaded_seq
    finally:
        fw.stop()
        batch.close()
        c.close()
    elapsed = time.monotonic() - t_start
    print(f"HIL kill during save: {KILLS} kills survived, old set {outcomes['old']}, new set "
          f"{outcomes['new']}; kill points: before the save {where['before']}, inside it "
          f"{where['inside']}, after its commit {where['after']}; save answer median "
          f"{save_s * 1000:.1f} ms; {elapsed:.0f} s")
    # how many land where depends on the machine's speed (quiet, 0 .. 0.6 x gave old 2 / new 98):
    # both outcomes and kills inside the save must occur
    assert outcomes["old"] >= KILLS // 50 and outcomes["new"] >= KILLS // 50, outcomes
    # a good fraction of the kills hit the save itself, not just the gaps around it
    assert where["inside"] >= KILLS // 50, where


# ---- killed in the middle of a move; the plant node restarted under a running node ----
# In lockstep the emulated arm's time is the SYNC producer's: while no node runs, no plant
# tick passes, so the drives' watchdog and the safe state are counted in plant ticks from
# the kill (plant tick k = firmware tick k; the restarted node's ticks continue the plant's).
DRIVE_WATCHDOG_TICKS = 3      # sim_plant.node.PlantNode.DRIVE_WATCHDOG_TICKS (docs/faults.md)


def _theta(rig, k, joint=0):
    """The arm's joint angle (rad) at plant tick k, from the plant's own trace."""
    trace = rig.plant.arm.trace
    rows = list(trace.rows)
    i = k - trace.first_tick
    assert 0 <= i < len(rows), f"plant tick {k} not in the plant's trace"
    return rows[i][trace.columns.index(f"theta{joint + 1}")]


def test_kill_mid_move_drives_idle_and_console_reconnects(can_channel):
    """flexarm-fw SIGKILLed 300 ticks into a 3 s move of both joints, started again with
    --start-safe (as a service that may restart under a moving arm runs it): the drives
    hold the dead node's last command at most their watchdog, then 0 V; the new node comes
    up in the safe state (fault `restart`), every joint idle with 0 V commanded, refuses
    moves (status busy) until CLEAR, then holds where the arm is (the reference from the
    encoders) and moves again; a console connected throughout says lost / back."""
    import os
    import signal

    import reconnect_cases as rc
    from conftest import make_fault_rig
    from flexarm.errors import NodeError
    from sim_plant.node import PlantNode

    assert PlantNode.DRIVE_WATCHDOG_TICKS == DRIVE_WATCHDOG_TICKS
    rig = make_fault_rig(can_channel).start()
    fw = rig.firmware
    h = rig.host
    seen = {}
    try:
        def kill():
            h.move("all", 0.6, duration_s=3.0)
            rig.wait_ticks(300)
            assert any(h.status(fresh=True)["moving"][:2]), "the move did not run"
            os.killpg(fw.proc.pid, signal.SIGKILL)
            seen["status"] = fw.proc.wait(timeout=30)
            time.sleep(0.5)          # the plant's last frames are handled
            seen["k_kill"] = rig.tick
            seen["last_cmd"] = rig.plant_node.command_log[-1][1]

        def restart():
            fw.argv_tail = [*fw.argv_tail, "--start-safe"]
            fw.start(rig, time.monotonic() + 120)

        back, lines = rc.console_reconnect(rig, kill, restart, timeout=300)
        assert seen["status"] == -9
        k_kill, last = seen["k_kill"], seen["last_cmd"]
        assert any(last), f"the drives were not driven at the kill: {last}"
        assert back["restarted"] and back["state"] == "fault" and back["faults"] == ["restart"], back
        st = h.status(fresh=True)
        assert st["faults"] == ["restart"] and st["modes"][:2] == ["idle", "idle"], st
        assert st["moving"] == [False, False, False], st
        try:
            h.move(0, 0.0, duration_s=1.0)
        except NodeError as exc:
            refusal = exc
        else:
            raise AssertionError("the restarted node accepted a move before CLEAR")
        assert refusal.status == protocol.STATUS_BUSY, refusal
        k_clear = rig.tick
        log = [(k, d, f) for k, d, f in list(rig.plant_node.command_log) if k_kill <= k < k_clear]
        stale = [k for k, d, _f in log if d == last]
        # the dead node's last command stays on the drives at most for their watchdog ...
        assert len(stale) <= DRIVE_WATCHDOG_TICKS and all(k < k_kill + DRIVE_WATCHDOG_TICKS for k in stale), log[:8]
        zero = next(k for k, d, _f in log if not any(d))
        assert zero - k_kill + 1 <= DRIVE_WATCHDOG_TICKS, log[:8]
        # ... then 0 V on every drive, commanded safe, until the CLEAR
        after = [(k, d, f) for k, d, f in log if k >= zero]
        assert all(not any(d) for _k, d, _f in after), after[:8]
        assert all(f & protocol.CMD_SAFE for k, _d, f in after if k > zero), after[:8]
        theta0 = [_theta(rig, k_clear, j) for j in (0, 1)]
        assert h.clear() == 0
        rig.wait_ticks(200)
        st = h.status(fresh=True)
        assert st["faults"] == [] and st["modes"][:2] == ["hold", "hold"], st
        for j in (0, 1):
            drift = abs(_theta(rig, rig.tick - 1, j) - theta0[j])
            assert drift < 0.02, f"joint {j + 1} moved {drift:.3f} rad after the clear: not held where it was"
        h.move(0, theta0[0] - 0.1, duration_s=0.5)
        h.wait_idle(timeout=300)
        print(f"HIL kill mid-move: drives held the dead node's command {len(stale)} plant ticks, 0 V on "
              f"every drive from plant tick {zero - k_kill + 1} after the kill (watchdog "
              f"{DRIVE_WATCHDOG_TICKS}); restarted node: faults restart, modes idle, move refused with "
              f"status {refusal.status} (busy) until CLEAR; console: away {back['away_s']} s, {lines[-1]!r}")
    finally:
        rig.close()


def test_plant_restart_latches_sensor_loss_and_clears(can_channel):
    import fault_cases as fc
    from conftest import make_fault_rig

    rig = make_fault_rig(can_channel).start()
    h = rig.host
    try:
        miss_limit = int(h.get("sup.miss_limit"))
        assert miss_limit == fc.MISS_LIMIT
        h.set("ctl.kp.j1", 25.0)          # a non-default value that must survive
        rig.arm_fault_trace()             # (sets trace.*: before the snapshot)
        params = {p.name: h.get(p.name) for p in h.parameters() if not (p.ro or p.live)}
        modes = h.status(fresh=True)["modes"]
        rig.wait_ticks(20)
        rig.plant.stop()                  # the plant's CAN node goes silent at once
        k0 = rig.tick + 1                 # the first SYNC nobody answers
        # the firmware's own record (the fault-triggered trace): the tick each joint's bit latched
        h.trace_wait_done(timeout=300, poll=0.05)
        data = h.trace_upload(timeout=300)["data"]
        latched = {}
        for j in (1, 2):
            hits = [t for t, f in zip(data[0], data[1]) if f & fc.SENSOR[j]]
            assert hits, f"sensor_j{j} not latched in the record: {list(zip(data[0], data[1]))}"
            latched[j] = hits[0] - k0 + 1
        assert all(1 <= n <= miss_limit for n in latched.values()), \
            f"sensor loss latched after {latched} ticks (sup.miss_limit {miss_limit})"
        # a new plant node serves the same arm (a restarted sensor/drive node: the arm stays where it is)
        rig.plant.start(rig, time.monotonic() + 120)
        rig.wait_ticks(20)
        assert rig.faults() & (fc.SENSOR[1] | fc.SENSOR[2]), "the latch did not hold after the plant came back"
        assert h.clear() == 0, "faults left after CLEAR with the plant back"
        rig.wait_ticks(30)
        assert rig.faults() == 0
        after = {p.name: h.get(p.name) for p in h.parameters() if not (p.ro or p.live)}
        assert after == params, {k: (params[k], after[k]) for k in params if params[k] != after[k]}
        assert h.status(fresh=True)["modes"] == modes
        h.move(0, 0.1, duration_s=0.5)    # it moves again
        h.wait_idle(timeout=300)
        print(f"HIL plant restart: sensor loss latched {latched} ticks (joint: ticks) after the plant went silent "
              f"(sup.miss_limit {miss_limit}); CLEAR restored operation; {len(params)} parameters "
              f"and the modes {modes[:2]} unchanged")
    finally:
        rig.close()
