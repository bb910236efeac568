"""Input shaper in the C core versus the double-precision closed forms (ref_signal)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from flexarm.binding import core
from flexarm_protocol.generated import TICK_HZ
from flexarm.twins import signal as ref

FS = TICK_HZ


def quantised(modes):
    """The (f, zeta) the firmware actually sees: f in Q16 Hz, zeta in Q30."""
    return [(round(f * 65536) / 65536, round(z * 2**30) / 2**30) for f, z in modes]


def check_against_reference(modes, n, typ):
    d = core.shaper_design(modes, n, typ, FS)
    times, amps = ref.shaper(quantised(modes), n, typ)
    assert len(d["ticks"]) == len(amps)
    assert sum(d["amplitudes_q30"]) == 2**30
    assert all(a >= 0 for a in d["amplitudes_q30"])
    # amplitudes within 2 LSB of Q30 (1 from rounding + design error), times within 1e-6 tick;
    # impulses at coincident times (identical or nearly identical modes) may come in either
    # order: compare the impulses of each group of (nearly) equal times as a set
    def groups(ts, amps):
        out = []
        for t, a in sorted(zip(ts, amps)):
            if out and abs(t - out[-1][0]) * FS <= 1e-3:
                out[-1][1].append(a)
            else:
                out.append((t, [a]))
        return out
    got, want = groups(d["design_times_s"], d["amplitudes"]), groups(times, amps)
    assert [len(a) for _, a in got] == [len(a) for _, a in want]
    for (tg, ag), (tw, aw) in zip(got, want):
        assert abs(tg - tw) * FS <= 1e-6 * (1 + tw * FS)
        if len(ag) == 1:
            assert abs(ag[0] - aw[0]) <= 2.5 / 2**30
        else:   # which of them came first is the rounding's choice: the group's total
            assert abs(sum(ag) - sum(aw)) <= 2.5 * len(ag) / 2**30
    assert all(b >= a for a, b in zip(d["ticks"], d["ticks"][1:]))
    # rounding to the nearest tick (section 4.3)
    for tick, t in zip(d["ticks"], d["design_times_s"]):
        assert abs(tick - t * FS) <= 0.5 + 1e-9
    assert d["duration_ticks"] == d["ticks"][-1]
    centroid = sum(a * t for a, t in zip(d["amplitudes_q30"], d["ticks"])) / 2**30
    assert abs(d["centroid_ticks"] - centroid) <= 1 / 65536
    return d


EI_TYPES = ("ei", "2hump_ei", "3hump_ei")
TYPE_N = [("nimpulse", 2), ("nimpulse", 3), ("nimpulse", 4), ("nimpulse", 6), ("zv", 0), ("zvd", 0),
          ("mzv", 0), ("ei", 0), ("2hump_ei", 0), ("3hump_ei", 0)]


def v_design_max(typ):
    """residual vibration at the design point: 0 for the zero-vibration types, the 5 %
    tolerance (plus the fits' error, < 0.3 %) for the EI family"""
    return 0.053 if typ in EI_TYPES else 1e-3


@pytest.mark.parametrize("typ,n", TYPE_N)
def test_two_link_design_matches_closed_form(typ, n):
    modes = [(1.07, 0.11), (2.33, 0.065)]   # section 5.2 of Hillsley-Yurkovich
    d = check_against_reference(modes, n, typ)
    for f, z in quantised(modes):
        v = ref.residual_vibration(d["design_times_s"], d["amplitudes"], f, z)
        assert v <= v_design_max(typ)


def test_types_come_from_the_parameter_table():
    """One list of shaper types: the parameter table's shaper.type choices. The C core has a
    definition for each (shaper_type_info), the twin one too, and the node's build checks the
    enum values against the generated choices (node_ctl.c)."""
    from flexarm_protocol import params
    from flexarm.design import ctl_config
    choices = params.lookup("shaper.type").choices
    assert tuple(core.SHAPER_TYPES) == choices == tuple(ctl_config.SHAPER_TYPES)
    assert set(ref.TYPES) == set(choices)
    assert {"zv", "zvd", "mzv", "ei", "2hump_ei", "3hump_ei", "nimpulse"} == set(choices)
    for name in choices:
        n, zlim = core.shaper_type_info(name)
        tn, zmax, closed = ref.TYPES[name]
        assert n == tn
        # the core's first refused Q30 value is just above zmax (closed) or the first >= zmax
        assert zlim == pytest.approx(zmax, abs=2 / 2**30)


def grid(typ):
    """frequencies (Hz) x damping ratios over the type's valid range"""
    _, zmax, closed = ref.TYPES[typ]
    top = zmax if closed else 0.95
    zetas = [0.0, 0.01, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 0.8, 0.95]
    return [(f, z) for f in (0.5, 1.07, 2.33, 5.0, 17.3, 40.0, 120.0, 250.0) for z in zetas if z <= top]


@pytest.mark.parametrize("typ", ["zv", "zvd", "mzv", "ei", "2hump_ei", "3hump_ei", "nimpulse"])
def test_each_type_equals_its_published_definition(typ):
    """The firmware's design equals the published closed form or fit (the double twin in
    flexarm.twins.signal): amplitudes normalised to sum 1 within 1e-6, impulse times before
    rounding to ticks within 1e-5 of the period, over frequencies x damping ratios of the
    type's valid range."""
    checked = 0
    for f, z in grid(typ):
        n = 3 if typ == "nimpulse" else 0
        (fq, zq), = quantised([(f, z)])
        try:
            d = core.shaper_design([(f, z)], n, typ, FS)
        except core.ShaperError as exc:   # only the history limit may refuse these
            assert exc.code == 4 and f < 1.0
            continue
        times, amps = ref.shaper_mode(fq, zq, n, typ)
        assert len(d["amplitudes"]) == len(amps)
        assert sum(amps) == pytest.approx(1.0, abs=1e-12)
        for a, b in zip(d["amplitudes"], amps):
            assert abs(a - b) <= 1e-6
        for t, u in zip(d["design_times_s"], times):
            assert abs(t - u) * fq <= 1e-5
        checked += 1
    assert checked >= 20


def test_ei_is_the_published_damped_ei():
    """40 Hz, zeta 0.1: the damped EI fit gives a first amplitude 0.3549 and the middle
    impulse at 12.68 ms (the undamped closed form with K weighting would give 0.3507 and
    12.56 ms)."""
    d = core.shaper_design([(40.0, 0.1)], 0, "ei")
    assert d["amplitudes"][0] == pytest.approx(0.35488, abs=1e-5)
    assert d["design_times_s"][1] == pytest.approx(0.012681, abs=1e-6)
    assert len(d["amplitudes"]) == 3


@pytest.mark.parametrize("typ", EI_TYPES)
def test_ei_family_insensitivity(typ):
    """What the EI shapers are for: V <= 5 % at the design frequency (within the fits'
    accuracy) and over a wide band around it; the 2- and 3-hump shapers hold it over
    wider bands than EI (Singhose et al.: 5 % insensitivity about 0.4, 0.7, 0.9 of f)."""
    f0, z = 10.0, 0.05
    d = core.shaper_design([(f0, z)], 0, typ)
    v = lambda f: ref.residual_vibration(d["design_times_s"], d["amplitudes"], f, z)  # noqa: E731
    assert v(f0) <= 0.053
    band = {"ei": 0.15, "2hump_ei": 0.25, "3hump_ei": 0.35}[typ]
    for r in np.linspace(1 - band, 1 + band, 41):
        assert v(f0 * r) <= 0.055, (typ, r)


@pytest.mark.parametrize("typ,zeta", [("ei", 0.41), ("2hump_ei", 0.31), ("3hump_ei", 0.21), ("zv", 0.99),
                                      ("zvd", -0.01), ("mzv", 0.995)])
def test_out_of_range_damping_refused(typ, zeta):
    with pytest.raises(core.ShaperError) as info:
        core.shaper_design([(5.0, zeta)], 0, typ)
    assert info.value.code == 1
    with pytest.raises(ValueError, match="outside"):
        ref.shaper_mode(5.0, zeta, None, typ)


def test_zv_zvd_equal_paper_equations():
    f, z = quantised([(2.5, 0.065)])[0]
    d2 = core.shaper_design([(2.5, 0.065)], 2)
    d3 = core.shaper_design([(2.5, 0.065)], 3)
    e = math.exp(-z * math.pi / math.sqrt(1 - z * z))
    assert d2["amplitudes"] == pytest.approx([1 / (1 + e), e / (1 + e)], abs=1e-9)         # eqs. 8-9
    den = 1 + 2 * e + e * e
    assert d3["amplitudes"] == pytest.approx([1 / den, 2 * e / den, e * e / den], abs=1e-9)  # eqs. 18-20
    t1 = math.pi / (2 * math.pi * f * math.sqrt(1 - z * z))                                   # eq. 16
    assert d3["design_times_s"] == pytest.approx([0, t1, 2 * t1], abs=1e-8)                  # eqs. 16-17


def test_eq21_as_printed_would_not_cancel_the_mode():
    """Eq. 21 with exp(+...) gives increasing amplitudes; the designed ones decrease
    (eqs. 8-9, 18-20) and cancel the mode, the printed sign does not."""
    f, z, n = 1.5, 0.1, 4
    d = core.shaper_design([(f, z)], n)
    per = [a / math.comb(n - 1, j) for j, a in enumerate(d["amplitudes"])]
    assert all(a > b for a, b in zip(per, per[1:]))
    fq, zq = quantised([(f, z)])[0]
    assert ref.residual_vibration(d["design_times_s"], d["amplitudes"], fq, zq) < 1e-6
    x = math.exp(zq * math.pi / math.sqrt(1 - zq * zq))
    printed = [math.comb(n - 1, j) * x**j for j in range(n)]
    printed = [p / sum(printed) for p in printed]
    assert ref.residual_vibration(d["design_times_s"], printed, fq, zq) > 1e-2


mode_st = st.tuples(st.floats(min_value=0.5, max_value=40.0), st.floats(min_value=0.0, max_value=0.6))


@given(st.lists(mode_st, min_size=1, max_size=2), st.sampled_from(
    [("nimpulse", 2), ("nimpulse", 3), ("nimpulse", 4), ("nimpulse", 5), ("mzv", 0), ("ei", 0),
     ("zv", 0), ("zvd", 0), ("2hump_ei", 0), ("3hump_ei", 0)]))
@settings(max_examples=120, deadline=None)
def test_property_random_valid_designs(modes, typ_n):
    typ, n = typ_n
    _, zmax, _ = ref.TYPES[typ]
    try:
        d = check_against_reference(modes, n, typ)
    except core.ShaperError as exc:   # only the duration limit or the fits' damping range may refuse
        if exc.code == 1:
            assert max(z for _, z in quantised(modes)) > zmax - 1e-9
            return
        assert exc.code == 4
        times, _ = ref.shaper(quantised(modes), n, typ)
        assert max(times) * FS > 4095 - 0.5
        return
    for f, z in quantised(modes):
        v_design = ref.residual_vibration(d["design_times_s"], d["amplitudes"], f, z)
        assert v_design <= v_design_max(typ)
        # as applied (nearest tick): each impulse moves by <= dt/2, so V grows by <= w_d dt / 2
        v_used = ref.residual_vibration(d["times_s"], d["amplitudes"], f, z)
        wd = 2 * math.pi * f * math.sqrt(1 - z * z)
        assert v_used <= v_design + wd * (0.5 / FS) + 1e-9


@given(st.floats(min_value=0.3, max_value=250.0), st.floats(min_value=0.0, max_value=0.98),
       st.integers(min_value=2, max_value=6))
@settings(max_examples=100, deadline=None)
def test_property_nimpulse_any_damping(f, z, n):
    try:
        d = core.shaper_design([(f, z)], n)
    except core.ShaperError as exc:
        assert exc.code == 4
        return
    assert sum(d["amplitudes_q30"]) == 2**30
    fq, zq = quantised([(f, z)])[0]
    assert ref.residual_vibration(d["design_times_s"], d["amplitudes"], fq, zq) <= 1e-3


@pytest.mark.parametrize("modes,n,typ,code", [
    ([(2.0, -0.01)], 2, "nimpulse", 1), ([(2.0, 0.99)], 2, "nimpulse", 1), ([(2.0, 1.5)], 2, "nimpulse", 1),
    ([(0.0, 0.1)], 2, "nimpulse", 2), ([(-1.0, 0.1)], 2, "nimpulse", 2), ([(250.001, 0.1)], 2, "nimpulse", 2),
    ([(0.1, 0.0)], 2, "nimpulse", 4), ([(0.2, 0.0)], 3, "nimpulse", 4), ([(2.0, 0.1)], 1, "nimpulse", 3),
    ([(2.0, 0.1)], 17, "nimpulse", 3), ([(2.0, 0.5)], 0, "ei", 1),
    ([], 2, "nimpulse", 6), ([(9.0, 0.1)] * 5, 2, "nimpulse", 6)])
def test_refusals(modes, n, typ, code):
    with pytest.raises(core.ShaperError) as info:
        core.shaper_design(modes, n, typ)
    assert info.value.code == code


def test_refusal_leaves_previous_shaper_active():
    s = core.Shaper()
    s.configure([(2.0, 0.05)], 3)
    before = s.sequence()
    with pytest.raises(core.ShaperError):
        s.configure([(2.0, 0.995)], 3)
    with pytest.raises(core.ShaperError):
        s.configure([(0.1, 0.0)], 3)
    assert s.sequence() == before


def test_realtime_matches_reference_convolution():
    modes = [(1.07, 0.11), (2.33, 0.065)]
    s = core.Shaper()
    s.configure(modes, 3)
    d = s.sequence()
    k = np.arange(3000)
    r = np.round(np.clip(k - 100, 0, 1500) * 1e5).astype(np.int64)   # ramp then hold (raw Q27)
    got = np.array(s.run(r))
    want = ref.shaped_reference(d["ticks"], [a / 2**30 for a in d["amplitudes_q30"]], r)
    assert np.max(np.abs(got - want)) <= 1.0
    assert got[-1] == r[-1]
    assert s.duration_ticks == d["ticks"][-1]


def test_install_host_designed_sequence():
    """A sequence designed in double on the host, quantised to sum 2^30, is accepted and
    applied; malformed ones are refused and the active shaper stays."""
    times, amps = ref.shaper([(1.5, 0.05)], 3)
    ticks = [round(t * FS) for t in times]
    q = [round(a * 2**30) for a in amps]
    q[0] += 2**30 - sum(q)
    s = core.Shaper(0)
    s.install(ticks, q)
    assert s.duration_ticks == ticks[-1]
    assert s.centroid_ticks == pytest.approx(sum(a * t for a, t in zip(q, ticks)) / 2**30, abs=1 / 65536)
    out = s.run([1000] * (ticks[-1] + 1))
    assert out[-1] == 1000 and out[0] == round(1000 * q[0] / 2**30)
    for bad_ticks, bad_amps, code in [([0, 10], [2**29, 2**29 + 1], 9), ([5, 10], [2**29, 2**29], 9),
                                      ([0, 10], [2**30 + 1, -1], 9), ([0, 4096], [2**29, 2**29], 4)]:
        with pytest.raises(core.ShaperError) as info:
            s.install(bad_ticks, bad_amps)
        assert info.value.code == code
    assert s.duration_ticks == ticks[-1]


@pytest.mark.parametrize("typ,n,modes", [("nimpulse", 2, [(1.07, 0.11), (2.33, 0.065)]), ("zvd", 0, [(3.1, 0.3)]),
                                         ("mzv", 0, [(0.9, 0.6)]), ("ei", 0, [(1.07, 0.11), (2.6, 0.07)]),
                                         ("2hump_ei", 0, [(5.0, 0.25)]), ("3hump_ei", 0, [(2.0, 0.1), (7.0, 0.2)]),
                                         ("nimpulse", 9, [(4.0, 0.05)])])
@pytest.mark.parametrize("steps", [1, 2, 5])
def test_design_job_equals_design(typ, n, modes, steps):
    """The resumable design (shaper_job_*), run a few steps at a time, gives shaper_design's
    sequence bit for bit, and reports BUSY until it has."""
    want = core.shaper_design(modes, n, typ)
    job = core.ShaperJob(modes, n, typ)
    runs = 0
    while job.run(steps) == "busy":
        runs += 1
        assert runs < 2000
    got = job.sequence()
    assert got["ticks"] == want["ticks"] and got["amplitudes_q30"] == want["amplitudes_q30"]
    assert got["design_times_s"] == want["design_times_s"]
    assert job.steps <= (runs + 1) * steps and job.steps > runs * steps - steps
    assert job.run(3) == "ok"


def test_design_job_refusals():
    job = core.ShaperJob([(5.0, 0.45)], 0, "ei")
    while job.run(1) == "busy":
        pass
    assert job.status == 1 and job.sequence() is None
    job = core.ShaperJob([(0.1, 0.0)], 2, "nimpulse")
    assert job.run(100) == "error" and job.status == 4


def _seq(modes, n=2, typ="nimpulse"):
    d = core.shaper_design(modes, n, typ)
    return d["ticks"], d["amplitudes_q30"]


def test_switch_matches_twin_and_ends_exactly():
    """shaper_switch: each segment of the reference shaped by its own sequence (the twin
    flexarm.twins.signal.switched_reference); continuous output; exact final value; earlier
    sequences retire once past their span."""
    a, b, c = _seq([(1.1, 0.11), (2.4, 0.07)]), _seq([(1.05, 0.1), (2.6, 0.07)]), _seq([(1.0, 0.12)], 3)
    k = np.arange(4000)
    r = np.round(np.clip(k - 200, 0, 500) / 500 * 2e8).astype(np.int64)   # a ramp (Q27 ~ 1.5 rad)
    s = core.Shaper(0)
    s.install(*a)
    switches = [(320, *b), (450, *c)]
    got = []
    for i, x in enumerate(r):
        for bnd, t, amp in switches:
            if i == bnd:
                s.switch(t, amp)
        got.append(s.step(int(x)))
    got = np.array(got)
    want = ref.switched_reference((a[0], [v / 2**30 for v in a[1]]),
                                  [(bnd, t, [v / 2**30 for v in amp]) for bnd, t, amp in switches], r)
    assert np.max(np.abs(got - want)) <= 2.0      # one rounding per active sequence
    assert got[-1] == r[-1]
    assert np.max(np.abs(np.diff(got))) < 2e8 / 500 * 1.01     # no jump at a switch
    assert s.parts == 0 and s.rest_in() == 0


def test_switch_at_rest_folds_and_busy_refuses():
    a = _seq([(2.0, 0.1)])
    s = core.Shaper(1000)
    s.install(*a)
    for _ in range(300):
        s.step(1000)
    s.switch(*_seq([(2.5, 0.1)]))      # at rest: no part kept
    assert s.parts == 0
    out = [s.step(1000 + 10 * i) for i in range(50)]
    assert out[0] == round(1000 + 0 * 10) and out[-1] < 1000 + 10 * 49
    for i in range(4):                  # moving: each switch keeps the previous as a part
        s.switch(*_seq([(2.0 + 0.1 * i, 0.1)]))
        s.step(1500 + i)
    assert s.parts == 4
    with pytest.raises(core.ShaperError) as info:
        s.switch(*_seq([(3.0, 0.1)]))
    assert info.value.code == 10
    for _ in range(2000):
        last = s.step(2000)
    assert last == 2000 and s.parts == 0
    # a previous sequence longer than a part holds is refused while it still shapes
    s.install(*_seq([(1.0, 0.1), (1.5, 0.1), (2.0, 0.1), (2.5, 0.1)], 3))   # 81 impulses
    s.step(2100)
    with pytest.raises(core.ShaperError) as info:
        s.switch(*_seq([(3.0, 0.1)]))
    assert info.value.code == 10
