"""Target tier: the STM32F446 image's static checks and the core replayed under QEMU
(mps2-an386, Cortex-M4, target compiler flags) bit for bit against the host build."""
import shutil
import struct
import subprocess
import sys

import numpy as np
import pytest

import recordings
from qemu_run import (BOOT_ELF, IMAGE_ELF, INSNS_PER_COUNT, REPLAY_ELF, REPO, Replay, run_qemu)

ELFCHECK = [sys.executable, str(REPO / "tools" / "target" / "elfcheck.py")]
TARGET_CC = ["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=soft", "-O2",
             "-nostartfiles", "-nostdlib"]
STACK_LIMIT = 4096       # bytes, tick path
ISRS = ["SysTick_Handler", "CAN1_TX_IRQHandler", "CAN1_RX0_IRQHandler"]  # one per priority level


def elfcheck(*args):
    return subprocess.run(ELFCHECK + [str(a) for a in args], capture_output=True, text=True)


@pytest.fixture(scope="module", autouse=True)
def built():
    for f in (IMAGE_ELF, REPLAY_ELF, BOOT_ELF):
        if not f.exists():
            pytest.fail(f"{f} missing: run make target target-harness (make test-target does)")


# ---- QEMU machine ------------------------------------------------------------------
def test_qemu_boots_minimal_vector_table(tmp_path):
    r = run_qemu(BOOT_ELF, tmp_path, timeout=30)
    assert r.returncode == 0, r.stderr
    assert "flexarm-boot: vector table ok, semihosting ok" in r.stdout + r.stderr


# ---- static checks on the flash image ---------------------------------------------------
def test_image_vectors_sp_reset_and_bounds():
    r = elfcheck("image", IMAGE_ELF)
    print(r.stdout)
    assert r.returncode == 0, r.stderr
    assert "ok: vector table at 0x08000000" in r.stdout


def _patched(tmp_path, offset_in_vectors, value):
    """copy of the image with one vector-table word replaced"""
    elf = (tmp_path / "broken.elf")
    shutil.copy(IMAGE_ELF, elf)
    import elfcheck as ec
    img = ec.Elf(str(elf))
    vt = img.section(".isr_vector")
    data = bytearray(elf.read_bytes())
    struct.pack_into("<I", data, vt["offset"] + offset_in_vectors, value)
    elf.write_bytes(bytes(data))
    return elf


def test_image_check_rejects_reset_without_thumb_bit(tmp_path):
    import elfcheck as ec
    reset = ec.Elf(str(IMAGE_ELF)).symbols["Reset_Handler"][0]
    r = elfcheck("image", _patched(tmp_path, 4, reset & ~1))
    assert r.returncode == 1 and "Thumb bit" in r.stderr


def test_image_check_rejects_sp_outside_sram(tmp_path):
    r = elfcheck("image", _patched(tmp_path, 0, 0x20040000))
    assert r.returncode == 1 and "initial SP" in r.stderr


def test_no_soft_float_helper_in_image():
    r = elfcheck("float", IMAGE_ELF)
    assert r.returncode == 0, r.stderr


def test_float_check_catches_float_code(tmp_path):
    src = tmp_path / "f.c"
    src.write_text("volatile float a = 1.5f, b = 2.0f; volatile int i = 3;\n"
                   "void _start(void) { a = a * b + (float)i; for (;;) {} }\n")
    elf = tmp_path / "f.elf"
    subprocess.run(TARGET_CC + [str(src), "-o", str(elf), "-lgcc"], check=True)
    r = elfcheck("float", elf)
    assert r.returncode == 1
    assert "__aeabi_fmul" in r.stderr and "__aeabi_i2f" in r.stderr


def test_tick_path_stack_within_4k():
    r = elfcheck("stack", IMAGE_ELF, "--root", "main", *sum((["--isr", i] for i in ISRS), []),
                 "--su-dir", REPO / "build" / "target" / "obj", "--limit", STACK_LIMIT)
    print(r.stdout)
    assert r.returncode == 0, r.stderr
    assert "worst-case stack" in r.stdout


