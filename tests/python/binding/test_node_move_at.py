"""Synchronised move start at a given tick (MOVE_AT_REQ, node_move_at): the staged moves
start with the step of the requested tick exactly as moves requested right before it;
a past tick is refused with status 8 (late) and the earliest acceptable tick; all or
nothing for the joints of the mask."""
import sim_plant
from flexarm_protocol import codec as protocol
from flexarm.binding.node import SilNode, run_with_plant

LATE = protocol.STATUS_LATE


def two_link_node():
    node = SilNode()
    assert node.set("node.joints", 2) == 0
    for j in range(2):
        assert node.set_mode(j, "pd") == 0
    return node


def run(requests, ticks=400):
    """DAC codes of a two-link run with requests(k, node) called after step k."""
    plant = sim_plant.make_plant("two_link", noise=False)
    node = two_link_node()
    return run_with_plant(node, plant, ticks, after_step=requests), node


def test_staged_moves_equal_moves_requested_right_before_the_tick():
    def immediate(k, n):
        if k == 49:                        # requested after step 49: start with step 50
            assert n.move(0, 0.3, 200) == 0
            assert n.move(1, -0.2, 150) == 0

    def staged(k, n):
        if k == 5:                         # armed and staged long before tick 50
            assert n.move_at(0b11, 50) == (0, 6)
            assert n.move(0, 0.3, 200) == 0
            assert n.move(1, -0.2, 150) == 0
            assert not n.moving            # nothing moves before the start tick
        if k == 49:
            assert not n.moving
        if k == 50:
            assert n.moving

    ref, _ = run(immediate)
    got, _ = run(staged)
    assert got == ref
    assert any(c != [0, 0] for c in got[50:])          # the arm really moved
    assert all(c == [0, 0] for c in got[:50])


def test_past_tick_refused_with_the_earliest_acceptable_tick():
    node = two_link_node()
    for k in range(10):
        node.step(k, [0, 0], [0, 0])
    assert node.move_at(0b1, 9) == (LATE, 10)          # tick 9 stepped already
    assert node.move_at(0b1, 10) == (0, 10)            # the next step's tick is fine
    assert node.move_at(0b100, 20)[0] == 1              # no joint 2 on this node


def test_move_after_the_start_tick_is_late_and_nothing_starts():
    node = two_link_node()
    node.step(0, [0, 0], [0, 0])
    assert node.move_at(0b11, 3)[0] == 0
    assert node.move(0, 0.3, 100) == 0                   # staged
    for k in range(1, 5):
        node.step(k, [0, 0], [0, 0])
    assert not node.moving                               # joint 1 never staged: none started
    assert node.move(1, 0.3, 100) == 0                   # the arm is gone: an ordinary move
    assert node.moving


def test_staged_move_arriving_late_is_refused():
    node = two_link_node()
    node.step(0, [0, 0], [0, 0])
    assert node.move_at(0b01, 2)[0] == 0
    for k in range(1, 4):
        node.step(k, [0, 0], [0, 0])
    assert node.move(0, 0.3, 100) == 0                   # arm dropped at tick 2: immediate
    node2 = two_link_node()
    node2.step(0, [0, 0], [0, 0])
    assert node2.move_at(0b11, 5)[0] == 0
    assert node2.move(0, 0.3, 100) == 0
    for k in range(1, 4):
        node2.step(k, [0, 0], [0, 0])
    assert node2.move(1, 0.3, 100) == 0                  # still before tick 5: staged
    node2.step(4, [0, 0], [0, 0])
    assert not node2.moving
    node2.step(5, [0, 0], [0, 0])
    assert node2.moving


def test_cancel_by_empty_mask_and_by_stop():
    for cancel in (lambda n: n.move_at(0, 0), lambda n: n.stop(0b01)):
        node = two_link_node()
        node.step(0, [0, 0], [0, 0])
        assert node.move_at(0b01, 3)[0] == 0
        assert node.move(0, 0.3, 100) == 0
        cancel(node)
        for k in range(1, 6):
            node.step(k, [0, 0], [0, 0])
        assert not node.moving


def test_move_at_over_the_frame_interface():
    node = two_link_node()
    node.tick_begin(0)
    node.tick_end()
    node.sent()
    req = protocol.can_id("MOVE_AT_REQ")
    fid, data = protocol.encode("MOVE_AT_REQ", {"JointMask": 3, "Seq": 7, "StartTick": 40})
    assert fid == req
    node.on_frame(fid, data)
    fid, data = protocol.encode("MOVE_AT_REQ", {"JointMask": 1, "Seq": 8, "StartTick": 0})
    node.on_frame(fid, data)
    rsp = [protocol.decode("CMD_RSP", d) for i, d in node.sent() if i == protocol.can_id("CMD_RSP")]
    assert [(r["Req"], r["Status"], r["Seq"], r["Joint"], r["Value"]) for r in rsp] == [
        (6, 0, 7, 3, 40), (6, LATE, 8, 1, 1)]
