"""The ctypes mirrors of flexarm.binding.node have the C library's struct sizes
(sil_abi_sizes), and a mirror that drifts fails loudly before any call uses it."""
import ctypes

import pytest

from flexarm.binding import node


def test_mirrors_match_the_library():
    node.check_abi(node.lib())   # lib() ran it already; once more explicitly


def test_a_drifted_mirror_is_refused(monkeypatch):
    class Outputs(ctypes.Structure):   # the C struct with a field the mirror lacks
        _fields_ = [("dac", ctypes.c_int16 * node.JOINTS)]

    structs = list(node.ABI_STRUCTS)
    structs[1] = Outputs
    monkeypatch.setattr(node, "ABI_STRUCTS", tuple(structs))
    with pytest.raises(RuntimeError, match="ABI mismatch for Outputs"):
        node.check_abi(node.lib())
