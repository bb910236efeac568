"""sim_plant.fixedmath: the plant's elementary functions and small linear algebra from IEEE
operations only, and the plant's trajectory the same bits whatever the CPU features that
numpy, OpenBLAS and glibc's libm choose their kernels by.

The CPU cannot be swapped in a test, but what picks the kernels can be: OPENBLAS_CORETYPE
(OpenBLAS's dot/gemm/LAPACK kernels), NPY_DISABLE_CPU_FEATURES (numpy's SIMD dispatch) and
GLIBC_TUNABLES=glibc.cpu.hwcaps (glibc's FMA/AVX2 variants of sin, cos, exp, pow), each in a
fresh process. On this machine each of them changes the bits of numpy/libm results (the
probes, checked), not the plant's."""
import json
import math
import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from sim_plant import fixedmath as fm

ROOT = Path(__file__).resolve().parents[3]


def ulps(value, exact):
    return abs(value - exact) / math.ulp(exact) if exact else abs(value)


def test_the_compiled_twin_is_built_and_gives_the_pythons_bits():
    assert fm.COMPILED, "sim_plant._fixedmath not built: run `make setup` (pip install -e . builds it)"
    rng = random.Random(7)
    args = [0.0, -0.0, 1e-300, 5e-324, math.pi, -math.pi / 64, math.pi / 64, 1e5, -1e5, 1e5 + 1, 3e7, 1e300,
            709.78, 709.7, -745.0, -745.3, 710.0]
    args += [rng.uniform(-10, 10) for _ in range(20000)] + [rng.uniform(-1e5, 1e5) for _ in range(5000)]
    args += [rng.uniform(-800, 800) for _ in range(5000)] + [rng.uniform(-1e-3, 1e-3) for _ in range(2000)]
    for x in args:
        assert fm.sincos(x) == fm._py_sincos(x), x
        assert fm.exp(x) == fm._py_exp(x), x
    for x in (math.inf, -math.inf, math.nan):
        assert all(math.isnan(v) for v in fm.sincos(x)) and all(math.isnan(v) for v in fm._py_sincos(x))
    assert fm.exp(math.inf) == fm._py_exp(math.inf) == math.inf and fm.exp(-math.inf) == 0.0


