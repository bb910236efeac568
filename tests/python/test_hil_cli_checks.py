"""`flexarm hil` checks the scenario as `flexarm sim` builds it before any VM boots: a
configuration the firmware refuses (eta beyond the stability bound) or one the node cannot
be given over CAN exits 2 with one line."""
import subprocess
import sys


def hil(*args):
    return subprocess.run([sys.executable, "-m", "flexarm.cli", "hil", "--json", *args],
                          capture_output=True, text=True, timeout=120, check=False)


def test_eta_beyond_the_bound_refused_before_boot():
    r = hil("--plant", "one_link", "--controller", "inversion_ol", "--move", "90", "--set", "ctl.eta=0.6096")
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and "stability bound" in r.stderr and "booting" not in r.stderr


def test_inversion_cl_cannot_run_over_can_says_why():
    r = hil("--plant", "one_link", "--controller", "inversion_cl", "--move", "90")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "cannot run over CAN" in r.stderr and "modal state" in r.stderr