def test_worst_stack_fits_the_reserved_stack():
    """Whatever the 4 KB budget says, the worst case (thread mode, every call path, plus
    nested interrupts) must fit the stack the linker script reserves."""
    import json
    r = elfcheck("stack", IMAGE_ELF, "--root", "main", *sum((["--isr", i] for i in ISRS), []),
                 "--su-dir", REPO / "build" / "target" / "obj", "--limit", 1 << 20, "--json")
    assert r.returncode == 0, r.stderr
    worst = json.loads(r.stdout)["worst_bytes"]
    import elfcheck as ec
    reserve = ec.Elf(str(IMAGE_ELF)).section(".stack_reserve")["size"]
    print(f"worst-case stack {worst} bytes, reserved {reserve}")
    assert worst < reserve


# per-tick functions of the core and the node (the harness's request replay is not firmware)
@pytest.mark.parametrize("step", ["scen_signal_step", "scen_inversion_cl_step", "scen_inversion_ol_step",
                                  "node_step", "ctl_step"])
def test_controller_step_stack_within_4k(step):
    r = elfcheck("stack", REPLAY_ELF, "--root", step, "--su-dir",
                 REPO / "build" / "target" / "harness" / "obj", "--limit", STACK_LIMIT)
    print(r.stdout)
    assert r.returncode == 0, r.stderr


def test_stack_check_catches_deep_frame(tmp_path):
    src = tmp_path / "s.c"
    src.write_text("void sink(volatile char *p);\n"
                   "void leaf(void) { volatile char big[5000]; sink(big); }\n"
                   "void sink(volatile char *p) { p[0] = 1; }\n"
                   "void _start(void) { leaf(); for (;;) {} }\n")
    elf = tmp_path / "s.elf"
    subprocess.run(TARGET_CC + ["-fstack-usage", "-c", str(src), "-o", str(tmp_path / "s.o")],
                   check=True, cwd=tmp_path)
    subprocess.run(TARGET_CC + [str(tmp_path / "s.o"), "-o", str(elf)], check=True)
    r = elfcheck("stack", elf, "--root", "_start", "--su-dir", tmp_path, "--limit", STACK_LIMIT)
    assert r.returncode == 1 and "> 4096" in r.stderr


# ---- replay: target outputs bit-identical to the host build --------------------------------
@pytest.fixture(scope="module")
def replays(tmp_path_factory):
    done = {}
    for name in recordings.SCENARIOS:
        rp = Replay(name, tmp_path_factory.mktemp(name))
        rp.expected = rp.run_host()
        rp.actual = rp.run_target()
        done[name] = rp
    return done


@pytest.mark.parametrize("name", list(recordings.SCENARIOS))
def test_replay_bit_identical_to_host(replays, name):
    rp = replays[name]
    _, ticks_e, n_e, exp = rp.expected
    _, ticks_a, n_a, act = rp.actual
    assert (ticks_a, n_a) == (ticks_e, n_e) and ticks_e == len(rp.inputs)
    diff = np.argwhere(exp != act)
    if len(diff):
        k, w = diff[0]
        pytest.fail(f"{name}: {len(diff)} output words differ; first at tick {k} word {w}: "
                    f"host {exp[k, w]} target {act[k, w]}")
    assert (rp.dir / "expected.out").read_bytes() == (rp.dir / "replay.out").read_bytes()