def test_tables_are_the_correctly_rounded_values():
    """sin/cos(k pi/32) and 2^(j/64) as the module computes them (300-bit fixed point) equal
    the same computed to 1500 bits, rounded once: correctly rounded."""
    from fractions import Fraction
    one = 1 << 1500

    def series(a, signs, terms=170):
        x, acc, p = math.floor(a * one), [0, 0], one
        for n in range(terms):
            which, sign = signs[n % len(signs)]
            if which is not None:
                acc[which] += sign * p
            p = p * x // (one * (n + 1))
        return [float(Fraction(v, one)) for v in acc]
    pi = fm._pi(1500)
    for k in range(64):
        if k % 16:
            c, s = series(pi * k / 32, [(0, 1), (1, 1), (0, -1), (1, -1)])
            assert (fm.SC_SIN[k], fm.SC_COS[k]) == (s, c), k
    assert (fm.SC_SIN[16], fm.SC_COS[16], fm.SC_SIN[32], fm.SC_COS[32]) == (1.0, 0.0, 0.0, -1.0)
    ln2 = Fraction(sum(one // (k << k) for k in range(1, 1500)), one)
    for j in range(64):
        assert fm.EX_TABLE[j] == series(ln2 * j / 64, [(0, 1)])[0], j
    assert float(pi) == math.pi and float(ln2) == math.log(2.0)


def test_accuracy_against_libm():
    rng = random.Random(3)
    worst_s = worst_c = worst_e = worst_h = 0.0
    for _ in range(100000):
        x = rng.uniform(-50.0, 50.0)
        s, c = fm.sincos(x)
        worst_s = max(worst_s, ulps(s, math.sin(x)))
        worst_c = max(worst_c, ulps(c, math.cos(x)))
        y = rng.uniform(-700.0, 700.0)
        worst_e = max(worst_e, ulps(fm.exp(y), math.exp(y)))
        z = rng.uniform(-12.0, 12.0)
        worst_h = max(worst_h, ulps(fm.sinh(z), math.sinh(z)), ulps(fm.cosh(z), math.cosh(z)))
    # libm is within about 0.5 ulp of the exact value: these within 2.5 of it
    assert worst_s <= 2.0 and worst_c <= 2.0 and worst_e <= 1.0 and worst_h <= 4.0, (worst_s, worst_c, worst_e,
                                                                                       worst_h)
    worst_a = 0.0
    for _ in range(50000):
        y, x = rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0)
        worst_a = max(worst_a, ulps(fm.atan2(y, x), math.atan2(y, x)))
    assert worst_a <= 2.0, worst_a
    for y, x in ((0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (1.0, 0.0), (-1.0, -0.0), (0.0, -1.0),
                 (-0.0, -1.0), (1e-300, 1.0), (1.0, 1e-300), (-1.0, -1.0), (math.inf, 1.0), (math.nan, 1.0)):
        e, a = math.atan2(y, x), fm.atan2(y, x)
        assert (math.isnan(e) and math.isnan(a)) or (a == e and math.copysign(1, a) == math.copysign(1, e)), (y, x)
    assert np.array_equal(fm.atan2_array([1.0, -2.0], [0.5, 3.0]), [fm.atan2(1.0, 0.5), fm.atan2(-2.0, 3.0)])
    assert fm.sincos(1e300) == pytest.approx((math.sin(1e300), math.cos(1e300)), abs=1e-15)   # exact reduction
    assert fm.exp(710.0) == math.inf and fm.exp(-746.0) == 0.0 and fm.exp(0.0) == 1.0


def test_dot_matmul_gauss_legendre_and_eigh():
    rng = np.random.default_rng(1)
    a, b = rng.uniform(-1, 1, 96), rng.uniform(-1, 1, 96)
    assert fm.dot(a, b) == math.fsum(float(u) * float(v) for u, v in zip(a, b))
    m, n = rng.uniform(-1, 1, (3, 5)), rng.uniform(-1, 1, (5, 4))
    assert np.allclose(fm.matmul(m, n), m @ n, rtol=0, atol=1e-15)
    assert fm.matmul(m, n[:, 0]).shape == (3,) and fm.matmul(m[0], n).shape == (4,)
    x, w = fm.gauss_legendre(96)
    xn, wn = np.polynomial.legendre.leggauss(96)
    assert np.max(np.abs(x - xn)) < 1e-15 and np.max(np.abs(w - wn)) < 1e-14
    assert np.all(np.diff(x) > 0) and np.array_equal(x, -x[::-1]) and np.array_equal(w, w[::-1])
    for deg in (0, 2, 10, 190):                 # exact for polynomials of degree < 192
        assert abs(fm.dot(w, x ** deg) - 2.0 / (deg + 1)) < 1e-14
    k = rng.uniform(-1, 1, (6, 6))
    k = k @ k.T + 6 * np.eye(6)
    mm = rng.uniform(-1, 1, (6, 6))
    mm = mm @ mm.T + 6 * np.eye(6)
    w2, z = fm.eigh_generalized(k, mm)
    assert np.allclose(w2, scipy.linalg.eigh(k, mm, eigvals_only=True), rtol=1e-13)
    assert np.allclose(z.T @ mm @ z, np.eye(6), atol=1e-13) and np.allclose(k @ z, mm @ z * w2, atol=1e-12)
    with pytest.raises(ValueError, match="positive definite"):
        fm.eigh_generalized(k, -mm)


PROBE = r"""
import hashlib, json, math, struct, sys
import numpy as np
def h(vals):
    m = hashlib.sha256()
    for v in vals:
        m.update(struct.pack("<d", float(v)))
    return m.hexdigest()
rng = np.random.Generator(np.random.PCG64(5))
xs = rng.uniform(-10, 10, 20000)
probes = {"libm": h(math.sin(float(v)) for v in xs) + h(math.exp(float(v)) for v in xs),
          "numpy": h(np.sin(xs)) + h(np.exp(xs)) + h(np.cos(xs)),
          "blas": h((rng.uniform(-1, 1, (8, 96)) @ rng.uniform(-1, 1, (96, 8))).ravel())}
import sim_plant
out = {"probes": probes}
for name, cfg in (("two_link", {}), ("two_link", {"amplifier": "torque", "modes_per_link": 2})):
    arm = sim_plant.make_plant(name, **cfg)
    for k in range(int(sys.argv[1])):
        arm.advance([int(9000 * math.sin(k / 250.0)), int(6000 * math.cos(k / 170.0))])
    out[name + str(sorted(cfg.items()))] = h(v for row in arm.trace.rows for v in row)
print(json.dumps(out))
"""

VARIANTS = {
    "default": {},
    "openblas_prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "numpy_baseline_simd": {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4"},
    "libm_without_fma": {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"},
}


def _probe(extra, ticks=1500):
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES",
                                                           "GLIBC_TUNABLES")}
    env.update(extra)
    r = subprocess.run([sys.executable, "-c", PROBE, str(ticks)], capture_output=True, text=True, env=env,
                       timeout=600, check=False, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_plant_trajectory_is_the_same_bits_whatever_the_cpu_features_pick():
    runs = {name: _probe(extra) for name, extra in VARIANTS.items()}
    base = runs["default"]
    changed = set()
    for name, out in runs.items():
        for key, value in out.items():
            if key != "probes":
                assert value == base[key], (name, key)            # the plant: the same bits
        changed |= {p for p, v in out["probes"].items() if v != base["probes"][p]}
    # the variants did change what they steer (else the test proves nothing on this machine)
    assert changed, "no variant changed libm, numpy or BLAS results on this machine"


def test_sil_trace_is_the_same_bytes_with_other_kernels(tmp_path):
    """`flexarm sim` of the HY 5.2 composite move (1 s) in this process and in a process with
    every variant at once: the trace CSVs are equal byte for byte (the endpoint column too:
    the trace's atan2 is fixedmath's)."""
    import flexarm_cli
    scenario = ["--plant", "two_link", "--controller", "composite", "--move", "45,90", "--duration", "1"]
    here, there = tmp_path / "here.csv", tmp_path / "there.csv"
    r = flexarm_cli.in_process("sim", *scenario, "--trace", here)
    assert r.returncode == 0, r.stderr
    env = dict(os.environ)
    for extra in VARIANTS.values():
        env.update(extra)
    r = subprocess.run([sys.executable, "-m", "flexarm.cli", "sim", *scenario, "--trace", str(there)],
                       capture_output=True, text=True, env=env, timeout=600, check=False, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert here.read_bytes() == there.read_bytes()
