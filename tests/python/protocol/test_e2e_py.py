"""CRC-8 SAE J1850 vectors and E2E classification on the Python side (twin of e2e.c)."""
import crccheck.crc

from flexarm_protocol import e2e

VECTORS = [
    (bytes([0, 0, 0, 0]), 0x59), (bytes([0xF2, 0x01, 0x83]), 0x37),
    (bytes([0x0F, 0xAA, 0x00, 0x55]), 0x79), (bytes([0x00, 0xFF, 0x55, 0x11]), 0xB8),
    (bytes([0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF]), 0xCB),
    (bytes([0x92, 0x6B, 0x55]), 0x8C), (bytes([0xFF] * 4), 0x74), (b"123456789", 0x4B),
]


def test_crc8_vectors():
    for data, crc in VECTORS:
        assert e2e.crc8_j1850(data) == crc
        assert crccheck.crc.Crc8SaeJ1850.calc(data) == crc  # independent implementation


def test_protect_and_classify():
    rx = e2e.E2EReceiver(max_delta=2)
    frames = [e2e.protect(0x181, bytes(8), c) for c in range(40)]
    assert [e2e.counter_of(f) for f in frames[:16]] == list(range(15)) + [0]
    assert rx.check(0x181, frames[0], 8) == e2e.E2EClass.OK
    assert rx.check(0x181, frames[1], 8) == e2e.E2EClass.OK
    assert rx.check(0x181, frames[1], 8) == e2e.E2EClass.REPEATED
    assert rx.check(0x181, frames[3], 8) == e2e.E2EClass.LOST_SOME
    assert rx.check(0x181, frames[9], 8) == e2e.E2EClass.WRONG
    assert rx.check(0x182, frames[10], 8) == e2e.E2EClass.WRONG  # CRC covers the id
    assert rx.check(0x181, frames[10][:7], 8) == e2e.E2EClass.WRONG
    assert rx.check(0x181, frames[10], 8) == e2e.E2EClass.OK
    for c in range(11, 40):  # wraps 14 -> 0 without complaint
        assert rx.check(0x181, frames[c], 8) == e2e.E2EClass.OK
    assert rx.counts[e2e.E2EClass.WRONG] == 3
