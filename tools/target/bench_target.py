#!/usr/bin/env python3
"""make bench-target: instructions per control tick of each controller on the Cortex-M4
(QEMU mps2-an386, -icount shift=0, SysTick 25 MHz: 1 count = 40 instructions), from the
same recorded replays test-target checks bit for bit. Prints worst case, mean and median,
and the worst case as a share of the 5000-instruction budget (which fails the bench), of
the 2500-instruction goal per controller (reported, not enforced) and of a 180 MHz tick."""
import sys
import tempfile
from pathlib import Path

import numpy as np

import recordings  # noqa: E402
from qemu_run import INSNS_PER_COUNT, Replay  # noqa: E402

BUDGET = 5000
GOAL = 2500          # per controller tick: the target the controllers are being brought to
TICK_CYCLES = 180_000


def _row(name, ins):
    worst = int(ins.max())
    return (f"  {name:<28} {len(ins):>6} {worst:>7} {int(np.argmax(ins)):>7} {ins.mean():>7.0f} "
            f"{np.median(ins):>7.0f} {np.percentile(ins, 99):>7.0f} {worst / BUDGET:>7.2f}x "
            f"{worst / GOAL:>6.2f}x {100 * worst / TICK_CYCLES:>7.2f} %")


def main():
    head = (f"  {'scenario':<28} {'ticks':>6} {'worst':>7} {'at tick':>7} {'mean':>7} {'median':>7} "
            f"{'p99':>7} {'/budget':>8} {'/' + str(GOAL):>7} {'/tick':>9}")
    print("bench-target: instructions per 1 ms control tick on the Cortex-M4 (QEMU mps2-an386, "
          "-icount shift=0, resolution 40 instructions); budget 5000 = 2.8 % of 180000 cycles")
    over = []
    with tempfile.TemporaryDirectory() as tmp:
        requests = []

        def run(name):
            rp = Replay(name, Path(tmp) / name)
            rp.run_target()
            req = rp.request_instructions()
            if req.max() > 2 * INSNS_PER_COUNT:
                requests.append((name, int(req.max()), int(np.argmax(req))))
            return rp.instructions()
        print("controllers (ctl_step; the budget applies):")
        print(head)
        above_goal = []
        for name in recordings.CONTROLLERS:
            ins = run(name)
            print(_row(name, ins))
            if ins.max() > BUDGET:
                over.append(f"{name} worst {int(ins.max())} at tick {int(np.argmax(ins))}")
            if ins.max() > GOAL:
                above_goal.append(f"{name} {int(ins.max())}")
        print(f"controllers above the {GOAL}-instruction goal: " + (", ".join(above_goal) or "none"))
        print("components and the whole node (node_step) for comparison:")
        print(head)
        for name in recordings.COMPONENTS + recordings.NODES:
            print(_row(name, run(name)))
        ins = run("core_costs")
        ops = len(recordings.COST_OPS)
        print("core operations (median / worst instructions per call):")
        for i, op in enumerate(recordings.COST_OPS):
            print(f"  {op:<28} {np.median(ins[i::ops]):>7.0f} {int(ins[i::ops].max()):>7}")
        print("requests handled between ticks (moves, modes, parameter writes), worst:")
        for name, worst, tick in requests:
            print(f"  {name:<28} {worst:>7} instructions at tick {tick}")
    if over:
        print(f"bench-target: FAIL: over {BUDGET} instructions per tick: " + "; ".join(over), file=sys.stderr)
        return 1
    print(f"bench-target: ok, every controller within {BUDGET} instructions per tick")
    return 0


if __name__ == "__main__":
    sys.exit(main())
