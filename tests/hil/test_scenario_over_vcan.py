"""`flexarm hil` scenario form, run where it runs inside the environment (flexarm.hil_scenario):
the firmware binary and a fresh plant node in lockstep, trace and bus capture written."""
import csv
import json
import math
import subprocess
import sys

from flexarm.hil_capture import decode_log


def test_scenario_writes_metrics_trace_and_a_decodable_capture(can_channel, tmp_path):
    result, trace, capture = tmp_path / "result.json", tmp_path / "trace.csv", tmp_path / "bus.log"
    proc = subprocess.run(
        [sys.executable, "-m", "flexarm.hil_scenario", "-q", "--channel", can_channel,
         "--plant", "one_link", "--controller", "pd", "--move", "5", "--duration", "0.3",
         "--move-time", "0.1", "--trace", str(trace), "--capture", str(capture), "--result", str(result)],
        capture_output=True, text=True, timeout=900, check=False)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(result.read_text())
    assert out["plant"] == "one_link" and out["controller"] == "pd" and out["move_deg"] == [5.0]
    assert out["node_state"] == "operational" and out["faults"] == []
    assert out["sim_s_per_wall_s"] > 0
    with open(trace, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) >= 300                           # one row per tick of the run
    assert [int(r["tick"]) for r in rows] == list(range(len(rows)))
    final = out["metrics"]["final_error_deg"][0]
    assert abs(final - (math.degrees(float(rows[-1]["theta"])) - 5.0)) < 1e-6
    assert float(rows[0]["theta"]) == 0.0 and abs(float(rows[-1]["theta"])) > 0.0   # the arm moved
    frames = decode_log(capture)                      # every frame of the run decodes with the DBC
    assert len(frames) == out["capture_frames"] and len(frames) >= 3 * 300
    assert {"SYNC", "SENSOR_J0", "COMMAND", "MODE_REQ", "MOVE_REQ"} <= {n for n, _s in frames}
