"""A reconfiguration of the node at rest (parameter set, load, defaults, a restore's writes,
a mode change) holds the joints where they are: the reference stays the last commanded
target (ctl.h, ctl_reconfigure), the measured angles stay within an encoder count, and a
gain change mid-hold is bumpless (the command is continuous, then moves to the new law).

The C node (libflexarm_node.so) and the two-link plant in lockstep, in this process
(flexarm.binding.node.run_with_plant), plus one console session over the python-can virtual
bus (flexarm.sil.rig). Regression: `set ctl.kp.j1 ...` after a move once drove the elbow back
to its start-up reference (the reconfiguration reset the reference)."""
import json
import math

import pytest

import sim_plant
from flexarm_protocol import params as prm
from flexarm_protocol import codec as protocol
from flexarm.binding.node import SilNode, run_with_plant

REF = [protocol.sig_id("reference", j) for j in (0, 1)]
ANG = [protocol.sig_id("angle", j) for j in (0, 1)]
TARGET = (math.radians(45.0), math.radians(90.0))
Q27 = 1 << 27
COUNT_RAD = [prm.lookup(f"conv.enc_rad_per_count.j{j + 1}").from_raw(prm.lookup(f"conv.enc_rad_per_count.j{j + 1}").raw_default)
             for j in (0, 1)]
MOVE_TICK, ACT_TICK, END_TICK = 10, 3000, 6000


def _set(n, name, value):
    st = n.set(name, value)
    assert st == 0, f"set {name}={value}: status {st}"


def run_scenario(actions, before=None, model="two_link"):
    """Move 45/90 deg at MOVE_TICK, then actions {tick: f(node)}; returns per-tick
    (ref0, ref1, ang0, ang1) in rad and the node."""
    plant = sim_plant.make_plant(model, noise=False)
    node = SilNode()
    if before:
        before(node)
    log = []

    def act(k, n):
        if k == MOVE_TICK:
            assert n.move(0, TARGET[0]) == 0 and n.move(1, TARGET[1]) == 0
        if k in actions:
            actions[k](n)

    def rec(k, n):
        log.append([n.signal(s) / Q27 for s in REF + ANG])

    run_with_plant(node, plant, END_TICK, before_step=act, after_step=rec)
    return log, node


def assert_held(log, since=ACT_TICK, what=""):
    """References exactly unchanged; angles: the arm at rest sits in a limit cycle of a
    few counts around its target (period ~1 s), so compare its mean per 1000 ticks and its envelope
    with the 1000 ticks before the action, to one encoder count."""
    for j in (0, 1):
        target = round(TARGET[j] * Q27) / Q27
        assert log[since - 1][j] == target, f"{what}: joint {j} not at its target before"
        for k in range(since, END_TICK):
            assert log[k][j] == target, (
                f"{what}: joint {j} reference moved at tick {k}: {math.degrees(target):.4f} -> "
                f"{math.degrees(log[k][j]):.4f} deg")
        before = [row[2 + j] for row in log[since - 1000:since]]
        mean_before = sum(before) / len(before)
        env_before = max(abs(a - target) for a in before)
        for w in range(since, END_TICK, 1000):
            win = [row[2 + j] for row in log[w:w + 1000]]
            mean = sum(win) / len(win)
            assert abs(mean - mean_before) <= COUNT_RAD[j], (
                f"{what}: joint {j} mean angle moved after tick {w}: {math.degrees(mean_before):.4f} -> "
                f"{math.degrees(mean):.4f} deg")
            env = max(abs(a - target) for a in win)
            assert env <= env_before + COUNT_RAD[j] * 1.01, (
                f"{what}: joint {j} angle left its rest band after tick {w}: +-{math.degrees(env_before):.3f} -> "
                f"+-{math.degrees(env):.3f} deg")


def _save_with_kp22(n):
    _set(n, "ctl.kp.j1", 22)
    assert n.param_op("save")[0] == 0


