"""flexarm.plots: PNG figures of scenario runs (matplotlib, Agg backend, no display needed).

plot_endpoint(runs, path)  forearm endpoint angle vs time of several two-link runs, with the
                           target and its +-1 deg band (Hillsley-Yurkovich Fig. 10)
plot_joints(runs, path)    joint angles and their references vs time
runs: {label: flexarm.tracefile.Trace}. Both return the path written.
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from . import metrics  # noqa: E402


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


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