def test_replays_exercise_the_core(replays):
    """The comparison means something only if the outputs move."""
    sig = replays["two_link_signal"].expected[3]
    acc_in = replays["two_link_signal"].inputs
    assert np.ptp(sig[:, 3]) > (1 << 26) and np.any(sig[:, 3] != sig[:, 0])  # shaped move > 0.5 rad
    assert np.ptp(acc_in[:, 0]) > (1 << 22)                                # recorded accel > 0.25 m/s^2
    assert np.any(sig[:, 5] != acc_in[:, 0]) and np.ptp(sig[:, 5]) > 0     # filtered
    inv = replays["one_link_inversion_cl"].expected[3]
    assert np.count_nonzero(inv[:, 0]) > 0.9 * len(inv[:1900])            # torque active in the move
    assert np.ptp(inv[:, 0]) > (1 << 20)                                   # > 1 N m of swing
    ol = replays["one_link_inversion_ol"].expected[3]
    assert np.ptp(ol[:, 0]) > (1 << 20) and np.ptp(ol[:, 3]) > 0            # torque, delta_d move
    comp = replays["two_link_composite"].expected[3]
    flags = comp[:, 1] & 0xFF
    assert np.any(flags & 0x10) and np.any(flags & 0x08)                  # shaped phase, then feedback
    assert np.ptp(comp[:, 3]) > (1 << 26) and np.ptp(comp[:, 5]) > (1 << 22)  # shaped move, acc filtered
    inv_ctl = replays["one_link_inversion"].expected[3]
    assert (inv_ctl[:, 1] >> 8 & 0xFF).max() == 9 and np.ptp(inv_ctl[:, 0]) > (1 << 20)  # INV_CL torque
    fx = replays["fx"].expected[3]
    assert len(np.unique(fx[:, 4])) > 1000                                  # sin of random angles
    cf = replays["nbs_coarse_fine"].expected[3]
    assert set(np.unique(cf[:, 2] & 0xFF)) == {1, 2}                        # coarse, then fine (eq. 70)
    assert np.ptp(cf[:, 0]) > (1 << 24) and np.ptp(cf[:, 3]) > (100 << 20)  # > 1 rad/s, u > 100 rad/s^2


@pytest.mark.parametrize("name", recordings.NODES)
def test_node_replay_equals_the_recording_run(replays, name):
    """The node replayed (host and target) commands exactly what the host SIL node
    commanded in the closed-loop run that recorded its inputs; and the arm moved."""
    rp = replays[name]
    dac = rp.expected[3][:, 0:3]
    assert np.array_equal(dac, np.array(rp.sil_dac)), "replay differs from the recording run"
    assert np.ptp(dac[:, 0]) > 500                                  # commands of > 150 mV swing
    assert np.ptp(rp.inputs[:, 0]) > 500                            # encoder moved > 500 counts
    assert rp.expected[3][:, 4].max() == 0                          # no fault latched


def test_instruction_count_calibration(replays):
    """40000 instructions of a known loop read back as 1000 SysTick counts (1 count = 40)."""
    counts = replays["fx"].calibration_counts()
    assert abs(counts * INSNS_PER_COUNT - 40000) <= INSNS_PER_COUNT, counts


@pytest.mark.parametrize("name", list(recordings.SCENARIOS))
def test_cost_measured_every_tick(replays, name):
    """One cost per tick, every one a positive multiple of 40 instructions (the budget
    itself, <= 5000 per controller tick, is enforced by make bench: bench-target)."""
    ins = replays[name].instructions()
    assert len(ins) == len(replays[name].inputs)
    assert ins.min() > 0 and np.all(ins % INSNS_PER_COUNT == 0)


@pytest.mark.parametrize("name", list(recordings.CONTROLLERS))
def test_controller_ticks_within_the_budget(replays, name):
    """The budget make bench-target reports (bench_target.BUDGET), enforced in this tier: the
    worst controller step of each recorded run on the M4. For the composite and the scheduled
    two-link runs also the tick their moves start in, with the move requests handled in it."""
    from bench_target import BUDGET
    rp = replays[name]
    step = rp.instructions()
    assert int(step.max()) <= BUDGET, f"{name}: {int(step.max())} instructions at tick {int(np.argmax(step))}"
    if name in ("two_link_composite", "two_link_scheduled"):
        k = recordings.COMPOSITE_MOVE_TICK
        req = rp.request_instructions()
        assert req[k] > 0, f"{name}: no request measured at the move's tick {k}"
        assert int(req[k] + step[k]) <= BUDGET, f"{name}: move start tick {k}: {int(req[k])} + {int(step[k])}"


