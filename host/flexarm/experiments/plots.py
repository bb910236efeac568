"""flexarm.experiments.plots: PNG figures (matplotlib, Agg backend, no display needed); every axis
is labelled with its unit.

Scenario runs ({label: flexarm.experiments.tracefile.Trace}):
plot_endpoint(runs, path)  forearm endpoint angle vs time of several two-link runs, with the
                           target and its +-1 deg band (Hillsley-Yurkovich Fig. 10)
plot_joints(runs, path)    joint angles and their references vs time
Console figures:
runs(...)        joint angles (and endpoint angle when a run has it) against time for
                 several runs on one figure, with tip accelerations below
spectrum(...)    amplitude spectrum of tip accelerations with the identified peaks marked
sensitivity(...) predicted residual vibration V(f) of an impulse sequence, with the modes
robustness(...)  V(f) of one or several shapers at the same modes, with their durations
                 (`flexarm shaper --plot`)
verify(...)      measured against predicted residual vibration, over V(f)
Each returns the path written (str).
"""
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexarm.experiments import metrics
from flexarm.twins import signal as ref_signal  # noqa: E402


def _save(fig, path):
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def runs(run_list, path, title="runs"):
    """run_list: [{"label", "t" (s), "angles_deg": {name: array}, "tip_acc": {name: array},
    optional "endpoint_deg": {name: array}}]. Writes a PNG."""
    if not run_list:
        raise ValueError("plot: no runs to plot (capture first)")
    fig, (ax_a, ax_c) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for r in run_list:
        t = np.asarray(r["t"])
        for name, y in r.get("angles_deg", {}).items():
            ax_a.plot(t, y, label=f"{r['label']}: {name}")
        for name, y in r.get("endpoint_deg", {}).items():
            ax_a.plot(t, y, "--", label=f"{r['label']}: {name}")
        for name, y in r.get("tip_acc", {}).items():
            ax_c.plot(t, y, label=f"{r['label']}: {name}")
    ax_a.set_ylabel("angle (deg)")
    ax_a.set_title(title)
    ax_c.set_ylabel("tip acceleration (m/s$^2$)")
    ax_c.set_xlabel("time (s)")
    for ax in (ax_a, ax_c):
        ax.grid(True, alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7, loc="best")
    return _save(fig, path)


