"""The plant's per-tick arithmetic: one source (sim_plant.dynamics) run interpreted or
compiled with the same bits, CPU-independent (sim_plant.detmath, fixed generic target),
and the same trajectories as the equations' matrix form within a stated tolerance."""
import json
import math
import os
import random
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sim_plant
from sim_plant import detmath, kernels
from plant_reference import OneLinkReference, replay
from plant_runs import ONE_LINK, TWO_LINK, digest, run

HERE = Path(__file__).resolve().parent

# Full-run agreement with the matrix form (numpy solve, libm sin/cos): the largest
# difference of any state value over the run, absolute (rad, rad/s, m, m/s). Measured:
# 1.6e-15 (two-link composite, 3 s), i.e. rounding; the bound leaves room for other CPUs'
# BLAS/libm inside the reference.
REFERENCE_TOLERANCE = 1e-12


def _ulps(a, b):
    ia, ib = (struct.unpack("<q", struct.pack("<d", v))[0] for v in (a, b))
    ia = ia if ia >= 0 else -(1 << 63) - ia
    ib = ib if ib >= 0 else -(1 << 63) - ib
    return abs(ia - ib)


def test_detmath_within_an_ulp_of_libm():
    rnd = random.Random(7)
    for f, g, lo, hi in ((detmath.sin, math.sin, -50.0, 50.0), (detmath.cos, math.cos, -50.0, 50.0),
                         (detmath.sin, math.sin, -1e6, 1e6), (detmath.exp, math.exp, -700.0, 700.0),
                         (detmath.sinh, math.sinh, -20.0, 20.0), (detmath.cosh, math.cosh, -20.0, 20.0)):
        worst = max(_ulps(f(x), g(x)) for x in (rnd.uniform(lo, hi) for _ in range(20000)))
        assert worst <= (3 if f in (detmath.sinh, detmath.cosh) else 1), f.__name__
    for k in range(1, 3000):   # near the multiples of pi/2, where the reduction matters
        x = k * math.pi / 2
        for v in (x, math.nextafter(x, 0.0), math.nextafter(x, math.inf)):
            assert _ulps(detmath.sin(v), math.sin(v)) <= 1 and _ulps(detmath.cos(v), math.cos(v)) <= 1
    assert (detmath.sin(0.0), detmath.cos(0.0), detmath.exp(0.0)) == (0.0, 1.0, 1.0)
    assert detmath.exp(-800.0) == 0.0 and detmath.exp(800.0) == math.inf
    assert math.isnan(detmath.sin(2e6)) and math.isnan(detmath.cos(math.nan))


def test_compiled_kernels_fixed_generic_target_without_fma():
    k = kernels.get("compiled")
    assert k.kind == "compiled"
    import numba
    from numba.core import config
    assert (config.CPU_NAME, config.CPU_FEATURES) == ("generic", "")
    f = numba.njit(lambda a, b, c: a * b + c)
    f(1.0, 2.0, 3.0)
    asm = next(iter(f.inspect_asm().values())).lower()
    assert "mulsd" in asm and "addsd" in asm                   # a multiply, then an add
    assert not any(op in asm for op in ("vfmadd", "vfmsub", "vfnmadd", "vfnmsub", "ymm"))
    assert k.tl_tick.targetctx.codegen().magic_tuple()[1:] == ("generic", "")


@pytest.mark.parametrize("case", [TWO_LINK, ONE_LINK], ids=["two_link_composite", "one_link_inversion_cl"])
def test_compiled_and_python_same_bits_over_a_scenario(case):
    compiled, codes_c = run(case, "compiled")
    python, codes_p = run(case, "python")
    assert codes_c == codes_p
    assert len(compiled) == len(python) > 2900
    assert compiled == python            # every float of every row, bit for bit


@pytest.mark.parametrize("name,cfg", [("two_link", {"modes_per_link": 2, "amplifier": "torque"}),
                                      ("one_link", {"modes": 4, "load_scale": 2.0}),
                                      ("two_link", {"elbow_locked": True, "noise": True})])
def test_compiled_and_python_same_bits_more_modes(name, cfg):
    rows = {}
    for kind in ("compiled", "python"):
        p = sim_plant.make_plant(name, integrator=kind, **dict({"noise": False}, **cfg))
        n = p.joint_count
        out = [p.advance([int(20000 * math.sin(0.01 * k + j)) for j in range(n)]).as_dict()
               for k in range(400)]
        rows[kind] = (p.trace.rows, out, p.energy(), p.true_state())
    assert rows["compiled"] == rows["python"]


def test_two_link_scenario_against_the_matrix_form():
    """The composite run's DAC codes replayed through the module doc's matrix form."""
    rows, codes = run(TWO_LINK, "compiled")
    p = sim_plant.make_plant("two_link", **_plant_config(TWO_LINK))
    ref = replay(p, codes)
    nd = p.ndof
    got = np.array([r[1:1 + 2 * nd] for r in rows[1:]])   # theta1 theta2 rates deltas delta rates
    want = np.concatenate([ref[:, :2], ref[:, nd:nd + 2], ref[:, 2:nd], ref[:, nd + 2:]], axis=1)
    assert np.max(np.abs(got - want)) <= REFERENCE_TOLERANCE


def test_one_link_scenario_against_the_papers_form():
    rows, codes = run(ONE_LINK, "compiled")
    p = sim_plant.make_plant("one_link", **_plant_config(ONE_LINK))
    ref = replay(p, codes, OneLinkReference(p))
    m = p._m
    got = np.array([r[1:3 + 2 * m] for r in rows[1:]])     # theta, theta_dot, deltas, delta rates
    want = np.concatenate([ref[:, :1], ref[:, m + 1:m + 2], ref[:, 1:m + 1], ref[:, m + 2:]], axis=1)
    assert np.max(np.abs(got - want)) <= REFERENCE_TOLERANCE


def _plant_config(case):
    from flexarm.experiments import scenario
    sc = scenario.make_scenario(*case[:4], dict(case[4]))
    return dict(sc.plant_config, integrator="compiled")


def _cpu_flags():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def _child(env_extra):
    env = dict(os.environ, **env_extra)
    r = subprocess.run([sys.executable, str(HERE / "plant_runs.py")], cwd=HERE, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_same_trajectory_with_cpu_features_masked():
    """A full 3 s two-link composite run, compiled and interpreted, in a child process as
    this CPU gives it and in one with glibc's FMA/AVX2/AVX variants and numpy's SIMD
    dispatch switched off (what an emulated or older CPU selects): the same bits."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    npy_off = " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f))
    masked_env = {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4,-AVX,-AVX512F",
                  "NPY_DISABLE_CPU_FEATURES": npy_off}
    plain = _child({})
    masked = _child(masked_env)
    assert plain["ticks"] == masked["ticks"] > 2900
    assert plain["compiled"] == plain["python"] == masked["compiled"] == masked["python"]
    if {"fma", "avx2"} <= _cpu_flags():   # the masking took effect: libm itself changed
        assert plain["libm"] != masked["libm"]
    if npy_off:
        assert set(npy_off.split()).isdisjoint(masked["numpy_features"])


def test_full_run_digest_is_stable_in_process():
    rows, _ = run(TWO_LINK, "compiled")
    assert digest(rows) == _child({})["compiled"]
