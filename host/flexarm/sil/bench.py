"""`make bench` part bench-sil: SIL lockstep speed (simulated seconds per wall second).

Each scenario runs with the plant's tick interpreted (plant.integrator=python, the old
path: CPython on the plant's one right-hand side) and compiled (numba, the default), in
the same process, alternately; each figure is the median of REPEATS runs (wall-clock
time: a benchmark, tests never assert it), with the CPU-time figure beside it (the same
on a loaded machine). Both integrators give the same bits (tests/python/test_plant_kernels.py).
"""
import statistics
import sys
import time

from flexarm.experiments import scenario
from flexarm import sil

# (plant, controller, move, duration s, --set, target x real time)
CASES = (
    ("two_link", "composite", "45,90", 3.0, {}, 50.0),
    ("one_link", "inversion_cl", "90", 4.0, {"plant.encoder_cpr": "1048576"}, 50.0),
    # four flexible modes: two per link; and the one-link arm with four modes (the inversion
    # law's table holds no fourth mode shape slope this large: PD)
    ("two_link", "composite", "45,90", 3.0, {"plant.modes_per_link": "2"}, 20.0),
    ("one_link", "pd", "90", 4.0, {"plant.modes": "4"}, 20.0),
)
REPEATS = 5
KINDS = ("python", "compiled")


def measure(case):
    """{kind: (median sim s per wall s, median sim s per CPU s)} for one case."""
    plant, ctrl, move, dur, sets, _ = case
    scs = {k: scenario.make_scenario(plant, ctrl, move, dur, dict(sets, **{"plant.integrator": k}))
           for k in KINDS}
    for sc in scs.values():   # warm-up: numba's cache, the mode sets, the node library
        sil.run(sc)
    wall = {k: [] for k in KINDS}
    cpu = {k: [] for k in KINDS}
    for _ in range(REPEATS):
        for k, sc in scs.items():
            t0, c0 = time.perf_counter(), time.process_time()
            sil.run(sc)
            wall[k].append(dur / (time.perf_counter() - t0))
            cpu[k].append(dur / (time.process_time() - c0))
    return {k: (statistics.median(wall[k]), statistics.median(cpu[k])) for k in KINDS}


def main():
    for case in CASES:
        plant, ctrl, move, dur, sets, target = case
        r = measure(case)
        label = f"{plant}/{ctrl}" + "".join(f" {k}={v}" for k, v in sets.items())
        (pw, pc), (cw, cc) = r["python"], r["compiled"]
        verdict = "ok" if cw >= target else "BELOW TARGET"
        print(f"bench-sil: {label}: lockstep {cw:.1f} simulated s per wall s compiled "
              f"(interpreted: {pw:.1f}; {cw / pw:.1f}x), per CPU s {cc:.1f} vs {pc:.1f} "
              f"(median of {REPEATS}; {dur:g} s runs); target {target:g}: {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
