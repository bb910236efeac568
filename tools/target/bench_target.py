#!/usr/bin/env python3
"""make bench-target: instructions per control tick of each controller on the Cortex-M4
(QEMU mps2-an386, -icount shift=0, SysTick 25 MHz: 1 count = 40 instructions), from the
same recorded replays test-target checks bit for bit. Prints worst case, mean and median,
and the worst case as a share of the 5000-instruction budget and of a 180 MHz tick."""
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "target"))
import recordings  # noqa: E402
from qemu_run import Replay  # noqa: E402

BUDGET = 5000
TICK_CYCLES = 180_000


def main():
    print("bench-target: instructions per 1 ms control tick on the Cortex-M4 "
          "(QEMU icount; resolution 40 instructions)")
    print(f"  {'controller':<24} {'ticks':>6} {'worst':>7} {'mean':>7} {'median':>7} "
          f"{'worst/budget':>13} {'worst/tick@180MHz':>18}")
    failed = False
    with tempfile.TemporaryDirectory() as tmp:
        for name in recordings.CONTROLLERS + recordings.NODES:
            rp = Replay(name, Path(tmp) / name)
            rp.run_target()
            ins = rp.instructions()
            worst = int(ins.max())
            failed |= worst > BUDGET
            print(f"  {name:<24} {len(ins):>6} {worst:>7} {ins.mean():>7.0f} "
                  f"{np.median(ins):>7.0f} {worst / BUDGET:>12.2f}x {100 * worst / TICK_CYCLES:>16.2f} %")
    if failed:
        print(f"bench-target: a controller exceeds {BUDGET} instructions per tick", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
