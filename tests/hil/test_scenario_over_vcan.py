"""`flexarm hil` scenario form, run where it runs inside the environment (flexarm.hil.scenario):
the firmware binary and a fresh plant node in lockstep, the moves started at a given node
tick (MOVE_AT_REQ), trace and bus capture written. The HIL trace equals the SIL trace
(`flexarm sim`, same arguments) bit for bit: every column, every row, the CSV bytes."""
import json
import re
import subprocess
import sys

import flexarm_cli
import numpy as np

from flexarm.hil.capture import decode_log
from flexarm.experiments.tracefile import read_trace_csv, trace_differences

# 2.2 s: longer than the node's trace ring (2048 samples), so the reference columns come
# from a record streamed and drained during the run (flexarm.hil.plan.HilPlan.drain)
SCENARIO = ["--plant", "one_link", "--controller", "pd", "--move", "5", "--duration", "2.2"]


def test_scenario_trace_equals_sil_bit_for_bit_and_the_capture_decodes(can_channel, tmp_path):
    result, trace, capture = tmp_path / "result.json", tmp_path / "hil.csv", tmp_path / "bus.log"
    proc = subprocess.run(
        [sys.executable, "-m", "flexarm.hil.scenario", "-q", "--channel", can_channel, *SCENARIO,
         "--trace", str(trace), "--capture", str(capture), "--result", str(result)],
        capture_output=True, text=True, timeout=900, check=False)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(result.read_text())
    assert out["plant"] == "one_link" and out["controller"] == "pd" and out["move_deg"] == [5.0]
    assert out["node_state"] == "operational" and out["faults"] == []
    assert out["sim_s_per_wall_s"] > 0
    assert out["start_tick"] > 100                   # the node ran (bring-up, configuration) before
    sil_trace = tmp_path / "sil.csv"
    sil = flexarm_cli.in_process("sim", *SCENARIO, "--trace", sil_trace, "--json")
    assert sil.returncode == 0, sil.stderr
    hil_tr, sil_tr = read_trace_csv(trace), read_trace_csv(sil_trace)
    assert len(hil_tr) == 2200 and hil_tr.names == sil_tr.names
    assert np.all(np.isfinite(hil_tr["theta_ref"])) and hil_tr["theta_ref"][-1] > hil_tr["theta_ref"][0]
    assert trace_differences(hil_tr, sil_tr) == []
    assert trace.read_bytes() == sil_trace.read_bytes()
    assert out["metrics"] == json.loads(sil.stdout)["metrics"]
    assert max(abs(hil_tr["theta"])) > 4.5 and max(abs(hil_tr["dac1"])) > 0   # the arm moved (a 2 s move of 5 deg)
    header = trace.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t [s]", "tick [tick]", "theta [deg]", "theta_ref [deg]"]
    lines = capture.read_text().splitlines()          # candump -L: "(time) vcan0 ID#DATA" (+ python-can's R)
    assert lines and all(re.fullmatch(r"\(\d+\.\d+\) \S+ [0-9A-F]{3}#[0-9A-F]*( [RT])?", ln) for ln in lines)
    long = subprocess.run(["log2long"], input=capture.read_text(), capture_output=True, text=True, check=True)
    assert len(long.stdout.splitlines()) == len(lines)   # can-utils reads every frame of it
    frames = decode_log(capture)                      # every frame of the run decodes with the DBC
    assert len(frames) == out["capture_frames"] and len(frames) >= 3 * 2200
    names = {n for n, _s in frames}
    assert {"SYNC", "SENSOR_J1", "COMMAND", "MODE_REQ", "MOVE_AT_REQ", "MOVE_REQ", "TRACE_DATA"} <= names
    starts = [s for n, s in frames if n == "MOVE_AT_REQ"]
    assert starts[-1]["StartTick"] == out["start_tick"] and starts[-1]["JointMask"] == 1


def _run_hil_and_sil(can_channel, tmp_path, scenario, timeout=900):
    """Run the scenario over vcan (healthy node at the end) and with `flexarm sim`. Returns
    (HIL result JSON, HIL trace path, SIL trace path, SIL metrics)."""
    result, trace, sil_trace = tmp_path / "result.json", tmp_path / "hil.csv", tmp_path / "sil.csv"
    proc = subprocess.run([sys.executable, "-m", "flexarm.hil.scenario", "-q", "--channel", can_channel, *scenario,
                           "--trace", str(trace), "--result", str(result)],
                          capture_output=True, text=True, timeout=timeout, check=False)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(result.read_text())
    assert out["node_state"] == "operational" and out["faults"] == []
    sil = flexarm_cli.in_process("sim", *scenario, "--trace", sil_trace, "--json")
    assert sil.returncode == 0, sil.stderr
    return out, trace, sil_trace, json.loads(sil.stdout)["metrics"]


