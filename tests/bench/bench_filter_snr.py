"""`make bench` (signal core part): SNR and DC bias of the firmware Butterworth.

8th order, 7 Hz, 1 kHz (Hillsley-Yurkovich). Input: modes at 1.2 and 2.5 Hz, a 50 Hz
component and white noise, peak 0.2 and 1e-3 of int32 full scale. Reference: float64
filtering (scipy.signal.sosfilt) with the same quantised Q30 coefficients. Compared
structures on the same coefficients:
  core    : the firmware (flexarm.binding.core.Butter): DF-I, int64, rounding, 2nd-order error feedback
  q31trunc: the common embedded kernel (CMSIS-style arm_biquad_cascade_df1_q31 with
            postShift 1): DF-I, int64 accumulation, truncating shift, no error feedback
  q31round: the same with round-to-nearest, no error feedback
"""
import sys

import numpy as np
import scipy.signal as ss

from flexarm.binding import core
from flexarm_protocol.generated import TICK_HZ

FS, ORDER, FC, SECONDS = TICK_HZ, 8, 7.0, 30


def composite(n, level, seed=7):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    u = (np.sin(2 * np.pi * 1.2 * t) + 0.7 * np.sin(2 * np.pi * 2.5 * t + 1.0)
         + 0.3 * np.sin(2 * np.pi * 50.0 * t) + 0.2 * rng.standard_normal(n))
    return np.round(u / np.max(np.abs(u)) * level * 2**31).astype(np.int64)


def df1_plain(sections, x, rounding):
    """Reference kernels in exact Python integers (no error feedback)."""
    sig = [int(v) for v in x]
    for b0, b1, b2, a1, a2 in sections:
        x1 = x2 = y1 = y2 = 0
        out = []
        for v in sig:
            acc = b0 * v + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
            y = (acc + (1 << 29)) >> 30 if rounding else acc >> 30
            y = max(-2**31, min(2**31 - 1, y))
            x2, x1, y2, y1 = x1, v, y1, y
            out.append(y)
        sig = out
    return np.array(sig, dtype=np.float64)


def figures(y, yr):
    err = y - yr
    snr = 10 * np.log10(np.sum(yr**2) / np.sum(err**2))
    bias = abs(np.mean(err)) / 2**31
    return snr, bias


def main():
    sections = core.butter_design(ORDER, FC, FS)
    sos = core.sos_to_float(sections)
    n = SECONDS * FS
    rows = []
    for level, need_snr in [(0.2, 125.0), (1e-3, 110.0)]:
        x = composite(n, level)
        yr = ss.sosfilt(sos, x.astype(np.float64))
        f = core.Butter(0)
        f.configure(ORDER, FC, FS)
        y = f.run(x).astype(np.float64)
        for name, out in [("core", y), ("q31trunc", df1_plain(sections, x, False)),
                          ("q31round", df1_plain(sections, x, True))]:
            snr, bias = figures(out, yr)
            rows.append((name, level, snr, bias, need_snr))
    print(f"butter 8th order {FC:g} Hz / {FS} Hz, {SECONDS} s input, vs float64 with the same Q30 coefficients")
    print(f"  {'kernel':<9} {'input':>8} {'SNR dB':>8} {'|DC bias| FS':>13}")
    ok = True
    for name, level, snr, bias, need in rows:
        mark = ""
        if name == "core":
            good = snr >= need and bias < 1e-8
            ok &= good
            mark = f"  (need >= {need:g} dB, < 1e-8 FS: {'ok' if good else 'FAIL'})"
        print(f"  {name:<9} {level:>8g} {snr:>8.1f} {bias:>13.2e}{mark}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