def spectrum(freqs, mags, modes, path, channel_names=None, fmax=10.0, title="identification"):
    """Amplitude spectra (columns of mags) with vertical lines at identified modes."""
    fig, ax = plt.subplots(figsize=(9, 5))
    mags = np.atleast_2d(np.asarray(mags).T).T
    sel = freqs <= fmax
    for c in range(mags.shape[1]):
        name = channel_names[c] if channel_names else f"channel {c}"
        ax.semilogy(freqs[sel], mags[sel, c] + 1e-12, label=name)
    for m in modes:
        fd = m.get("damped_frequency_hz", m["frequency_hz"])
        ax.axvline(fd, color="k", ls=":", lw=1)
        ax.annotate(f"{m['frequency_hz']:.3f} Hz\nzeta {m['damping_ratio']:.3f}",
                    (fd, ax.get_ylim()[1]), fontsize=8, va="top", ha="left")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("tip acceleration amplitude (m/s$^2$)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def sensitivity_curve(times_s, amps, zeta, fmax=6.0, n=600):
    f = np.linspace(0.05, fmax, n)
    v = np.array([ref_signal.residual_vibration(times_s, amps, fi, zeta) for fi in f])
    return f, v


def sensitivity(times_s, amps, modes, path, fmax=6.0, title="shaper sensitivity"):
    """V(f) (percentage residual vibration, %) at each mode's damping ratio."""
    fig, ax = plt.subplots(figsize=(9, 5))
    zetas = sorted({round(m[1], 4) for m in modes}) or [0.0]
    for z in zetas:
        f, v = sensitivity_curve(times_s, amps, z, fmax)
        ax.plot(f, 100 * v, label=f"V(f), zeta = {z}")
    for fm, zm in modes:
        ax.axvline(fm, color="k", ls=":", lw=1)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("residual vibration V (%)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def robustness(curves, modes, path, primary=None, title=None):
    """curves: {label: shaper sequence dict (times_s, amplitudes, duration_s)}; modes: [(f, zeta)].
    V(f) in % against frequency, the damping ratio interpolated linearly between the modes'
    (constant beyond the first and last),
    the modes marked with their +-20 % bands, the 5 % line; the legend gives each shaper's
    duration. `primary` is drawn thicker."""
    fig, ax = plt.subplots(figsize=(9, 5.5))
    fmax = 1.6 * max(f for f, _ in modes)
    f = np.linspace(fmax / 400, fmax, 800)
    ms = sorted(modes)
    zeta = np.interp(f, [m[0] for m in ms], [m[1] for m in ms])
    for label, seq in curves.items():
        v = [ref_signal.residual_vibration(seq["times_s"], seq["amplitudes"], fi, zi) for fi, zi in zip(f, zeta)]
        lw = 2.4 if label == primary else 1.2
        ax.plot(f, 100 * np.array(v), lw=lw, label=f"{label}: duration {seq['duration_s']:.3f} s")
    for fm, zm in modes:
        ax.axvline(fm, color="k", ls=":", lw=1)
        ax.axvspan(0.8 * fm, 1.2 * fm, color="0.85", alpha=0.4, lw=0)
        ax.annotate(f"{fm:.3f} Hz, zeta {zm:.3f}", (fm, 101), fontsize=8, ha="center", va="bottom")
    ax.axhline(5.0, color="r", ls="--", lw=0.8, label="5 % (EI tolerance)")
    ax.set_xlim(0, fmax)
    ax.set_ylim(0, 110)
    ax.set_xlabel("plant mode frequency (Hz)")
    ax.set_ylabel("residual vibration V (% of unshaped)")
    ax.set_title(title or "shaper robustness: V(f); grey = +-20 % frequency error around each mode")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path)


def verify(times_s, amps, modes, measured, predicted, path, fmax=6.0):
    """measured/predicted: [(f_hz, ratio)] residual vibration relative to unshaped."""
    fig, ax = plt.subplots(figsize=(9, 5))
    z = float(np.mean([m[1] for m in modes])) if modes else 0.0
    f, v = sensitivity_curve(times_s, amps, z, fmax)
    ax.plot(f, 100 * v, label=f"predicted V(f), zeta = {z:.3f}")
    if predicted:
        ax.plot([p[0] for p in predicted], [100 * p[1] for p in predicted], "o",
                label="predicted at the modes")
    if measured:
        ax.plot([p[0] for p in measured], [100 * p[1] for p in measured], "s",
                label="measured (shaped / unshaped)")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("residual vibration (% of unshaped)")
    ax.set_title("shaper verify: measured vs predicted residual vibration")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def deg(rad):
    return np.asarray(rad, dtype=float) * 180.0 / math.pi


def plot_endpoint(runs, path, title="Forearm endpoint angle (cf. Hillsley-Yurkovich Fig. 10)"):
    fig, ax = plt.subplots(figsize=(8, 4.5))
    target = None
    for label, tr in runs.items():
        ax.plot(tr["t"], tr["endpoint"], label=label, lw=1.3)
        target = metrics.endpoint_target_deg(tr.meta)
    if target is not None:
        ax.axhline(target, color="k", lw=0.8, ls="--", label=f"target {target:.1f} deg")
        ax.axhspan(target - 1, target + 1, color="0.85", zorder=0)
        ax.set_ylim(target - 30, target + 45)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("forearm endpoint angle [deg]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    return _save(fig, path)


def plot_joints(runs, path, title="Joint angles"):
    names = [n for n in ("theta", "theta1", "theta2") if n in next(iter(runs.values()))]
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.6 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        for label, tr in runs.items():
            line, = ax.plot(tr["t"], tr[name], label=label, lw=1.2)
            if f"{name}_ref" in tr:
                ax.plot(tr["t"], tr[f"{name}_ref"], color=line.get_color(), lw=0.7, ls=":")
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(title + " (dotted: controller reference)")
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(loc="lower right")
    return _save(fig, path)
