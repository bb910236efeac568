"""Shaper auto-tuning in SIL: identify at the move's final pose (fully extended, joints in
their velocity loops), design the shaper from it as `shaper apply` does, and compare the
residual vibration of the paper's 45/90 deg move with the hand-set shaper of section 5.2
(1.07 Hz / 0.11 and 2.33 Hz / 0.065, two impulses per mode)."""
import numpy as np
import pytest

from flexarm.tuning import ident, live as tuning
from flexarm.experiments import plots
from flexarm.twins import signal as ref_signal
from flexarm.sil import shaper_check as shaper_sil
from flexarm_protocol.generated import TICK_HZ

pytestmark = pytest.mark.slow   # whole-scenario runs: `pytest -m 'not slow'` leaves them out


@pytest.fixture(scope="module")
def identified():
    # the final pose of the move: shoulder at 45 deg, forearm extended
    rd = shaper_sil.ring_down(0, theta1_deg=45.0, theta2_deg=0.0, seed=11)
    res = ident.identify(rd["acc"], float(TICK_HZ), rd["ring_start_s"], excitation_v=rd["excitation"])
    return res


@pytest.fixture(scope="module")
def runs(identified):
    values = tuning.shaper_params(identified["modes"], impulses=2)
    tuned = tuning.shaper_modes(values)
    return {"tuned": (tuned, shaper_sil.shaped_move(tuned)),
            "paper": (shaper_sil.PAPER_SHAPER, shaper_sil.shaped_move(shaper_sil.PAPER_SHAPER)),
            "unshaped": (None, shaper_sil.shaped_move(None))}


def test_tuned_shaper_no_worse_than_hand_set(runs):
    tuned = runs["tuned"][1]
    paper = runs["paper"][1]
    unshaped = runs["unshaped"][1]
    for link in (0, 1):
        assert tuned["residual_tip_acc_rms"][link] <= paper["residual_tip_acc_rms"][link]
        assert paper["residual_tip_acc_rms"][link] < 0.2 * unshaped["residual_tip_acc_rms"][link]
    assert tuned["residual_deflection_rms_m"] <= paper["residual_deflection_rms_m"]
    # the move itself happened: shoulder at 45 deg, forearm near extended
    assert abs(tuned["final_deg"][0] - 45.0) < 0.5


def test_tuned_shaper_params_in_range_and_match_modes(identified):
    values = tuning.shaper_params(identified["modes"], impulses=2)
    assert values["shaper.impulses"] == 2 and values["shaper.type"] == "nimpulse"
    assert 0.9 < values["shaper.f1_hz"] < 1.3 and 2.2 < values["shaper.f2_hz"] < 2.8
    # predicted residual of the tuned sequence at the identified modes is ~0, the paper's is not
    plant = [(m["frequency_hz"], m["damping_ratio"]) for m in identified["modes"]]
    _, _, tuned = tuning.predicted_residuals(tuning.shaper_modes(values), plant)
    _, _, paper = tuning.predicted_residuals(shaper_sil.PAPER_SHAPER, plant)
    assert max(v for _, v in tuned) < 0.01
    assert max(v for _, v in paper) > max(v for _, v in tuned)


def test_shaper_params_refuse_out_of_range():
    with pytest.raises(ValueError):
        tuning.shaper_params([{"frequency_hz": 900.0, "damping_ratio": 0.1}])
    with pytest.raises(ValueError, match="no identified modes"):
        tuning.shaper_params([])


def test_plots_write_pngs(tmp_path, runs, identified):
    f, mag = identified["spectrum"]
    p1 = plots.spectrum(f, mag, identified["modes"], tmp_path / "s.png", ["tip 1", "tip 2"])
    times, amps = ref_signal.shaper(runs["tuned"][0], 2)
    p2 = plots.sensitivity(times, amps, runs["tuned"][0], tmp_path / "v.png")
    rl = [{"label": k, "t": r["t"], "angles_deg": {"shoulder": r["theta_deg"][:, 0],
                                                  "elbow": r["theta_deg"][:, 1]},
           "tip_acc": {"forearm tip": r["tip_acc"][:, 1]}} for k, (_, r) in runs.items()]
    p3 = plots.runs(rl, tmp_path / "r.png")
    for p in (p1, p2, p3):
        data = open(p, "rb").read()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10000
    with pytest.raises(ValueError):
        plots.runs([], tmp_path / "x.png")
