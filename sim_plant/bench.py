"""`make bench` part for the plant: host CPU time per 1 ms advance() (median over repeats).

Drives each arm as the lockstep node will: one advance() per tick with a varying
command, noise and trace on (the defaults), with the tick compiled (numba, the default
in process) and interpreted (integrator=python, the CAN node's default): the same bits.
Prints one line per case and, last, one JSON object; the two-link target is <= 100
us/step interpreted (reported, not asserted).
"""
import json
import math
import sys
import time

import sim_plant

CASES = (
    ("one_link", {}),
    ("one_link", {"modes": 3}),
    ("two_link", {}),
    ("two_link", {"amplifier": "torque"}),
    ("two_link", {"modes_per_link": 2}),
    ("nbs_link", {}),
)


def measure(name, cfg, ticks=2000, repeats=7):
    p = sim_plant.make_plant(name, **cfg)
    p.advance([0] * p.joint_count)   # compiled: load the kernel before timing
    n = p.joint_count
    cmds = [[int(12000 * math.sin(0.01 * k + j)) for j in range(n)] for k in range(ticks)]
    per_step = []
    for _ in range(repeats):
        p.reset()
        t0 = time.process_time()
        for c in cmds:
            p.advance(c)
        per_step.append((time.process_time() - t0) / ticks * 1e6)
    per_step.sort()
    return per_step[len(per_step) // 2], p.substeps


def main():
    out = []
    for name, base in CASES:
        kinds = ("compiled", "python") if "integrator" in sim_plant.parameters(name) else (None,)
        for kind in kinds:
            cfg = dict(base, integrator=kind) if kind else dict(base)
            med, sub = measure(name, cfg)
            label = name + "".join(f" {k}={v}" for k, v in cfg.items())
            out.append({"case": label, "us_per_step": round(med, 1), "substeps": sub,
                        "realtime_factor": round(1000.0 / med, 1)})
            print(f"bench-plant: {label:52s} {med:7.1f} us/step (median of 7 x 2000 ticks, "
                  f"{sub} substeps, {1000.0 / med:6.1f}x real time)")
    two = next(o for o in out if o["case"] == "two_link integrator=python")
    verdict = "ok" if two["us_per_step"] <= 100.0 else "OVER BUDGET"
    print(f"bench-plant: two_link default {two['us_per_step']} us/step vs budget 100 us: {verdict}")
    print(json.dumps({"bench": "plant", "cases": out, "two_link_budget_us": 100.0}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
