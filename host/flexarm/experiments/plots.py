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
Studies (flexarm.experiments.study):
study_metric(...) one metric over one or two swept keys: lines, a heat map of a grid, or
                 sampled points coloured by the metric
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


def plot_endpoint(runs, path, title="Forearm endpoint angle (cf. Hillsley-Yurkovich Fig. 10)", styles=None,
                  zoom_from_s=1.5):
    """runs: {label: trace}; styles: {label: matplotlib line keywords} (optional). Two panels:
    the whole move, and from zoom_from_s on at +-3 deg about the target (the residual vibration)."""
    fig, (ax, zoom) = plt.subplots(2, 1, figsize=(8, 7), gridspec_kw={"height_ratios": [3, 2]})
    target = None
    for label, tr in runs.items():
        style = (styles or {}).get(label, {})
        ax.plot(tr["t"], tr["endpoint"], label=label, lw=1.3, **style)
        late = tr["t"] >= zoom_from_s
        zoom.plot(tr["t"][late], tr["endpoint"][late], label=label, lw=1.3, **style)
        target = metrics.endpoint_target_deg(tr.meta)
    if target is not None:
        for a in (ax, zoom):
            a.axhline(target, color="k", lw=0.8, ls="--", label=f"target {target:.1f} deg")
            a.axhspan(target - 1, target + 1, color="0.85", zorder=0)
        ax.set_ylim(target - 30, target + 45)
        zoom.set_ylim(target - 3, target + 3)
    ax.set_ylabel("forearm endpoint angle [deg]")
    ax.set_title(title)
    zoom.set_title(f"from {zoom_from_s:g} s, +-3 deg about the target (grey: +-1 deg settling band)", fontsize=9)
    zoom.set_xlabel("time [s]")
    zoom.set_ylabel("[deg]")
    for a in (ax, zoom):
        a.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def plot_joints(runs, path, title="Joint angles", styles=None):
    """runs: {label: trace}; styles: {label: matplotlib line keywords} (optional)."""
    names = [n for n in ("theta", "theta1", "theta2") if n in next(iter(runs.values()))]
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.6 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        for label, tr in runs.items():
            line, = ax.plot(tr["t"], tr[name], label=label, lw=1.2, **(styles or {}).get(label, {}))
            if f"{name}_ref" in tr:
                ax.plot(tr["t"], tr[f"{name}_ref"], color=line.get_color(), lw=0.7, ls=":")
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(title + " (dotted: controller reference)")
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(loc="lower right")
    return _save(fig, path)


def _axis_values(texts):
    """Positions for an axis of swept values: the numbers when every value is one, else
    0, 1, ... in order of first appearance (with the texts as tick labels)."""
    try:
        return [float(t) for t in texts], None
    except ValueError:
        order = list(dict.fromkeys(texts))
        return [float(order.index(t)) for t in texts], order


def study_metric(runs, keys, metric, path, labels=None, heatmap=False, title=None):
    """A study's metric over one or two swept keys. runs: [{"values": {key: text}, "metric":
    float or None, "error": text}]; labels: {key or metric: axis label with unit}.
    One key: the metric against it, one line per combination of the other swept keys (failed
    runs marked x on the axis). Two keys: a heat map of the grid (each cell annotated; failed
    runs "error", undefined metrics "n/a") or, for sampled keys, points coloured by the metric."""
    labels = labels or {}
    if not runs:
        raise ValueError("plot: no finished runs")
    fig, ax = plt.subplots(figsize=(8, 5.5))
    mlabel = labels.get(metric, metric)
    if len(keys) == 1:
        k = keys[0]
        xs, cats = _axis_values([r["values"][k] for r in runs])
        others = [o for o in runs[0]["values"] if o != k]
        groups = {}
        for x, r in zip(xs, runs):
            groups.setdefault(tuple(r["values"][o] for o in others), []).append((x, r))
        for g, pts in groups.items():
            pts.sort(key=lambda p: p[0])
            y = [np.nan if p[1]["metric"] is None else p[1]["metric"] for p in pts]
            label = ", ".join(f"{o}={v}" for o, v in zip(others, g)) or None
            ax.plot([p[0] for p in pts], y, "o-", label=label)
            bad = [p[0] for p in pts if p[1]["error"]]
            if bad:
                ax.plot(bad, [0] * len(bad), "x", color="red", markersize=9, clip_on=False,
                        transform=ax.get_xaxis_transform())
        if cats:
            ax.set_xticks(range(len(cats)), cats)
        ax.set_xlabel(labels.get(k, k))
        ax.set_ylabel(mlabel)
        ax.grid(True, alpha=0.3)
        if any(g for g in groups) and len(groups) <= 12:
            ax.legend(fontsize=7, loc="best")
    elif heatmap:
        kx, ky = keys
        xt = list(dict.fromkeys(r["values"][kx] for r in runs))
        yt = list(dict.fromkeys(r["values"][ky] for r in runs))
        z = np.full((len(yt), len(xt)), np.nan)
        note = {}
        for r in runs:
            i, j = yt.index(r["values"][ky]), xt.index(r["values"][kx])
            if r["metric"] is not None:
                z[i, j] = r["metric"]
            note[(i, j)] = "error" if r["error"] else ("n/a" if r["metric"] is None else f"{r['metric']:.4g}")
        im = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap="viridis")
        ax.set_facecolor("0.85")
        fig.colorbar(im, ax=ax, label=mlabel)
        finite = z[np.isfinite(z)]
        mid = (finite.min() + finite.max()) / 2 if finite.size else 0.0
        for (i, j), text in note.items():
            dark = np.isfinite(z[i, j]) and z[i, j] < mid
            ax.text(j, i, text, ha="center", va="center", fontsize=9, color="white" if dark else "black")
        ax.set_xticks(range(len(xt)), xt)
        ax.set_yticks(range(len(yt)), yt)
        ax.set_xlabel(labels.get(kx, kx))
        ax.set_ylabel(labels.get(ky, ky))
    else:
        kx, ky = keys
        xs, xc = _axis_values([r["values"][kx] for r in runs])
        ys, yc = _axis_values([r["values"][ky] for r in runs])
        ok = [i for i, r in enumerate(runs) if r["metric"] is not None]
        bad = [i for i, r in enumerate(runs) if r["metric"] is None]
        if ok:
            sc = ax.scatter([xs[i] for i in ok], [ys[i] for i in ok], c=[runs[i]["metric"] for i in ok],
                            cmap="viridis", s=40)
            fig.colorbar(sc, ax=ax, label=mlabel)
        if bad:
            ax.scatter([xs[i] for i in bad], [ys[i] for i in bad], facecolors="none", edgecolors="red", s=40,
                       label="failed or undefined")
            ax.legend(fontsize=7, loc="best")
        if xc:
            ax.set_xticks(range(len(xc)), xc)
        if yc:
            ax.set_yticks(range(len(yc)), yc)
        ax.set_xlabel(labels.get(kx, kx))
        ax.set_ylabel(labels.get(ky, ky))
        ax.grid(True, alpha=0.3)
    ax.set_title(title or metric, fontsize=10)
    return _save(fig, path)