def test_parameter_writes_at_rest_fit_in_half_a_tick(replays):
    """The one-link node's start-up writes (node.joints, amp.type.j1) reconfigure the
    controller in the tick where they arrive. Blocks whose parameters did not change are
    not designed again (no Butterworth, shaper or model design), so requests plus step
    stay under half of a 180 MHz tick (before: 199,480 instructions, 1.1 ms, a late tick)."""
    rp = replays["one_link_node"]
    req, step = rp.request_instructions(), rp.instructions()
    assert len(req) == len(step) and req[0] > 0          # the writes are measured, at tick 0
    assert int((req + step).max()) <= 90_000, int(np.argmax(req + step))

def test_cost_breakdown_separates_operations(replays):
    """core_costs: the same operation costs the same within a few counts every time it
    runs, and the operations differ (so make bench's breakdown is meaningful)."""
    ins = replays["core_costs"].instructions()
    ops = len(recordings.COST_OPS)
    per_op = [ins[i::ops] for i in range(ops)]
    shaper_step, butter_step = per_op[2], per_op[3]
    assert np.ptp(shaper_step) <= 4 * INSNS_PER_COUNT and np.ptp(butter_step) <= 4 * INSNS_PER_COUNT
    # shaper_reset is O(1) (fill value + count of valid samples), not a 4096-sample fill
    assert np.median(per_op[4]) <= np.median(shaper_step) + 2 * INSNS_PER_COUNT
    assert np.median(per_op[0]) > 4 * np.median(per_op[1])              # cycloid (sin/cos) vs pulse


# ---- the flash image itself on QEMU's STM32F405 model (netduinoplus2) ----------------------
def _image_symbol(name):
    import elfcheck as ec
    return ec.Elf(str(IMAGE_ELF)).symbols[name][0]


def test_flash_image_boots_and_ticks_on_stm32f4_model():
    """The real image on netduinoplus2 (STM32F405: same core, flash at 0x08000000, SRAM at
    0x20000000, SysTick; no RCC, bxCAN or IWDG model): reset, bounded clock start-up that
    falls back to HSI, SysTick ticking and the tick loop running in thread mode."""
    import re
    import threading
    import time
    ticks_addr = _image_symbol("systick_ticks")
    state_addr = _image_symbol("hal_stm32_state")
    cmd = ["qemu-system-arm", "-M", "netduinoplus2", "-nographic", "-serial", "none",
           "-monitor", "stdio", "-kernel", str(IMAGE_ELF)]
    p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True)
    chunks = []
    reader = threading.Thread(target=lambda: chunks.extend(iter(lambda: p.stdout.read(1), "")), daemon=True)
    reader.start()

    def monitor(command, pattern):
        """one monitor command; its answer (the output after it that matches pattern)"""
        start = len(chunks)
        p.stdin.write(command + "\n")
        p.stdin.flush()
        deadline = time.monotonic() + 60.0      # a hang guard, not a speed requirement
        while time.monotonic() < deadline and p.poll() is None:
            m = re.search(pattern, "".join(chunks[start:]))
            if m:
                return m
            time.sleep(0.05)
        raise AssertionError(f"no answer to {command!r} from the QEMU monitor: {''.join(chunks)[-500:]}")
    try:
        def word(addr):
            return int(monitor(f"xp /1wx 0x{addr:08x}", rf"{addr:016x}: (0x[0-9a-f]{{8}})").group(1), 16)
        # SysTick fires from systick_init on (PRIMASK is clear at reset), before the bounded
        # bxCAN wait and the watchdog start: wait for both, however slow the host is
        for _ in range(600):
            if word(ticks_addr) > 100 and word(state_addr + 20) != 0:
                break
            time.sleep(0.1)
        # stopped at an arbitrary instant the core may be in the SysTick handler (XPSR says
        # "handler"): sample until it is caught in thread mode, where the tick loop runs
        for _ in range(50):
            regs = monitor("stop\ninfo registers", r"R15=([0-9a-f]{8})\s+XPSR=[0-9a-f]+ \S+ \S+ ([\w-]+)")
            if regs.group(2) == "priv-thread":
                break
            monitor("cont", r"\(qemu\) ")
        script = f"xp /1wx 0x{ticks_addr:08x}\nxp /6wx 0x{state_addr:08x}\nquit\n"
        p.stdin.write(script)
        p.stdin.flush()
        p.wait(timeout=30)
        reader.join(timeout=10)
        out = "".join(chunks)
    finally:
        if p.poll() is None:
            p.kill()
    mem = {}
    for a, ws in re.findall(r"([0-9a-f]{16}): ((?:0x[0-9a-f]{8} ?)+)", out):
        for i, w in enumerate(ws.split()):
            mem[int(a, 16) + 4 * i] = int(w, 16)
    ticks = mem[ticks_addr]
    state = [mem[state_addr + 4 * i] for i in range(6)]
    assert ticks > 100, f"SysTick did not run the tick: {ticks}"
    assert state[0] == 2 and state[1] == 16_000_000       # CLOCK_SOURCE_HSI, 16 MHz: no RCC model
    flags = state[4]
    assert flags & 0xFF == 0                               # can_ok false: no bxCAN model (bounded wait)
    assert (flags >> 8) & 0xFF == 1                        # tick_ok
    assert state[5] == 50                                  # watchdog started, 50 ms nominal
    pc = int(regs.group(1), 16)
    assert 0x08000000 <= pc < 0x08040000 and "priv-thread" in regs.group(0)


