"""The in-process firmware node (flexarm.binding.node) on a python-can bus, in lockstep.

Runs exactly the tick loop of firmware/port/linux (hal.h): SYNC(k) out, collect sensor
frames until the node has all of tick k or `lockstep_timeout` s passed, node_tick_end
(COMMAND(k), heartbeat, trace frames), drain requests, next tick. Used by tests and
demos where no SocketCAN exists (python-can 'virtual'); the node logic is the C code.
"""
import time

import can

from flexarm.binding.node import SilNode


class SilBusFirmware:
    def __init__(self, bus, node_id=1, lockstep_timeout=0.2, erase_storage=True):
        self.bus = bus
        self.node = SilNode(node_id=node_id, erase_storage=erase_storage)
        self.lockstep_timeout = lockstep_timeout
        self.tick = 0

    def _flush(self):
        for fid, data in self.node.sent():
            self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    def _deliver(self, msg):
        if not (msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame):
            self.node.on_frame(msg.arbitration_id, bytes(msg.data))
            self._flush()  # answers to requests go out at once, as on the port

    def run_tick(self):
        self.node.tick_begin(self.tick)
        self._flush()
        end = time.monotonic() + self.lockstep_timeout
        while not self.node.tick_complete():
            left = end - time.monotonic()
            if left <= 0:
                break
            msg = self.bus.recv(timeout=left)
            if msg is not None:
                self._deliver(msg)
        self.node.tick_end()
        self._flush()
        msg = self.bus.recv(timeout=0)
        while msg is not None:
            self._deliver(msg)
            msg = self.bus.recv(timeout=0)
        self.tick += 1

    def run(self, max_ticks=0, stop=lambda: False):
        while not stop() and (not max_ticks or self.tick < max_ticks):
            self.run_tick()
        return self.tick
