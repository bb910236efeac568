"""flexarm.experiments.dls_eta: the closed-loop inversion at a link point on a sampled tick.

`python -m flexarm.experiments dls_eta [--json] [--png PATH]`

De Luca-Siciliano (section 5) put the output at eta = 0.9 ft and show the closed-loop
inversion working there, simulated in continuous time. The firmware holds the torque over
a 1 ms tick. This experiment takes the emulated section-5 arm (sim_plant one_link,
linearised about the move: flexarm.design.inversion_sampled) and reports

  diagnosis   the eigenvalues at eta = 0.9 ft and 1 kHz: the paper's continuous loop,
              its zero dynamics, the law's own integration of the internal dynamics,
              (semi-implicit Euler for the paper's form, backward Euler for the sampled one),
              the ZOH-sampled loop with the state measured, + the current loop of the
              amplifier, + the firmware's joint-rate estimate (the scenarios' default),
              + a one-tick delay, and the sampled-data form (inv.form = sampled);
              also linearised at the move's peak joint rate, and on the arm with the
              paper's passive damping (f_i = 0.2 sqrt(k_i), not in the law's model)
  map         the largest eta whose sampled loop is stable (no eigenvalue growing
              faster than SIGMA_TOL, 10 % over a 10 s run) against the sample rate,
              250 Hz - 10 kHz, for the paper's law with the firmware's rate estimate,
              the paper's law with the rate measured (tachometer), and the sampled form
              (tachometer; its implicit internal integration is stable at any rate); for the
              nominal arm (F = 0, the paper's Figs. 15-16 case) and the damped one
  png         the map, eta* (emulated 0.927 ft, paper 0.934 ft) and eta = 0.9 ft marked
"""
import argparse
import json
import sys

import numpy as np
import sim_plant

from flexarm.design import inversion_sampled as S
from flexarm.design.ctl_model import inversion_model
from flexarm.experiments.scenario import DLS_KP, DLS_KV, DLS_VEL_FILTER_HZ

FT = 0.3048
ETA_PAPER_FT = 0.9
ETA_STAR_PAPER_FT = 0.934
FS_TICK = 1000.0
FS_GRID = (250.0, 315.0, 400.0, 500.0, 630.0, 800.0, 1000.0, 1250.0, 1600.0, 2000.0, 2500.0, 3150.0, 4000.0,
           5000.0, 6300.0, 8000.0, 10000.0)   # the R10 series: 10 per decade, 1 kHz on it
PEAK_RATE = 2.0 * (np.pi / 2) / 2.0   # rad/s: the section-5 cycloid (D = 90 deg, T = 2 s) peaks at 2 D/T
LABELS = {"paper_estimate": "paper's law, firmware rate estimate (200 Hz filtered difference)",
          "paper_tacho": "paper's law, rate measured (tachometer)",
          "sampled_tacho": "sampled-data form (inv.form = sampled), tachometer"}


class Arm:
    """One emulated arm: the law's model at any eta (nominal constants: the damping of
    `damped` is the real arm's, not the model's), the arm's damping, the amplifier."""

    def __init__(self, passive_damping=0.0):
        self.nominal = sim_plant.make_plant("one_link")
        self.real = sim_plant.make_plant("one_link", passive_damping=passive_damping)
        self.f_plant = list(self.real.paper_model()["f"])
        self.bw = float(self.nominal.config["torque_bandwidth_hz"])
        self.eta_star = float(self.nominal.gamma_zero())

    def model(self, eta):
        return inversion_model(self.nominal, eta=eta, kp=DLS_KP, kv=DLS_KV, gamma_margin=0.0)


def _eig(z, T):
    """(rho, sigma 1/s, Hz) of the largest |z|."""
    z = np.asarray(z)
    i = int(np.argmax(np.abs(z)))
    s = np.log(complex(z[i])) / T
    return {"rho": float(abs(z[i])), "sigma_per_s": float(s.real), "freq_hz": float(abs(s.imag) / (2 * np.pi))}


def _loop(arm, eta, fs, **kw):
    T = 1.0 / fs
    return _eig(np.linalg.eigvals(S.sampled_loop(arm.model(eta), T, **kw)), T)


