"""HIL tier: runs inside the vcan environment (`make test-hil`, tools/with-vcan).

Outside it the tests fail (never skip): the tier is only green when it really ran
against a live SocketCAN interface.
"""
import os
from pathlib import Path

import pytest

ARPHRD_CAN = 280   # /sys/class/net/<if>/type of a CAN interface (linux/if_arp.h)


@pytest.fixture(scope="session")
def can_channel():
    """Name of the live vcan interface provided by the HIL environment."""
    channel = os.environ.get("FLEXARM_HIL_CAN")
    if not channel:
        pytest.fail("not inside the HIL environment (FLEXARM_HIL_CAN unset): "
                    "run `make test-hil` or `tools/with-vcan .venv/bin/python -m pytest tests/hil`")
    net = Path("/sys/class/net") / channel
    if not net.is_dir():
        pytest.fail(f"HIL environment names {channel}, but there is no such interface")
    return channel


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
    from flexarm.hil_errors import HilSetupError
    from flexarm.hil_node import LiveNode, check_pieces
    missing = check_pieces()
    if missing:
        pytest.fail("live node pieces missing: " + "; ".join(missing))
    node = LiveNode("two_link", can_channel)
    try:
        node.start()
    except HilSetupError as exc:
        node.stop()
        pytest.fail(str(exc))
    yield node
    status = node.stop()
    assert status["fw"] == 0, f"flexarm-fw did not exit cleanly on SIGTERM: {status}"
