"""De Luca-Siciliano section 5 as SIL scenarios (encoder 2^20 counts/rev), held to the paper."""
import subprocess
import sys

import pytest

from flexarm.experiments import papers as experiments

pytestmark = pytest.mark.slow   # whole-scenario runs: `pytest -m 'not slow'` leaves them out


@pytest.fixture(scope="module")
def dls5():
    return {k: m for k, (_, m) in experiments.run_experiment("dls5").items()}


def test_feedforward_five_times_better_than_pd(dls5):
    assert dls5["pd"]["max_joint_error_deg"] >= 5 * dls5["pd_ff"]["max_joint_error_deg"]


def test_closed_loop_inversion_joint_error_like_paper(dls5):
    assert 0.003 <= dls5["inversion_cl"]["max_joint_error_deg"] <= 0.012, dls5["inversion_cl"]


def test_link_point_output_halves_tip_error(dls5):
    joint_based = min(dls5["inversion_cl"]["max_tip_error_m"], dls5["inversion_ol"]["max_tip_error_m"])
    assert dls5["ol_eta_0.9ft"]["max_tip_error_m"] * 1.5 <= joint_based, dls5


def test_double_load_still_tracks(dls5):
    # Figs 8-9: ripples, but robust: joint error stays at the closed-loop scale
    assert dls5["cl_double_load"]["max_joint_error_deg"] < 0.05
    assert dls5["cl_double_load"]["final_joint_error_deg"] < 0.01


def test_passive_damping_stops_tip_oscillation(dls5):
    # Figs 11-12: oscillations in the tip vanish after the trajectory ends
    assert dls5["cl_double_load_damped"]["final_tip_error_m"] < 0.3 * dls5["cl_double_load"]["final_tip_error_m"]


def test_eta_2ft_refused_naming_the_bound():
    reason = experiments.refusal("dls5", "eta_2.0ft")
    assert reason and "Gamma(eta)" in reason and "eta*" in reason


def test_eta_2ft_cli_exits_nonzero_with_one_line():
    r = subprocess.run([sys.executable, "-m", "flexarm.cli", "sim", "--plant", "one_link", "--controller",
                        "inversion_cl", "--move", "90", "--set", "plant.encoder_cpr=1048576",
                        "--set", "ctl.eta=0.6096", "--json"], capture_output=True, text=True)
    assert r.returncode != 0
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "stability bound" in lines[0] and "Gamma(eta) <= margin" in lines[0]
