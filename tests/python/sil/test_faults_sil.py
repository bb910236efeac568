"""The fault table (docs/faults.md, "Faults and reactions") row by row against the C firmware
in-process on a python-can virtual bus (flexarm.sil.fault_rig.FaultRig with a NodeThread): the same
test bodies (tests/support/fault_cases.py) run against the flexarm-fw binary on vcan in
tests/hil/test_faults_*.py."""

import pytest

import fault_cases as fc

from flexarm.sil.fault_rig import FaultRig
from flexarm.sil.wiring import NodeThread


@pytest.fixture
def rig():
    r = FaultRig(NodeThread(lockstep_timeout=0.05)).start()
    yield r
    r.close()


@pytest.mark.parametrize("row", fc.LATCHING, ids=lambda f: f.__name__)
def test_latching_row(rig, row):
    detection, reaction = row(rig)
    print(f"{row.__name__}: detection {detection} ticks, reaction {reaction} ticks")


@pytest.mark.parametrize("row", fc.COUNTED, ids=lambda f: f.__name__)
def test_counted_row(rig, row):
    row(rig)


# Single lost frames below the latch limit: the node holds the last good sample for that
# tick and marks it held (ctl.h CTL_IN_HELD), so the rate estimate does not differentiate
# the held sample (it did: one lost frame moved the trajectory by ~8 one-tick steps).
def test_isolated_losses_hold_one_sample():
    dev, step = fc.row_isolated_losses(lambda: FaultRig(NodeThread(lockstep_timeout=0.1)), drops=40)
    print(f"isolated losses: max deviation {dev:.3e} rad, one-sample step {step:.3e} rad")
