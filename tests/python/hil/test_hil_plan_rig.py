"""The HIL scenario plan (flexarm.hil.plan.HilPlan, what `flexarm hil` runs) over a CAN
bus without SocketCAN: the C firmware node and the plant node on a python-can virtual
bus (flexarm.sil.rig), the requests through flexarm.client. The synchronised start at a
tick makes the scenario trace equal the SIL trace bit for bit, every column."""
import time

import numpy as np

from flexarm.hil import plan as scenarios
from flexarm_protocol.generated import TICK_HZ
from flexarm.sil import runner as silrun
from flexarm.sil.rig import SilRig
from flexarm.experiments.tracefile import read_trace_csv, trace_differences, write_trace_csv


def run_plan_on_rig(plan, tmp_path):
    cfg = dict(plan.sc.plant_config)
    with SilRig(plan.sc.plant, plant_config=cfg, timeout=10.0) as rig:
        with rig.client() as c:
            plan.configure(c)
            start = plan.start(c)
            end = start - plan.sc.move_tick + plan.ticks
            deadline = time.monotonic() + 300
            while rig.plant.arm.tick < end + 2:
                assert time.monotonic() < deadline, "rig too slow"
                plan.drain(c)
                time.sleep(0.05)
            reference = plan.reference(c, timeout=60)
    log = tmp_path / "plant_log.csv"
    rig.plant_node.write_trace(log)
    return plan.trace(log, start, reference), start, log


def test_hil_plan_trace_equals_sil_bit_for_bit(tmp_path):
    plan = scenarios.hil_plan("two_link", "composite", (45, 90), 0.4, [])
    tr, start, log = run_plan_on_rig(plan, tmp_path)
    assert start > plan.sc.move_tick + 50           # the node ran a while before the start
    sil = silrun.run(plan.sc)
    assert trace_differences(tr, sil) == []
    assert np.all(np.isfinite(tr["theta1_ref"])) and tr["theta2_ref"][-1] != tr["theta2_ref"][0]
    assert np.any(tr["dac2"] != 0)                  # it moved
    # the plant's own log has a header with units
    header = log.read_text().splitlines()[0].split(",")
    assert header[:3] == ["tick [tick]", "sync_counter [1]", "t [s]"] and "theta1 [rad]" in header
    # the CSV round trip keeps it exact
    write_trace_csv(tmp_path / "hil.csv", tr)
    back = read_trace_csv(tmp_path / "hil.csv")
    assert trace_differences(back, sil) == []


def test_hil_plan_reference_beyond_the_trace_ring_is_complete(tmp_path):
    """A run longer than the node's trace ring (TRACE_DEPTH samples): the reference,
    streamed and drained while it runs, is there for every row and equals SIL's."""
    ticks = scenarios.TRACE_DEPTH + scenarios.REF_CHUNK + 300
    plan = scenarios.hil_plan("one_link", "pd", (5,), ticks / TICK_HZ, [])
    tr, _start, _log = run_plan_on_rig(plan, tmp_path)
    assert len(tr) == ticks and np.all(np.isfinite(tr["theta_ref"]))
    assert trace_differences(tr, silrun.run(plan.sc)) == []


def test_hil_plan_closed_loop_inversion_on_the_plants_modal_frames(tmp_path):
    """inversion_cl over CAN: the plant node sends its modal state (SENSOR_MODAL_M<i>,
    plant.modal_sensor), the node feeds it to INV_CL (node.modal_enable); the trace equals
    SIL's, which takes the same integers."""
    plan = scenarios.hil_plan("one_link", "inversion_cl", (90,), 0.4, ["plant.encoder_cpr=1048576"])
    assert "modal_sensor=1" in plan.plant_config and plan.sc.node_params["node.modal_enable"] is True
    tr, _start, _log = run_plan_on_rig(plan, tmp_path)
    assert trace_differences(tr, silrun.run(plan.sc)) == []
    assert np.any(tr["torque"] != 0)


def test_hil_plan_sampled_inversion_at_a_link_point_on_tacho_and_modal_frames(tmp_path):
    """The sampled-data form of inversion_cl at eta = 0.9 ft over CAN: its correction gains
    through the parameter table (inv.form, inv.dk_*, inv.amp_pole), the joint rate from the
    plant node's SENSOR_AUX (plant.aux_frames, node.aux_enable) and the modal state from
    SENSOR_MODAL; the trace equals SIL's, which takes the same integers."""
    plan = scenarios.hil_plan("one_link", "inversion_cl", (90,), 0.4,
                              ["plant.encoder_cpr=1048576", "ctl.eta=0.27432", "ctl.inv_form=sampled"])
    assert "aux_frames=1" in plan.plant_config and plan.sc.node_params["node.aux_enable"] is True
    assert plan.sc.node_params["inv.form"] == "sampled" and plan.sc.node_params["inv.dk_theta"] != 0
    tr, _start, _log = run_plan_on_rig(plan, tmp_path)
    assert trace_differences(tr, silrun.run(plan.sc)) == []
    assert np.any(tr["torque"] != 0)


def test_hil_plan_nbs_coarse_fine_equals_sil_bit_for_bit(tmp_path):
    """The NBS link's Fig. 6 case: the design block and the parameters written over CAN,
    the tracker frames from the plant node, the law started by its mode switch (its start
    tick from the cf_phase trace signal): every column equals SIL's node engine, and the
    core engine's (which adds the law's internals), switch tick included."""
    plan = scenarios.hil_plan("nbs_link", "coarse_fine", None, 0.8, ["plant.case=fig6"])
    tr, start, _log = run_plan_on_rig(plan, tmp_path)
    assert start > plan.sc.move_tick + 50            # the node ran (configuration: 654 design words) before
    assert trace_differences(tr, silrun.run(plan.sc, engine="node")) == []
    core = silrun.run(plan.sc, engine="core")
    for name in [n for n, _u, _s in silrun.CF_COLUMNS]:
        core.columns = [(n, u) for n, u in core.columns if n != name]
        core.data.pop(name)
    assert trace_differences(tr, core) == []
    assert tr.meta["switch_tick"] == core.meta["switch_tick"] and 500 < tr.meta["switch_tick"] < 700
    assert np.ptp(tr["dac2"]) > 1000