def diagnosis(eta_ft=ETA_PAPER_FT, fs=FS_TICK):
    """The eigenvalue table of the report (module doc)."""
    arm, damped = Arm(), Arm(passive_damping=1.0)
    eta = eta_ft * FT
    md = arm.model(eta)
    T = 1.0 / fs
    g, _, _, gamma, _ = S.law_terms(md)
    cont = S.continuous_loop(S.linear_arm(md), md)
    zd, _ = S.zero_dynamics(md)
    vf = DLS_VEL_FILTER_HZ
    out = {"eta_m": eta, "eta_ft": eta_ft, "fs_hz": fs, "gamma": float(gamma),
           "continuous_loop": [[float(v.real), float(v.imag / (2 * np.pi))] for v in sorted(cont, key=abs)],
           "zero_dynamics_hz": sorted({round(float(abs(v.imag) / (2 * np.pi)), 6) for v in zd}),
           "internal_integration": _eig(S.internal_integration(md, T, scheme="semi_implicit"), T),
           "internal_integration_implicit": _eig(S.internal_integration(md, T, scheme="implicit"), T)}
    rows = {
        "zoh": dict(rate="exact"),
        "zoh_amp": dict(rate="exact", amp_bandwidth_hz=arm.bw),
        "zoh_estimate": dict(rate="filtered", vel_filter_hz=vf),
        "zoh_amp_estimate": dict(rate="filtered", vel_filter_hz=vf, amp_bandwidth_hz=arm.bw),
        "zoh_amp_delay1": dict(rate="exact", amp_bandwidth_hz=arm.bw, delay=1),
        "sampled_form": dict(form="sampled", rate="exact", amp_bandwidth_hz=arm.bw),
        "sampled_form_estimate": dict(form="sampled", rate="filtered", vel_filter_hz=vf, amp_bandwidth_hz=arm.bw),
    }
    out["sampled_loops"] = {k: _loop(arm, eta, fs, **kw) for k, kw in rows.items()}
    # linearised at the move's peak joint rate (n2 stiffening), correction designed at rest
    corr = S.design(md, T, arm.bw)
    moving = {}
    for name, form in (("paper_tacho", "paper"), ("sampled_tacho", "sampled")):
        A = S.sampled_loop(md, T, form, "exact", amp_bandwidth_hz=arm.bw, theta_dot0=PEAK_RATE,
                           correction=corr if form == "sampled" else None)
        moving[name] = _eig(np.linalg.eigvals(A), T)
    out["at_peak_rate"] = {"theta_dot_rad_s": PEAK_RATE, **moving}
    # the damped arm (damping not in the law's model): the correction for the nominal arm,
    # and one designed knowing the damping
    fd = damped.f_plant
    out["damped_arm"] = {
        "f_plant": fd,
        "continuous_loop_max_re": float(S.continuous_loop(S.linear_arm(md, f_plant=fd), md).real.max()),
        "paper_estimate": _loop(arm, eta, fs, rate="filtered", vel_filter_hz=vf, amp_bandwidth_hz=arm.bw, f_plant=fd),
        "paper_tacho": _loop(arm, eta, fs, rate="exact", amp_bandwidth_hz=arm.bw, f_plant=fd),
        "sampled_tacho": _loop(arm, eta, fs, form="sampled", rate="exact", amp_bandwidth_hz=arm.bw, f_plant=fd),
        "sampled_tacho_design_knows_damping": _eig(np.linalg.eigvals(S.sampled_loop(
            md, T, "sampled", "exact", amp_bandwidth_hz=arm.bw, f_plant=fd,
            correction=S.design(md, T, arm.bw, f_plant=fd))), T),
    }
    return out


