"""`make bench` part bench-sil: SIL lockstep speed (simulated seconds per wall second).

Median of 3 runs of each scenario (wall-clock time, a benchmark: tests never assert it).
"""
import statistics
import sys
import time

from flexarm.experiments import scenario
from flexarm import sil

CASES = (("two_link", "composite", "45,90", 3.0), ("one_link", "inversion_cl", "90", 4.0))
REPEATS = 3


def main():
    for plant, ctrl, move, dur in CASES:
        speeds = []
        for _ in range(REPEATS):
            sc = scenario.make_scenario(plant, ctrl, move, dur, {})
            t0 = time.perf_counter()
            sil.run(sc)
            speeds.append(dur / (time.perf_counter() - t0))
        print(f"bench-sil: {plant}/{ctrl} (engine {sc.engine}) lockstep {statistics.median(speeds):.2f} "
              f"simulated s per wall s "
              f"(median of {REPEATS}; {dur:g} s runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
