"""The transport-independent node_step (SIL, in-process) and the CAN path (frames on a
python-can virtual bus, plant node, client) give the same trace, bit for bit."""
from flexarm.binding.node import sil_move_trace

from test_node_loop import make_rig, wait_ticks

SIGNALS = [("angle", 0), ("dac", 0), ("reference", 0), ("tip_acc", 0)]
LENGTH = 300
TARGET = 0.2
MOVE_MS = 150


def sil_trace(move_tick=20):
    data = sil_move_trace(signals=SIGNALS, target_rad=TARGET, duration_ms=MOVE_MS, length=LENGTH,
                          move_tick=move_tick)
    assert len(data[0]) == LENGTH
    return data


def test_sil_is_time_invariant():
    assert sil_trace(20) == sil_trace(57)


def test_can_path_trace_equals_sil_trace():
    expected = sil_trace()
    r = make_rig()
    try:
        c = r.host
        c.trace_arm(["move"], signals=SIGNALS, length=LENGTH, pretrigger=0)
        wait_ticks(r, 30)
        c.move(0, TARGET, duration_s=MOVE_MS / 1000)
        c.trace_wait_done(timeout=60)
        got = c.trace_upload()["data"]
    finally:
        r.close()
    assert got == expected
    assert max(expected[1]) > 1000  # the move really drove the amplifier