def continuous_run(eta_m, duration_s=4.0, passive_damping=0.0):
    """The paper's closed loop as the paper simulates it: continuous time (no tick), the
    state measured exactly, the torque ideal, on the emulated arm's nonlinear model
    (sim_plant one_link, section 2), the section-5 move (90 deg cycloid in 2 s).
    Metrics as flexarm.experiments.metrics.one_link_metrics computes them."""
    from scipy.integrate import solve_ivp

    from flexarm.twins.inversion import InversionLaw

    real = sim_plant.make_plant("one_link", passive_damping=passive_damping)
    law = InversionLaw(inversion_model(sim_plant.make_plant("one_link"), eta=eta_m, kp=DLS_KP, kv=DLS_KV,
                                       gamma_margin=0.0))
    m, L, D, T = real._m, real.length, np.pi / 2, 2.0

    def ref(t):
        s = min(max(t / T, 0.0), 1.0)
        w = 2 * np.pi / T
        return (D * (s - np.sin(2 * np.pi * s) / (2 * np.pi)), D / T * (1 - np.cos(2 * np.pi * s)),
                D / T * w * np.sin(2 * np.pi * s) if 0 < s < 1 else 0.0)

    def f(t, x):
        x = list(x)
        u = law.cl(*ref(t), x[0], x[m + 1], x[1:m + 1], x[m + 2:])
        thdd, dd = real._accel(x, u)
        return x[m + 1:] + [thdd] + dd

    ts = np.arange(0.0, duration_s, 1e-3)
    sol = solve_ivp(f, (0.0, duration_s), [0.0] * (2 * m + 2), t_eval=ts, method="DOP853", rtol=1e-9, atol=1e-12)
    X = sol.y.T
    yd = np.array([ref(t)[0] for t in ts])
    th = X[:, 0]
    w = X[:, 1:m + 1] @ real.phi_e
    tip = np.hypot(L * np.cos(th) - w * np.sin(th) - L * np.cos(yd), L * np.sin(th) + w * np.cos(th) - L * np.sin(yd))
    y = th + (X[:, 1:m + 1] @ np.ravel(real.mode_set.phi(np.array([eta_m / L])))) / eta_m if eta_m > 0 else th
    return {"eta_m": eta_m, "max_tip_error_m": float(tip.max()), "final_tip_error_m": float(tip[-1]),
            "max_joint_error_deg": float(np.degrees(np.abs(th - yd)).max()),
            "max_output_error_deg": float(np.degrees(np.abs(y - yd)).max())}


def stability_map(fs_grid=FS_GRID, arms=(("nominal", 0.0), ("damped", 1.0)), loops=S.LOOPS):
    """{arm: {loop: [largest stable eta (m) per fs]}, plus limited flags}."""
    out = {}
    for name, c in arms:
        arm = Arm(passive_damping=c)
        res = {}
        for label, form, rate in loops:
            etas, limited = [], []
            for fs in fs_grid:
                e, lim = S.largest_stable_eta(arm.model, arm.eta_star, fs, form, rate, arm.bw,
                                              vel_filter_hz=DLS_VEL_FILTER_HZ, f_plant=arm.f_plant, grid=30, iters=16)
                etas.append(e)
                limited.append(lim)
            res[label] = {"eta_max_m": etas, "limited": limited}
        out[name] = {"passive_damping": c, "loops": res}
    return out


def run(fs_grid=None):
    fs_grid = FS_GRID if fs_grid is None else fs_grid
    arm = Arm()
    return {"fs_hz": list(fs_grid), "sigma_tol_per_s": S.SIGMA_TOL, "eta_star_m": arm.eta_star,
            "eta_star_ft": arm.eta_star / FT, "eta_star_paper_ft": ETA_STAR_PAPER_FT,
            "eta_paper_ft": ETA_PAPER_FT, "tick_hz": FS_TICK, "vel_filter_hz": DLS_VEL_FILTER_HZ,
            "amp_bandwidth_hz": arm.bw, "labels": LABELS, "diagnosis": diagnosis(),
            "continuous": {"joint": continuous_run(0.0), "eta_0.9ft": continuous_run(ETA_PAPER_FT * FT)},
            "map": stability_map(fs_grid)}