def _hil_equals_sil(can_channel, tmp_path, scenario):
    """Run the scenario over vcan and in SIL: the traces are equal (columns, rows, CSV bytes)
    and so are the metrics. Returns (HIL result JSON, HIL trace)."""
    out, trace, sil_trace, sil_metrics = _run_hil_and_sil(can_channel, tmp_path, scenario)
    hil_tr = read_trace_csv(trace)
    assert trace_differences(hil_tr, read_trace_csv(sil_trace)) == []
    assert trace.read_bytes() == sil_trace.read_bytes()
    assert out["metrics"] == sil_metrics
    return out, hil_tr


def test_one_link_inversion_at_a_link_point_equals_sil_bit_for_bit(can_channel, tmp_path):
    """The inversion law's configuration (model, eta = 0.9 ft, gains) through the node's
    parameter table over CAN: the HIL trace equals SIL's exactly. Short (0.2 s) for TCG."""
    scenario = ["--plant", "one_link", "--controller", "inversion_ol", "--move", "90", "--duration", "0.2",
                "--set", "plant.encoder_cpr=1048576", "--set", "ctl.eta=0.27432"]
    out, hil_tr = _hil_equals_sil(can_channel, tmp_path, scenario)
    assert out["metrics"]["eta_m"] == 0.27432
    assert max(abs(hil_tr["torque"])) > 0 and "y_eta" in hil_tr.names


def test_two_link_per_link_shapers_equal_sil_bit_for_bit(can_channel, tmp_path):
    """Section 4.2's independent two-impulse shapers (shaper.modes.jN over CAN): the HIL
    trace equals SIL's exactly. Short (0.3 s) for TCG."""
    scenario = ["--plant", "two_link", "--controller", "shaped", "--move", "20,20", "--duration", "0.3",
                "--set", "plant.theta2_deg=-10", "--set", "ctl.shaper_per_joint=1"]
    _out, hil_tr = _hil_equals_sil(can_channel, tmp_path, scenario)
    assert max(abs(hil_tr["dac1"])) > 0 and max(abs(hil_tr["dac2"])) > 0


def test_one_link_closed_loop_inversion_equals_sil_bit_for_bit(can_channel, tmp_path):
    """inversion_cl over CAN: the plant node sends the link's modal state (SENSOR_MODAL_M1,
    M1; plant.modal_sensor), the node feeds it to INV_CL (node.modal_enable): the HIL trace
    equals SIL's exactly. Short (0.2 s) for TCG."""
    scenario = ["--plant", "one_link", "--controller", "inversion_cl", "--move", "90", "--duration", "0.2",
                "--set", "plant.encoder_cpr=1048576"]
    out, hil_tr = _hil_equals_sil(can_channel, tmp_path, scenario)
    assert out["faults"] == [] and max(abs(hil_tr["torque"])) > 0


def test_one_link_sampled_inversion_at_a_link_point_equals_sil_bit_for_bit(can_channel, tmp_path):
    """The sampled-data form of inversion_cl at the paper's eta = 0.9 ft (ctl.inv_form=sampled):
    its correction gains through the node's parameter table over CAN, the joint rate from
    the plant node's tachometer frames (SENSOR_AUX, plant.aux_frames) and the modal state
    from SENSOR_MODAL: the HIL trace equals SIL's exactly. Short (0.2 s) for TCG."""
    scenario = ["--plant", "one_link", "--controller", "inversion_cl", "--move", "90", "--duration", "0.2",
                "--set", "plant.encoder_cpr=1048576", "--set", "ctl.eta=0.27432", "--set", "ctl.inv_form=sampled"]
    out, hil_tr = _hil_equals_sil(can_channel, tmp_path, scenario)
    assert out["metrics"]["eta_m"] == 0.27432 and out["faults"] == []
    assert max(abs(hil_tr["torque"])) > 0 and "y_eta" in hil_tr.names


def test_two_link_scheduled_shaper_equals_sil_bit_for_bit(can_channel, tmp_path):
    """The shaper scheduled on the elbow angle (the mode table shaper.schedule.* written over
    CAN, the first part designed across ticks before the move starts, the second switched in
    during it): the HIL trace equals SIL's exactly. 0.45 s: the start and one part switch."""
    scenario = ["--plant", "two_link", "--controller", "shaped", "--move", "45,90", "--duration", "0.45",
                "--set", "ctl.shaper_schedule=auto"]
    _out, hil_tr = _hil_equals_sil(can_channel, tmp_path, scenario)
    ref = hil_tr["theta1_ref"]
    first = int(np.argmax(np.abs(ref - ref[0]) > 1e-9))
    assert 0 < first < 80 and max(abs(hil_tr["dac1"])) > 0 and max(abs(hil_tr["dac2"])) > 0


