"""Shaping scheduled on the elbow angle (firmware/core/sched.h, ctl.h "Scheduled shaping"):
the mode table against its double twin, the node's refusals, the scheduled move (design
across ticks, parts switched in, exact end), and the Hillsley-Yurkovich 5.2 move with the
scheduled shaper against the paper's fixed one."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from flexarm.binding import core
from flexarm.binding.node import SilNode
from flexarm.design import schedule
from flexarm.experiments import scenario
from flexarm.twins import signal as ref

PAR_OK, PAR_ERANGE = 0, 2


@pytest.fixture(scope="module")
def rows():
    return schedule.plant_table("two_link")


def quantised_table(rows):
    elbows = [round(math.radians(e) * 2**27) / 2**27 for e, _ in rows]
    modes = [[(round(f * 65536) / 65536, round(z * 2**30) / 2**30) for f, z in ms] for _, ms in rows]
    return elbows, modes


def test_plant_table_is_the_emulated_arms_modes(rows):
    """the auto table: `flexarm-plant modes` (joints in their velocity loops) at 45..180 deg"""
    import sim_plant
    assert [e for e, _ in rows] == [45.0, 90.0, 135.0, 180.0]
    for e, ms in rows:
        f, z = sim_plant.make_plant("two_link", noise="0", elbow_deg=str(e), joints="servo").modes()
        assert ms == [(pytest.approx(float(a)), pytest.approx(float(b))) for a, b in zip(f, z)]
    # the modes move with the elbow as in Table 1: upper arm down, forearm up towards extended
    assert rows[0][1][0][0] > rows[-1][1][0][0] and rows[0][1][1][0] < rows[-1][1][1][0]


@given(st.floats(min_value=-0.3, max_value=math.pi), st.sampled_from([1, 2, 3, 7]))
@settings(max_examples=200, deadline=None)
def test_interpolation_equals_twin(e, mask):
    rows = schedule.plant_table("two_link")
    elbows, modes = quantised_table(rows)
    t = core.sched_table(elbows, modes)
    got = core.sched_modes_at(t, e, mask)
    e_q = round(e * 2**27) / 2**27
    want = ref.schedule_modes(elbows, modes, e_q, mask)
    assert len(got) == len(want) == bin(mask & 3).count("1")
    for (fg, zg), (fw, zw) in zip(got, want):
        assert abs(fg - fw) <= 1.0 / 65536 and abs(zg - zw) <= 1.0 / 2**30
    if e_q in elbows or e_q <= elbows[0] or e_q >= elbows[-1]:   # exact at and beyond the breakpoints
        assert got == want


def test_interpolation_error_between_breakpoints(rows):
    """4 breakpoints at 45 deg spacing: the interpolated modes stay within 2 % of the arm's
    modes in between (the auto-tune criterion for an angle between breakpoints)."""
    import sim_plant
    elbows, modes = quantised_table(rows)
    t = core.sched_table(elbows, modes)
    for e in (60.0, 67.5, 112.5, 157.5, 170.0):
        f, z = sim_plant.make_plant("two_link", noise="0", elbow_deg=str(e), joints="servo").modes()
        got = core.sched_modes_at(t, math.radians(e))
        for (fg, zg), fp, zp in zip(got, f, z):
            assert abs(fg / fp - 1) < 0.02 and abs(zg / zp - 1) < 0.15


def test_elbow_angle():
    assert core.sched_elbow(0.0) == pytest.approx(math.pi, abs=1e-8)
    assert core.sched_elbow(-math.pi / 2) == pytest.approx(math.pi / 2, abs=1e-8)
    assert core.sched_elbow(math.pi / 4) == pytest.approx(3 * math.pi / 4, abs=1e-8)
    assert core.sched_elbow(4.0) == 0.0
    assert ref.elbow_angle(-math.pi / 2) == pytest.approx(math.pi / 2)


def test_table_check_refusals(rows):
    elbows, modes = quantised_table(rows)
    assert core.sched_check(core.sched_table(elbows, modes)) == 0
    assert core.sched_check(core.sched_table(elbows[:1], modes[:1])) == 1          # one breakpoint
    assert core.sched_check(core.sched_table(elbows, modes, parts=0)) == 1
    assert core.sched_check(core.sched_table(elbows[::-1], modes)) == 2            # not increasing
    assert core.sched_check(core.sched_table([0.5, 0.5, 1, 2], modes)) == 2
    holey = [list(m) for m in modes]
    holey[2] = [holey[2][0]]                                                       # slot 2 missing at one
    assert core.sched_check(core.sched_table(elbows, holey)) == 3
    # the host-side check says it in one line
    for bad, needle in ((rows[:1], "breakpoint"), (rows[::-1], "strictly increasing"),
                        ([rows[0], (90.0, [(0.0, 0.1), (2.4, 0.1)])], "frequency"),
                        ([rows[0], (90.0, [(1.1, 1.5), (2.4, 0.1)])], "damping")):
        with pytest.raises(ValueError, match=needle) as info:
            schedule.check_table(bad)
        assert "\n" not in str(info.value)


def _node_with_table(rows, **extra):
    n = SilNode()
    for name, v in {**extra, **schedule.table_params(rows)}.items():
        assert n.set(name, v) == PAR_OK, name
    return n


def _table_raw(n):
    return {name: n.get(name) for name in schedule.param_names()}


def test_node_refuses_bad_tables_and_keeps_the_previous(rows):
    """A table that is not monotone, has fewer than 2 breakpoints, or holds a frequency or
    damping ratio the shaper refuses: the write is refused (status range) and the node keeps
    the table it had."""
    n = _node_with_table(rows)
    before = _table_raw(n)
    assert n.set("shaper.schedule.elbow.k1", math.radians(30.0)) == PAR_ERANGE     # below k0 = 45 deg
    assert n.set("shaper.schedule.points", 1) == PAR_ERANGE                        # one breakpoint
    assert n.set("shaper.schedule.f1_hz.k0", 0.05) == PAR_ERANGE                   # ZV x ZV longer than 4.095 s
    assert n.set("shaper.schedule.f2_hz.k3", 0.0) == PAR_ERANGE                    # slot 2 unused at one breakpoint
    assert n.set("shaper.type", "ei") == PAR_OK
    assert n.set("shaper.schedule.z2.k1", 0.45) == PAR_ERANGE                      # EI's fit holds to 0.4
    assert n.set("shaper.type", "nimpulse") == PAR_OK
    assert n.set("shaper.impulses", 6) == PAR_ERANGE                               # 36 impulses > 32 per part
    assert _table_raw(n) == before
    assert n.get("shaper.type") == "nimpulse" and n.get("shaper.impulses") == 2
    # an empty table is the fixed shaper again
    assert n.set("shaper.schedule.points", 0) == PAR_OK


def test_node_refuses_a_table_on_one_joint(rows):
    n = SilNode()
    assert n.set("node.joints", 1) == PAR_OK
    for name, v in list(schedule.table_params(rows).items())[:-1]:
        assert n.set(name, v) == PAR_OK
    assert n.set("shaper.schedule.points", 4) == PAR_ERANGE        # the elbow is joint 1


@pytest.fixture(scope="module")
def hysched():
    """python -m flexarm.experiments hysched: the papers' moves, fixed and scheduled"""
    from flexarm.experiments import papers
    return papers.run_experiment("hysched")