def plot(result, path):
    """The map as a PNG (two panels: nominal and damped arm). Returns the path."""
    from flexarm.experiments.plots import _save, plt

    fs = np.asarray(result["fs_hz"])
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True)
    styles = {"paper_estimate": ("tab:red", "o-"), "paper_tacho": ("tab:orange", "s-"),
              "sampled_tacho": ("tab:blue", "^-")}
    titles = {"nominal": "section-5 arm, no passive damping (F = 0)",
              "damped": "arm with the paper's passive damping f = 0.2 sqrt(k)\n(not in the law's model)"}
    order = [a for a in ("nominal", "damped") if a in result["map"]] + \
        [a for a in result["map"] if a not in ("nominal", "damped")]
    for ax, arm in zip(axes, order):
        data = result["map"][arm]
        for label, d in data["loops"].items():
            color, st = styles[label]
            ax.semilogx(fs, np.asarray(d["eta_max_m"]) / FT, st, color=color, ms=4, label=result["labels"][label])
        ax.axhline(result["eta_star_ft"], color="k", lw=1.2,
                   label=f"eta* = {result['eta_star_ft']:.3f} ft (emulated arm; paper {result['eta_star_paper_ft']} ft)")
        ax.axhline(result["eta_paper_ft"], color="tab:green", ls="--", lw=1.2,
                   label=f"eta = {result['eta_paper_ft']} ft (the paper's output point)")
        ax.axvline(result["tick_hz"], color="grey", ls=":", lw=1, label="firmware tick 1 kHz")
        ax.set_xlabel("sample rate (Hz)")
        ax.set_title(titles.get(arm, arm), fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylim(0, 1.0)
    axes[0].set_ylabel("largest stable eta (ft)")
    axes[-1].legend(fontsize=7, loc="lower right")   # the damped panel: nothing below 0.5 ft there
    zero = [f for f, e in zip(fs, result["map"].get("nominal", {}).get("loops", {}).get("paper_estimate", {})
                              .get("eta_max_m", [])) if e == 0.0]
    if zero and order and order[0] == "nominal":
        axes[0].annotate(f"<= {max(zero):.0f} Hz: even the joint output (eta = 0)\ngrows faster than the tolerance "
                         "(undamped modes)", (fs[0], 0.3), fontsize=7, va="bottom")
    fig.suptitle(f"closed-loop inversion at a link point: stable = no eigenvalue of the sampled loop growing "
                 f"faster than {result['sigma_tol_per_s']:.4f} /s", fontsize=10)
    return _save(fig, path)


def _fmt(e):
    return f"|z| {e['rho']:.6f}  sigma {e['sigma_per_s']:+9.3f} /s  at {e['freq_hz']:6.1f} Hz"


def report(result):
    d = result["diagnosis"]
    lines = [f"dls_eta: eta = {d['eta_ft']} ft, {d['fs_hz']:.0f} Hz, Gamma = {d['gamma']:.4f}; "
             f"eta* = {result['eta_star_ft']:.4f} ft (paper {result['eta_star_paper_ft']})",
             "  continuous loop (paper, ideal torque, state measured): " +
             ", ".join(f"{re:+.2f}{'+-' if im else ''}{f'j2pi {abs(im):.2f} Hz' if im else ''}"
                       for re, im in d["continuous_loop"] if im >= 0),
             f"  internal integration, paper's form (semi-implicit Euler): {_fmt(d['internal_integration'])}",
             f"  internal integration, sampled form (backward Euler):     "
             f"{_fmt(d['internal_integration_implicit'])}"]
    for k, e in d["sampled_loops"].items():
        lines.append(f"  {k:<24} {_fmt(e)}")
    for k in ("paper_tacho", "sampled_tacho"):
        lines.append(f"  at {d['at_peak_rate']['theta_dot_rad_s']:.2f} rad/s {k:<13} {_fmt(d['at_peak_rate'][k])}")
    for k, e in d["damped_arm"].items():
        if isinstance(e, dict):
            lines.append(f"  damped arm {k:<34} {_fmt(e)}")
    c = result.get("continuous")
    if c:
        ratio = c["eta_0.9ft"]["max_tip_error_m"] / c["joint"]["max_tip_error_m"]
        lines.append(f"  continuous time (the paper's simulation): max tip error joint output "
                     f"{c['joint']['max_tip_error_m']:.5f} m, eta = 0.9 ft {c['eta_0.9ft']['max_tip_error_m']:.5f} m "
                     f"(ratio {ratio:.3f}; the paper: halved)")
    lines.append(f"largest stable eta (ft) against the sample rate (sigma <= {result['sigma_tol_per_s']:.4f} /s):")
    lines.append(f"  {'fs (Hz)':<22}" + "".join(f"{f:>7.0f}" for f in result["fs_hz"]))
    for arm, data in result["map"].items():
        for label, v in data["loops"].items():
            lines.append(f"  {arm + ' ' + label:<22}" + "".join(f"{e / FT:>7.3f}" for e in v["eta_max_m"]))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m flexarm.experiments dls_eta", description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--png", default=None, help="write the map here (default build/experiments/dls_eta.png)")
    a = ap.parse_args(argv)
    from flexarm import REPO_ROOT
    res = run()
    path = plot(res, a.png or REPO_ROOT / "build" / "experiments" / "dls_eta.png")
    res["png"] = path
    if a.json:
        print(json.dumps(res, sort_keys=True))
    else:
        print(report(res))
        print(f"map: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
