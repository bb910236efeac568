"""Modal identification (flexarm.tuning.ident) against the two-link emulator, in-process.

The experiment is the one `flexarm identify` runs on the node: every joint's position
gain zero, one joint gets the firmware's smoothstep velocity pulse, then zero velocity
command, so the arm rings down in the `joints=servo` configuration; tip accelerations
are the accelerometer ADC counts converted with the node's default conv.acc_per_count.
"""
import math

import numpy as np
import pytest

import sim_plant
from flexarm.tuning import ident
from flexarm_protocol import params as prm
from flexarm_protocol.generated import TICK_HZ

FS = float(TICK_HZ)
ACC_PER_COUNT = prm.lookup("conv.acc_per_count.j1").default   # m/s^2 per ADC count
DAC_PER_RAD_S = prm.lookup("amp.dac_per_unit.j1").default    # count/(rad/s)


def ring_down_record(joint, amplitude, duration, elbow_deg=180.0, seed=1, n=2048, pre=100):
    plant = sim_plant.make_plant("two_link", elbow_deg=elbow_deg, seed=seed, noise=True)
    t = (np.arange(n) - pre) / FS
    v = ident.smoothstep_velocity(t, amplitude, duration)
    acc = np.empty((n, 2))
    r = plant.sample()
    for k in range(n):
        acc[k] = r.accel
        cmd = [0, 0]
        cmd[joint] = int(round(v[k] * DAC_PER_RAD_S))
        r = plant.advance(cmd)
    true_f, true_z = plant.modes(joints="servo")
    return acc * ACC_PER_COUNT, v, (pre / FS + duration + 0.05), true_f, true_z


def match(modes, true_f, true_z):
    errs = []
    for f, z in zip(true_f, true_z):
        m = min(modes, key=lambda m: abs(m["frequency_hz"] - f))
        errs.append((abs(m["frequency_hz"] / f - 1), abs(m["damping_ratio"] / z - 1), m))
    return errs


@pytest.mark.parametrize("elbow_deg", [180.0, 135.0, 90.0, 45.0])
def test_shoulder_pulse_finds_both_modes(elbow_deg):
    acc, v, ring, tf, tz = ring_down_record(0, 0.02, 0.15, elbow_deg, seed=int(elbow_deg))
    res = ident.identify(acc, FS, ring, excitation_v=v)
    assert len(tf) == 2 and tf[0] < 10 and tf[1] < 10      # both modes below 10 Hz
    for ferr, zerr, m in match(res["modes"], tf, tz):
        assert ferr < 0.01, (m, tf, tz)
        assert zerr < 0.15, (m, tf, tz)
        assert m["frequency_hz_std"] > 0 and m["damping_ratio_std"] > 0
        assert len(m["coherence"]) == 2
    assert len(res["modes"]) == 2


def test_elbow_pulse_finds_the_forearm_mode():
    acc, v, ring, tf, tz = ring_down_record(1, 0.1, 0.25, 135.0, seed=3)
    res = ident.identify(acc, FS, ring)
    ferr, zerr, _ = match(res["modes"], tf[1:], tz[1:])[0]
    assert ferr < 0.01 and zerr < 0.15


def test_single_damped_sinusoid_exact():
    fs, f, z = FS, 3.2, 0.04
    t = np.arange(3000) / fs
    wn = 2 * math.pi * f
    y = np.exp(-z * wn * t) * np.sin(wn * math.sqrt(1 - z * z) * t + 0.3)
    res = ident.identify(y, fs, 0.0)
    (m,) = res["modes"]
    assert abs(m["frequency_hz"] - f) < 1e-4 and abs(m["damping_ratio"] - z) < 1e-4
    assert abs(m["log_decrement_damping"] - z) < 0.1 * z


def test_noise_only_finds_no_confident_mode():
    rng = np.random.default_rng(5)
    res = ident.identify(rng.normal(size=(2048, 2)), FS, 0.3)
    assert len(res["modes"]) <= 1 or all(m["fits"] < res["fits"] for m in res["modes"])


def test_bad_records_refused():
    with pytest.raises(ValueError, match="too short"):
        ident.identify(np.zeros(200), FS, 0.1)
    y = np.zeros(2000)
    y[5] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        ident.identify(y, FS, 0.0)
    with pytest.raises(ValueError, match="pulse duration"):
        ident.excitation(0.1, 6.0)
