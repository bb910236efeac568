"""The client against a lockstep node slower than real time (as in the HIL VM under TCG): the
heartbeat, CAN_STATUS and trace waits count the node's ticks, so the tools' defaults work
whatever the node's speed; a node that answers but never sends the frame still fails, in
its ticks. The rig: the C firmware and the plant node in lockstep (flexarm.sil.rig), the
plant slowed to ~50 ticks per second (a heartbeat every 2 s, a CAN_STATUS every 20 s)."""
import time

import pytest

from flexarm.client.node import NodeDeadline, NodeTimeout, tick_delta
from flexarm.sil.rig import SilRig

TICK_S = 0.02          # wall seconds per plant tick: 50 ticks/s


@pytest.fixture(scope="module")
def slow_rig():
    rig = SilRig("two_link", timeout=1.0)
    arm = rig.plant.arm
    advance = arm.advance

    def slow_advance(cmd):
        time.sleep(TICK_S)
        return advance(cmd)
    arm.advance = slow_advance          # before the rig starts: every tick of its life is slow
    rig.start()
    yield rig
    rig.close()


def test_discover_and_fresh_heartbeats_with_the_default_timeout(slow_rig):
    with slow_rig.client() as c:
        assert c.timeout == 1.0
        info = c.discover()                       # its status waits past one heartbeat period
        assert info.state == "operational"
        first = c.status(fresh=True)              # 100 ticks: ~2 s at this speed, timeout 1 s
        second = c.status(fresh=True)
        assert tick_delta(second["tick"], first["tick"]) == 100


def test_a_node_that_answers_but_sends_no_heartbeat_fails_in_its_ticks(slow_rig):
    with slow_rig.client() as c:
        c.discover()
        hb_id = next(i for i, kind in c._ids.items() if kind == "HEARTBEAT")
        c._ids[hb_id] = None                      # this client no longer sees heartbeats
        start = c.node_ticks()
        with pytest.raises(NodeTimeout, match="no heartbeat within 200 of its ticks"):
            c.status(fresh=True, timeout=0.1)     # one period (100 ticks) + 0.1 s of node time
        assert tick_delta(c.node_ticks(), start) >= 200


def test_node_deadline_counts_ticks_not_wall_seconds(slow_rig):
    with slow_rig.client() as c:
        c.discover()
        d = NodeDeadline(c, 0.1)                 # 100 ticks: ~2 s at 50 ticks/s
        while not d.expired():
            time.sleep(0.02)
        # a wall-time deadline of 0.1 s would have ended after ~5 of the node's ticks
        assert d.elapsed_ticks() >= 100


def test_trace_wait_and_upload_in_the_node_time(slow_rig):
    """A 200-sample record takes ~4 s and its upload (4 frames a tick) ~1 s of wall time at
    this speed: both within timeouts of 0.5 s of the node's time (500 ticks)."""
    with slow_rig.client() as c:
        c.discover()
        c.trace_arm(["request"], signals=[("angle", 0), ("tick", 0)], length=200, pretrigger=0)
        c.trace_trigger()
        assert c.trace_wait_done(timeout=0.5)["state"] == "done"
        rec = c.trace_upload(timeout=0.5)
        ticks = rec["data"][1]
        assert rec["samples"] == 200 and ticks == list(range(ticks[0], ticks[0] + 200))
        c.move(0, 0.01, duration_s=0.2)
        assert not any(c.wait_idle(timeout=0.5)["moving"])     # 200 ticks of motion: ~4 s


def test_an_answer_is_waited_for_in_the_node_time_while_its_heartbeats_come():
    """_AnswerWait (every request, discover): past the wall timeout the wait goes on while
    the node's heartbeats come, until `timeout` s of its ticks (HEARTBEAT.Tick) have passed
    and as many ticks ran (heartbeats times their period); with no heartbeat at all, or once
    they stop, it ends. A fake client fed by a thread: a heartbeat every 10 ticks, one every
    0.01 s (a tenth of real time); a starved real-time node whose counter jumps 50 ticks a
    heartbeat (4 of 5 heartbeat ticks skipped); asserted on the ticks counted, not on wall
    time."""
    import threading

    from flexarm.client.node import Client, _AnswerWait
    from flexarm_protocol.generated import TICK_HZ

    class Fake:
        heartbeat_tick_first_after = Client.heartbeat_tick_first_after

        def __init__(self):
            self.heartbeats, self.heartbeat_tick, self.heartbeat_interval_s = 0, 0xFFFFF0, None
            self.heartbeat_period_ticks = 10
            self._hb_ticks, self._lock = {}, threading.Lock()

        def beat(self, step=10):
            tick = (self.heartbeat_tick + step) & 0xFFFFFF    # wraps at 2^24 in the first run
            self._hb_ticks[self.heartbeats + 1] = tick
            self.heartbeat_tick, self.heartbeat_interval_s = tick, 0.01
            self.heartbeats += 1

    def run_until_over(client, seconds, ticker):
        wait = _AnswerWait(client, seconds)
        stop = threading.Event()
        th = threading.Thread(target=ticker, args=(client, stop), daemon=True)
        th.start()
        while wait.left_s() > 0:
            time.sleep(0.01)
        stop.set()
        th.join()
        return wait.elapsed_ticks()

    def slow(client, stop):
        while not stop.is_set():
            client.beat()
            time.sleep(0.01)

    def skips(client, stop):
        while not stop.is_set():
            client.beat(50)
            time.sleep(0.01)

    def stalls(client, stop):
        for _ in range(20):
            client.beat()
            time.sleep(0.01)
        stop.wait()

    assert run_until_over(Fake(), 0.2, slow) >= round(0.2 * TICK_HZ)     # the node's 0.2 s: 200 ticks
    assert run_until_over(Fake(), 0.2, skips) >= 4 * round(0.2 * TICK_HZ)  # 200 ticks run: ~950 counted
    assert run_until_over(Fake(), 0.2, lambda c, stop: stop.wait()) == 0  # a silent bus: wall time
    assert run_until_over(Fake(), 0.2, stalls) == 190                     # the beats stopped (20th - 1st)
