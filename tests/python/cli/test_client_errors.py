"""The client's receive side and flexarm's errors: undecodable frames are counted, a receive
error of the bus ends a wait at once (NodeAbsent naming it) instead of a silent timeout,
timeouts are NodeTimeout; the command lines report UsageError as one line (exit 2) and any
other exception as an internal error with its traceback (exit 1)."""
import time
import types

import can
import pytest

from flexarm.client import Client, FlexarmError, NodeAbsent, NodeError, NodeTimeout
from flexarm_protocol import codec as protocol
from flexarm_protocol.cli import UsageError, run_subcommands


def test_hierarchy():
    assert issubclass(NodeTimeout, FlexarmError) and issubclass(NodeTimeout, TimeoutError)
    assert issubclass(NodeAbsent, FlexarmError) and issubclass(NodeError, FlexarmError)


def test_undecodable_frames_are_counted():
    channel = f"undecodable-{time.monotonic_ns()}"
    with can.Bus(interface="virtual", channel=channel) as tx, \
            Client(interface="virtual", channel=channel, timeout=0.2) as c:
        hb = protocol.can_id("HEARTBEAT")
        tx.send(can.Message(arbitration_id=hb, data=b"\x05", is_extended_id=False))  # 1 of 8 bytes
        tx.send(can.Message(arbitration_id=0x7FE, data=b"\x00", is_extended_id=False))  # not ours
        end = time.monotonic() + 5
        while c.undecodable_frames < 1 and time.monotonic() < end:
            time.sleep(0.01)
        assert c.undecodable_frames == 1
        with pytest.raises(NodeTimeout):
            c.status(timeout=0.1)


class BrokenBus(can.BusABC):
    """A bus whose receive fails, as a CAN interface that went away."""

    def __init__(self):
        super().__init__(channel="broken")

    def _recv_internal(self, timeout):
        raise can.CanOperationError("interface went down")

    def send(self, msg, timeout=None):
        pass


def test_a_bus_error_ends_the_wait_at_once():
    with Client(bus=BrokenBus(), timeout=30.0) as c:
        t0 = time.monotonic()
        with pytest.raises(NodeAbsent, match="interface went down"):
            c.get("ctl.kp.j1")
        assert time.monotonic() - t0 < 5.0     # not the 30 s timeout
        assert isinstance(c.bus_error, can.CanOperationError)


def _command(fn):
    return types.SimpleNamespace(HELP="test", add_arguments=lambda p: None, run=fn)


def _raise(exc):
    def run(args):
        raise exc
    return run


@pytest.mark.parametrize("exc,status,lines", [(UsageError("bad value"), 2, 1),
                                              (ValueError("a bug"), 1, None),
                                              (RuntimeError("a bug"), 1, None)])
def test_run_subcommands_errors(monkeypatch, capsys, exc, status, lines):
    import importlib
    monkeypatch.setattr(importlib, "import_module", lambda name: _command(_raise(exc)))
    assert run_subcommands("prog", "d", {"x": "m"}, ["x"]) == status
    err = capsys.readouterr().err
    if lines == 1:
        assert err == "prog x: error: bad value\n"
    else:
        assert "Traceback (most recent call last)" in err and err.rstrip().endswith("internal error (traceback above)")
