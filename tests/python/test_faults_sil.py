"""The fault table (README, "Faults and reactions") row by row against the C firmware
in-process on a python-can virtual bus (flexarm.fault_rig, transport "sil"): the same
test bodies (tests/fault_cases.py) run against the flexarm-fw binary on vcan in
tests/hil/test_faults_*.py."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import fault_cases as fc  # noqa: E402

from flexarm.fault_rig import Rig  # noqa: E402


@pytest.fixture
def rig():
    r = Rig("sil", lockstep_timeout=0.05)
    yield r
    r.close()


@pytest.mark.parametrize("row", fc.LATCHING, ids=lambda f: f.__name__)
def test_latching_row(rig, row):
    detection, reaction = row(rig)
    print(f"{row.__name__}: detection {detection} ticks, reaction {reaction} ticks")


@pytest.mark.parametrize("row", fc.COUNTED, ids=lambda f: f.__name__)
def test_counted_row(rig, row):
    row(rig)


# Known violation (issue 9 finding, open): since the core controller (ctl.h) drives the
# joints, a held sample is differentiated into a velocity spike and one lost frame moves
# the trajectory by ~8 one-tick steps (1.6e-2 rad vs 1.8e-3 rad). The bound is the spec;
# strict xfail so the test turns red when the controller is fixed and this mark stays.
@pytest.mark.xfail(strict=True, reason="ctl.h differentiates the held sample (open finding)")
def test_isolated_losses_hold_one_sample():
    dev, step = fc.row_isolated_losses(lambda: Rig("sil", lockstep_timeout=0.1), drops=40)
    print(f"isolated losses: max deviation {dev:.3e} rad, one-sample step {step:.3e} rad")
