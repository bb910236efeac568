"""The rows of the fault table (docs/faults.md) as test bodies, shared by the SIL run
(tests/python/sil/test_faults_sil.py, python-can virtual bus, in-process firmware) and the HIL
run (tests/hil/test_faults_*.py, the flexarm-fw binary on vcan0). Each takes a started
flexarm.sil.fault_rig.FaultRig and returns the measured figures (ticks).

Latching rows check: detection tick (the firmware's own trace) and reaction tick (the
first COMMAND with the SAFE flag the drives received) both within sup.miss_limit ticks
of the first faulty tick (other limits where the table says so); the safe state holds
while the cause lasts and after it (latched); a clear while the cause is present does
not stick; a clear after the cause is gone does.
"""
from flexarm_protocol import params, codec as protocol

MISS_LIMIT = 3
SENSOR = {j: protocol.FAULTS[f"sensor_j{j}"] for j in (1, 2)}
ENC_JUMP = {j: protocol.FAULTS[f"enc_jump_j{j}"] for j in (1, 2)}
FOLLOW = protocol.FAULTS["following"]
ACCEL = {j: protocol.FAULTS[f"accel_j{j}"] for j in (1, 2)}
ID_CLASH = protocol.FAULTS["id_clash"]
STUCK_TICKS = int(params.lookup("sup.acc_stuck_ticks").default)   # node defaults (params.toml)
FOLLOW_TICKS = int(params.lookup("sup.follow_ticks").default)


def _prepare(r):
    r.host.set("node.hb_period_ms", 10)
    r.arm_fault_trace()


# Ticks of a latching burst, by where the rig's firmware runs: the flexarm-fw process on vcan waits
# its longer lockstep timeout (tests/hil/conftest.py) for every missing frame, so its bursts are shorter.
BURST_IN_PROCESS, BURST_PROCESS = 10, 7


def burst_of(r):
    return BURST_IN_PROCESS if r.firmware.in_process else BURST_PROCESS


def latching_row(r, spec, bits, burst=None, limit=MISS_LIMIT, lead=20, clear_during=True):
    """Inject spec for `burst` ticks from k0; returns (detection, reaction) in ticks
    counted from k0 (1 = in the first faulty tick)."""
    burst = burst_of(r) if burst is None else burst
    _prepare(r)
    k0 = r.tick + lead
    r.plant_node.add_fault(f"{spec},ticks={burst}" if ":" in spec else f"{spec}:ticks={burst}", start=k0)
    r.wait_tick(k0 + limit + 1)
    det_tick, det_bits = r.detection()
    assert det_tick is not None, "no fault detected"
    assert det_bits & bits, f"latched {det_bits:#06x}, expected {bits:#06x}"
    detection = det_tick - k0 + 1
    react = r.reaction_tick(k0)
    assert react is not None, "no SAFE command reached the drives"
    reaction = react - k0 + 1
    assert 1 <= detection <= limit, f"detected after {detection} ticks (limit {limit})"
    assert detection <= reaction <= limit, f"safe state after {reaction} ticks (limit {limit})"
    r.wait_ticks(2)
    assert r.safe_at(r.tick - 2), "not in the safe state while the cause lasts"
    if clear_during and r.tick < k0 + burst - limit - 2:
        r.host.clear()
        r.wait_ticks(limit + 1)
        assert r.faults() & bits, "clear stuck although the cause is still present"
    r.wait_tick(k0 + burst + 3)
    assert r.faults() & bits, "the fault did not stay latched after the cause went"
    assert r.safe_at(r.tick - 2), "left the safe state without a clear"
    assert r.host.clear() == 0
    k1 = r.tick
    r.wait_ticks(30)
    assert r.faults() == 0, f"re-latched {r.faults():#06x} after the cause went"
    assert r.reaction_tick(k1 + 3) is None, "safe state after a clear with the cause gone"
    return detection, reaction


# ---- rows ----
def row_frame_loss(r):
    return latching_row(r, "drop:joint=2", SENSOR[2])


def row_node_silent(r):
    return latching_row(r, "silent", SENSOR[1] | SENSOR[2])


def row_crc_error(r):
    before = r.host.get("diag.bad_crc")
    out = latching_row(r, "corrupt:joint=1,where=crc", SENSOR[1])
    assert r.host.get("diag.bad_crc") - before >= burst_of(r)
    return out


