"""HIL tier: runs inside the vcan environment (`make test-hil`, tools/with-vcan).

Outside it the tests fail (never skip): the tier is only green when it really ran
against a live SocketCAN interface.

In parallel (pytest-xdist, `make test-hil HIL_WORKERS=N`) each worker has a bus of its
own: worker gw0 the environment's interface, worker gwK a vcan interface it creates
(flexarm.hil.native.extra_channel: <channel>w<K>) and deletes at the end, so that the
nodes of two tests never share a bus.
"""
import os
from pathlib import Path

import pytest

ARPHRD_CAN = 280   # /sys/class/net/<if>/type of a CAN interface (linux/if_arp.h)


def _worker_index():
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    return int(worker[2:]) if worker.startswith("gw") and worker[2:].isdigit() else 0


@pytest.fixture(scope="session")
def can_channel():
    """Name of the live vcan interface of this worker (the HIL environment's for gw0)."""
    channel = os.environ.get("FLEXARM_HIL_CAN")
    if not channel:
        pytest.fail("not inside the HIL environment (FLEXARM_HIL_CAN unset): "
                    "run `make test-hil` or `tools/with-vcan .venv/bin/python -m pytest tests/hil`")
    if not (Path("/sys/class/net") / channel).is_dir():
        pytest.fail(f"HIL environment names {channel}, but there is no such interface")
    index = _worker_index()
    if index == 0:
        yield channel
        return
    from flexarm.hil import native as hil_native
    own, why = hil_native.bring_up(hil_native.extra_channel(channel, index))
    if own is None:
        pytest.fail(f"worker {index}: no bus of its own ({why}); "
                    "run the tier in one process: make test-hil HIL_WORKERS=1")
    try:
        yield own.channel
    finally:
        hil_native.tear_down(own)


@pytest.fixture(scope="session")
def hil_path():
    return os.environ.get("FLEXARM_HIL_PATH", "")


@pytest.fixture(scope="module")
def live_node(can_channel):
    """flexarm-fw + flexarm-plant run (two_link) in lockstep on the HIL channel, per module
    (stopped after it, so that the other modules see a quiet bus). For tests that only need
    a running node; each bring-up costs 20-40 s under TCG (the plant's Python start).

    Fails (never skips) when the firmware binary or the plant node is missing.
    """
    from flexarm.hil.errors import HilSetupError
    from flexarm.hil.node import LiveNode, check_pieces
    missing = check_pieces()
    if missing:
        pytest.fail("live node pieces missing: " + "; ".join(missing))
    node = LiveNode("two_link", can_channel)
    try:
        node.start()
    except HilSetupError as exc:
        pytest.fail(str(exc))
    yield node
    status = node.close()
    assert status["fw"] == 0, f"flexarm-fw did not exit cleanly on SIGTERM: {status}"


# A lost frame costs the firmware this long in lockstep before it goes on with the tick (the HIL
# fault rows' bursts are short for it: fault_cases.BURST).
FAULT_LOCKSTEP_TIMEOUT_S = 0.6


def make_fault_rig(channel):
    """The fault-injection rig over vcan: the flexarm-fw binary, the plant node in this process
    (not started: start() or `with`)."""
    from flexarm.hil.node import FirmwareProcess
    from flexarm.sil.fault_rig import FaultRig
    return FaultRig(FirmwareProcess(lockstep_timeout=FAULT_LOCKSTEP_TIMEOUT_S), interface="socketcan",
                    channel=channel, client_timeout=20.0)


@pytest.fixture
def rig(can_channel):
    """A fault-injection rig per test (the rows of tests/support/fault_cases.py)."""
    r = make_fault_rig(can_channel).start()
    yield r
    r.close()