# ---- port arithmetic that runs on the host too ----------------------------------------------
def test_bxcan_bit_timing(tmp_path):
    """bxcan_timing_compute (the port's bit-timing search) built for the host."""
    src = tmp_path / "t.c"
    src.write_text('#include <stdio.h>\n#include "bxcan.h"\n'
                   "int main(void) { const unsigned long p[] = {45000000, 16000000, 42000000, 1000000, 36000000};\n"
                   "for (int i = 0; i < 5; i++) { bxcan_timing_t t = {0};\n"
                   "  int ok = bxcan_timing_compute((uint32_t)p[i], 1000000u, &t);\n"
                   '  printf("%d %u %u %u %u %u\\n", ok, t.brp, t.tseg1, t.tseg2, t.sjw, t.sample_permille); }\n'
                   "return 0; }\n")
    exe = tmp_path / "t"
    port = REPO / "firmware" / "port" / "stm32f446"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", f"-I{port}", str(src),
                    str(port / "bxcan_timing.c"), "-o", str(exe)], check=True)
    rows = [list(map(int, line.split())) for line in
            subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.splitlines()]
    for ok, brp, ts1, ts2, sjw, sp in rows:
        if ok:   # whatever was chosen: 1 Mbit/s exactly, legal segments, sample point near 87.5 %
            assert 1 <= ts1 <= 16 and 1 <= ts2 <= 8 and 1 <= sjw <= min(4, ts2)
            assert 800 <= sp <= 900
    assert rows[0] == [1, 3, 12, 2, 2, 866]     # 45 MHz APB1 (180 MHz HCLK / 4): 15 tq
    assert rows[1] == [1, 1, 13, 2, 2, 875]     # 16 MHz HSI fallback: 16 tq, 87.5 %
    assert rows[2][0] == 1 and 42_000_000 // (rows[2][1] * (1 + rows[2][2] + rows[2][3])) == 1_000_000
    assert rows[3][0] == 0                      # 1 MHz clock: fewer than 8 tq per bit, refused
    assert rows[4][0] == 1 and rows[4][1] * (1 + rows[4][2] + rows[4][3]) == 36


