"""The console's heartbeat watch against the C node in-process on a python-can virtual bus
(flexarm.sil.rig.SilRig): the node thread stopped (silent at once) and a new node started in
its place; the same test body runs against the flexarm-fw process SIGKILLed on vcan in
tests/hil/test_process_faults.py (tests/support/reconnect_cases.py)."""
import time

import pytest

import reconnect_cases as rc

from flexarm.sil.rig import SilRig


@pytest.fixture
def rig():
    r = SilRig("two_link", {"seed": 4}).start()
    yield r
    r.close()


def test_console_says_lost_refuses_and_reconnects_after_a_restart(rig):
    back, lines = rc.console_reconnect(rig, kill=rig.firmware.stop,
                                       restart=lambda: rig.firmware.start(rig, time.monotonic() + 60))
    assert back["restarted"] and back["state"] == "operational" and back["faults"] == []
    print("\n".join(lines))
