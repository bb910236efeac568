"""The in-process firmware node (flexarm.binding.node) on a CAN transport, in lockstep.

`lockstep_tick` is the tick loop of firmware/port/linux (hal.h), written once: SYNC(k)
out, collect frames until the node has all of tick k or `timeout` s passed,
node_tick_end (COMMAND(k), heartbeat, trace frames), drain what else arrived. Every
frame the node sends (answers to requests too) goes out at once, as on the port.
`SilBusFirmware` runs it on a python-can bus (tests and demos where no SocketCAN exists:
python-can 'virtual'); tools/soak.py runs it on frames passed in memory. The node logic
is the C code.
"""
import time

import can

from flexarm.binding.node import SilNode


def lockstep_tick(node, tick, send, recv, timeout):
    """One lockstep tick k = `tick` of `node` (a SilNode). send(id, data) transmits a
    frame; recv(timeout_s) returns the next received (id, data) within timeout_s, or None.
    With timeout 0 (a transport that never waits) the tick collects what is there."""
    def flush():
        for fid, data in node.sent():
            send(fid, data)

    def deliver(frame):
        node.on_frame(*frame)
        flush()

    node.tick_begin(tick)
    flush()
    end = time.monotonic() + timeout
    while not node.tick_complete():
        frame = recv(max(0.0, end - time.monotonic()))
        if frame is not None:
            deliver(frame)
        elif time.monotonic() >= end:
            break
    node.tick_end()
    flush()
    frame = recv(0)
    while frame is not None:
        deliver(frame)
        frame = recv(0)


class SilBusFirmware:
    """The C node ticking in lockstep on a python-can bus (the Linux port's loop)."""

    def __init__(self, bus, node_id=1, lockstep_timeout=0.2, erase_storage=True):
        self.bus = bus
        self.node = SilNode(node_id=node_id, erase_storage=erase_storage)
        self.lockstep_timeout = lockstep_timeout
        self.tick = 0

    def _send(self, fid, data):
        self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    def _recv(self, timeout):
        """The next standard data frame within timeout s (others are skipped), or None."""
        end = time.monotonic() + timeout
        while True:
            msg = self.bus.recv(timeout=max(0.0, end - time.monotonic()))
            if msg is None:
                return None
            if not (msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame):
                return msg.arbitration_id, bytes(msg.data)

    def run_tick(self):
        lockstep_tick(self.node, self.tick, self._send, self._recv, self.lockstep_timeout)
        self.tick += 1

    def run(self, max_ticks=0, stop=lambda: False):
        while not stop() and (not max_ticks or self.tick < max_ticks):
            self.run_tick()
        return self.tick