def row_payload_corrupt(r):
    before = r.host.get("diag.e2e_wrong")
    out = latching_row(r, "corrupt:joint=1,where=payload,bits=2,seed=3", SENSOR[1])
    assert r.host.get("diag.e2e_wrong") - before >= burst_of(r)
    return out


def row_delayed_frames(r):
    return latching_row(r, "delay:joint=1,by=2", SENSOR[1])


def row_encoder_jump(r):
    return latching_row(r, "enc_jump:joint=1,counts=200000", ENC_JUMP[1])


def row_accel_saturated(r):
    return latching_row(r, "accel_sat:joint=2,sign=-1", ACCEL[2])


def row_accel_stuck(r):
    """Stuck accelerometer: detected only where the law uses it (feedback, composite)
    and while the joint moves: sup.acc_stuck_ticks equal codes, then miss_limit ticks."""
    r.host.mode(0, "feedback")
    r.host.move(0, 0.3, duration_s=1.0)
    r.wait_ticks(5)
    return latching_row(r, "accel_stuck:joint=1", ACCEL[1], burst=STUCK_TICKS + 20,
                        limit=STUCK_TICKS + MISS_LIMIT, lead=5, clear_during=False)


def row_amplifier_ignores(r):
    """The amplifier ignores commands during a 1 rad move: following error > 0.5 rad for
    sup.follow_ticks ticks latches SUP_F_FOLLOW (limit counted from the move start)."""
    _prepare(r)
    k0 = r.tick + 10
    r.plant_node.add_fault("amp_ignore:joint=1,ticks=2000", start=k0)
    r.wait_tick(k0)
    r.host.move(0, 1.0, duration_s=0.2)
    # the (rate-limited) reference passes 0.5 rad a few hundred ms into the move; then
    # sup.follow_ticks of persistence
    r.wait_tick(k0 + 900)
    det_tick, bits = r.detection()
    assert bits & FOLLOW, f"latched {bits:#06x}"
    react = r.reaction_tick(k0)
    assert react is not None and react <= det_tick
    detection = det_tick - k0 + 1
    assert FOLLOW_TICKS < detection < FOLLOW_TICKS + 700
    r.host.clear()
    r.wait_ticks(5)
    assert r.faults() == 0  # safe state resyncs the reference: nothing left to follow
    r.plant_node.clear_faults()
    return detection, react - k0 + 1


def row_impostor(r):
    """A second node sends COMMAND with the firmware's id: the firmware sees its own id
    (id clash, latched on the first such frame, safe from the next COMMAND: <= 2 ticks);
    the drives never apply the impostor's codes: a second COMMAND for a tick makes them
    apply neither (0 V); one arriving after the next SYNC is refused as late (which of the
    two happens depends on who is faster: the SIL firmware is Python-paced, flexarm-fw
    answers within microseconds)."""
    _prepare(r)
    k0 = r.tick + 20
    burst = 8
    r.plant_node.add_fault(f"impostor:id=command,ticks={burst}", start=k0)
    r.wait_tick(k0 + burst + 3)
    det_tick, bits = r.detection()
    assert bits & ID_CLASH, f"latched {bits:#06x}"
    detection = det_tick - k0 + 1
    assert 1 <= detection <= 2
    log = {k: d for k, d, _f in list(r.plant_node.command_log)}
    # the impostor's codes (+-4000) never reach the amplifiers: its frame is either the
    # second COMMAND of a tick (conflict: 0 V) or arrives after the next SYNC (late)
    assert all(tuple(log[k][:2]) != (4000, -4000) for k in range(k0, k0 + burst)), log
    st = r.plant_node.stats
    # each impostor frame was refused one way or another (conflict, late, E2E repeated)
    assert st["commands_conflict"] + st["commands_late"] + st["commands_bad"] >= burst - 1, st
    assert r.faults() & ID_CLASH and r.safe_at(r.tick - 2)  # latched, the SAFE COMMAND alone now
    assert r.host.clear() == 0
    k1 = r.tick
    r.wait_ticks(20)
    assert r.faults() == 0 and r.reaction_tick(k1 + 3) is None
    return detection, detection


# ---- rows that must not latch ----
def row_duplicates_counted_only(r):
    before = r.host.get("diag.e2e_repeated")
    k0 = r.tick + 10
    r.plant_node.add_fault("duplicate:joint=1,ticks=50", start=k0)
    r.wait_tick(k0 + 60)
    assert r.faults() == 0
    assert r.host.get("diag.e2e_repeated") - before == 50
    assert r.reaction_tick(k0) is None