def test_nbs_link_coarse_fine_fig6_equals_sil_bit_for_bit(can_channel, tmp_path):
    """The NBS link's Fig. 6 case over CAN: the plant node sends the end-point tracker frames
    (SENSOR_TRACKER), the host writes the coarse/fine design block word by word (PARAM_REQ at
    the block's ids) and the parameters as SIL's node engine does, and starts the law with one
    MODE_REQ; the tick it started comes from the node's coarse/fine phase trace signal. Every
    column of the HIL trace equals `flexarm sim`'s, which adds the law's internals (cf_phase,
    u, the estimates: not on the bus); the CSV equals SIL's without them byte for byte, and
    the metrics (switch time included) are SIL's. 1.2 s: the switch (0.67 s) plus 0.5 s."""
    from flexarm.experiments.tracefile import write_trace_csv
    from flexarm.sil.runner import CF_COLUMNS
    scenario = ["--plant", "nbs_link", "--controller", "coarse_fine", "--duration", "1.2", "--set", "plant.case=fig6"]
    out, trace, sil_trace, sil_metrics = _run_hil_and_sil(can_channel, tmp_path, scenario, timeout=1800)
    hil_tr, sil_tr = read_trace_csv(trace), read_trace_csv(sil_trace)
    internals = {name for name, _unit, _scale in CF_COLUMNS}
    assert hil_tr.names == [n for n in sil_tr.names if n not in internals] and len(hil_tr) == 1200
    for name in internals:
        sil_tr.columns = [(n, u) for n, u in sil_tr.columns if n != name]
        sil_tr.data.pop(name)
    assert trace_differences(hil_tr, sil_tr) == []
    shared = tmp_path / "sil_shared.csv"
    write_trace_csv(shared, sil_tr)
    assert trace.read_bytes() == shared.read_bytes()
    assert out["metrics"] == {k: v for k, v in sil_metrics.items() if k in out["metrics"]}
    assert out["metrics"]["switch_time_s"] == sil_metrics["switch_time_s"] and 0.5 < sil_metrics["switch_time_s"] < 0.7
    assert np.ptp(hil_tr["dac2"]) > 1000          # the arm moved


def test_two_link_composite_whole_3s_run_equals_host_sil_bit_for_bit(can_channel, hil_path, tmp_path):
    """Hillsley-Yurkovich section 5.2's composite move, the whole 3 s run, over vcan: the
    trace equals the SIL trace computed on the host's own CPU outside the VM (`make
    hil-reference`, flexarm.hil.reference: `flexarm sim`, same arguments) byte for byte,
    every column (the plant's float state included: its arithmetic does not depend on the
    CPU, sim_plant.fixedmath), and the metrics are the host's."""
    import pytest
    from flexarm.hil import reference
    try:
        ref_csv, meta = reference.check("hy52_composite_3s")
    except ValueError as exc:
        pytest.fail(str(exc))
    scenario = reference.SCENARIOS["hy52_composite_3s"]
    result, trace = tmp_path / "result.json", tmp_path / "hil.csv"
    proc = subprocess.run([sys.executable, "-m", "flexarm.hil.scenario", "-q", "--channel", can_channel, *scenario,
                           "--trace", str(trace), "--result", str(result)],
                          capture_output=True, text=True, timeout=1800, check=False)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(result.read_text())
    assert out["node_state"] == "operational" and out["faults"] == []
    if hil_path == "vm":                          # the claim: another CPU than the one SIL ran on
        assert reference.cpu_model() != meta["cpu_model"], (reference.cpu_model(), meta["cpu_model"])
    hil_tr, sil_tr = read_trace_csv(trace), read_trace_csv(ref_csv)
    assert len(hil_tr) == 3000 and hil_tr.names == sil_tr.names
    assert {"theta1", "theta2", "elbow_x", "elbow_y", "tip_x", "tip_y", "delta1_1", "tau1"} <= set(hil_tr.names)
    assert trace_differences(hil_tr, sil_tr) == []
    assert trace.read_bytes() == ref_csv.read_bytes()
    assert out["metrics"] == meta["metrics"]
    assert max(abs(hil_tr["theta1"])) > 40.0 and max(abs(hil_tr["theta2"])) > 80.0   # the move was made
