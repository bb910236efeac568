"""Reset during save: the node's parameters survive a kill at any point of a save.

What runs: build/host/flexarm-pstore-harness (tests/reset/pstore_harness.c), i.e. the
real app's parameter service (node_param SET + SAVE -> pstore.c, two alternating
records with sequence numbers and CRC-32) on the real Linux port storage backend
(firmware/port/linux/hal_linux.c: the records file rewritten as temp + fsync + rename
+ fsync dir, once for the erase and once for the write of every save). It is NOT the
flexarm-fw binary: that one needs SocketCAN, which this kernel lacks outside the HIL
VM; the harness runs exactly the same storage code (node_init load path included)
without CAN, so it can be killed hundreds of times in a few seconds. The same
two-record scheme (pstore.c) is what the STM32 target uses over its flash HAL, where a
reset can also tear a write; tests/unit/test_app_pstore_torn.c covers torn records.

Each round starts the harness saving generation after generation of an 8-parameter set,
SIGKILLs it after a random delay (mostly mid-save), then boots a fresh harness from the
file: it must come up with exactly the last generation reported saved or the one being
saved when killed -- never a mix, never defaults, never a storage fault.
"""
import random
import signal
import struct
import subprocess
import time
import zlib
from pathlib import Path

import pytest

from flexarm_protocol import params as prm

pytestmark = pytest.mark.slow   # whole-scenario runs: `pytest -m 'not slow'` leaves them out

ROOT = Path(__file__).resolve().parents[3]
HARNESS = ROOT / "build" / "host" / "flexarm-pstore-harness"
ROUNDS = 200
SLOT = 1024            # hal_linux.c LX_RECORD_BYTES: the file is two slots of this size
MAGIC_V2, MAGIC_V1 = 0x32505846, 0x31505846
# the harness's HARNESS_SET (tests/reset/pstore_harness.c h_set) and its generation values
H_SET = ["node.hb_period_ms", "node.deadline_us", "sup.miss_limit", "sup.enc_step_max",
         "ctl.move_ms.j1", "ctl.move_ms.j2", "ctl.move_ms.j3", "trace.upload_per_tick"]


def _h_value(k, g):
    p = prm.lookup(H_SET[k])
    span = p.raw_max - p.raw_min + 1
    v = p.raw_min + (g * 7 + k * 3) % span
    if v == p.raw_default:
        v = v + 1 if v + 1 <= p.raw_max else p.raw_min
    return v


def _record(seq, raw, magic=MAGIC_V2):
    """pstore.h's record from every parameter's raw value (table order): format 2 holds the
    stored (not live) ones, format 1 every one."""
    vals = [v for p, v in zip(prm.PARAMS, raw) if magic == MAGIC_V1 or not p.live]
    body = struct.pack("<IIII", magic, prm.SCHEMA_CRC, seq, len(vals)) + struct.pack(f"<{len(vals)}i", *vals)
    return body + struct.pack("<I", zlib.crc32(body))


def _store_file(path, rec0=b"", rec1=b""):
    path.write_bytes(rec0[:SLOT].ljust(SLOT, b"\xff") + rec1[:SLOT].ljust(SLOT, b"\xff"))


def _check(store):
    out = subprocess.run([str(HARNESS), str(store), "check"], capture_output=True, text=True,
                         timeout=10, check=True).stdout.split()
    return {"gen": int(out[1]), "faults": int(out[3], 16), "saved_valid": int(out[5]), "seq": int(out[7])}


@pytest.fixture(scope="module")
def harness():
    if not HARNESS.exists():
        pytest.fail(f"{HARNESS} not built (make {HARNESS.relative_to(ROOT)})")
    return HARNESS


def test_harness_saves_and_reloads(harness, tmp_path):
    store = tmp_path / "params.bin"
    assert _check(store) == {"gen": 0, "faults": 0, "saved_valid": 0, "seq": 0}
    out = subprocess.run([str(harness), str(store), "save", "3"], capture_output=True, text=True,
                         check=True, timeout=30).stdout.split("\n")
    assert out[:3] == ["saved 1", "saved 2", "saved 3"]
    assert _check(store) == {"gen": 3, "faults": 0, "saved_valid": 1, "seq": 3}


