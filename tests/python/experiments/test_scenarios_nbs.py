"""The NBS link under coarse/fine control as a scenario: `flexarm sim --plant nbs_link
--controller coarse_fine`, its JSON, its refusals, and (slow) the paper's Figs. 6 and 7."""
import json
import subprocess
import sys

import pytest

from flexarm import sil
from flexarm.experiments import lee, metrics, scenario
from flexarm_protocol.cli import UsageError

KEYS = ("settling_time_s", "converged", "switch_time_s", "final_tip_error_m", "phi_f_deg", "theta_f_deg",
        "theta_tip_f_deg", "phi_tip_f_deg", "growth_rate_1_s", "diverged_at_s")


def test_cli_json_has_the_metrics():
    r = subprocess.run([sys.executable, "-m", "flexarm.cli", "sim", "--plant", "nbs_link", "--controller",
                        "coarse_fine", "--duration", "0.8", "--set", "plant.case=fig6", "--set",
                        "ctl.period_ticks=2", "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    m = out["metrics"]
    for k in KEYS:
        assert k in m
    assert m["switch_time_s"] is not None and 0.5 < m["switch_time_s"] < 0.8   # Fig. 6 switches at ~0.67 s
    assert m["converged"] is False                                           # 0.8 s: not yet


@pytest.mark.parametrize("args, reason", [
    (["--move", "10,10"], "target is plant.target"),
    (["--set", "ctl.period_ticks=25"], "ctl.period_ticks"),
    (["--set", "plant.case=fig13"], "plant.case"),
    (["--set", "ctl.cf_coarse=quadratic"], "ctl.cf_coarse"),
])
def test_cli_refusals_are_one_line(args, reason):
    r = subprocess.run([sys.executable, "-m", "flexarm.cli", "sim", "--plant", "nbs_link", "--controller",
                        "coarse_fine", "--duration", "0.1", "--json"] + args, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and reason in lines[0], r.stderr


def test_controller_plant_pairing():
    with pytest.raises(UsageError):
        scenario.make_scenario("two_link", "coarse_fine", "10,10", 1.0, {})
    with pytest.raises(UsageError):
        scenario.make_scenario("nbs_link", "pd", None, 1.0, {})


def test_paper_figures_table():
    assert lee.paper_figure("fig8", 1)["settling_time_s"] == 5.0
    assert lee.paper_figure("fig8", 5)["converged"] is False
    assert lee.paper_figure("fig10", 10)["converged"] is True
    labels = [r[0] for r in lee.runs()]
    assert "fig11" in labels and "fig12" in labels and len(labels) == 13


def test_fig8_without_nhat_diverges_after_the_switch():
    """The evidence for eq. 67 with N-hat: without it (the paper's "may be omitted") the coarse
    stage's estimate of the 6 m Fig. 8 arm is 1.1 m off at the switch and the fine stage
    diverges within half a second of it (docs/experiments-nbs.md)."""
    sc = scenario.make_scenario("nbs_link", "coarse_fine", None, 3.5, {"plant.case": "fig8", "ctl.cf_coarse": "linear"})
    m = metrics.run_metrics(sil.run(sc))
    assert not m["converged"] and m["diverged_at_s"] is not None
    assert 2.2 < m["switch_time_s"] < 2.5 and m["diverged_at_s"] < m["switch_time_s"] + 0.6
    est = lee.oracle_run("fig8", 1, coarse="linear", until_switch=True)
    assert abs(est["theta"]["tip_est_m"] - est["theta"]["tip_true_m"]) > 1.0
    est = lee.oracle_run("fig8", 1, coarse="nhat", until_switch=True)
    assert abs(est["theta"]["tip_est_m"] - est["theta"]["tip_true_m"]) < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("case, paper_ts, duration", [("fig6", 3.0, 8.0), ("fig7", 4.2, 8.0), ("fig8", 5.0, 15.0),
                                                      ("fig9", 5.0, 15.0)])
def test_settling_time_within_1_5_of_the_paper(case, paper_ts, duration):
    sc = scenario.make_scenario("nbs_link", "coarse_fine", None, duration, {"plant.case": case})
    m = metrics.run_metrics(sil.run(sc))
    assert m["converged"]
    assert paper_ts / 1.5 <= m["settling_time_s"] <= paper_ts * 1.5, m["settling_time_s"]
    assert abs(m["phi_tip_f_deg"] - 45.0) < 0.05 and abs(m["theta_tip_f_deg"] - 45.0) < 0.05
    assert m["final_tip_error_m"] < 2e-3


def test_node_configuration_order_design_block_before_cf_enable():
    """The one configuration both the SIL node engine and `flexarm hil` write: joints idle,
    the design block's words at the ids of params.toml [block.cf_design], then the
    parameters by name (cf.enable last, after ctl.period_ticks), never the modes."""
    from flexarm_protocol.generated import BLOCKS
    sc = scenario.make_scenario("nbs_link", "coarse_fine", None, 0.1, {"plant.case": "fig6"})
    steps = sc.node_configuration()
    kinds = [k for k, _key, _v in steps]
    assert steps[:2] == [("mode", 0, "idle"), ("mode", 1, "idle")]
    block = BLOCKS["cf_design"]
    words = [(key, v) for k, key, v in steps if k == "word"]
    assert [key for key, _v in words] == list(range(block["base"], block["base"] + block["words"]))
    assert [v for _key, v in words] == list(sc.cf_words)
    names = [key for k, key, _v in steps if k == "param"]
    assert kinds.index("param") > max(i for i, k in enumerate(kinds) if k == "word")
    assert names[-1] == "cf.enable" and names.index("ctl.period_ticks") < names.index("cf.enable")
    assert "node.tracker_enable" in names and not any(n.startswith("ctl.mode.") for n in names)
