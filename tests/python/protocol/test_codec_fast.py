"""The integer packer of flexarm_protocol.codec (the per-tick path) against cantools, over every
DBC message: the same bytes for random raw values in range and at the range ends, the same
decoded values, cantools' own error for what it refuses; and the table CRC against the
bitwise CRC-8 SAE J1850 over random payloads."""
import random

import cantools
import crccheck.crc
import pytest

from flexarm_protocol import codec as protocol, e2e

MESSAGES = [m.name for m in protocol.database().messages]


def raw_range(sig):
    """Raw values cantools' strict encode accepts for this signal (scaling off)."""
    conv = sig.conversion
    bits_lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
    bits_hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
    if sig.minimum is None or sig.maximum is None:
        return bits_lo, bits_hi
    a = (sig.minimum - conv.offset) / conv.scale
    b = (sig.maximum - conv.offset) / conv.scale
    lo, hi = sorted((a, b))
    return max(bits_lo, int(round(lo))), min(bits_hi, int(round(hi)))


def cantools_encode(msg, values):
    full = {s.name: 0 for s in msg.signals}
    full.update(values)
    return bytes(msg.encode(full, scaling=False, strict=True))


@pytest.mark.parametrize("name", MESSAGES)
def test_pack_and_unpack_equal_cantools(name):
    msg = protocol.database().get_message_by_name(name)
    layout = protocol._layout(name)
    assert layout is not None, f"{name}: no integer layout (every signal is little endian and integer)"
    rng = random.Random(name)
    cases = []
    for _ in range(300):
        cases.append({s.name: rng.randint(*raw_range(s)) for s in msg.signals})
    for pick in (0, 1):
        cases.append({s.name: raw_range(s)[pick] for s in msg.signals})
    cases.append({})                                       # every signal 0 (the codec's default)
    for values in cases:
        try:
            want = cantools_encode(msg, values)
        except cantools.database.EncodeError:
            # the widened check at a scaled range end: cantools refuses, the packer must not pack
            assert layout.pack(values) is None, (name, values)
            continue
        got = layout.pack(values)
        if got is None:
            # left to cantools: only a scaled signal at its rounded range end may be
            assert any(s.conversion.scale != 1 for s in msg.signals), (name, values)
            continue
        assert got == want, (name, values)
        assert layout.unpack(got) == msg.decode(got, scaling=False, decode_choices=False), (name, values)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(msg.length))
        assert layout.unpack(data) == msg.decode(data, scaling=False, decode_choices=False), (name, data)


@pytest.mark.parametrize("name", ["SENSOR_J0", "COMMAND", "PARAM_REQ", "HEARTBEAT"])
def test_what_cantools_refuses_it_still_refuses(name):
    msg = protocol.database().get_message_by_name(name)
    sig = next(s for s in msg.signals if s.name not in ("Crc", "Counter") and not s.conversion.choices)
    lo, hi = raw_range(sig)
    for bad in ({sig.name: hi + 1}, {sig.name: lo - 1}, {"NoSuchSignal": 1}):
        assert protocol._layout(name).pack(bad) is None
        with pytest.raises(Exception) as fast:
            protocol.encode(name, bad, counter=0)
        with pytest.raises(Exception) as slow:
            cantools_encode(msg, bad)
        assert type(fast.value) is type(slow.value) and str(fast.value) == str(slow.value)
    # not a plain int (a float raw value): cantools converts it, as before
    values = {sig.name: float(lo)}
    want = cantools_encode(msg, values)
    if name in protocol.gen.E2E_FRAMES:
        want = e2e.protect(protocol.can_id(name), want, 0)
    assert protocol.encode(name, values, counter=0)[1] == want


def test_decode_of_another_length_is_cantools():
    msg = protocol.database().get_message_by_name("COMMAND")
    data = bytes(range(msg.length + 2))       # longer than the DBC length: cantools decodes the first bytes
    assert protocol.decode("COMMAND", data) == msg.decode(data, scaling=False, decode_choices=False)
    with pytest.raises(cantools.database.DecodeError):
        protocol.decode("COMMAND", data[:3])


def test_table_crc_equals_the_bitwise_crc():
    rng = random.Random(7)
    for n in range(0, 12):
        for _ in range(50):
            data = bytes(rng.randrange(256) for _ in range(n))
            assert e2e.crc8_j1850(data) == crccheck.crc.Crc8SaeJ1850.calc(data)
            fid = rng.randrange(0x800)
            if n >= 2:
                whole = bytes([fid & 0xFF, fid >> 8]) + data[1:]
                assert e2e.frame_crc(fid, data) == crccheck.crc.Crc8SaeJ1850.calc(whole)
