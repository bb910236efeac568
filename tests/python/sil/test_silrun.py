"""SIL scenario runner: edge conversions equal the node's, traces, CLI contract, determinism."""
import json
import subprocess
import sys

import numpy as np
import pytest

from flexarm_protocol import codec as protocol
from flexarm_protocol.cli import UsageError
from flexarm_protocol.generated import TICK_S

from flexarm.experiments import metrics, scenario
from flexarm.sil import runner as silrun
from flexarm.binding.node import SilNode
from flexarm.experiments.tracefile import read_trace_csv, write_trace_csv

SIG_ANGLE, SIG_TIP_ACC, SIG_COMMAND, SIG_DAC = 4, 5, 6, 3


@pytest.mark.parametrize("plant,ctrl,move,sets", [
    ("two_link", "composite", "45,90", {}),
    ("one_link", "pd", "90", {"plant.encoder_cpr": "1048576"}),
])
def test_edge_conversions_equal_the_node(plant, ctrl, move, sets):
    sc = scenario.make_scenario(plant, ctrl, move, 1.0, sets)
    node = SilNode()
    for name, value in sc.node_params.items():
        if name.startswith(("conv.", "amp.")):
            assert node.set(name, value) == 0, name
    edges = [silrun.EdgeConverter(sc.node_params, j) for j in range(len(sc.moves))]
    rng = np.random.default_rng(7)
    rail = int(node.get("sup.acc_rail"))
    for k in range(200):
        # random full-range counts tick after tick are encoder jumps to the node's
        # plausibility check: re-reference every tick (CLEAR of the jump bits), so every
        # value is converted; ADC codes below the rail (at the rail a reading is refused)
        assert node.clear(sum(protocol.FAULTS[f"enc_jump_j{j}"] for j in (1, 2, 3))) == 0
        enc = [int(v) for v in rng.integers(-2**31, 2**31 - 1, 3)]
        acc = [int(v) for v in rng.integers(-rail + 1, rail, 3)]
        node.step(k, enc, acc)
        assert node.faults == 0
        for j, e in enumerate(edges):
            assert node.signal(16 * j + SIG_ANGLE) == e.angle_q27(enc[j])
            assert node.signal(16 * j + SIG_TIP_ACC) == e.tip_acc_q24(acc[j])
            assert node.signal(16 * j + SIG_DAC) == e.dac(node.signal(16 * j + SIG_COMMAND))
    for e in edges:  # saturating DAC edge
        assert e.dac(2**31 - 1) == e.dac_limit and e.dac(-2**31) == -e.dac_limit


def test_same_scenario_twice_is_bit_identical():
    a = silrun.run(scenario.make_scenario("two_link", "composite", "20,20", 0.6, {}))
    b = silrun.run(scenario.make_scenario("two_link", "composite", "20,20", 0.6, {}))
    for name in a.names:
        assert np.array_equal(a[name], b[name], equal_nan=True), name


def test_trace_csv_has_units_and_round_trips(tmp_path):
    tr = silrun.run(scenario.make_scenario("one_link", "pd_ff", "30", 0.3, {}))
    path = tmp_path / "t.csv"
    write_trace_csv(path, tr)
    header = path.read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]" and "theta [deg]" in header and "dac1 [count]" in header
    back = read_trace_csv(path)
    assert back.columns == tr.columns
    for name in tr.names:
        assert np.array_equal(back[name], np.asarray(tr[name], dtype=float), equal_nan=True), name


def test_metrics_settling_definition():
    tr = silrun.run(scenario.make_scenario("two_link", "composite", "45,90", 2.0, {}))
    m = metrics.run_metrics(tr)
    target = m["target_deg"]
    t = tr["t"] - tr.meta["move_tick"] * tr.meta["dt"]
    after = tr["endpoint"][t >= m["settling_time_s"]]
    assert np.all(np.abs(after - target) <= 1.0)
    just_before = tr["endpoint"][t < m["settling_time_s"]][-1]
    assert abs(just_before - target) > 1.0


