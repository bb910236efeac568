"""flexarm.experiments.lee: Lee, Haynes, Wang, Tsai (NBS), the numerical results (Figs. 6-12)
on the emulated NBS link under the firmware's coarse/fine control (SIL, flexarm.sil.run).

Runs (flexarm.experiments.nbs_scenario; plant.case=figN gives the paper's arm and its control
parameters, nothing fitted):
  fig6..fig10          Delta t = 1 ms (the paper's "unified system")
  sampling study       the Fig. 8 and Fig. 10 arms at Delta t = 1, 2, 4, 5, 10 ms
                       (Fig. 11 = Fig. 10 at 10 ms; Fig. 12 = Fig. 8 at 4 ms; the paper: Fig. 8
                       at 5 and 10 ms has no converging solution)
Evidence next to each run: the metrics (flexarm.experiments.metrics, nbs_link), the same run
with the coarse observer without N-hat (ctl.cf_coarse=linear, the paper's "may be omitted":
"linear_coarse"), the linear closed loop's growth rate (flexarm.design.nbs.closed_loop_growth:
the plant's n = 12 linear model with the n-hat = 4 observer, unified and sampled), and for a
run that does not converge a diagnostic the firmware cannot do (the double twin with its
estimate set to the plant's true state, projected on the observer's nodes, at the switch):
whether the fine control converges from a correct estimate.
PNGs (build/experiments/lee/ by default): per run the joint angles theta, phi (solid) and the
tip angles of eqs. 94-95 (marked) against time, the switch to fine control marked, as the
paper's Figs. 6-12 draw them.
"""
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

CASES = ("fig6", "fig7", "fig8", "fig9", "fig10")
SAMPLING_ARMS = ("fig8", "fig10")
PERIODS = (1, 2, 4, 5, 10)
DURATION_S = {"fig6": 8.0, "fig7": 8.0, "fig8": 15.0, "fig9": 15.0, "fig10": 40.0}
PAPER_SAMPLING = {("fig10", 10): "converges, noticeably different from Fig. 10 (Fig. 11)",
                  ("fig8", 10): "no converging solution", ("fig8", 5): "no converging solution",
                  ("fig8", 4): "converges, t_s ~10 s (Fig. 12)"}
PAPER_SAMPLING_TS = {("fig8", 4): 10.0}


def runs():
    """(label, case, period_ticks) of the study."""
    out = [(c, c, 1) for c in CASES]
    for arm in SAMPLING_ARMS:
        for p in PERIODS[1:]:
            label = {("fig10", 10): "fig11", ("fig8", 4): "fig12"}.get((arm, p), f"{arm}_dt{p}")
            out.append((label, arm, p))
    return out


def paper_figure(case, period):
    from sim_plant import nbs_cases
    if period == 1:
        p = nbs_cases.CASES[case]["paper"]
        return {"settling_time_s": p.get("settling_s"), "converged": True, "phi_f_deg": p.get("phi_f_deg")}
    text = PAPER_SAMPLING.get((case, period))
    if text is None:
        return {"settling_time_s": None, "converged": None, "note": "not reported"}
    return {"settling_time_s": PAPER_SAMPLING_TS.get((case, period)), "converged": not text.startswith("no"),
            "note": text}


def scenario_for(case, period, duration=None, coarse="nhat"):
    from flexarm.experiments import scenario
    sets = {"plant.case": case, "ctl.period_ticks": str(period), "ctl.cf_coarse": coarse}
    return scenario.make_scenario("nbs_link", "coarse_fine", None, duration or DURATION_S[case], sets)


def linear_evidence(case, periods=PERIODS):
    from sim_plant import nbs_cases, nbs_link
    from flexarm.design import nbs
    sc = scenario_for(case, 1, 1.0)
    lp = nbs_link.linear_model(**nbs_cases.case_config(case))
    g = nbs.closed_loop_growth(lp, sc.ctl_config.cf, periods)
    return {"unified_1_s": g["unified"], "sampled_1_s": {str(k): v for k, v in g["sampled"].items()}}