def test_hy52_scheduled_shaping_leaves_a_third_of_the_fixed_shapers_vibration(hysched):
    """Section 5.2's 45/90 deg move ends fully extended, where the forearm mode is 11 % above
    the paper's 2.33 Hz: shaped only, the scheduled shaper leaves at most a third of the fixed
    shaper's residual vibration (endpoint angle, peak to peak over the last second)."""
    fixed = hysched["hy52_shaped_fixed"][1]
    sched = hysched["hy52_shaped_scheduled"][1]
    assert sched["residual_pp_deg"] <= fixed["residual_pp_deg"] / 3
    assert fixed["residual_pp_deg"] > 0.5           # the fixed shaper's vibration is real


def test_hy52_composite_settles_no_later(hysched):
    fixed = hysched["hy52_composite_fixed"][1]
    sched = hysched["hy52_composite_scheduled"][1]
    assert sched["settling_time_s"] is not None and fixed["settling_time_s"] is not None
    assert sched["settling_time_s"] <= fixed["settling_time_s"]
    assert abs(sched["final_error_deg"]) < 1.0


def test_hy42_small_moves_scheduled_no_worse(hysched):
    """Section 4.2's small moves near the extended arm: the scheduled shaper leaves less
    residual vibration than the paper's coupled 1.2 / 2.5 Hz shaper, shaped only and composite."""
    for ctrl in ("coupled", "composite"):
        fixed = hysched[f"hy42_{ctrl}_fixed"][1]
        sched = hysched[f"hy42_{ctrl}_scheduled"][1]
        assert sched["residual_pp_deg"] < fixed["residual_pp_deg"]
        assert sched["settling_time_s"] <= fixed["settling_time_s"]


def test_scheduled_move_starts_after_its_design_both_joints_together(hysched):
    """The first part is designed across ticks (CTL_SCHED_STEPS per tick) before the move
    starts; both joints' moves start in the same tick and end exactly at their targets."""
    tr = hysched["hy52_shaped_scheduled"][0]
    trf = hysched["hy52_shaped_fixed"][0]
    starts = []
    for j in (1, 2):
        r = tr[f"theta{j}_ref"]
        starts.append(int(np.argmax(np.abs(r - r[0]) > 1e-9)))
        rf = trf[f"theta{j}_ref"]
        fixed_start = int(np.argmax(np.abs(rf - rf[0]) > 1e-9))
        assert 0 < starts[-1] - fixed_start < 60
        assert r[-1] == pytest.approx(rf[-1], abs=1e-9)
    assert starts[0] == starts[1]


