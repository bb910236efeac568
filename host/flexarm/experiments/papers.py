"""flexarm.experiments.papers: the papers' experiments as named scenario sets, with the papers' figures.

Each run is (label, plant, controller, move, duration_s, sets). `run_experiment(name)`
runs them in SIL and returns {label: (trace, metrics)}; `python -m flexarm.experiments
[NAME ...] [--json]` prints the measured metrics next to the paper's.

hy52   Hillsley-Yurkovich 5.2 / Fig. 10: upper arm 45 deg, forearm 90 deg, ending extended;
       feedback only (paper gains), shaping only (two-impulse 1.07 Hz/0.11 * 2.33 Hz/0.065),
       composite. 3 s runs (the span of Fig. 10), so residual_pp_deg is over 2-3 s.
hy42   section 4.2: about 20 deg per link from (0, -10) deg, same direction; independent
       two-impulse shapers (1.2 Hz/0.11 upper arm, 2.5 Hz/0.065 forearm) versus the coupled
       four-impulse shaper (both modes convolved) on both joints.
hysched beyond the papers: the moves of hy52 (shaped only and composite) and hy42 (the coupled
       shaper, shaped only and composite) with the paper's fixed shaper and, next to each, the
       shaper scheduled on the elbow angle (ctl.shaper_schedule=auto: the emulated arm's own
       modes at 45, 90, 135, 180 deg; the same two-impulse type; docs/shapers.md).
dls5   De Luca-Siciliano section 5: 0 -> 90 deg in T = 2 s (cycloid), 4 s run, kp 2500,
       kv 100, torque amplifier, encoder 2^20 counts/rev.
lee    Lee et al. (NBS), Figs. 6-12: coarse/fine control of the 3-D link, Figs. 6-10 at
       Delta t = 1 ms and the sampling study (flexarm.experiments.lee; not in the default set:
       about 10 minutes on two cores). `--out DIR` for its PNGs, `--jobs N`, `--only LABEL`.
dls_eta  the closed-loop inversion at a link point on a sampled tick: eigenvalues at
       eta = 0.9 ft and the largest stable eta against the sample rate (an analysis, not
       runs: flexarm.experiments.dls_eta; its own options --json, --png PATH).
"""
import argparse
import sys

from flexarm.experiments import metrics, scenario
from flexarm import sil

HI_RES = {"plant.encoder_cpr": "1048576"}
HY42_COUPLED = {"plant.theta2_deg": "-10", "ctl.shaper.f1_hz": "1.2", "ctl.shaper.z1": "0.11",
                "ctl.shaper.f2_hz": "2.5", "ctl.shaper.z2": "0.065"}
SCHED = {"ctl.shaper_schedule": "auto"}
ETA_09FT = "0.27432"
ETA_20FT = "0.6096"

EXPERIMENTS = {
    "hy52": [
        ("feedback", "two_link", "feedback", "45,90", 3.0, {}),
        ("shaped", "two_link", "shaped", "45,90", 3.0, {}),
        ("composite", "two_link", "composite", "45,90", 3.0, {}),
    ],
    "hy42": [
        ("per_link", "two_link", "shaped", "20,20", 4.0,
         {"plant.theta2_deg": "-10", "ctl.shaper.f1_hz": "1.2", "ctl.shaper.z1": "0.11",
          "ctl.shaper.f2_hz": "2.5", "ctl.shaper.z2": "0.065", "ctl.shaper_per_joint": "1"}),
        ("coupled", "two_link", "shaped", "20,20", 4.0, HY42_COUPLED),
    ],
    "hysched": [
        ("hy52_shaped_fixed", "two_link", "shaped", "45,90", 3.0, {}),
        ("hy52_shaped_scheduled", "two_link", "shaped", "45,90", 3.0, SCHED),
        ("hy52_composite_fixed", "two_link", "composite", "45,90", 3.0, {}),
        ("hy52_composite_scheduled", "two_link", "composite", "45,90", 3.0, SCHED),
        ("hy42_coupled_fixed", "two_link", "shaped", "20,20", 4.0, HY42_COUPLED),
        ("hy42_coupled_scheduled", "two_link", "shaped", "20,20", 4.0, {**HY42_COUPLED, **SCHED}),
        ("hy42_composite_fixed", "two_link", "composite", "20,20", 4.0, HY42_COUPLED),
        ("hy42_composite_scheduled", "two_link", "composite", "20,20", 4.0, {**HY42_COUPLED, **SCHED}),
    ],
    "dls5": [
        ("pd", "one_link", "pd", "90", 4.0, HI_RES),
        ("pd_ff", "one_link", "pd_ff", "90", 4.0, HI_RES),
        ("inversion_cl", "one_link", "inversion_cl", "90", 4.0, HI_RES),
        ("inversion_ol", "one_link", "inversion_ol", "90", 4.0, HI_RES),
        ("cl_double_load", "one_link", "inversion_cl", "90", 4.0, {**HI_RES, "plant.load_scale": "2"}),
        ("cl_double_load_damped", "one_link", "inversion_cl", "90", 4.0,
         {**HI_RES, "plant.load_scale": "2", "plant.passive_damping": "1"}),
        ("ol_eta_0.9ft", "one_link", "inversion_ol", "90", 4.0, {**HI_RES, "ctl.eta": ETA_09FT}),
        ("cl_eta_0.9ft_sampled", "one_link", "inversion_cl", "90", 4.0,
         {**HI_RES, "ctl.eta": ETA_09FT, "ctl.inv_form": "sampled"}),
    ],
}
# Refused configurations: (label, plant, controller, move, sets) -> must exit non-zero.
REFUSED = {"dls5": [("eta_2.0ft", "one_link", "inversion_cl", "90", {**HI_RES, "ctl.eta": ETA_20FT})]}

