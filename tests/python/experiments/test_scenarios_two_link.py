"""Hillsley-Yurkovich sections 5.2 and 4.2 as SIL scenarios, held to the paper."""
import pytest

from flexarm.experiments import papers as experiments, hy_gain_study

pytestmark = pytest.mark.slow   # whole-scenario runs: `pytest -m 'not slow'` leaves them out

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
                   "vibration), not the paper's 5 deg (docs/experiments.md, 'The two HY 5.2 gaps')")
def test_composite_undershoot_like_paper(hy52):
    assert within(hy52["composite"]["undershoot_deg"], 5.0), hy52["composite"]


@pytest.mark.xfail(strict=True, reason="known gap: the feedback phase's position correction of the "
                   "slew's joint errors (elbow ~2 deg past) re-excites the ~1 Hz upper-arm mode, which the "
                   "paper's Ka barely damps on the emulated arm (docs/experiments.md, 'The two HY 5.2 gaps')")
def test_shaping_alone_leaves_more_residual_than_composite(hy52):
    assert hy52["shaped"]["residual_pp_deg"] > hy52["composite"]["residual_pp_deg"]


def test_every_run_ends_near_the_target(hy52):
    for label, m in hy52.items():
        assert abs(m["final_error_deg"]) < 2.0, (label, m)


def test_coupled_shaper_leaves_less_residual_vibration(hy42):
    assert hy42["coupled"]["residual_pp_deg"] < hy42["per_link"]["residual_pp_deg"]
    assert hy42["coupled"]["overshoot_deg"] < hy42["per_link"]["overshoot_deg"]


# Section 5.1's tuning procedure repeated on the emulated arm (flexarm.experiments.hy_gain_study): the paper's
# Ka_i are the gains that minimised vibration, so with a faithful arm and unit mapping the
# procedure's optimum sits near the mapped paper gain (1x).
@pytest.fixture(scope="module")
def ka_forearm():
    return hy_gain_study.sweep(1)


@pytest.fixture(scope="module")
def ka_upper_arm():
    return hy_gain_study.sweep(0)


def test_ka_sweep_measures_vibration(ka_forearm, ka_upper_arm):
    # the measure responds to the gain: zero Ka vibrates more than the best, too much Ka goes unstable
    for rows in (ka_forearm, ka_upper_arm):
        rms = [r[3] for r in rows]
        assert rms[0] > 1.1 * min(rms) and rms[-1] > 1.5 * min(rms)


def test_forearm_ka_tuning_procedure_gives_the_papers_gain(ka_forearm):
    assert 0.5 <= hy_gain_study.best_multiple(ka_forearm) <= 2.0, ka_forearm


@pytest.mark.xfail(strict=True, reason="known gap: on the emulated arm the section 5.1 procedure's "
                   "vibration minimum for the upper arm is at ~30x the mapped Ka1 = -0.04 V/V "
                   "(docs/experiments.md, 'The two HY 5.2 gaps')")
def test_upper_arm_ka_tuning_procedure_gives_the_papers_gain(ka_upper_arm):
    assert 0.5 <= hy_gain_study.best_multiple(ka_upper_arm) <= 2.0, ka_upper_arm


@pytest.mark.parametrize("joint", [0, 1])
def test_kp_tuning_procedure_gives_the_papers_gain_within_2x(joint):
    # shaft-position half of the procedure (Ka = 0): fastest settling near the mapped paper Kp,
    # so the amplifier scale behind kp (and ka) is not the source of the upper arm's Ka gap
    rows = hy_gain_study.kp_sweep(joint, multiples=(0.25, 0.5, 1, 2, 4))
    assert 0.5 <= hy_gain_study.fastest_kp_multiple(rows) <= 2.0, rows