def test_node_scheduled_move_details(rows):
    """On the node: moving while the design runs, the shaped reference ends exactly at the
    target, a stop during the design cancels the move, a move asked for while the reference
    still moves starts at once."""
    import sim_plant
    sc = scenario.make_scenario("two_link", "shaped", "45,90", 3.0, {"ctl.shaper_schedule": "auto"})
    n = SilNode()
    for name, v in sc.node_params.items():
        if not name.startswith("ctl.mode."):
            assert n.set(name, v) == PAR_OK, name
    plant = sim_plant.make_plant("two_link", **sc.plant_config)
    valid = 3

    def step(k):
        r = plant.sample()
        dac, _ = n.step(k, list(r.encoder) + [0], list(r.accel) + [0], valid)
        plant.advance(dac[:2])

    step(0)
    for j in (0, 1):
        assert n.set_mode(j, "shaped") == PAR_OK
    step(1)
    target = sc.moves[0].target_rad
    assert n.move(0, target, 500) == PAR_OK
    moving_before_start = []
    for k in range(2, 12):
        step(k)
        moving_before_start.append(n.moving)
    assert all(moving_before_start)
    assert n.signal(8) / 2**27 == pytest.approx(sc.moves[0].start_rad, abs=1e-7)   # not started yet
    for k in range(12, 2000):
        step(k)
    assert n.signal(8) == round(target * 2**27)                  # reference at the target
    assert n.signal(9) == round(target * 2**27)                  # shaped reference exactly there too
    assert not n.moving
    # a stop while the design runs: the move never starts
    assert n.move(0, target + 0.2, 500) == PAR_OK
    step(2000)
    assert n.stop(1) == PAR_OK
    for k in range(2001, 2100):
        step(k)
    assert n.signal(8) == round(target * 2**27) and not n.moving


def test_scheduled_shaped_reference_equals_twin(rows):
    """The C controller's shaped reference under the schedule against its double twin: the
    move cut in `parts` parts, part p shaped by the shaper of the elbow angle at its middle
    (modes interpolated by flexarm.twins.signal.schedule_modes), each segment of the
    reference convolved with its own sequence (switched_reference)."""
    from flexarm.binding.ctl import Controller
    from flexarm.design.ctl_config import CtlConfig, JointConfig
    parts, dur = 3, 500
    bp0 = rows[0][1]
    jc = JointConfig(amp="velocity", out_limit=12.0, kp=3.0, kff_v=1.0, vel_filter_hz=50.0,
                     slew={"type": "nimpulse", "n_impulses": 2, "modes": bp0, "mask": 3})
    c = Controller(CtlConfig([jc, jc], schedule={"rows": rows, "parts": parts}))
    start = (0.0, -math.pi / 2)
    dist = (math.radians(45), math.radians(90))
    c.step(0, theta=start)
    for j in (0, 1):
        c.set_mode(j, "shaped", 0)
    ref_, sref = [], []
    for k in range(1, 2600):
        if k == 5:
            for j in (0, 1):
                c.move(j, start[j] + dist[j], dur, "pulse", k)
        out = c.step(k, theta=start)
        ref_.append([o["theta_ref"] for o in out])
        sref.append([o["theta_sref"] for o in out])
    ref_, sref = np.array(ref_), np.array(sref)
    first = int(np.argmax(np.abs(ref_[:, 0] - ref_[0, 0]) > 0))
    t0 = first   # row i is tick i + 1: the first changed reference is at tick t0 + 1
    assert 5 < t0 < 5 + 60      # designed across ticks, then started
    assert np.argmax(np.abs(ref_[:, 1] - ref_[0, 1]) > 0) == first     # both joints together
    elbows, modes = quantised_table(rows)
    seqs = []
    for p in range(parts):
        mid = ((2 * p + 1) * dur + parts) // (2 * parts)
        elbow_theta = round((start[1] + dist[1] * mid / dur) * 2**27) / 2**27
        e = round(ref.elbow_angle(elbow_theta) * 2**27) / 2**27
        ms = [(round(f * 65536) / 65536, round(z * 2**30) / 2**30) for f, z in ref.schedule_modes(elbows, modes, e, 3)]
        d = core.shaper_design(ms, 2, "nimpulse")
        seqs.append((d["ticks"], [a / 2**30 for a in d["amplitudes_q30"]]))
    bounds = [t0] + [t0 + (p * dur + parts // 2) // parts for p in range(1, parts)]
    for j in (0, 1):
        r = np.concatenate([[ref_[0, j]], ref_[:, j]])       # index = tick
        y = ref.switched_reference(seqs[0], [(b + 1, *s) for b, s in zip(bounds, seqs)], r)
        got = np.concatenate([[sref[0, j]], sref[:, j]])
        assert np.max(np.abs(got - y)) * 2**27 <= 3.0
        assert got[-1] == r[-1]