def cli(*args):
    return subprocess.run([sys.executable, "-m", "flexarm.cli", "sim", *args], capture_output=True, text=True)


def test_cli_json_and_trace(tmp_path):
    path = tmp_path / "c.csv"
    r = cli("--plant", "one_link", "--controller", "inversion_cl", "--move", "90", "--duration", "0.5",
            "--trace", str(path), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert set(out["metrics"]) >= {"max_joint_error_deg", "max_output_error_deg", "max_tip_error_m"}
    assert path.exists() and len(path.read_text().splitlines()) == 501


@pytest.mark.parametrize("args", [
    ("--plant", "three_link", "--controller", "pd", "--move", "9"),
    ("--plant", "one_link", "--controller", "pid", "--move", "9"),
    ("--plant", "two_link", "--controller", "composite", "--move", "45"),
    ("--plant", "one_link", "--controller", "pd", "--move", "x"),
    ("--plant", "one_link", "--controller", "pd", "--move", "9", "--set", "plant.no_such=1"),
    ("--plant", "one_link", "--controller", "pd", "--move", "9", "--set", "ctl.kp=-5"),
    ("--plant", "one_link", "--controller", "pd", "--move", "9", "--set", "novalue"),
    ("--plant", "two_link", "--controller", "inversion_cl", "--move", "9,9"),
])
def test_cli_bad_input_one_line(args):
    r = cli(*args, "--json")
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_hil_plan_configures_by_name_and_retries_a_late_start():
    """The plan flexarm hil uses: parameters by name, modes, the reference trace armed,
    then a synchronised start, placed further ahead when the node answers late
    (tests/python/hil/test_hil_plan_rig.py runs it against the C node on a CAN bus)."""
    from flexarm.hil import plan as scenarios
    from flexarm.client.node import MoveTooLate

    class FakeClient:
        def __init__(self):
            self.calls = []
            self.tick = 1000

        def set(self, name, value):
            self.calls.append(("set", name, value))

        def mode(self, j, m):
            self.calls.append(("mode", j, m))

        def trace_arm(self, triggers, signals, length, pretrigger, decimation):
            self.calls.append(("trace_arm", tuple(triggers), tuple(signals), length, pretrigger))

        def status(self, fresh=False):
            self.tick += 50
            return {"tick": self.tick}

        def move_at(self, joints, tick):
            self.calls.append(("move_at", tuple(joints), tick))
            if tick < self.tick + 300:
                raise MoveTooLate("move at", self.tick + 1)

        def move(self, j, target, duration_s=None):
            self.calls.append(("move", j, target, duration_s))

    plan = scenarios.hil_plan("two_link", "composite", (45, 90), 2.0, ["plant.seed=3"])
    c = FakeClient()
    plan.configure(c)
    start = plan.start(c)
    assert ("mode", 1, "composite") in c.calls and ("set", "ctl.kp.j1", plan.sc.node_params["ctl.kp.j1"]) in c.calls
    assert ("trace_arm", ("move",), (protocol.SIG_TICK, ("reference", 0), ("reference", 1)), scenarios.TRACE_DEPTH, 2) in c.calls
    assert ("set", "trace.stream", True) in c.calls            # drained while it runs
    at = [x for x in c.calls if x[0] == "move_at"]
    assert [x[2] for x in at] == [1050 + 100, 1100 + 400] and start == 1500
    assert [x[:2] for x in c.calls[-2:]] == [("move", 0), ("move", 1)]
    assert "theta2_deg=-90.0" in plan.plant_config and plan.ticks == 2000


@pytest.mark.parametrize("plant,ctrl,move,sets", [
    ("two_link", "composite", "45,90", {}),
    ("two_link", "feedback", "20,-30", {"ctl.ka": "0.01"}),
    ("one_link", "pd_ff", "90", {"plant.encoder_cpr": "1048576"}),
    ("one_link", "inversion_ol", "90", {"plant.encoder_cpr": "1048576"}),
    ("one_link", "inversion_ol", "90", {"plant.encoder_cpr": "1048576", "ctl.eta": "0.27432"}),
    ("two_link", "shaped", "20,20", {"plant.theta2_deg": "-10", "ctl.shaper_per_joint": "1"}),
    ("one_link", "inversion_cl", "90", {"plant.encoder_cpr": "1048576"}),
    ("one_link", "inversion_cl", "90", {"plant.encoder_cpr": "1048576", "plant.load_scale": "2"}),
    ("two_link", "composite", "20,20", {"shaper.modes.j1": "3", "shaper.modes.j2": "2"}),
])
def test_node_engine_equals_core_engine_bit_for_bit(plant, ctrl, move, sets):
    """SIL through node_step (the firmware node library) gives exactly the DAC codes of
    ctl_step with the node's edge: the parameter table maps onto the same controller."""
    sc = scenario.make_scenario(plant, ctrl, move, 1.5, sets)
    assert sc.engine == "node"
    a = silrun.run(sc, engine="node")
    b = silrun.run(sc, engine="core")
    for j in range(1, len(sc.moves) + 1):
        assert np.array_equal(a[f"dac{j}"], b[f"dac{j}"]), j
        assert np.any(a[f"dac{j}"] != 0)
    assert a.meta["engine"] == "node" and b.meta["engine"] == "core"


def test_inversion_model_and_eta_go_to_the_node_table():
    """The inversion law's configuration (model, output point eta, gains, margin) is in the
    node's parameter table (inv.*), so inversion_ol runs on the node (SIL and over CAN);
    the node refuses an eta beyond the stability bound as the core does."""
    from flexarm.binding import node as node_sil
    from flexarm.hil import plan as scenarios
    sc = scenario.make_scenario("one_link", "inversion_ol", "90", 1.0, {"ctl.eta": "0.27432"})
    p = sc.node_params
    assert p["inv.enable"] is True and list(p)[-1] == "inv.enable"     # enabled last, model checked then
    assert p["inv.eta"] == pytest.approx(0.27432, abs=1e-7) and p["inv.kp"] == 2500 and p["inv.kv"] == 100
    assert p["inv.gamma_margin"] == pytest.approx(scenario.GAMMA_MARGIN, abs=1e-9)
    assert scenarios.hil_plan("one_link", "inversion_ol", (90,), 1.0, ["ctl.eta=0.27432"]).sc.engine == "node"
    cl = scenarios.hil_plan("one_link", "inversion_cl", (90,), 1.0, [])   # modal frames from the plant node
    assert cl.sc.engine == "node" and "modal_sensor=1" in cl.plant_config
    node = node_sil.SilNode()
    for name, value in p.items():
        if not name.startswith("ctl.mode."):
            assert node.set(name, value) == 0, name
    assert node.set_mode(0, "inversion_ol") == 0 and node.set_mode(0, "hold") == 0
    # eta = 2 ft: the host's design (eta and the mode shapes there) written, then enabling
    # is refused (Gamma(eta) below the margin), and the law stays off
    import sim_plant
    from flexarm.design.node_params import inversion_params
    far = inversion_params(scenario.inversion_model(sim_plant.make_plant("one_link", noise=False), 0.6096))
    assert node.set("inv.enable", 0) == 0
    for name, raw in far.items():
        assert node.set_raw(name, raw) == 0, name
    assert node.set("inv.enable", 1) == 2
    assert node.get("inv.enable") is False and node.set_mode(0, "inversion_ol") == 2


def test_engines_by_controller():
    assert scenario.make_scenario("one_link", "inversion_ol", "90", 1.0, {}).engine == "node"
    assert scenario.make_scenario("one_link", "inversion_cl", "90", 1.0, {}).engine == "node"
    assert scenario.make_scenario("two_link", "shaped", "20,20", 1.0, {"ctl.shaper_per_joint": "1"}).engine == "node"
    assert scenario.make_scenario("two_link", "shaped", "20,20", 1.0, {}).engine == "node"


def test_per_joint_shapers_are_node_parameters():
    """Section 4.2's independent shapers as shaper.modes.jN (bit i-1 = mode i): the node
    maps them onto each joint's shaper; hil_plan accepts them; a joint left without a mode
    cannot be shaped, refused in one line."""
    from flexarm.hil import plan as scenarios
    sc = scenario.make_scenario("two_link", "shaped", "20,20", 1.0, {"ctl.shaper_per_joint": "1"})
    assert sc.node_params["shaper.modes.j1"] == 1 and sc.node_params["shaper.modes.j2"] == 2
    assert [len(j.slew["modes"]) for j in sc.ctl_config.joints] == [1, 1]
    assert [j.slew["modes"][0][0] for j in sc.ctl_config.joints] == pytest.approx([1.07, 2.33], abs=1e-4)
    assert scenarios.hil_plan("two_link", "shaped", (20, 20), 1.0, ["ctl.shaper_per_joint=1"]).sc is not None
    whole = scenario.make_scenario("two_link", "shaped", "20,20", 1.0, {})
    assert whole.node_params["shaper.modes.j1"] == 7 and len(whole.ctl_config.joints[0].slew["modes"]) == 2
    node = SilNode()
    assert node.set("shaper.modes.j2", 4) == 0           # mode 3 only, and shaper.f3_hz = 0
    assert node.set_mode(1, "shaped") == 2 and node.set_mode(0, "shaped") == 0
    assert node.set_raw("shaper.modes.j2", 8) != 0       # out of range: the node checks too
    with pytest.raises(UsageError, match="refused for joint 1"):
        scenario.make_scenario("two_link", "shaped", "20,20", 1.0, {"shaper.modes.j2": "4"})


def test_table_values_the_scenario_does_not_name_are_kept():
    sc = scenario.make_scenario("two_link", "shaped", "20,20", 1.0, {"ctl.pos_max.j1": "1.5"})
    assert sc.node_params["ctl.pos_max.j1"] == pytest.approx(1.5, abs=1e-8)


def _endpoint_trace(endpoint_deg):
    """A two-link trace whose forearm endpoint angle is the given series (target 45 deg)."""
    from flexarm.experiments.tracefile import Trace
    e = np.asarray(endpoint_deg, dtype=float)
    t = np.arange(len(e)) * TICK_S
    meta = {"plant": "two_link", "move_tick": 0, "dt": TICK_S, "target_rad": [np.radians(45.0), 0.0],
            "lengths": [0.75, 0.5]}
    return Trace([("t", "s"), ("endpoint", "deg")], {"t": t, "endpoint": e}, meta)


def test_metrics_undershoot_is_the_swing_back():
    ramp = np.linspace(0.0, 45.0, 2000)
    # monotone approach from short of the target: no swing back (not the 1 deg band)
    assert metrics.run_metrics(_endpoint_trace(np.r_[ramp[:-200], np.full(500, 44.5)]))["undershoot_deg"] == 0.0
    # overshoot to 50, back to 41 (4 deg short), settle: the dip after the first passage
    m = metrics.run_metrics(_endpoint_trace(np.r_[ramp, np.linspace(45, 50, 100), np.linspace(50, 41, 200),
                                                  np.linspace(41, 45, 200), np.full(500, 45.0)]))
    assert m["undershoot_deg"] == pytest.approx(4.0) and m["overshoot_deg"] == pytest.approx(5.0)
    # arrives at 44.5 without reaching the target, falls back to 43: 1.5 deg of swing back
    m = metrics.run_metrics(_endpoint_trace(np.r_[ramp[:-22], np.linspace(44.5, 43.0, 100), np.full(500, 44.9)]))
    assert m["undershoot_deg"] == pytest.approx(1.5, abs=0.03)
