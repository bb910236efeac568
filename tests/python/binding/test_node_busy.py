"""Who may change what: while a joint moves, the C node (libflexarm_node.so, in lockstep
with the two-link plant) refuses with status busy every write of a parameter that changes a
limit, a supervisor threshold or safe state, the amplifier, the sensor edge or the
controller's configuration (the table's `idle` flag), as it refuses save, load and
defaults; each refusal counts in diag.param_busy and changes nothing: the move runs
bit for bit as without them. At rest the same writes are taken. Then the same through the
console (flexarm.sil.rig, python-can virtual bus): one line, the counter in `status`."""
import pytest

import sim_plant
from flexarm.binding.node import SilNode, run_with_plant
from flexarm.console import commands as console_commands  # noqa: F401 - register
from flexarm.console.session import ConsoleError, Session
from flexarm.sil.rig import SilRig
from flexarm_protocol import codec as protocol
from flexarm_protocol import params as prm

BUSY = protocol.STATUS_BUSY
MOVE_TICK, TRY_TICK, END_TICK = 10, 400, 2600
SIGNALS = [protocol.sig_id(kind, j) for kind in ("reference", "angle", "command") for j in (0, 1)]
# what must be guarded (the "limits, supervisor thresholds, amplifier type"): by name
GUARDED_PREFIXES = ("sup.", "amp.type.", "amp.dac_limit.", "amp.dac_per_unit.", "ctl.pos_min.",
                    "ctl.pos_max.", "ctl.out_limit.", "ctl.rate_limit.", "node.deadline_us", "node.joints",
                    "conv.enc_")


def idle_params():
    return [p for p in prm.PARAMS if p.idle]


def other_raw(p, raw):
    return p.raw_min if raw != p.raw_min else p.raw_max


def test_the_table_flags_limits_thresholds_and_the_amplifier_idle():
    names = {p.name for p in idle_params()}
    for p in prm.PARAMS:
        if p.name.startswith(GUARDED_PREFIXES):
            assert p.name in names, f"{p.name} writable while a joint moves"
    assert prm.lookup("diag.param_busy").ro and prm.lookup("diag.param_busy").live


def run(attempt):
    """The 0.3/0.2 rad move; at TRY_TICK (moving) attempt(node) if given. Per-tick signals."""
    plant = sim_plant.make_plant("two_link", noise=False)
    node = SilNode()
    log = []

    def before(k, n):
        if k == MOVE_TICK:
            assert n.move(0, 0.3, 1500) == 0 and n.move(1, 0.2, 1500) == 0
        if k == TRY_TICK and attempt:
            assert n.moving
            attempt(n)

    def after(k, n):
        log.append([n.signal(s) for s in SIGNALS])

    dac = run_with_plant(node, plant, END_TICK, before_step=before, after_step=after)
    return node, log, dac


def test_refused_while_moving_counted_and_nothing_changes():
    outcome = {}

    def attempt(n):
        before = {p.name: n.param_op("get", p.id)[1] for p in idle_params()}
        refused = 0
        for p in idle_params():
            st, answered = n.param_op("set", p.id, p.wire(other_raw(p, before[p.name])))
            assert st == BUSY, f"set {p.name} while moving: status {st}"
            assert answered == before[p.name]
            refused += 1
        for op in ("save", "load", "defaults"):
            assert n.param_op(op)[0] == BUSY, op
            refused += 1
        assert {p.name: n.param_op("get", p.id)[1] for p in idle_params()} == before
        # others stay writable while moving: the heartbeat period, the recorder
        assert n.set("node.hb_period_ms", 200) == 0 and n.set("trace.decimation", 3) == 0
        assert n.get("diag.param_busy") == refused
        outcome["refused"] = refused

    node, log, dac = run(attempt)
    _, log0, dac0 = run(None)
    assert outcome["refused"] == len(idle_params()) + 3
    assert log == log0 and dac == dac0            # the refusals changed nothing of the move
    assert not node.moving and node.faults == 0
    # at rest: the same writes are taken and the counter stays
    for name, value in (("sup.miss_limit", 5), ("ctl.pos_max.j1", 1.0), ("amp.type.j2", "torque"),
                        ("amp.dac_limit.j1", 1000), ("sup.follow_max", 0.25)):
        assert node.set(name, value) == 0, name
    assert node.param_op("save")[0] == 0
    assert node.get("diag.param_busy") == outcome["refused"]


@pytest.fixture
def session():
    rig = SilRig("two_link", {"seed": 5}).start()
    c = rig.client()
    c.discover()
    lines = []
    s = Session(c, out=lines.append, bus_factory=rig.bus)
    s.lines = lines
    yield s
    c.close()
    rig.close()


def test_console_refusal_is_one_line_and_counted(session):
    s, c = session, session.client
    s.execute("move 20 10 --time 3")
    assert any(c.status(fresh=True)["moving"])
    with pytest.raises(ConsoleError) as exc:
        s.execute("set node.hb_period_ms 200 sup.miss_limit 7")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith("set: sup.miss_limit refused while a joint moves (busy, status 4)")
    assert msg.endswith("nothing written")
    assert c.get("sup.miss_limit") == 3 and c.get("node.hb_period_ms") == 100   # neither written
    with pytest.raises(ConsoleError, match="node refused: save: busy"):
        s.execute("save")
    s.execute("status")
    assert s.results[-1]["refused"]["param_busy"] == 2
    assert any(line == "refused requests 2  of them while a joint moved 2" for line in s.lines)
    s.execute("get diag.param_busy")
    assert s.results[-1]["values"] == {"diag.param_busy": 2}
    s.execute("wait; set node.hb_period_ms 200 sup.miss_limit 7; save")
    assert c.get("sup.miss_limit") == 7 and c.get("node.hb_period_ms") == 200
    assert c.get("diag.param_busy") == 2
