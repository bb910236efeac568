"""Bus capture during a HIL run: every frame on the channel, in candump -L format, via python-can.

    with BusCapture("vcan0", "run.log") as cap: ...      # cap.frames = frames written

The log is readable by can-utils (canplayer, log2asc), by python-can (can.LogReader) and
decodes with cantools and protocol/flexarm.dbc (decode_log checks that every frame does).
"""
import can

from flexarm_protocol import codec as protocol


class BusCapture:
    def __init__(self, channel, path):
        self.channel = channel
        self.path = str(path)
        self.frames = 0

    def _count(self, _msg):
        self.frames += 1

    def __enter__(self):
        self.bus = can.Bus(interface="socketcan", channel=self.channel)
        self.writer = can.CanutilsLogWriter(self.path, channel=self.channel)
        self.notifier = can.Notifier(self.bus, [self.writer, self._count], timeout=0.1)
        return self

    def __exit__(self, *exc):
        self.notifier.stop()
        self.writer.stop()
        self.bus.shutdown()
        return False


def decode_log(path):
    """[(frame name, decoded signals)] for every frame of a candump -L log; raises on any
    frame the DBC does not declare or cannot decode."""
    db = protocol.database()
    out = []
    for msg in can.LogReader(str(path)):
        message = db.get_message_by_frame_id(msg.arbitration_id)
        out.append((message.name, message.decode(bytes(msg.data), decode_choices=False)))
    return out