def row_accel_noise_filtered(r):
    k0 = r.tick + 10
    r.plant_node.add_fault("accel_noise:joint=1,sigma=300,ticks=300,seed=4", start=k0)
    r.host.move(0, 0.2, duration_s=0.2)
    r.wait_tick(k0 + 320)
    assert r.faults() == 0 and r.reaction_tick(k0) is None
    assert abs(r.plant.arm.true_state()["theta"][0] - 0.2) < 0.03


def row_command_corrupt(r):
    """COMMAND frames with bad E2E are not applied by the drives (the previous codes are
    held); after DRIVE_WATCHDOG_TICKS ticks in a row without a good COMMAND the drives go
    to 0 V by themselves. (After a burst of B >= 2 the first good frame resynchronises the
    counter and is refused too: the drive's E2E max_delta is 2.)"""
    st = r.plant_node.stats
    r.host.move(0, 0.2, duration_s=0.5)
    r.wait_ticks(20)
    bad0, wd0 = st["commands_bad"], st["drive_watchdog_ticks"]
    k0 = r.tick + 10
    r.plant_node.add_fault("cmd_corrupt:ticks=1,bits=1,seed=2", start=k0)
    r.wait_tick(k0 + 10)
    assert st["commands_bad"] - bad0 == 1 and st["drive_watchdog_ticks"] == wd0
    log = {k: d for k, d, _f in list(r.plant_node.command_log)}
    assert log[k0] == log[k0 - 1] and log[k0 + 1] != log[k0], "corrupted command applied"
    k1 = r.tick + 10
    r.plant_node.add_fault("cmd_corrupt:ticks=6,bits=3,seed=5", start=k1)
    r.wait_tick(k1 + 12)
    assert 6 <= st["commands_bad"] - bad0 - 1 <= 7
    assert st["drive_watchdog_ticks"] - wd0 >= 4
    log = {k: d for k, d, _f in list(r.plant_node.command_log)}
    assert all(not any(log[k]) for k in range(k1 + 2, k1 + 6)), "drive output not zeroed"
    assert r.faults() == 0  # the firmware does not see the drives' side


def first_drive_tick(r):
    for k, dacs, _f in list(r.plant_node.command_log):
        if any(dacs):
            return k
    return None


def move_theta(r, faults=(), ticks=500, target=0.3, duration=0.3):
    """One move; plant joint-1 angle from the first tick the drives got a non-zero code."""
    for spec, start in faults:
        r.plant_node.add_fault(spec, start=start)
    r.host.move(0, target, duration_s=duration)
    r.wait_ticks(ticks)
    k = first_drive_tick(r)
    theta = r.theta(0)
    return theta[k:k + ticks - 50]


def row_isolated_losses(rig_factory, drops=60):
    """Single-frame losses below the threshold (every 7th tick, and a reordered pair)
    change the joint trajectory by no more than the hold of one sample: max |theta -
    theta_ref| stays below the largest one-tick step of the reference trajectory."""
    with rig_factory() as r:
        ref = move_theta(r)
        ref_misses = r.host.get("diag.deadline_miss")
    with rig_factory() as r:
        k = r.tick + 5
        faults = [(f"drop:joint=1,ticks=1", k + 7 * i) for i in range(drops)]
        faults.append(("reorder:joint=1,ticks=1", k + 3))
        got = move_theta(r, faults)
        assert r.faults() == 0 and r.reaction_tick(0) is None, (
            f"faults {r.faults():#06x}, misses {r.host.get('diag.deadline_miss')}")
        lost = r.plant_node.faults.counts().get("drop", 0)
    n = min(len(ref), len(got))
    step = max(abs(ref[i] - ref[i - 1]) for i in range(1, n))
    dev = max(abs(ref[i] - got[i]) for i in range(n))
    assert lost >= drops * 0.8
    worst = max(range(n), key=lambda i: abs(ref[i] - got[i]))
    assert step > 0 and dev <= step, (f"deviation {dev:.3e} rad > one-sample hold {step:.3e} rad "
                                      f"(at sample {worst} of {n}; reference-run misses {ref_misses})")
    return dev, step


LATCHING = [row_frame_loss, row_node_silent, row_crc_error, row_payload_corrupt, row_delayed_frames,
            row_encoder_jump, row_accel_saturated, row_accel_stuck, row_amplifier_ignores, row_impostor]
COUNTED = [row_duplicates_counted_only, row_accel_noise_filtered, row_command_corrupt]
