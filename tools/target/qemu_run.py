"""Run the replay harness on the host build and under QEMU (mps2-an386), shared by
tests/target and tools/target/bench_target.py."""
import os
import shlex
import struct
import subprocess
from pathlib import Path

import numpy as np

import recordings

REPO = Path(__file__).resolve().parents[2]
HBUILD = REPO / "build" / "target" / "harness"
REPLAY_ELF = HBUILD / "replay.elf"
REPLAY_HOST = HBUILD / "replay-host"
BOOT_ELF = HBUILD / "boot.elf"
IMAGE_ELF = REPO / "build" / "target" / "flexarm.elf"
INSNS_PER_COUNT = 40      # -icount shift=0: 1 ns/insn; mps2 SysTick at 25 MHz = 40 ns/count
DEFAULT_QEMU = ("qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none "
                "-semihosting-config enable=on,target=native -icount shift=0")


def qemu_cmd(elf):
    return shlex.split(os.environ.get("TGT_QEMU", DEFAULT_QEMU)) + ["-kernel", str(elf)]


def run_qemu(elf, cwd, timeout=120):
    return subprocess.run(qemu_cmd(elf), cwd=cwd, capture_output=True, text=True, timeout=timeout)


class Replay:
    """One scenario replayed on both builds; arrays of outputs and per-tick costs."""

    def __init__(self, name, workdir):
        self.name = name
        self.dir = Path(workdir)
        self.dir.mkdir(parents=True, exist_ok=True)
        scenario, cfg, rows = recordings.SCENARIOS[name]()
        # node scenarios: the DAC codes the host SIL node produced while recording
        self.sil_dac = getattr(recordings._node_run, "last_sil_dac", None) if name in recordings.NODES else None
        self.scenario = scenario
        self.inputs = np.array(rows, dtype=np.int64)
        recordings.write_input(self.dir / "replay.in", scenario, cfg, rows)

    def run_host(self):
        subprocess.run([str(REPLAY_HOST), "replay.in", "expected.out"], cwd=self.dir, check=True,
                       capture_output=True, text=True)
        return recordings.read_output(self.dir / "expected.out")

    def run_target(self):
        r = run_qemu(REPLAY_ELF, self.dir)
        self.console = r.stdout + r.stderr
        if r.returncode != 0 or "replay: done" not in self.console:
            raise RuntimeError(f"QEMU replay of {self.name} failed (exit {r.returncode}): "
                               f"{self.console.strip()[-400:]}")
        out = recordings.read_output(self.dir / "replay.out")
        data = (self.dir / "replay.cost").read_bytes()
        costs = np.array(struct.unpack(f"<{len(data) // 4}I", data), dtype=np.int64)
        self.prep_costs, self.costs = costs[0::2], costs[1::2]    # (prepare, step) per tick
        return out

    def calibration_counts(self):
        for line in self.console.splitlines():
            if line.startswith("calibration-counts-40000-insns"):
                return int(line.split()[-1])
        raise RuntimeError("no calibration line in the QEMU console")

    def instructions(self):
        """per-tick instruction counts of the step (resolution 40 instructions)"""
        return self.costs * INSNS_PER_COUNT

    def request_instructions(self):
        """per-tick instruction counts of the requests handled before the step"""
        return self.prep_costs * INSNS_PER_COUNT
