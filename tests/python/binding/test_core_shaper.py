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
    # impulses at coincident times (identical modes) may come in either order
    def key(pair):
        return (round(pair[0] * FS, 3), pair[1])
    got_pairs = sorted(zip(d["design_times_s"], d["amplitudes"]), key=key)
    want_pairs = sorted(zip(times, amps), key=key)
    for (tg, ag), (tw, aw) in zip(got_pairs, want_pairs):
        assert abs(ag - aw) <= 2.5 / 2**30
        assert abs(tg - tw) * FS <= 1e-6 * (1 + tw * FS)
    assert all(b >= a for a, b in zip(d["ticks"], d["ticks"][1:]))
    # rounding to the nearest tick (section 4.3)
    for tick, t in zip(d["ticks"], d["design_times_s"]):
        assert abs(tick - t * FS) <= 0.5 + 1e-9
    assert d["duration_ticks"] == d["ticks"][-1]
    centroid = sum(a * t for a, t in zip(d["amplitudes_q30"], d["ticks"])) / 2**30
    assert abs(d["centroid_ticks"] - centroid) <= 1 / 65536
    return d


@pytest.mark.parametrize("typ,n", [("nimpulse", 2), ("nimpulse", 3), ("nimpulse", 4), ("nimpulse", 6),
                                   ("mzv", 3), ("ei", 3)])
def test_two_link_design_matches_closed_form(typ, n):
    modes = [(1.07, 0.11), (2.33, 0.065)]   # section 5.2 of Hillsley-Yurkovich
    d = check_against_reference(modes, n, typ)
    for f, z in quantised(modes):
        v = ref.residual_vibration(d["design_times_s"], d["amplitudes"], f, z)
        assert v <= (0.05 if typ == "ei" else 1e-3)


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
    [("nimpulse", 2), ("nimpulse", 3), ("nimpulse", 4), ("nimpulse", 5), ("mzv", 3), ("ei", 3)]))
@settings(max_examples=120, deadline=None)
def test_property_random_valid_designs(modes, typ_n):
    typ, n = typ_n
    try:
        d = check_against_reference(modes, n, typ)
    except core.ShaperError as exc:   # only the duration limit may refuse these
        assert exc.code == 4
        times, _ = ref.shaper(quantised(modes), n, typ)
        assert max(times) * FS > 4095 - 0.5
        return
    for f, z in quantised(modes):
        v_design = ref.residual_vibration(d["design_times_s"], d["amplitudes"], f, z)
        assert v_design <= (0.05 if typ == "ei" else 1e-3)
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
    ([(0.1, 0.0)], 2, "nimpulse", 4), ([(0.2, 0.0)], 3, "nimpulse", 4), ([(2.0, 0.1)], 1, "nimpulse", 3), ([(2.0, 0.1)], 4, "mzv", 3),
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