# ---- parameter records: a reset during a save never loses both ------------------------------
def _build_powerloss(tmp_path, *defines):
    exe = tmp_path / "powerloss"
    inc = [f"-I{REPO / d}" for d in ("firmware/hal", "firmware/app", "protocol/gen/c", "firmware/core")]
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", *defines, *inc,
                    str(REPO / "tests/target/host/pstore_powerloss.c"), str(REPO / "firmware/app/pstore.c"),
                    str(REPO / "firmware/app/crc.c"), str(REPO / "protocol/gen/c/prm_table.c"),
                    "-o", str(exe)], check=True)
    return subprocess.run([str(exe)], capture_output=True, text=True)


def test_reset_during_save_keeps_a_record(tmp_path):
    r = _build_powerloss(tmp_path)
    print(r.stdout)
    assert r.returncode == 0, r.stdout
    assert int(r.stdout.split()[1]) > 1000          # every erase step and every byte, 4 histories


def test_powerloss_test_catches_a_single_record_store(tmp_path):
    """The same injection on storage with one record for both must find the loss."""
    r = _build_powerloss(tmp_path, "-DPL_ONE_SLOT")
    assert r.returncode == 1 and "no valid record" in r.stdout, r.stdout


# ---- CAN error state: ESR register -> bxcan_status_t -> hal.h hal_can_status_t -------------
def test_bxcan_esr_decoding_to_hal_status(tmp_path):
    """bxcan_esr_decode + hal_stm32_can_convert built for the host, against the ESR layout of
    RM0390 (EWGF bit 0, EPVF bit 1, BOFF bit 2, LEC bits 6:4, TEC 23:16, REC 31:24)."""
    exe = tmp_path / "esr"
    port = REPO / "firmware" / "port" / "stm32f446"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-Werror",
                    f"-I{port}", f"-I{REPO / 'firmware/hal'}",
                    str(REPO / "tests/target/host/can_status_decode.c"), str(port / "bxcan_status.c"),
                    "-o", str(exe)], check=True)

    def esr(tec=0, rec=0, ewg=0, epv=0, boff=0, lec=0, junk=0):
        return (rec << 24) | (tec << 16) | (lec << 4) | (boff << 2) | (epv << 1) | ewg | junk

    cases = [esr(),
             esr(tec=96, rec=1, ewg=1, lec=3),                   # ack errors, warning
             esr(tec=136, rec=0, ewg=1, epv=1, lec=5),           # error passive
             esr(tec=248, rec=127, ewg=1, epv=1, boff=1, lec=4),  # bus off
             esr(tec=0, rec=255, lec=7),                         # LEC 7 (set by software)
             esr(boff=1),                                        # bus off, counters already 0
             esr(tec=1, rec=2, lec=6, junk=0x8)]                 # reserved bit 3 ignored
    out = subprocess.run([str(exe), *[f"{c:x}" for c in cases]], check=True, capture_output=True,
                         text=True).stdout.splitlines()
    rows = [[list(map(int, half.split())) for half in line.split("|")] for line in out]
    assert len(rows) == len(cases)
    expect_hw = [[0, 0, 0, 0, 0, 0], [96, 1, 1, 0, 0, 3], [136, 0, 1, 1, 0, 5],
                 [248, 127, 1, 1, 1, 4], [0, 255, 0, 0, 0, 7], [0, 0, 0, 0, 1, 0], [1, 2, 0, 0, 0, 6]]
    # hal state: warning 1, passive 2 (also set when bus off), bus off 4; counters from the driver
    expect_hal = [[0, 0, 0, 0], [96, 1, 1, 3], [136, 0, 3, 5], [248, 127, 7, 4], [0, 255, 0, 7],
                  [0, 0, 6, 0], [1, 2, 0, 6]]
    for (hw, hal), ehw, ehal in zip(rows, expect_hw, expect_hal):
        assert hw == ehw
        assert hal == ehal + [3, 2, 7]
