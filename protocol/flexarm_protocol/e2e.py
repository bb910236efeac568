"""End-to-end protection of cyclic frames (Python twin of firmware/app/e2e.[ch]).

Byte 0 = CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF) over the CAN id (low byte,
high byte) and payload bytes 1..len-1; byte 1 bits 3..0 = counter 0..14.
"""
from enum import IntEnum

COUNTER_MOD = 15


def _crc8_table():
    """CRC of each byte value through the 8 shifts of the bitwise algorithm (poly 0x1D)."""
    table = []
    for crc in range(256):
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return bytes(table)


_CRC8_TABLE = _crc8_table()


def crc8_j1850(data, state=0xFF, final=True):
    """CRC-8 SAE J1850 of data, a byte at a time through the table (a few times faster than
    bit by bit, which matters on the plant node's per-tick path)."""
    crc = state
    table = _CRC8_TABLE
    for b in data:
        crc = table[crc ^ b]
    return crc ^ 0xFF if final else crc


def frame_crc(can_id, data):
    """CRC byte of a frame with this id and payload (len >= 2)."""
    table = _CRC8_TABLE
    crc = table[0xFF ^ (can_id & 0xFF)]
    crc = table[crc ^ ((can_id >> 8) & 0xFF)]
    for b in data[1:]:
        crc = table[crc ^ b]
    return crc ^ 0xFF


def protect(can_id, data, counter):
    """Return payload with the counter (mod 15) and CRC written in."""
    d = bytearray(data)
    d[1] = (d[1] & 0xF0) | (counter % COUNTER_MOD)
    d[0] = frame_crc(can_id, d)
    return bytes(d)


def counter_of(data):
    return data[1] & 0x0F


class E2EClass(IntEnum):
    OK = 0
    REPEATED = 1
    LOST_SOME = 2
    WRONG = 3


class E2EReceiver:
    """Receive classification of one data id (see firmware/app/e2e.h)."""

    def __init__(self, max_delta=2):
        self.max_delta = max_delta
        self.last = None
        self.counts = {c: 0 for c in E2EClass}

    def check(self, can_id, data, expected_len):
        cls = self._classify(can_id, data, expected_len)
        self.counts[cls] += 1
        return cls

    def _classify(self, can_id, data, expected_len):
        if len(data) != expected_len or len(data) < 2:
            return E2EClass.WRONG
        if frame_crc(can_id, data) != data[0]:
            return E2EClass.WRONG
        c = counter_of(data)
        if c >= COUNTER_MOD:
            return E2EClass.WRONG
        if self.last is None:
            self.last = c
            return E2EClass.OK
        delta = (c - self.last) % COUNTER_MOD
        if delta:
            self.last = c
        if delta == 0:
            return E2EClass.REPEATED
        if delta == 1:
            return E2EClass.OK
        if delta <= self.max_delta:
            return E2EClass.LOST_SOME
        return E2EClass.WRONG
