"""Every DBC message: encoded by the generated C codec, decoded by Python (cantools), and
the reverse. ctypes structs are derived from the DBC (cantools' C struct rules: one
field per signal, in signal order, the smallest fitting (u)intN_t)."""
import ctypes
import random
import re

import pytest

from flexarm.binding import node as node_sil
from flexarm_protocol import codec as protocol


def c_type(sig):
    for bits, (s, u) in ((8, (ctypes.c_int8, ctypes.c_uint8)), (16, (ctypes.c_int16, ctypes.c_uint16)),
                         (32, (ctypes.c_int32, ctypes.c_uint32)), (64, (ctypes.c_int64, ctypes.c_uint64))):
        if sig.length <= bits:
            return s if sig.is_signed else u
    raise AssertionError(sig.name)


def snake(name):
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", name).lower()


def c_struct(msg):
    return type(msg.name, (ctypes.Structure,), {"_fields_": [(s.name, c_type(s)) for s in msg.signals]})


def c_funcs(msg):
    L = node_sil.lib()
    pack = getattr(L, f"flexarm_{snake(msg.name)}_pack")
    unpack = getattr(L, f"flexarm_{snake(msg.name)}_unpack")
    pack.restype = ctypes.c_int
    unpack.restype = ctypes.c_int
    return pack, unpack


def random_raw(sig, rng):
    lo = int(sig.minimum) if sig.minimum is not None else (-(1 << (sig.length - 1)) if sig.is_signed else 0)
    hi = int(sig.maximum) if sig.maximum is not None else ((1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1)
    if sig.scale != 1:  # Target: physical range given in rad; raw int32
        lo, hi = round(sig.minimum / sig.scale), round(sig.maximum / sig.scale)
        lo, hi = max(lo, -(1 << 31)), min(hi, (1 << 31) - 1)
    return rng.choice([lo, hi, rng.randint(lo, hi), rng.randint(lo, hi)])


MESSAGES = [m.name for m in protocol.database().messages]


@pytest.mark.parametrize("name", MESSAGES)
def test_c_encode_python_decode_and_back(name):
    msg = protocol.database().get_message_by_name(name)
    S = c_struct(msg)
    pack, unpack = c_funcs(msg)
    rng = random.Random(name)
    for _ in range(25):
        values = {s.name: random_raw(s, rng) for s in msg.signals}
        src = S(**values)
        buf = (ctypes.c_uint8 * 8)()
        n = pack(buf, ctypes.byref(src), ctypes.c_size_t(8))
        assert n == msg.length
        data = bytes(buf[:n])
        assert msg.decode(data, scaling=False, decode_choices=False) == values
        py = msg.encode(values, scaling=False)
        assert bytes(py) == data
        dst = S()
        arr = (ctypes.c_uint8 * len(py)).from_buffer_copy(py)
        assert unpack(ctypes.byref(dst), arr, ctypes.c_size_t(len(py))) == 0
        assert {f: getattr(dst, f) for f, _ in S._fields_} == values
    # too short a buffer is refused by the C unpacker
    short = (ctypes.c_uint8 * 8)()
    assert unpack(ctypes.byref(S()), short, ctypes.c_size_t(msg.length - 1)) < 0
