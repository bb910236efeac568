"""flexarm_protocol.frames on python-can's socketcan bus (vcan): the frames written on the bus's
socket are the ones python-can writes and reads, and what is not a standard data frame is SKIP."""
import can

from flexarm_protocol.frames import SKIP, Frames


def test_frames_on_the_socket_equal_python_can_messages(can_channel):
    with can.Bus(interface="socketcan", channel=can_channel) as a, \
            can.Bus(interface="socketcan", channel=can_channel) as b:
        fa, fb = Frames(a), Frames(b)
        assert fa.sock is a.socket and fb.sock is b.socket
        for fid, data in ((0x080, b"\x5a\x03"), (0x181, bytes(range(8))), (0x7FF, b"")):
            fa.send(fid, data)
            msg = b.recv(5.0)
            assert (msg.arbitration_id, bytes(msg.data), msg.is_extended_id, msg.dlc) == (fid, data, False, len(data))
            a.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            assert fb.recv(5.0) == (fid, data)
        a.send(can.Message(arbitration_id=0x1234567, data=b"\x01", is_extended_id=True))
        a.send(can.Message(arbitration_id=0x123, is_remote_frame=True, is_extended_id=False, dlc=2))
        assert fb.recv(5.0) is SKIP and fb.recv(5.0) is SKIP
        assert fb.recv(0) is None and fb.recv(0.05) is None
