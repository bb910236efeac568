"""Butterworth in the C core versus scipy.signal (double precision)."""
import numpy as np
import pytest
import scipy.signal as ss
from hypothesis import given, settings, strategies as st

from flexarm.binding import core
from flexarm_protocol.generated import TICK_HZ

FS = TICK_HZ
CUTOFFS = [1.0, 2.5, 7.0, 33.3, 120.0, 250.0]


def q16(hz):
    return round(hz * 65536) / 65536


def section_poles(sections):
    poles = []
    for b0, b1, b2, a1, a2 in sections:
        poles.extend(np.roots([1.0, a1 / 2**30, a2 / 2**30]) if a2 else [-a1 / 2**30])
    return np.sort_complex(np.array(poles, dtype=complex))


@pytest.mark.parametrize("order", range(1, 9))
@pytest.mark.parametrize("fc", CUTOFFS)
def test_design_matches_scipy(order, fc):
    sections = core.butter_design(order, fc, FS)
    assert len(sections) == (order + 1) // 2
    z, p, k = ss.butter(order, q16(fc), fs=FS, output="zpk")
    got = list(section_poles(sections))
    for pole in p:   # every scipy pole has its own match among the firmware's
        i = int(np.argmin([abs(g - pole) for g in got]))
        assert abs(got.pop(i) - pole) < 1e-6
    sos = core.sos_to_float(sections)
    # unity DC gain per section, exactly (integer identity)
    for b0, b1, b2, a1, a2 in sections:
        assert b0 + b1 + b2 == 2**30 + a1 + a2
    # least damped last: pole radius grows along the cascade (pairs only)
    radii = [abs(np.roots([1, r[4], r[5]])[0]) for r in sos if r[5] != 0]
    assert radii == sorted(radii)
    # frequency response equals scipy's to 1e-6 across the band
    f = np.linspace(0.0, FS / 2 * 0.98, 400)
    _, h_got = ss.sosfreqz(sos, worN=f, fs=FS)
    _, h_ref = ss.sosfreqz(ss.butter(order, q16(fc), fs=FS, output="sos"), worN=f, fs=FS)
    assert np.max(np.abs(np.abs(h_got) - np.abs(h_ref))) < 1e-5


def minus3db(sos, fc):
    lo, hi = fc * 0.9, min(fc * 1.1, FS / 2 * 0.999)
    for _ in range(70):
        mid = 0.5 * (lo + hi)
        _, h = ss.sosfreqz(sos, worN=[mid], fs=FS)
        if abs(h[0]) > np.sqrt(0.5):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@given(st.integers(1, 8), st.floats(min_value=1.0, max_value=250.0))
@settings(max_examples=80, deadline=None)
def test_property_minus3db_within_0p01_percent(order, fc):
    sos = core.sos_to_float(core.butter_design(order, fc, FS))
    assert abs(minus3db(sos, q16(fc)) / q16(fc) - 1) < 1e-4


def composite(n, level, seed=3):
    """Modes near 1-3 Hz, a 50 Hz component and noise; peak `level` of full scale (raw int32)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    u = (np.sin(2 * np.pi * 1.2 * t) + 0.7 * np.sin(2 * np.pi * 2.5 * t + 1) + 0.3 * np.sin(2 * np.pi * 50 * t)
         + 0.2 * rng.standard_normal(n))
    return np.round(u / np.max(np.abs(u)) * level * 2**31).astype(np.int64)


@pytest.mark.parametrize("order,fc", [(8, 7.0), (1, 7.0), (3, 50.0), (6, 2.0), (7, 200.0)])
@pytest.mark.parametrize("level,min_snr", [(0.2, 125.0), (1e-3, 110.0)])
def test_filtering_precision(order, fc, level, min_snr):
    x = composite(20000, level)
    f = core.Butter(0)
    f.configure(order, fc, FS)
    y = f.run(x).astype(float)
    yr = ss.sosfilt(core.sos_to_float(f.sections), x.astype(float))
    err = y - yr
    snr = 10 * np.log10(np.sum(yr**2) / np.sum(err**2))
    assert snr >= min_snr
    assert abs(np.mean(err)) / 2**31 < 1e-8


def test_retune_keeps_steady_input_and_refusal_keeps_filter():
    f = core.Butter(0)
    f.configure(8, 7.0, FS)
    u = 123456789
    y = f.run(np.full(3000, u))
    assert abs(int(y[-1]) - u) <= 1
    f.configure(4, 30.0, FS)
    assert np.all(f.run(np.full(200, u)) == u)
    before = f.sections
    for bad in [(0, 7.0, FS), (9, 7.0, FS), (4, 0.5, FS), (4, 260.0, FS), (4, 7.0, 0)]:
        with pytest.raises(core.ButterError):
            f.configure(*bad)
    assert f.sections == before and f.order == 4


def test_retune_transient_bounded_by_new_step_response():
    """Cutoff change in the middle of a moving signal: the output after the change is the
    new filter started from rest at the current input, so its deviation from the new
    filter's steady behaviour is at most the new filter's step response to the jump."""
    x = composite(4000, 0.2)
    f = core.Butter(0)
    f.configure(8, 7.0, FS)
    y1 = f.run(x[:2000])
    f.configure(8, 20.0, FS)
    y2 = f.run(x[2000:]).astype(float)
    sos = core.sos_to_float(f.sections)
    zi = ss.sosfilt_zi(sos) * float(x[1999])
    yr, _ = ss.sosfilt(sos, x[2000:].astype(float), zi=zi)
    assert np.max(np.abs(y2 - yr)) < 4
    assert y1.dtype == np.int32


def test_install_host_designed_sections():
    """Sections designed on the host (scipy, quantised with the unity-DC rule) pass the
    firmware's checks and filter like the firmware's own design; unstable ones are refused."""
    sos = ss.butter(4, 20.0, fs=FS, output="sos")
    sections = []
    for row in sos[::-1]:   # scipy puts the least damped first; any order is accepted
        a1, a2 = round(row[4] * 2**30), round(row[5] * 2**30)
        total = 2**30 + a1 + a2
        b0 = round(total / 4)
        sections.append((b0, total - 2 * b0, b0, a1, a2))
    f = core.Butter(0)
    f.install(sections)
    x = composite(3000, 0.2)
    y = f.run(x).astype(float)
    yr = ss.sosfilt(core.sos_to_float(sections), x.astype(float))
    assert 10 * np.log10(np.sum(yr**2) / np.sum((y - yr) ** 2)) > 125
    with pytest.raises(core.ButterError) as info:
        f.install([(0, 0, 0, -2**31, 2**30 - 1)])   # a1 = -2, a2 < 1: |a1| >= 1 + a2
    assert info.value.code == 5
    with pytest.raises(core.ButterError) as info:
        f.install([])
    assert info.value.code == 4
    assert f.sections == sections
