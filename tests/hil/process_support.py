"""Helpers of the process-fault HIL tests (test_process_faults.py): the flexarm-fw binary
started, SIGKILLed and started again on the HIL bus, and the parameter sets of the
kill-during-save run."""
import os
import signal
import subprocess
import time

import can

from flexarm.client.node import Client
from flexarm.errors import NodeTimeout
from flexarm.hil.node import firmware_missing, firmware_path
from flexarm_protocol import codec as protocol
from flexarm_protocol import params as prm

# The saved set: the eight parameters the reset harness uses (tests/reset/pstore_harness.c),
# none of them changes what this test needs (the bus, the parameter service).
SAVE_SET = ("node.hb_period_ms", "node.deadline_us", "sup.miss_limit", "sup.enc_step_max",
            "ctl.move_ms.j1", "ctl.move_ms.j2", "ctl.move_ms.j3", "trace.upload_per_tick")


def set_values(seq):
    """Raw values of SAVE_SET in the record with sequence number seq >= 1: distinct between
    neighbouring records, never the default, inside the range (the harness's rule)."""
    out = {}
    for k, name in enumerate(SAVE_SET):
        p = prm.lookup(name)
        span = p.raw_max - p.raw_min + 1
        v = p.raw_min + (seq * 7 + k * 3) % span
        if v == p.raw_default:
            v = v + 1 if v + 1 <= p.raw_max else p.raw_min
        out[name] = v
    return out


class FwProcess:
    """build/host/flexarm-fw on `channel` (real-time 1 ms ticks unless lockstep args are
    given), with a storage file; start(), kill() (SIGKILL), output in `log`."""

    def __init__(self, channel, storage, log, args=()):
        missing = firmware_missing()
        if missing:
            raise AssertionError(missing)
        self.argv = [str(firmware_path()), "--can", channel, "--storage", str(storage), *args]
        self.log = log
        self.proc = None

    def start(self):
        with open(self.log, "ab") as log:
            self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                         start_new_session=True)
        return self

    def kill(self):
        """SIGKILL now; returns the exit status (-9 when the signal ended it)."""
        try:
            os.kill(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        return self.proc.wait(timeout=30)

    def stop(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.kill()


def wait_answer(c, fw, timeout=30.0, try_s=1.0):
    """Poll the node with short requests until it answers (a fresh process takes a few
    tens of ms to open its socket and load its storage); returns diag.saves. try_s is in the
    node's time too (the client's answer wait counts SYNC tick indices, and a real-time node
    under TCG skips tens of indices a tick): 1 s, not the 50 ms that never let one answer in."""
    end = time.monotonic() + timeout
    saved_timeout = c.timeout
    c.timeout = try_s
    try:
        while True:
            if fw.proc.poll() is not None:
                raise AssertionError(f"flexarm-fw exited with {fw.proc.returncode}: {open(fw.log).read()[-500:]}")
            try:
                return int(c.get("diag.saves"))
            except NodeTimeout:
                if time.monotonic() > end:
                    raise
    finally:
        c.timeout = saved_timeout


def client(channel, timeout=5.0):
    return Client(channel=channel, interface="socketcan", timeout=timeout)


class ParamBatch:
    """Parameter requests sent back to back and their answers collected afterwards (one
    round trip for a batch instead of one per request: under the VM's TCG a python-can round
    trip costs ~20 ms). A bus of its own on the channel; answers matched by Seq."""

    BATCH = 8       # requests in flight at once (the node answers within its tick)

    def __init__(self, channel, node_id=1):
        self.node_id = node_id
        rsp = protocol.can_id("PARAM_RSP", node_id)
        self.bus = can.Bus(interface="socketcan", channel=channel,
                           can_filters=[{"can_id": rsp, "can_mask": 0x7FF, "extended": False}])
        self.seq = 0

    def close(self):
        self.bus.shutdown()

    def run(self, requests, timeout=5.0):
        """requests: [(op name, parameter name, raw value)] -> [(status, raw value)]."""
        out = []
        for i in range(0, len(requests), self.BATCH):
            out += self._batch(requests[i:i + self.BATCH], timeout)
        return out

    def _batch(self, requests, timeout):
        want = {}
        for op, name, raw in requests:
            self.seq = (self.seq + 1) & 0xFF
            p = prm.lookup(name)
            fid, data = protocol.encode("PARAM_REQ", {"Op": protocol.OP[op], "Seq": self.seq, "ParamId": p.id,
                                                      "Value": p.wire(raw)}, node_id=self.node_id)
            want[self.seq] = (op, p)
            self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        got = {}
        end = time.monotonic() + timeout
        while len(got) < len(want):
            msg = self.bus.recv(timeout=max(0.0, end - time.monotonic()))
            if msg is None:
                raise NodeTimeout(f"{len(want) - len(got)} of {len(want)} parameter answers missing")
            r = protocol.decode("PARAM_RSP", bytes(msg.data))
            if r["Seq"] in want and r["ParamId"] == want[r["Seq"]][1].id:
                got[r["Seq"]] = (r["Status"], r["Value"])
        return [got[s] for s in want]

    def write(self, values):
        """Set every name = raw; AssertionError unless each is taken as given."""
        answers = self.run([("set", n, v) for n, v in values.items()])
        for (name, raw), (status, value) in zip(values.items(), answers):
            assert status == 0 and value == prm.lookup(name).wire(raw), (name, raw, status, value)

    def read(self, names):
        answers = self.run([("get", n, 0) for n in names])
        out = {}
        for name, (status, value) in zip(names, answers):
            assert status == 0, (name, status)
            p = prm.lookup(name)
            out[name] = value & 0xFFFFFFFF if p.raw_min >= 0 else value
        return out