RECONFIGURATIONS = {
    "set_kp": ({ACT_TICK: lambda n: _set(n, "ctl.kp.j1", 25)}, None),
    "set_elbow_gains": ({ACT_TICK: lambda n: _set(n, "ctl.kp.j2", 5),
                         ACT_TICK + 1: lambda n: _set(n, "ctl.fb_kp.j2", 12),
                         ACT_TICK + 500: lambda n: _set(n, "ctl.kp.j2", 20)}, None),
    "load": ({ACT_TICK: lambda n: _set(n, "ctl.kp.j1", 30),
              ACT_TICK + 200: lambda n: n.param_op("load")}, _save_with_kp22),
    "defaults": ({ACT_TICK: lambda n: n.param_op("defaults")}, _save_with_kp22),
    # a restore writes each changed parameter in turn (console `restore`)
    "restore": ({ACT_TICK + i: (lambda name, v: lambda n: _set(n, name, v))(name, v) for i, (name, v) in
                 enumerate([("ctl.kp.j1", 18), ("ctl.kv.j1", 0.01), ("ctl.kp.j2", 15), ("ctl.bumpless_ms.j1", 80),
                            ("ctl.vel_filter_hz.j2", 40), ("filter.cutoff_hz", 6), ("ctl.ka.j1", -0.002)])},
                None),
    "mode_request": ({ACT_TICK: lambda n: n.set_mode(protocol_all(), "pd"),
                      ACT_TICK + 300: lambda n: n.set_mode(1, "feedback")}, None),
    "mode_parameter": ({ACT_TICK: lambda n: _set(n, "ctl.mode.j1", "pd_ff"),
                        ACT_TICK + 300: lambda n: _set(n, "ctl.mode.j2", "hold")}, None),
    "shaper_on": ({ACT_TICK: lambda n: _set(n, "shaper.f1_hz", 1.07),
                   ACT_TICK + 1: lambda n: n.set_mode(protocol_all(), "shaped_fb"),
                   ACT_TICK + 2: lambda n: _set(n, "ctl.kp.j1", 24)}, None),
}


def protocol_all():
    return protocol.ALL_JOINTS


@pytest.mark.parametrize("case", sorted(RECONFIGURATIONS))
def test_reconfiguration_at_rest_holds_the_joints(case):
    actions, before = RECONFIGURATIONS[case]
    log, node = run_scenario(actions, before)
    assert node.faults == 0
    assert_held(log, what=case)


def test_move_in_the_tick_of_a_reconfiguration_starts_at_the_held_target():
    """set + move handled in one tick: the move starts at the held 45/90 deg, not at the
    reference the controller had at start-up (0)."""
    later = (math.radians(50.0), math.radians(80.0))

    def set_and_move(n):
        _set(n, "ctl.kp.j1", 25)
        _set(n, "ctl.kp.j2", 25)
        assert n.move(0, later[0], 500) == 0 and n.move(1, later[1], 500) == 0
    log, _ = run_scenario({ACT_TICK: set_and_move})
    for j in (0, 1):
        lo, hi = sorted((TARGET[j], later[j]))
        refs = [row[j] for row in log[ACT_TICK:]]
        assert min(refs) >= lo - 1e-8 and max(refs) <= hi + 1e-8, (
            f"joint {j}: reference left [{math.degrees(lo)}, {math.degrees(hi)}] deg: "
            f"{math.degrees(min(refs)):.3f}..{math.degrees(max(refs)):.3f}")
        assert refs[-1] == round(later[j] * Q27) / Q27


# ---------------------------------------------------------------- synthetic inputs
def _step(node, k, enc, acc=(0, 0, 0)):
    dac, _ = node.step(k, list(enc) + [0] * (3 - len(enc)), list(acc))
    return dac


def test_gain_change_mid_hold_is_bumpless():
    """Hold with a steady error (the arm held off its reference): a kp change makes no step
    in the command; the command moves to the new law's value with ctl.bumpless_ms."""
    node = SilNode()
    assert node.set("ctl.rate_limit.j1", 0.5) == 0
    tau = node.get("ctl.bumpless_ms.j1")
    for k in range(50):                     # holds at 0 (the angle it starts at)
        _step(node, k, (0, 0))
    err = (40, 0)                           # 40 counts off the reference, steady
    for k in range(50, 600):
        before = _step(node, k, err)[0]
    assert before != 0
    assert node.set("ctl.kp.j1", 40) == 0   # twice the gain
    after = [_step(node, k, err)[0] for k in range(600, 600 + 10 * int(tau))]
    assert abs(after[0] - before) <= 0.03 * abs(before) + 2, f"command step {before} -> {after[0]}"
    assert abs(after[-1] - 2 * before) <= 0.01 * abs(before) + 2
    steps = [abs(b - a) for a, b in zip([before] + after, after)]
    assert max(steps) <= 0.05 * abs(before), f"largest step {max(steps)} of {before}"
    # reaching it takes the bumpless time constant: about 63 % after tau ticks
    frac = (after[int(tau)] - before) / before
    assert 0.5 < frac < 0.75, frac


