"""A node's frames on a python-can bus, without a python-can Message per frame where the bus
is python-can's SocketCAN bus.

    frames = Frames(bus)            # bus: any python-can Bus
    frames.send(0x181, payload)     # a standard data frame
    frames.recv(0.05)               # (id, payload) | SKIP (extended, remote, error) | None (timeout)

On python-can's socketcan bus (vcan0, can0) the frames are read and written as struct
can_frame on the bus's own socket, which python-can opened, bound and configured (its
kernel filters included). python-can's Message around each frame costs some 10 us of
Python per frame natively and 0.5-1 ms under the HIL VM's emulation (TCG), and a lockstep
tick has four frames at the plant node: as much as the plant's physics (docs/hil.md,
"Where a tick's time goes"). Any other python-can bus (virtual) goes through
bus.recv / bus.send. Errors: can.CanOperationError, as python-can raises them.
"""
import select
import socket
import struct

import can

_CAN_FRAME = struct.Struct("=IB3x8s")      # struct can_frame: id, length, pad, data
_CAN_HEAD = struct.Struct("=IB")
_CAN_EFF_RTR_ERR = 0x80000000 | 0x40000000 | 0x20000000
SKIP = object()           # Frames.recv: a frame that is not a standard data frame


class Frames:
    """Standard data frames on a python-can bus (see the module docstring)."""

    def __init__(self, bus):
        self.bus = bus
        sock = getattr(bus, "socket", None)
        self.sock = sock if isinstance(sock, socket.socket) and sock.family == socket.AF_CAN else None
        if self.sock is not None:
            self._poll = select.poll()
            self._poll.register(self.sock, select.POLLIN)

    def recv(self, timeout):
        if self.sock is None:
            msg = self.bus.recv(timeout=timeout)
            if msg is None:
                return None
            if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
                return SKIP
            return msg.arbitration_id, bytes(msg.data)
        try:
            if not self._poll.poll(None if timeout is None else timeout * 1000.0):
                return None
            frame = self.sock.recv(72)
        except OSError as exc:
            raise can.CanOperationError(f"Failed to receive: {exc.strerror}", exc.errno) from exc
        can_id, length = _CAN_HEAD.unpack_from(frame)
        if can_id & _CAN_EFF_RTR_ERR:
            return SKIP
        return can_id, frame[8:8 + length]

    def send(self, fid, data):
        if self.sock is None:
            self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            return
        try:
            self.sock.send(_CAN_FRAME.pack(fid, len(data), data))
        except OSError as exc:
            raise can.CanOperationError(f"Failed to transmit: {exc.strerror}", exc.errno) from exc
