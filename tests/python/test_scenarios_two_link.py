"""Hillsley-Yurkovich sections 5.2 and 4.2 as SIL scenarios, held to the paper."""
import pytest

from flexarm import experiments

PAPER_FACTOR = 1.5


@pytest.fixture(scope="module")
def hy52():
    return {k: m for k, (_, m) in experiments.run_experiment("hy52").items()}


@pytest.fixture(scope="module")
def hy42():
    return {k: m for k, (_, m) in experiments.run_experiment("hy42").items()}


def within(value, paper, factor=PAPER_FACTOR):
    return value is not None and paper / factor <= value <= paper * factor


def test_composite_settles_faster_than_feedback(hy52):
    assert hy52["composite"]["settling_time_s"] is not None
    assert hy52["composite"]["settling_time_s"] < hy52["feedback"]["settling_time_s"]


def test_composite_less_undershoot_than_feedback(hy52):
    assert hy52["composite"]["undershoot_deg"] < hy52["feedback"]["undershoot_deg"]


def test_feedback_settling_time_like_paper(hy52):
    assert within(hy52["feedback"]["settling_time_s"], 2.5), hy52["feedback"]


def test_feedback_undershoot_like_paper(hy52):
    assert within(hy52["feedback"]["undershoot_deg"], 16.0), hy52["feedback"]


def test_composite_settling_time_like_paper(hy52):
    assert within(hy52["composite"]["settling_time_s"], 1.5), hy52["composite"]


def test_shaping_little_undershoot(hy52):
    # "very little undershoot": well below the feedback scheme's
    assert hy52["shaped"]["undershoot_deg"] < 0.25 * hy52["feedback"]["undershoot_deg"]


@pytest.mark.xfail(strict=True, reason="known gap: the emulated composite run swings back only 0.77 deg "
                   "after its first passage (its open-loop slew ends 1.2 deg past the target with little "
                   "vibration), not the paper's 5 deg (README, Scenarios)")
def test_composite_undershoot_like_paper(hy52):
    assert within(hy52["composite"]["undershoot_deg"], 5.0), hy52["composite"]


@pytest.mark.xfail(strict=True, reason="known gap: the feedback phase's position correction of the "
                   "slew's joint errors (elbow ~2 deg past) re-excites the ~1 Hz upper-arm mode, which the "
                   "paper's Ka barely damps on the emulated arm (README, Scenarios)")
def test_shaping_alone_leaves_more_residual_than_composite(hy52):
    assert hy52["shaped"]["residual_pp_deg"] > hy52["composite"]["residual_pp_deg"]


def test_every_run_ends_near_the_target(hy52):
    for label, m in hy52.items():
        assert abs(m["final_error_deg"]) < 2.0, (label, m)


def test_coupled_shaper_leaves_less_residual_vibration(hy42):
    assert hy42["coupled"]["residual_pp_deg"] < hy42["per_link"]["residual_pp_deg"]
    assert hy42["coupled"]["overshoot_deg"] < hy42["per_link"]["overshoot_deg"]
