"""The vcan environment itself: a real SocketCAN interface, python-can and candump on it."""
import os
import shutil
import subprocess
import time
from pathlib import Path

import can
import pytest

from conftest import ARPHRD_CAN

RECV_TIMEOUT_S = 10.0   # generous: under TCG one frame takes about a millisecond


def sample_frames():
    """Standard and extended IDs, every DLC 0..8, distinct payloads."""
    frames = []
    for i in range(40):
        dlc = i % 9
        extended = i % 3 == 0
        arbitration_id = (0x1ABC0000 + i * 7919) & 0x1FFFFFFF if extended else (0x100 + i * 13) & 0x7FF
        data = bytes((i * 31 + k * 17) & 0xFF for k in range(dlc))
        frames.append(can.Message(arbitration_id=arbitration_id, is_extended_id=extended, data=data))
    return frames


def same_frame(a, b):
    return (a.arbitration_id == b.arbitration_id and a.is_extended_id == b.is_extended_id
            and a.dlc == b.dlc and bytes(a.data) == bytes(b.data))


def test_environment_path_is_declared(hil_path):
    assert hil_path in ("native", "vm")


def test_interface_is_a_live_can_device(can_channel):
    net = Path("/sys/class/net") / can_channel
    assert int((net / "type").read_text()) == ARPHRD_CAN
    flags = int((net / "flags").read_text(), 16)
    assert flags & 0x1, "interface is not up (IFF_UP clear)"
    assert int((net / "mtu").read_text()) in (16, 72)   # classical CAN or CAN FD capable vcan


def test_python_can_frames_round_trip(can_channel):
    frames = sample_frames()
    with can.Bus(interface="socketcan", channel=can_channel) as tx, \
         can.Bus(interface="socketcan", channel=can_channel) as rx:
        for msg in frames:
            tx.send(msg)
        got = []
        deadline = time.monotonic() + RECV_TIMEOUT_S
        while len(got) < len(frames) and time.monotonic() < deadline:
            msg = rx.recv(timeout=0.5)
            if msg is not None:
                got.append(msg)
        assert len(got) == len(frames)
        for sent, received in zip(frames, got):
            assert same_frame(sent, received), (sent, received)
            assert received.channel == can_channel
        # The sender does not hear itself (receive_own_messages defaults to off).
        assert tx.recv(timeout=0.2) is None


def test_kernel_filters_apply(can_channel):
    wanted = 0x321
    with can.Bus(interface="socketcan", channel=can_channel) as tx, \
         can.Bus(interface="socketcan", channel=can_channel,
                 can_filters=[{"can_id": wanted, "can_mask": 0x7FF, "extended": False}]) as rx:
        for arbitration_id in (0x320, wanted, 0x322, wanted):
            tx.send(can.Message(arbitration_id=arbitration_id, is_extended_id=False, data=[arbitration_id & 0xFF]))
        first = rx.recv(timeout=RECV_TIMEOUT_S)
        second = rx.recv(timeout=RECV_TIMEOUT_S)
        assert first is not None and second is not None
        assert {first.arbitration_id, second.arbitration_id} == {wanted}
        assert rx.recv(timeout=0.2) is None


def _wait_for_text(path, text, sender, probe, deadline):
    """Send probe until text shows up in path (candump is listening and flushing)."""
    while time.monotonic() < deadline:
        if probe is not None:
            sender.send(probe)
        time.sleep(0.05)
        if text in path.read_text():
            return True
    return False


def test_candump_log_captures_and_decodes(can_channel, tmp_path):
    candump = shutil.which("candump")
    assert candump, "candump (can-utils) missing: make setup"
    log = tmp_path / "capture.log"
    frames = sample_frames()
    probe = can.Message(arbitration_id=0x7FE, is_extended_id=False, data=b"probe")
    marker = can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"end")
    with can.Bus(interface="socketcan", channel=can_channel) as tx, open(log, "wb") as out:
        # stdbuf: candump writes through stdio; line buffering makes the log live.
        proc = subprocess.Popen(["stdbuf", "-oL", candump, "-L", can_channel], stdout=out)
        try:
            deadline = time.monotonic() + RECV_TIMEOUT_S
            assert _wait_for_text(log, f"{can_channel} 7FE#", tx, probe, deadline), "candump never logged"
            for msg in frames:
                tx.send(msg)
            assert _wait_for_text(log, f"{can_channel} 7FF#", tx, marker, deadline), "end marker not logged"
        finally:
            proc.terminate()
            proc.wait(timeout=10)
    logged = [m for m in can.LogReader(str(log)) if m.arbitration_id not in (0x7FE, 0x7FF)]
    assert len(logged) == len(frames)
    for sent, read in zip(frames, logged):
        assert same_frame(sent, read), (sent, read)
        assert read.channel == can_channel
    stamps = [m.timestamp for m in logged]
    assert stamps == sorted(stamps) and stamps[0] > 0
