"""HIL: the sensor plausibility rows of the fault table against flexarm-fw on vcan0
(see test_faults_bus.py for the set-up)."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import fault_cases as fc  # noqa: E402

from flexarm.sil.fault_rig import Rig  # noqa: E402

LOCKSTEP_TIMEOUT_S = 0.6
fc.BURST = 7   # short bursts: each missing frame costs LOCKSTEP_TIMEOUT_S


@pytest.fixture
def rig(can_channel):
    r = Rig("hil", channel=can_channel, lockstep_timeout=LOCKSTEP_TIMEOUT_S)
    yield r
    r.close()


def test_encoder_jump(rig):
    print("HIL encoder jump: detection %d, reaction %d ticks" % fc.row_encoder_jump(rig))


def test_accelerometer_saturated(rig):
    print("HIL accel saturated: detection %d, reaction %d ticks" % fc.row_accel_saturated(rig))


def test_accelerometer_stuck(rig):
    print("HIL accel stuck: detection %d, reaction %d ticks" % fc.row_accel_stuck(rig))


def test_accelerometer_noise_filtered(rig):
    fc.row_accel_noise_filtered(rig)