# The papers' figures (None: stated qualitatively only).
PAPER = {
    "hy52": {"feedback": {"settling_time_s": 2.5, "undershoot_deg": 16.0},
             "shaped": {"undershoot_deg": "very little", "residual_pp_deg": "vibration remains"},
             "composite": {"settling_time_s": 1.5, "undershoot_deg": 5.0}},
    "hy42": {"per_link": {"residual_pp_deg": "2.5 Hz vibration remains (Fig. 5)"},
             "coupled": {"residual_pp_deg": "vibrationless (Fig. 6)"}},
    "hysched": {"hy52_shaped_fixed": "the paper's shaper (hy52 shaped)",
                "hy52_composite_fixed": "the paper's shaper (hy52 composite)",
                "hy42_coupled_fixed": "the paper's shaper (hy42 coupled)",
                "hy42_composite_fixed": "not in the paper: composite control of 4.2's move",
                **{k: "not in the paper: shaper scheduled on the elbow angle (docs/shapers.md)"
                   for k in ("hy52_shaped_scheduled", "hy52_composite_scheduled", "hy42_coupled_scheduled",
                             "hy42_composite_scheduled")}},
    "dls5": {"pd": {"max_joint_error_deg": "~1e-2 scale (Fig. 3)"},
             "pd_ff": {"max_joint_error_deg": "an order of magnitude below PD (Fig. 5)"},
             "inversion_cl": {"max_joint_error_deg": 0.006},
             "inversion_ol": {"max_joint_error_deg": "about 2x closed loop (Fig. 10)"},
             "ol_eta_0.9ft": {"max_tip_error_m": "half of joint-based (Figs 15-16)"},
             "cl_eta_0.9ft_sampled": {"max_tip_error_m": "half of joint-based (Figs 15-16)"},
             "eta_2.0ft": "beyond eta* = 0.934 ft: unstable, refused"},
}


def make(run):
    label, plant, ctrl, move, dur, sets = run
    return scenario.make_scenario(plant, ctrl, move, dur, dict(sets))


def run_experiment(name, progress=None):
    out = {}
    for run in EXPERIMENTS[name]:
        sc = make(run)
        trace = sil.run(sc)
        out[run[0]] = (trace, metrics.run_metrics(trace))
        if progress:
            progress(name, run[0], out[run[0]][1])
    return out


def refusal(name, label):
    """The one-line reason the refused configuration gives (UsageError text)."""
    from flexarm_protocol.cli import UsageError
    for lab, plant, ctrl, move, sets in REFUSED[name]:
        if lab == label:
            try:
                scenario.make_scenario(plant, ctrl, move, None, dict(sets))
            except UsageError as e:
                return str(e)
            return None
    raise KeyError(label)


def _lee(a):
    from flexarm.experiments import lee
    prog = None if a.json else (lambda label, m: print(f"  {label}: converged {m['converged']}, "
                                                      f"t_s {m['settling_time_s']}", file=sys.stderr))
    res = lee.run_study(jobs=a.jobs, out_dir=a.out, selection=a.only or None, progress=prog)
    return res


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "dls_eta":
        from flexarm.experiments import dls_eta
        return dls_eta.main(argv[1:])
    ap = argparse.ArgumentParser(prog="python -m flexarm.experiments", description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=list(EXPERIMENTS))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--out", default=None, help="lee: directory for the PNGs (default build/experiments/lee)")
    ap.add_argument("--jobs", type=int, default=2, help="lee: runs in parallel")
    ap.add_argument("--only", action="append", default=[], metavar="LABEL", help="lee: only this run (repeatable)")
    a = ap.parse_args(argv)
    unknown = [n for n in a.names if n not in EXPERIMENTS and n != "lee"]
    if unknown:
        print(f"unknown experiment {unknown[0]!r} (known: {', '.join(list(EXPERIMENTS) + ['lee'])})", file=sys.stderr)
        return 2
    if "lee" in a.names:
        from flexarm.experiments import lee
        res = _lee(a)
        if a.json:
            import json
            print(json.dumps({"measured": {"lee": res}}, sort_keys=True, default=str))
        else:
            print("== lee")
            for line in lee.table(res):
                print("  " + line)
        a.names = [n for n in a.names if n != "lee"]
        if not a.names:
            return 0
    result = {}
    for name in a.names:
        res = run_experiment(name)
        result[name] = {label: m for label, (_, m) in res.items()}
        for lab, *_ in REFUSED.get(name, []):
            result[name][lab] = {"refused": refusal(name, lab)}
    if a.json:
        import json
        print(json.dumps({"measured": result, "paper": PAPER}, sort_keys=True))
        return 0
    for name, runs in result.items():
        print(f"== {name}")
        for label, m in runs.items():
            vals = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in m.items())
            print(f"  {label:24s} {vals}")
            print(f"  {'':24s} paper: {PAPER.get(name, {}).get(label)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
