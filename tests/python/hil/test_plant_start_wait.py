"""flexarm.hil.node.PlantProcess: a plant node past its ready timeout that still uses CPU is
slow, not hung, and is waited for (up to PLANT_START_SLACK more timeouts); one whose CPU time
stalls is reported hung; the message says which. A stand-in process replaces
`flexarm-plant run` (no CAN needed): it burns CPU, then opens a socket (the plant's bus)."""
import sys
import time

import pytest

from flexarm.hil import node as hil_node

BUSY_THEN_SOCKET = """
import socket, sys, time
t0 = time.process_time()
while time.process_time() - t0 < float(sys.argv[1]):
    pass
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
time.sleep(60)
"""


class _Wiring:
    channel = "vcan-test"

    def __init__(self, tmp_path, ready_timeout):
        self.ready_timeout = ready_timeout
        self.tmp = tmp_path

    def log_path(self, role):
        return self.tmp / f"{role}.log"

    def fail(self, reason):
        raise RuntimeError(reason)


def _plant(monkeypatch, script_argv):
    end = hil_node.PlantProcess("two_link")
    spawn = end._spawn
    monkeypatch.setattr(end, "_spawn", lambda wiring, argv: spawn(wiring, script_argv))
    return end


def test_a_slow_plant_that_runs_is_waited_for_past_the_ready_timeout(tmp_path, monkeypatch):
    monkeypatch.setattr(hil_node, "PLANT_STALL_S", 10.0)
    monkeypatch.setattr(hil_node, "PLANT_START_SLACK", 1000.0)   # limits far off: a loaded machine
    # 1.5 s of its own CPU time before it opens the socket: past the 0.3 s timeout whatever the load
    end = _plant(monkeypatch, [sys.executable, "-c", BUSY_THEN_SOCKET, "1.5"])
    wiring = _Wiring(tmp_path, ready_timeout=0.3)
    t0 = time.monotonic()
    try:
        end.start(wiring, t0 + wiring.ready_timeout)
        assert hil_node._socket_fds(end.pid) >= 1
        assert hil_node._cpu_seconds(end.pid) >= 1.4
    finally:
        end.stop()


def test_a_plant_whose_cpu_time_stalls_is_reported_hung(tmp_path, monkeypatch):
    monkeypatch.setattr(hil_node, "PLANT_STALL_S", 1.0)
    monkeypatch.setattr(hil_node, "PLANT_START_SLACK", 1000.0)
    end = _plant(monkeypatch, [sys.executable, "-c", "import time; time.sleep(60)"])
    wiring = _Wiring(tmp_path, ready_timeout=0.3)
    try:
        with pytest.raises(RuntimeError, match=r"plant node did not open vcan-test within \d+ s "
                                               r"\(.* s of CPU time; none for the last \d+ s: hung\)"):
            end.start(wiring, time.monotonic() + wiring.ready_timeout)
    finally:
        end.stop()


def test_a_plant_that_keeps_running_is_given_up_on_after_the_slack(tmp_path, monkeypatch):
    monkeypatch.setattr(hil_node, "PLANT_STALL_S", 60.0)
    monkeypatch.setattr(hil_node, "PLANT_START_SLACK", 2.0)
    end = _plant(monkeypatch, [sys.executable, "-c", BUSY_THEN_SOCKET, "1000"])
    wiring = _Wiring(tmp_path, ready_timeout=0.2)
    try:
        with pytest.raises(RuntimeError, match=r"within \d+ s \(.* s of CPU time; still starting\)"):
            end.start(wiring, time.monotonic() + wiring.ready_timeout)
    finally:
        end.stop()


def test_cpu_seconds_of_a_gone_process_is_zero():
    assert hil_node._cpu_seconds(2 ** 22 + 12345) == 0.0
