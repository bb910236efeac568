"""A short soak (tools/soak.py, `make soak` runs 30 simulated minutes): 20 simulated
seconds of back-and-forth moves with random faults from the table on the firmware's CAN
path; no undetected fault, no false alarm, memory flat, every latch logged with its tick."""
import csv
from pathlib import Path

import pytest
import soak

ROOT = Path(__file__).resolve().parents[3]

pytestmark = pytest.mark.slow   # whole-scenario runs: `pytest -m 'not slow'` leaves them out


def test_short_soak(tmp_path, capsys):
    log = tmp_path / "faults.csv"
    rc = soak.main(["--minutes", "0.34", "--seed", "5", "--log", str(log)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "undetected 0, false alarms 0" in out
    rows = list(csv.DictReader(open(log)))
    injected = [r for r in rows if r["event"] == "inject"]
    latched = [r for r in rows if r["event"] == "latched"]
    assert len(injected) >= 4
    assert all(int(r["tick"]) > 0 and int(r["bits"]) > 0 for r in latched)