def oracle_run(case, period=1, duration=None, coarse="nhat", replace=True, until_switch=False):
    """Diagnostic (double twin, not the firmware): the scenario's bench and design, the
    estimate set to the plant's true state at the switch (replace). Returns the metrics, or
    with until_switch the estimate at the switch against the true state (switch_estimate)."""
    import sim_plant
    from flexarm.experiments import metrics
    from flexarm.experiments.tracefile import TraceRecorder
    from flexarm.sil.runner import EdgeConverter, _diverged, add_cf_columns
    from flexarm.twins.cfine import CoarseFine
    sc = scenario_for(case, period, duration, coarse)
    plant = sim_plant.make_plant("nbs_link", **sc.plant_config)
    d = sc.ctl_config.cf.quantized()
    tw = CoarseFine(d)
    edges = [EdgeConverter(sc.node_params, j) for j in range(2)]
    rec = TraceRecorder(plant, dict(sc.meta, plant="nbs_link", dt=plant.dt, move_tick=sc.move_tick))
    n, nh = plant.n, d.n_hat
    idx = [(i + 1) * (n // nh) - 1 for i in range(nh)]
    uzf_hat = np.asarray(sc.meta.get("uz_f_hat")) if sc.meta.get("uz_f_hat") is not None else None
    if uzf_hat is None:
        from sim_plant import nbs_link
        from flexarm.experiments.nbs_scenario import RUNTIME_PLANT_KEYS
        cfg = {k: v for k, v in plant.config.items() if k not in RUNTIME_PLANT_KEYS}
        uzf_hat = np.asarray(nbs_link.linear_model(**dict(cfg, elements=nh))["uz_f"])
    r = plant.sample()
    log = []
    w = [0.0, 0.0]
    for k in range(sc.ticks):
        theta = [edges[j].angle_q27(r.encoder[j]) / 2.0 ** 27 for j in range(2)]
        trk = None if r.tracker is None else [v * 2.0 ** -11 for v in r.tracker]
        if k == sc.move_tick - 1:
            tw.start(k, theta, (0.0, 0.0))
        if tw.phase == 1 and k % d.period_ticks == 0 and trk is not None:
            tw.tracker, tw.have_tracker = np.asarray(trk), True
            if tw._switch_ready():
                x = plant.state_vector()
                pf = plant.pose
                true = []
                for a in range(2):
                    off = 2 + a * n
                    U = np.asarray(x[off:off + n])[idx] - (uzf_hat if a == 1 else 0.0)
                    Ud = np.asarray(x[4 + 2 * n + a * n:4 + 3 * n + a * n])[idx]
                    fin = pf["theta_f"] if a == 0 else pf["phi_f"]
                    true.append(np.concatenate([U, [x[a] - fin], Ud, [x[2 + 2 * n + a]]]))
                if until_switch:
                    return switch_estimate(tw, true, k * plant.dt)
                if replace:
                    tw.x = true
        if tw.phase:
            w = tw.step(k, trk)
        dac = [edges[j].dac(int(round(w[j] * 2 ** 24))) for j in range(2)]
        rec.record(r, dac, None)
        log.append((tw.phase, 0, tw.u[0] * 2 ** 20, tw.u[1] * 2 ** 20, 0, 0, w[0] * 2 ** 24, w[1] * 2 ** 24))
        if k % 100 == 0 and _diverged(plant, sc.meta["diverge_m"]):
            rec.meta["diverged_at_s"] = k * plant.dt
            break
        r = plant.advance(dac)
    tr = rec.trace()
    add_cf_columns(tr, log)
    return metrics.run_metrics(tr)


def switch_estimate(tw, true, t):
    """The estimate at the switch against the true state (per axis theta, phi): the tip
    deflection (m), its rate (m/s), and the fine law's first u = -C alpha from each (rad/s^2)."""
    nh = tw.d.n_hat
    out = {"t_s": t}
    for a, name in ((0, "theta"), (1, "phi")):
        e, x, C = tw.x[a], true[a], tw.d.axes[a].C
        out[name] = {"tip_est_m": float(e[nh - 1]), "tip_true_m": float(x[nh - 1]),
                     "tip_rate_est_m_s": float(e[2 * nh]), "tip_rate_true_m_s": float(x[2 * nh]),
                     "u_from_est": float(-C @ e), "u_from_true": float(-C @ x)}
    return out


def _switch_estimates(args):
    case, coarse = args
    return case, coarse, oracle_run(case, 1, coarse=coarse, until_switch=True)


def _oracle(args):
    label, case, period = args
    return label, oracle_run(case, period)


def _one(args):
    label, case, period = args
    from flexarm import sil
    from flexarm.experiments import metrics
    sc = scenario_for(case, period)
    trace = sil.run(sc)
    return label, case, period, trace, metrics.run_metrics(trace)


LINEAR_KEYS = ("converged", "settling_time_s", "switch_time_s", "diverged_at_s", "max_u_rad_s2")


def _linear(args):
    """The run with the coarse observer without N-hat (eq. 67 linear): the evidence."""
    label, case, period = args
    from flexarm import sil
    from flexarm.experiments import metrics
    m = metrics.run_metrics(sil.run(scenario_for(case, period, coarse="linear")))
    return label, {k: m.get(k) for k in LINEAR_KEYS}


def run_study(jobs=2, out_dir=None, plots=True, selection=None, oracle=True, progress=None, linear_coarse=True):
    """All runs (or `selection`, labels) -> {"runs": {label: {...}}, "linear": {...}, "oracle": {...}};
    each run has "linear_coarse" (the run without N-hat) unless linear_coarse is false."""
    todo = [r for r in runs() if selection is None or r[0] in selection]
    result = {"runs": {}, "linear": {}, "oracle": {}}
    traces = {}
    pool = ProcessPoolExecutor(max_workers=jobs) if jobs > 1 else None
    it = pool.map(_one, todo) if pool else map(_one, todo)
    for label, case, period, trace, m in it:
        traces[label] = trace
        result["runs"][label] = {"case": case, "period_ms": period, "measured": m,
                                 "paper": paper_figure(case, period)}
        if progress:
            progress(label, m)
    if linear_coarse:
        it = pool.map(_linear, todo) if pool else map(_linear, todo)
        for label, m in it:
            result["runs"][label]["linear_coarse"] = m
    if pool:
        pool.shutdown()
    for case in sorted({c for _, c, _ in todo}):
        result["linear"][case] = linear_evidence(case)
    if linear_coarse:   # the estimate at the switch with and without N-hat (Delta t = 1 ms)
        result["switch_estimate"] = {}
        cases = sorted({c for _, c, p in todo if p == 1}, key=CASES.index)
        args = [(c, co) for c in cases for co in ("nhat", "linear")]
        pool = ProcessPoolExecutor(max_workers=jobs) if jobs > 1 and len(args) > 1 else None
        it = pool.map(_switch_estimates, args) if pool else map(_switch_estimates, args)
        for case, coarse, est in it:
            result["switch_estimate"].setdefault(case, {})[coarse] = est
        if pool:
            pool.shutdown()
    if oracle:
        todo_o = [(label, r["case"], r["period_ms"]) for label, r in result["runs"].items()
                  if not r["measured"]["converged"]]
        pool = ProcessPoolExecutor(max_workers=jobs) if jobs > 1 and len(todo_o) > 1 else None
        it = pool.map(_oracle, todo_o) if pool else map(_oracle, todo_o)
        for label, m in it:
            result["oracle"][label] = m
        if pool:
            pool.shutdown()
    if plots:
        out = Path(out_dir or "build/experiments/lee")
        for label, trace in traces.items():
            result["runs"][label]["png"] = plot_run(trace, out / f"{label}.png", label,
                                                    result["runs"][label])
    return result


def plot_run(trace, path, label, info):
    """Joint angles (solid) and tip angles (marked) against time, like the paper's figures."""
    from flexarm.experiments.plots import _save
    import matplotlib.pyplot as plt
    t = trace["t"]
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    every = max(1, len(t) // 40)
    for name, tip, col, lab in (("theta1", "theta1_tip", "C0", "theta"), ("theta2", "theta2_tip", "C1", "phi")):
        ax.plot(t, trace[name], color=col, lw=1.4, label=f"{lab} (joint)")
        ax.plot(t, trace[tip], color=col, lw=0.8, ls="--", marker="o", markevery=every, ms=4,
                label=f"{lab}_tip (eqs. 94-95)")
    m = info["measured"]
    if m.get("switch_time_s") is not None:
        ax.axvline(m["switch_time_s"], color="0.5", lw=0.8, ls=":", label="coarse -> fine (eq. 70)")
    if m.get("settling_time_s") is not None:
        ax.axvline(m["settling_time_s"], color="k", lw=0.8, ls="-.", label=f"t_s = {m['settling_time_s']:.2f} s")
    ax.set_ylim(-20, 110)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle [deg]")
    p = info["paper"]
    ts = p.get("settling_time_s")
    verdict = "converged" if m["converged"] else ("diverged" if m.get("diverged_at_s") else "not converged")
    ax.set_title(f"{label}: {info['case']} arm, Delta t = {info['period_ms']} ms, {verdict}; "
                 f"paper t_s {ts if ts is not None else '-'} s", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    return _save(fig, path)


def _fmt(v, nd=3):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}g}" if abs(v) < 1e4 else f"{v:.2e}"
    return str(v)


def table(result):
    """The study as text lines: measured next to the paper."""
    lines = [f"{'run':9s} {'arm':6s} {'dt ms':>5s} {'converged':>9s} {'paper':>6s} {'t_s s':>6s} {'paper':>6s} "
             f"{'switch s':>8s} {'diverged s':>10s} {'phi_f':>6s} {'lin. 1/s':>8s} {'true-estimate diag.':>19s} "
             f"{'without N-hat':>22s}"]
    order = sorted(result["runs"].items(), key=lambda kv: (CASES.index(kv[1]["case"]), kv[1]["period_ms"]))
    for label, r in order:
        m, p = r["measured"], r["paper"]
        lin = result["linear"].get(r["case"], {}).get("sampled_1_s", {}).get(str(r["period_ms"]))
        o = result.get("oracle", {}).get(label)
        diag = "-" if o is None else (f"t_s {_fmt(o['settling_time_s'])} s" if o["converged"]
                                      else "not converged")
        lc = r.get("linear_coarse")
        lin_c = "-" if lc is None else (f"t_s {_fmt(lc['settling_time_s'])} s" if lc["converged"] else
                                        (f"diverged at {_fmt(lc['diverged_at_s'])} s" if lc.get("diverged_at_s")
                                         else "not converged"))
        lines.append(f"{label:9s} {r['case']:6s} {r['period_ms']:5d} {_fmt(m['converged']):>9s} "
                     f"{_fmt(p.get('converged')):>6s} {_fmt(m['settling_time_s']):>6s} "
                     f"{_fmt(p.get('settling_time_s')):>6s} {_fmt(m['switch_time_s']):>8s} "
                     f"{_fmt(m.get('diverged_at_s')):>10s} {_fmt(m['phi_f_deg'], 4):>6s} {_fmt(lin):>8s} {diag:>19s} "
                     f"{lin_c:>22s}")
    return lines
