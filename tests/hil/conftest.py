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
