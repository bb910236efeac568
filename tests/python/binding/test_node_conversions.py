"""The node's edge conversions (raw device units <-> SI, firmware/app/node.c) against their
double-precision twins: encoder counts -> rad (wrapping), accelerometer ADC -> m/s^2,
controller command -> DAC code (rounded, clamped)."""
import math
import random

import pytest

from flexarm_protocol import params, codec as protocol
from flexarm.binding.node import SilNode
from sim_plant.devices import G0

ANGLE_LSB = 2.0 ** -27
ACC_LSB = 2.0 ** -24
ENC_JUMP_BITS = sum(protocol.FAULTS[f"enc_jump_j{j}"] for j in (1, 2, 3))   # SUP_F_ENC_JUMP_ALL


def protocol_bit(name):
    return protocol.FAULTS[name]


def p_si(name):
    p = params.lookup(name)
    return p.from_raw(p.raw_default)


@pytest.fixture(scope="module")
def node():
    n = SilNode()
    assert n.set_mode(0, "idle") == 0 and n.set_mode(1, "idle") == 0
    return n


def test_encoder_to_angle_matches_double(node):
    rng = random.Random(1)
    for j, cpr in ((0, 7200), (1, 2000)):
        k_q = params.lookup(f"conv.enc_rad_per_count.j{j + 1}")
        k = k_q.raw_default / 2 ** 32  # the quantised scale the firmware holds
        assert abs(k - 2 * math.pi / cpr) < 2 ** -33
        for counts in [0, 1, -1, cpr, -cpr, 123456, -98765] + [rng.randint(-2_000_000, 2_000_000) for _ in range(50)]:
            enc = [0, 0]
            enc[j] = counts
            # arbitrary counts tick after tick are encoder jumps to the plausibility check
            # (test_encoder_jump_is_refused): re-reference first, as after a homing (CLEAR
            # of the jump bit takes the next count as the new reference)
            assert node.clear(ENC_JUMP_BITS) == 0
            node.step(0, enc, [0, 0])
            got = node.signal(protocol.sig_id("angle", j)) * ANGLE_LSB
            ref = counts * k
            if abs(ref) < 15.9:
                assert abs(got - ref) <= 0.5 * ANGLE_LSB + 1e-15, (j, counts)


def _wrap32(x):
    x &= 0xFFFFFFFF
    return x - (1 << 32) if x >= 1 << 31 else x


def test_encoder_wraps_like_the_counter(node):
    """A counter crossing INT32_MAX -> INT32_MIN: the angle continues (offset subtraction
    wraps) and the jump check sees the wrapped difference (a small step, no fault)."""
    for j in range(2):
        assert node.set(f"conv.enc_offset.j{j + 1}", 2**31 - 10) == 0
    k0 = params.lookup("conv.enc_rad_per_count.j1").raw_default / 2 ** 32
    k1 = params.lookup("conv.enc_rad_per_count.j2").raw_default / 2 ** 32
    step = params.lookup("sup.enc_step_max").raw_default
    assert node.clear() == 0
    c0, c1 = 2**31 - 10 - 5 * step, 2**31 - 10 + 3 * step   # joint 1 starts past the wrap
    for k in range(12):
        enc = [_wrap32(c0 + k * step), _wrap32(c1 - k * step)]   # full steps of the limit
        node.step(k, enc, [0, 0])
        assert node.faults == 0, k
        a0 = node.signal(protocol.sig_id("angle", 0)) * ANGLE_LSB
        a1 = node.signal(protocol.sig_id("angle", 1)) * ANGLE_LSB
        assert abs(a0 - (k - 5) * step * k0) < 2 * ANGLE_LSB, k
        assert abs(a1 - (3 - k) * step * k1) < 2 * ANGLE_LSB, k
    assert _wrap32(c0 + 11 * step) < 0 and _wrap32(c1 - 11 * step) > 0   # both crossed
    for j in range(2):
        assert node.set(f"conv.enc_offset.j{j + 1}", 0) == 0


def test_encoder_jump_is_refused(node):
    """One count beyond sup.enc_step_max in one tick: refused, the last count held; the
    same jump across the wrap too; miss_limit of them latch enc_jump_j1."""
    step = params.lookup("sup.enc_step_max").raw_default
    assert node.clear() == 0
    node.step(0, [2**31 - 3, 0], [0, 0])
    held = node.signal(protocol.sig_id("angle", 0))
    for k in range(1, 4):
        node.step(k, [_wrap32(2**31 - 3 + step + 1), 0], [0, 0])
        assert node.signal(protocol.sig_id("angle", 0)) == held
    assert node.faults == protocol_bit("enc_jump_j1")
    assert node.clear() == 0
    node.step(4, [0, 0], [0, 0])
    assert node.faults == 0


def test_accel_adc_to_si_matches_double(node):
    """In-range codes convert exactly; codes at the rail (|code| >= sup.acc_rail, the ADC
    full scale: a clipped reading) are refused by the plausibility check, the last good
    value held."""
    k = params.lookup("conv.acc_per_count.j1").raw_default / 2 ** 24
    assert abs(k - 5 * G0 / 32767) < 2 ** -25
    rail = params.lookup("sup.acc_rail").raw_default
    assert rail == 32767
    assert node.clear() == 0
    for adc in (-32766, -1, 0, 1, 1000, 32766, 12345):
        other = -adc
        node.step(0, [0, 0], [adc, other])
        got = node.signal(protocol.sig_id("tip_acc", 0)) * ACC_LSB
        assert got == pytest.approx(adc * k, abs=1e-12)
        assert node.signal(protocol.sig_id("tip_acc", 1)) * ACC_LSB == pytest.approx(other * k, abs=1e-12)
    for adc in (-32768, -32767, 32767):
        node.step(0, [0, 0], [adc, 5])
        assert node.signal(protocol.sig_id("tip_acc", 0)) * ACC_LSB == pytest.approx(12345 * k, abs=1e-12)
        assert node.signal(protocol.sig_id("tip_acc", 1)) * ACC_LSB == pytest.approx(5 * k, abs=1e-12)
    assert node.faults == protocol_bit("accel_j1")   # three in a row latched
    assert node.clear() == 0


def test_command_to_dac_matches_double():
    """hold mode at an angle error: DAC = round(cmd * dac_per_unit), clamped to the limit."""
    node = SilNode()
    assert node.set("ctl.out_limit.j1", 100) == 0
    assert node.set("ctl.kff_v.j1", 0) == 0
    node.step(0, [0, 0], [0, 0])           # hold at angle 0
    dpu = params.lookup("amp.dac_per_unit.j1").raw_default / 2 ** 16
    for counts in (5, 17, -40, 111, 400):
        assert node.clear(ENC_JUMP_BITS) == 0   # re-reference: the angle error is set, not a jump
        for k in range(1, 4):
            dac, _ = node.step(k, [counts, 0], [0, 0])
        assert node.faults == 0
        cmd = node.signal(protocol.sig_id("command", 0)) / 2 ** 24
        assert cmd != 0
        ref = max(-32767, min(32767, math.floor(cmd * dpu + 0.5)))
        assert dac[0] == ref, (counts, cmd)
        assert node.signal(protocol.sig_id("dac", 0)) == dac[0]
    assert node.set("amp.dac_limit.j1", 1000) == 0
    dac, _ = node.step(10, [400, 0], [0, 0])
    assert dac[0] == -1000
