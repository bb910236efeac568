"""Interim `make demo`: a shaped versus unshaped step of a one-mode arm model through the C core.

The firmware's signal core (libflexarm_core.so, the same C sources as the firmware) does
the work: the shaper (ZV and ZVD, designed in fixed point from the mode) shapes a 20 deg
joint step, and the 8th-order 7 Hz Butterworth filters the noisy tip accelerometer.
The plant is one flexible mode (forearm of Hillsley-Yurkovich, 2.33 Hz, zeta 0.065),
integrated exactly (zero-order hold) in double precision:

    y'' + 2 zeta w y' + w^2 y = w^2 r   (tip angle y following the joint reference r)

Run: python -m flexarm.demo [--output PNG] [--json]
"""
import argparse
import math
import sys
from pathlib import Path

import numpy as np
import scipy.linalg

from . import core
from .cliutil import print_json

FS = 1000
MODE_HZ, MODE_ZETA = 2.33, 0.065       # section 5.2: forearm mode
STEP_RAD = math.radians(20.0)          # small-angle move of section 4.2
LINK_M = 0.5                           # forearm length: tip acceleration = L * y''
SECONDS = 4.0
DEFAULT_PNG = Path(__file__).resolve().parents[2] / "build" / "demo" / "shaped_step.png"


def plant_response(r):
    """Tip angle y and tip angular acceleration for the held reference r (rad), per tick."""
    w = 2 * math.pi * MODE_HZ
    a = np.array([[0.0, 1.0], [-w * w, -2 * MODE_ZETA * w]])
    b = np.array([0.0, w * w])
    m = np.zeros((3, 3))
    m[:2, :2], m[:2, 2] = a, b
    e = scipy.linalg.expm(m / FS)
    ad, bd = e[:2, :2], e[:2, 2]
    x = np.zeros(2)
    y, acc = np.empty(len(r)), np.empty(len(r))
    for k, rk in enumerate(r):
        y[k] = x[0]
        acc[k] = a[1] @ x + w * w * rk
        x = ad @ x + bd * rk
    return y, acc


def residual(y, target, after_tick):
    return float(np.max(np.abs(y[after_tick:] - target)))


def run_demo(png_path):
    n = int(SECONDS * FS)
    k = np.arange(n)
    step = np.where(k >= 100, core.to_q(STEP_RAD, 27), 0).astype(np.int64)   # Q27 rad
    cases = {"unshaped": None, "ZV (N=2)": 2, "ZVD (N=3)": 3}
    results = {}
    for name, impulses in cases.items():
        if impulses is None:
            shaped, seq = step, None
        else:
            s = core.Shaper(0)
            s.configure([(MODE_HZ, MODE_ZETA)], impulses, "nimpulse", FS)
            shaped, seq = np.array(s.run(step), dtype=np.int64), s.sequence(FS)
        r = shaped / 2**27
        y, acc = plant_response(r)
        results[name] = {
            "reference": r, "tip": y, "tip_acc": acc * LINK_M,
            "overshoot_deg": math.degrees(float(np.max(y)) - STEP_RAD),
            "duration_s": (seq["duration_s"] if seq else 0.0),
            "centroid_s": (seq["centroid_s"] if seq else 0.0),
            "sequence": seq,
        }
    # residual vibration: peak deviation from the target once the longest shaper has ended
    settle_tick = 100 + max(res["sequence"]["duration_ticks"] for res in results.values() if res["sequence"]) + 1
    for res in results.values():
        res["residual_deg"] = math.degrees(residual(res["tip"], STEP_RAD, settle_tick))
        res["residual_from_s"] = settle_tick / FS
    # tip accelerometer of the unshaped move, +-0.05 m/s^2 noise, filtered by the firmware's Butterworth
    rng = np.random.default_rng(0)
    raw_acc = results["unshaped"]["tip_acc"] + 0.05 * rng.standard_normal(n) + 0.2 * np.sin(2 * np.pi * 50 * k / FS)
    f = core.Butter(0)
    f.configure(8, 7.0, FS)
    filtered = f.run(np.round(raw_acc * 2**24)) / 2**24                   # Q24 m/s^2

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = k / FS
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for name, res in results.items():
        line, = ax1.plot(t, np.degrees(res["tip"]), label=f"tip, {name}: residual {res['residual_deg']:.3f} deg")
        ax1.plot(t, np.degrees(res["reference"]), "--", color=line.get_color(), linewidth=0.8)
    ax1.set_ylabel("angle (deg)")
    ax1.set_title(f"20 deg step, one mode {MODE_HZ} Hz / zeta {MODE_ZETA}: shaper from the C core (dashed: reference)")
    ax1.legend(loc="lower right", fontsize=8)
    ax1.grid(True, alpha=0.3)
    ax2.plot(t, raw_acc, color="0.7", linewidth=0.6, label="tip accelerometer (unshaped move, noise + 50 Hz)")
    ax2.plot(t, filtered, color="C3", label="8th-order 7 Hz Butterworth, C core (Q24)")
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("m/s^2")
    ax2.legend(loc="upper right", fontsize=8)
    ax2.grid(True, alpha=0.3)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
    return results, png_path


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m flexarm.demo", description=__doc__.splitlines()[0])
    p.add_argument("--output", type=Path, default=DEFAULT_PNG, help=f"PNG to write (default {DEFAULT_PNG})")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    args = p.parse_args(argv)
    results, png = run_demo(args.output)
    if args.json:
        print_json({"png": str(png), "cases": {
            name: {k: v for k, v in res.items() if k in ("overshoot_deg", "residual_deg", "duration_s", "centroid_s")}
            for name, res in results.items()}})
        return 0
    print(f"flexarm demo: 20 deg step of a one-mode arm ({MODE_HZ} Hz, zeta {MODE_ZETA}), "
          f"shaper and filter run in the C core ({core.lib_path()})")
    print(f"  {'case':<11} {'overshoot':>10} {'residual vibration':>19} {'shaper duration':>16} {'centroid lag':>13}")
    for name, res in results.items():
        print(f"  {name:<11} {res['overshoot_deg']:>8.3f} deg {res['residual_deg']:>15.4f} deg "
              f"{res['duration_s']:>14.3f} s {res['centroid_s']:>11.4f} s")
    for name in ("ZV (N=2)", "ZVD (N=3)"):
        seq = results[name]["sequence"]
        pairs = ", ".join(f"{a:.6f}@{t}" for a, t in zip(seq["amplitudes"], seq["ticks"]))
        print(f"  {name} impulses (amplitude@tick): {pairs}")
    print(f"  (residual vibration: peak |tip - target| from t = {results['unshaped']['residual_from_s']:.3f} s on)")
    print(f"plot: {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
