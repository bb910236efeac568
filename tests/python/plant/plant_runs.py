"""Scenario-length plant runs for the plant's kernel tests (in-process, or as a child
process with CPU features masked: `python plant_runs.py` prints one JSON object)."""
import hashlib
import json
import math
import sys

from flexarm.experiments import scenario
from flexarm.sil import runner as silrun

# (plant, controller, move, duration s, --set): the runs the tests compare
TWO_LINK = ("two_link", "composite", "45,90", 3.0, {})
ONE_LINK = ("one_link", "inversion_cl", "90", 4.0, {"plant.encoder_cpr": "1048576"})


def run(case, integrator):
    """(plant trace rows, DAC codes per tick) of a SIL run (node engine) of `case`."""
    plant, ctl, move, dur, sets = case
    sc = scenario.make_scenario(plant, ctl, move, dur, dict(sets, **{"plant.integrator": integrator}))
    r = silrun.NodeRun(sc)
    assert r.plant.integrator == integrator, r.plant.integrator
    tr = r.run()
    n = r.plant.joint_count
    codes = [[int(tr.data[f"dac{j + 1}"][k]) for j in range(n)] for k in range(len(tr.data["tick"]))]
    return r.plant.trace.rows, codes


def digest(rows):
    """SHA-256 of the rows' floats, bit for bit."""
    h = hashlib.sha256()
    for row in rows:
        h.update(",".join(float(v).hex() for v in row).encode())
    return h.hexdigest()


def libm_digest():
    """SHA-256 of math.sin/cos/exp over a grid: shows which libm variant this process got."""
    h = hashlib.sha256()
    for i in range(20000):
        x = -20.0 + i * 0.002
        h.update(float(math.sin(x) + math.cos(x) + math.exp(x / 4)).hex().encode())
    return h.hexdigest()


def main():
    import numpy as np  # noqa: F401 - loaded as in a run, for its CPU dispatch report
    from numpy._core._multiarray_umath import __cpu_features__
    out = {"libm": libm_digest(),
           "numpy_features": sorted(k for k, v in __cpu_features__.items() if v)}
    for kind in ("compiled", "python"):
        rows, _ = run(TWO_LINK, kind)
        out[kind] = digest(rows)
        out["ticks"] = len(rows)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
