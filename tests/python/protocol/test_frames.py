"""flexarm_protocol.frames on python-can's virtual bus (the socketcan path: tests/hil/test_frames_vcan.py)."""
import can

from flexarm_protocol.frames import SKIP, Frames


def test_virtual_bus_goes_through_python_can_messages():
    a = can.Bus(interface="virtual", channel="frames-test")
    b = can.Bus(interface="virtual", channel="frames-test")
    try:
        fa, fb = Frames(a), Frames(b)
        assert fa.sock is None and fb.sock is None
        fa.send(0x181, b"\x01\x02\x03")
        assert fb.recv(1.0) == (0x181, b"\x01\x02\x03")
        for kw in ({"is_extended_id": True}, {"is_remote_frame": True}, {"is_error_frame": True}):
            a.send(can.Message(arbitration_id=0x123, data=b"", **({"is_extended_id": False} | kw)))
            assert fb.recv(1.0) is SKIP
        assert fb.recv(0) is None and b.recv(0) is None
    finally:
        a.shutdown()
        b.shutdown()
