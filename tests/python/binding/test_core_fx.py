"""The C fixed-point primitives (via flexarm.binding.core) against Python's double math."""
import math

import pytest
from hypothesis import given, settings, strategies as st

from flexarm.binding import core


@given(st.floats(min_value=-40.0, max_value=0.69))
@settings(max_examples=300, deadline=None)
def test_exp_q24_to_q30_within_half_lsb(x):
    raw = core.to_q(x, 24)
    got = core.fx_exp_q(raw, 24, 30)
    ref = math.exp(raw / 2**24) * 2**30
    assert abs(got - ref) <= 0.5 + 1e-6


@given(st.integers(min_value=0, max_value=2**31 - 1), st.sampled_from([0, 16, 24, 30]))
@settings(max_examples=300, deadline=None)
def test_sqrt_q_within_half_lsb(x, q):
    got = core.fx_sqrt_q(x, q)
    ref = math.sqrt(x / 2**q) * 2**q
    assert abs(got - min(ref, 2**31 - 1)) <= 0.5 + 1e-6


@given(st.floats(min_value=-15.9, max_value=15.9))
@settings(max_examples=300, deadline=None)
def test_sin_cos_q30(a):
    raw = core.to_q(a, 27)
    ad = raw / 2**27
    assert abs(core.fx_sin_q30(raw) - math.sin(ad) * 2**30) <= 0.5 + 1e-5
    assert abs(core.fx_cos_q30(raw) - math.cos(ad) * 2**30) <= 0.5 + 1e-5


@given(st.integers(-2**31, 2**31 - 1), st.integers(-2**31, 2**31 - 1))
@settings(max_examples=300, deadline=None)
def test_atan2_q27(y, x):
    got = core.fx_atan2_q27(y, x)
    ref = math.atan2(y, x) * 2**27 if (x or y) else 0.0
    assert abs(got - ref) <= 0.5 + 1e-5


@given(st.integers(-2**31, 2**31 - 1), st.integers(-2**31, 2**31 - 1), st.integers(0, 31))
@settings(max_examples=300, deadline=None)
def test_div_q_rounds_and_saturates(num, den, q):
    got = core.fx_div_q(num, den, q)
    if den == 0:
        assert got == (2**31 - 1 if num > 0 else (-2**31 if num < 0 else 0))
        return
    from fractions import Fraction
    exact = Fraction(num * 2**q, den)
    ref = math.floor(abs(exact) + Fraction(1, 2)) * (1 if exact >= 0 else -1)
    assert got == max(-2**31, min(2**31 - 1, ref))


@pytest.mark.parametrize("name,fn,lo,hi", [
    ("exp", math.exp, -30.0, 4.8), ("sin", math.sin, -100.0, 100.0),
    ("cos", math.cos, -100.0, 100.0), ("sqrt", math.sqrt, 0.0, 127.0)])
def test_w56_functions_1e15(name, fn, lo, hi):
    for i in range(200):
        x = lo + (hi - lo) * i / 199
        raw = core.to_w56(x)
        xd = raw / 2**56
        got = core.from_w56(core.fx_w56(name, raw))
        assert abs(got - fn(xd)) <= 1e-15 * max(1.0, abs(fn(xd))), (name, x)
