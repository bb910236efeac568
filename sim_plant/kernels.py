"""The two ways to run sim_plant.dynamics: interpreted (CPython) or compiled (numba).

get(kind) -> Kernels with the functions tl_tick, tl_outputs, tl_mass, tl_accel, ol_tick,
ol_outputs, ol_accel and `vector(values)` (the buffer type they want: list or float64
array). kind: "python", "compiled", or "auto" (compiled when numba can be loaded, else
python; SIM_PLANT_INTEGRATOR=python|compiled in the environment overrides "auto").

Compiled: numba's nopython mode on the unchanged source of sim_plant.dynamics and
sim_plant.detmath, for the generic x86-64 CPU (NUMBA_CPU_NAME=generic, no extra CPU
features: SSE2 only, hence no FMA instruction to contract into) and without fast-math,
so every operation is the IEEE double operation CPython performs, in the same order:
both kinds give the same bits (tests/python/test_plant_kernels.py), on every CPU.
The compiled code is cached on disk by numba (__pycache__ beside the sources).
"""
import os
import sys
import types

from . import detmath, dynamics

KINDS = ("auto", "compiled", "python")
ENV = "SIM_PLANT_INTEGRATOR"
FUNCTIONS = ("tl_tick", "tl_outputs", "tl_mass", "tl_accel", "ol_tick", "ol_outputs", "ol_accel")

_cache = {}


class Kernels:
    """The per-tick functions of one kind; `kind` is "python" or "compiled"."""

    def __init__(self, kind, funcs, vector, reason=""):
        self.kind = kind
        self.reason = reason          # why "auto" fell back to python ("" otherwise)
        self.vector = vector
        for name, fn in funcs.items():
            setattr(self, name, fn)


def _python():
    return Kernels("python", {n: getattr(dynamics, n) for n in FUNCTIONS},
                   lambda values: [float(v) for v in values])


def _numba_module():
    """Import numba set for the generic CPU (before its first import, or refuse)."""
    if "numba" not in sys.modules:
        os.environ["NUMBA_CPU_NAME"] = "generic"
        os.environ["NUMBA_CPU_FEATURES"] = ""
    import numba
    from numba.core import config
    if config.CPU_NAME != "generic" or config.CPU_FEATURES not in ("", None):
        raise RuntimeError("numba was loaded for the host CPU before sim_plant "
                           "(NUMBA_CPU_NAME must be generic)")
    return numba


def _compiled():
    import numpy as np
    numba = _numba_module()
    jit = {}
    # the functions of both modules, rebound to each other's compiled versions
    names = {}
    for mod in (detmath, dynamics):
        for name, obj in vars(mod).items():
            if isinstance(obj, types.FunctionType) and obj.__module__ == mod.__name__:
                names[name] = obj
    glob = {}
    for name, fn in names.items():
        g = dict(fn.__globals__)
        clone = types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
        clone.__qualname__ = fn.__qualname__
        clone.__module__ = fn.__module__
        jit[name] = numba.njit(clone, cache=True, fastmath=False)
        glob[name] = g
    for name, g in glob.items():   # calls resolve to the compiled functions
        for other, disp in jit.items():
            if other in g:
                g[other] = disp

    def vector(values):
        return np.array([float(v) for v in values], dtype=np.float64)
    return Kernels("compiled", {n: jit[n] for n in FUNCTIONS}, vector)


def get(kind="auto"):
    """Kernels of `kind` (see module doc); raises ValueError for an unknown kind and
    RuntimeError when "compiled" was asked for and numba cannot be used."""
    if kind not in KINDS:
        raise ValueError(f"integrator {kind!r}: must be one of {'|'.join(KINDS)}")
    if kind == "auto":
        kind = os.environ.get(ENV, "") or "auto"
        if kind not in KINDS:
            raise ValueError(f"{ENV}={kind!r}: must be one of {'|'.join(KINDS[1:])}")
    if kind in _cache:
        return _cache[kind]
    if kind == "python":
        k = _python()
    elif kind == "compiled":
        k = _compiled()
    else:
        try:
            k = _compiled()
        except Exception as exc:  # noqa: BLE001 - any failure to load means: interpret
            k = _python()
            k.reason = f"numba unavailable ({type(exc).__name__}: {exc})"
    _cache[kind] = k
    return k


def main():
    """Compile the plants' tick functions into numba's
    on-disk cache (make runs it before the test tiers, so no test process and no HIL VM
    compiles them), and say what was done."""
    import time

    import sim_plant
    t0 = time.perf_counter()
    k = get("compiled")
    for name in ("two_link", "one_link"):
        p = sim_plant.make_plant(name, noise=False, integrator="compiled")
        p.advance([0] * p.joint_count)
    print(f"sim_plant.kernels: {k.kind} tick functions ready in {time.perf_counter() - t0:.1f} s "
          f"(numba cache beside sim_plant/dynamics.py)")
    return 0

