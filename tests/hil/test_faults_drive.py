"""HIL: the amplifier / command rows of the fault table and the isolated-loss bound
against flexarm-fw on vcan0 (see test_faults_bus.py for the set-up)."""

import fault_cases as fc
from conftest import make_fault_rig


def test_amplifier_ignores_commands(rig):
    print("HIL amplifier ignores: detection %d, reaction %d ticks" % fc.row_amplifier_ignores(rig))


def test_command_frames_with_bad_e2e_not_applied(rig):
    fc.row_command_corrupt(rig)


# Single lost frames: held one sample (ctl.h CTL_IN_HELD; see tests/python/sil/test_faults_sil.py).
def test_isolated_losses_hold_one_sample(can_channel):
    dev, step = fc.row_isolated_losses(
        lambda: make_fault_rig(can_channel), drops=12)
    print(f"HIL isolated losses: max deviation {dev:.3e} rad <= one-sample step {step:.3e} rad")