def test_record_layout_is_the_stored_parameters(harness):
    out = subprocess.run([str(harness), "-", "layout"], capture_output=True, text=True, check=True,
                         timeout=10).stdout.split()
    stored = [p for p in prm.PARAMS if not p.live]
    assert out == ["format", "2", "record_bytes", str(20 + 4 * len(stored)), "stored", str(len(stored)),
                   "of", str(len(prm.PARAMS)), "magic", f"0x{MAGIC_V2:08x}"]
    assert 20 + 4 * len(stored) <= SLOT < 20 + 4 * len(prm.PARAMS)   # the whole table would not fit
    assert not [p.name for p in stored if p.name.startswith("diag.")]


def test_a_record_written_by_a_tool_loads(harness, tmp_path):
    """A format-2 record built here from the table (what a host tool writes) boots as the
    generation it holds: the two sides agree on the layout."""
    raw = [p.raw_default for p in prm.PARAMS]
    index = {p.name: i for i, p in enumerate(prm.PARAMS)}
    for k, name in enumerate(H_SET):
        raw[index[name]] = _h_value(k, 5)
    store = tmp_path / "params.bin"
    _store_file(store, rec1=_record(12, raw))
    assert _check(store) == {"gen": 5, "faults": 0, "saved_valid": 1, "seq": 12}


def test_old_format_record_refused_then_replaced(harness, tmp_path):
    """A format-1 record (every parameter, magic FXP1) with a correct CRC: refused, the node
    starts from defaults and says so (param_load, bit 10); the next save replaces it."""
    raw = [p.raw_default for p in prm.PARAMS]
    raw[[p.name for p in prm.PARAMS].index("sup.miss_limit")] = 9
    store = tmp_path / "params.bin"
    _store_file(store, rec0=_record(3, raw, magic=MAGIC_V1))
    param_load = 1 << 10
    assert _check(store) == {"gen": 0, "faults": param_load, "saved_valid": 0, "seq": 0}
    _store_file(store, rec0=bytes(range(256)) * 4)                  # no format at all
    assert _check(store) == {"gen": 0, "faults": param_load, "saved_valid": 0, "seq": 0}
    subprocess.run([str(harness), str(store), "save", "1"], check=True, capture_output=True, timeout=30)
    assert _check(store) == {"gen": 1, "faults": 0, "saved_valid": 1, "seq": 1}


def test_kill_during_save_keeps_old_or_new_set(harness, tmp_path):
    store = tmp_path / "params.bin"
    subprocess.run([str(harness), str(store), "save", "1"], check=True, capture_output=True, timeout=30)
    # one save's duration on this disk, to spread the kill points over several saves
    t0 = time.monotonic()
    subprocess.run([str(harness), str(store), "save", "5"], check=True, capture_output=True, timeout=60)
    save_s = (time.monotonic() - t0) / 5
    rng = random.Random(9)
    gen = _check(store)["gen"]
    outcomes = {"old": 0, "new": 0}
    for rnd in range(ROUNDS):
        p = subprocess.Popen([str(harness), str(store), "save"], stdout=subprocess.PIPE, text=True)
        time.sleep(rng.uniform(0.0, 3.0 * save_s))
        p.send_signal(signal.SIGKILL)
        out, _ = p.communicate(timeout=10)
        done = [int(ln.split()[1]) for ln in out.splitlines() if ln.startswith("saved ")]
        last_done = done[-1] if done else gen
        st = _check(store)
        assert st["gen"] >= 1, f"round {rnd}: booted with defaults or a mix: {st}"
        assert st["gen"] in (last_done, last_done + 1), f"round {rnd}: gen {st['gen']}, saved {last_done}"
        assert st["faults"] == 0 and st["saved_valid"] == 1, f"round {rnd}: {st}"
        outcomes["old" if st["gen"] == last_done else "new"] += 1
        gen = st["gen"]
    # the kills did land on both sides of the commit point: some rounds lost the save
    # in progress (old set), some kept it (new set)
    assert outcomes["old"] > 10 and outcomes["new"] > 10, outcomes
