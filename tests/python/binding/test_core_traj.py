"""Trajectory generators in the C core versus the double formulas (ref_signal.trajectory)."""
import math

import pytest
from hypothesis import given, settings, strategies as st

from flexarm.binding import core
from flexarm_protocol.generated import TICK_HZ
from flexarm.twins import signal as ref


@given(st.sampled_from(["cycloid", "quintic", "pulse"]), st.integers(1, 5000),
       st.floats(min_value=-3.0, max_value=3.0), st.floats(min_value=-3.0, max_value=3.0),
       st.integers(0, 2**32 - 1))
@settings(max_examples=60, deadline=None)
def test_property_profiles(kind, n, p0, dist, k0):
    fs = TICK_HZ
    p0r, dr = core.to_q(p0, 27), core.to_q(dist, 27)
    tr = core.Traj(kind, k0, n, fs, p0r, dr)
    d = dr / 2**27
    for k in sorted({0, 1, n // 3, n // 2, n - 1} - {n}):
        p, v, a = tr.eval(k0 + k)
        rp, rv, ra = ref.trajectory(kind, k / n, d, n / fs)
        assert abs(p - (p0r + rp * 2**27)) <= 1
        assert abs(v - max(-2**31, min(2**31 - 1, rv * 2**24))) <= 1
        if kind != "pulse":
            assert abs(a - max(-2**31, min(2**31 - 1, ra * 2**20))) <= 1
    assert tr.eval(k0 + n)[:2] == (p0r + dr, 0)
    assert tr.eval(k0 - 1) == (p0r, 0, 0)
    assert tr.done(k0 + n) and not tr.done(k0 + n - 1)


def test_de_luca_siciliano_section5_move():
    """0 -> 90 deg, T = 2 s, velocity (90/T)(1 - cos(360 t/T)) deg/s; integrating v gives p."""
    fs, n = TICK_HZ, 2000
    tr = core.Traj("cosine", 0, n, fs, 0, core.to_q(math.pi / 2, 27))
    pts = [tr.eval(k) for k in range(n + 1)]
    assert pts[0] == (0, 0, 0)
    assert pts[-1] == (core.to_q(math.pi / 2, 27), 0, 0)
    peak = max(v for _, v, _ in pts) / 2**24
    assert peak == pytest.approx(math.radians(90.0), abs=1e-6)   # 2D/T = 90 deg/s
    # trapezoidal integral of v equals the position to 1e-6 rad
    pos = 0.0
    for k in range(1, n + 1):
        pos += 0.5 * (pts[k][1] + pts[k - 1][1]) / 2**24 / fs
        assert abs(pos - pts[k][0] / 2**27) < 1e-5


@pytest.mark.parametrize("args,code", [
    (("spline", 0, 10, 1000, 0, 1), 1), (("cycloid", 0, 0, 1000, 0, 1), 2),
    (("cycloid", 0, 10, 0, 0, 1), 3), (("cycloid", 0, 10, 1000, 2**31 - 1, 5), 4)])
def test_refusals(args, code):
    with pytest.raises(core.TrajError) as info:
        core.Traj(*args)
    assert info.value.code == code
