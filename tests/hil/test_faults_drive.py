"""HIL: the amplifier / command rows of the fault table and the isolated-loss bound
against flexarm-fw on vcan0 (see test_faults_bus.py for the set-up)."""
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


def test_amplifier_ignores_commands(rig):
    print("HIL amplifier ignores: detection %d, reaction %d ticks" % fc.row_amplifier_ignores(rig))


def test_command_frames_with_bad_e2e_not_applied(rig):
    fc.row_command_corrupt(rig)


# Single lost frames: held one sample (ctl.h CTL_IN_HELD; see tests/python/test_faults_sil.py).
def test_isolated_losses_hold_one_sample(can_channel):
    dev, step = fc.row_isolated_losses(
        lambda: Rig("hil", channel=can_channel, lockstep_timeout=LOCKSTEP_TIMEOUT_S), drops=12)
    print(f"HIL isolated losses: max deviation {dev:.3e} rad <= one-sample step {step:.3e} rad")