def test_reconfiguration_in_safe_state_keeps_the_joints_idle():
    """A parameter write while faulted leaves every joint idle (reference following the
    arm); clearing then holds the angle the arm has at that time (node.h)."""
    node = SilNode()
    for k in range(50):
        _step(node, k, (0, 0))
    miss = node.get("sup.miss_limit")
    k = 50
    for _ in range(int(miss) + 5):          # sensor frames lost: fault latched, safe state
        node.step(k, [0, 0, 0], [0, 0, 0], valid=0)
        k += 1
    assert node.faults != 0
    assert node.set("ctl.kp.j1", 30) == 0
    for _ in range(50):                     # still where it was for a while
        _step(node, k, (0, 0))
        k += 1
    for i in range(1, 101):                 # then the arm drifts to 200 counts while faulted
        _step(node, k, (2 * i, i))          # (gradually: a one-tick jump is an encoder fault)
        k += 1
    assert node.clear() == 0
    _step(node, k, (200, 100))
    for j, counts in ((0, 200), (1, 100)):
        ref = node.signal(REF[j]) / Q27
        assert abs(ref - counts * COUNT_RAD[j]) <= COUNT_RAD[j], (
            f"joint {j}: holds {math.degrees(ref):.3f} deg after clear, arm at "
            f"{math.degrees(counts * COUNT_RAD[j]):.3f} deg")


# ---------------------------------------------------------------- console, end to end
def test_console_session_reconfigures_without_moving_the_arm(tmp_path):
    """`move 45 90; wait` then set / save / load / restore / mode / defaults through the
    console (client over the virtual bus): a request-triggered trace of the references and
    angles over the whole sequence shows no motion."""
    from flexarm.console import commands as console_commands  # noqa: F401 - registers the commands
    from flexarm.console.session import Session
    from flexarm.sil.rig import SilRig
    rig = SilRig("two_link", {"noise": False}).start()
    try:
        c = rig.client()
        c.discover()
        s = Session(c, out=lambda *_: None, bus_factory=rig.bus)
        s.execute("move 45 90 --no-trace; wait")
        # the trace configuration is part of the saved record and the dump (load/restore keep it)
        c.trace_arm(["request"], signals=REF + ANG, length=2048, pretrigger=0, decimation=4)
        dump = tmp_path / "p.json"
        s.execute(f"set ctl.kp.j1 22; save; dump {dump}")
        doc = json.loads(dump.read_text())
        doc["params"]["ctl.kp.j2"] = 15.0
        doc["params"]["ctl.ka.j1"] = -0.002
        dump.write_text(json.dumps(doc))
        c.trace_trigger()
        s.execute(f"set ctl.kp.j1 25; set ctl.kv.j2 0.01; load; restore {dump}; mode all pd; "
                  "mode 2 feedback; set ctl.mode.j1 hold")
        c.trace_wait_done(timeout=120)
        rec = c.trace_upload(timeout=120)
        s.execute("defaults")
        c.trace_arm(["request"], signals=REF + ANG, length=256, pretrigger=0, decimation=4)
        c.trace_trigger()
        c.trace_wait_done(timeout=120)
        rec2 = c.trace_upload(timeout=120)
    finally:
        rig.close()
    for r in (rec, rec2):
        for j in (0, 1):
            refs, angs = r["data"][j], r["data"][2 + j]
            assert set(refs) == {round(TARGET[j] * Q27)}, f"joint {j}: reference moved: {sorted(set(refs))[:5]} {round(TARGET[j] * Q27)}"
            # the arm at rest sits in a limit cycle of +-2 counts (shoulder) around the target
            dev = max(abs(a - round(TARGET[j] * Q27)) for a in angs) / Q27
            assert dev <= 3 * COUNT_RAD[j] * 1.01, f"joint {j}: angle {math.degrees(dev):.3f} deg off its target"
