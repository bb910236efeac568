"""flexarm.experiments.hy_gain_study: Hillsley-Yurkovich section 5.1's gain-tuning procedure, repeated on the emulated arm.

The paper gives its feedback gains without units and says how they were found: "with the upper
arm link stationary at 0 deg and the forearm endpoint acceleration gain set to 0, the shaft
position feedback gain was determined ...; once the shaft position gain was determined, the
endpoint acceleration gain was determined by selecting the gain that minimized vibrational
motion. This procedure was repeated for the upper arm link with the forearm link locked at 90 deg."

So the paper's Ka_i is (close to) the vibration-minimising gain of that procedure on its arm. This
module runs the same procedure in SIL with the scenario's mapping of the paper's gains to SI
(flexarm.experiments.scenario.hy_gains_si: Ka in V/V at 1 V/g) and reports, per multiple of the mapped Ka, how
much the link vibrates; if the mapping (and the arm) matched the paper, the minimum would sit near 1x.

  joint 2 (forearm): upper arm held at 0 deg by its own eq. 24 loop with Ka1 = 0, forearm
                     20 deg step under eq. 25 from -20 deg
  joint 1 (upper arm): forearm locked at 90 deg (plant.elbow_locked, the bracket of section 3),
                     upper arm 20 deg step under eq. 24

Vibration measure: rms of the link's tip deflection (its first assumed mode, m) after the move
(from 0.5 s for the forearm, 0.6 s for the upper arm, to the end of a 4 s run).

`--kp` (kp_sweep): the shaft-position half of the procedure, Ka = 0, per multiple of the mapped
Kp_i: settling time of the link's tip angle (upper arm: elbow seen from the shoulder; forearm: its
tip seen from the elbow) to +-1 deg of the 20 deg step's target, over a 6 s run (None: not settled).

    python -m flexarm.experiments.hy_gain_study [--joint 1|2] [--kp] [--json]
"""
import argparse
import json
import sys

import numpy as np

from flexarm.experiments import scenario
from flexarm import sil

KP_MULTIPLES = (0.25, 0.5, 0.75, 1, 1.5, 2, 4)
KP_RUN_S = 6.0
SETTLE_BAND_DEG = 1.0
MULTIPLES = {0: (0, 1, 2, 4, 7, 10, 15, 20, 30, 45), 1: (0, 0.5, 1, 1.5, 2, 3)}
PAPER_KA_V_PER_V = scenario.HY_KA_V_PER_V
RUN_S = 4.0
SETTLED_FROM_S = {0: 0.6, 1: 0.5}


def _sets(joint, ka_si):
    if joint == 0:
        return "20,0", {"plant.elbow_locked": "1", "plant.theta2_deg": "-90", "ctl.ka.j1": repr(ka_si)}
    return "0,20", {"plant.theta2_deg": "-20", "ctl.ka.j1": "0", "ctl.ka.j2": repr(ka_si)}


def sweep(joint, multiples=None, duration_s=RUN_S):
    """[(multiple of the mapped Ka, Ka in the paper's V/V, ka in s/m, rms tip deflection m)]."""
    mapped = scenario.make_scenario("two_link", "feedback", "0,0", 0.01, {}).meta["ka_si"][joint]
    out = []
    for mult in (MULTIPLES[joint] if multiples is None else multiples):
        move, sets = _sets(joint, mult * mapped)
        tr = sil.run(scenario.make_scenario("two_link", "feedback", move, duration_s, sets))
        d = tr[f"delta{joint + 1}_1"][tr["t"] >= SETTLED_FROM_S[joint]]
        out.append((float(mult), float(mult * PAPER_KA_V_PER_V[joint]), float(mult * mapped),
                    float(np.sqrt(np.mean(d * d)))))
    return out


def _tip_angle_deg(tr, joint):
    if joint == 0:
        return np.degrees(np.arctan2(tr["elbow_y"], tr["elbow_x"]))
    return np.degrees(np.arctan2(tr["tip_y"] - tr["elbow_y"], tr["tip_x"] - tr["elbow_x"]))


def kp_sweep(joint, multiples=KP_MULTIPLES, duration_s=KP_RUN_S):
    """[(multiple of the mapped Kp, kp in 1/s, settling time s or None)] with Ka = 0 on both joints."""
    mapped = scenario.make_scenario("two_link", "feedback", "0,0", 0.01, {}).meta["kp_si"][joint]
    out = []
    for mult in multiples:
        move, sets = _sets(joint, 0.0)
        sets = {**sets, "ctl.ka": "0", f"ctl.fb_kp.j{joint + 1}": repr(mult * mapped)}
        sets.pop(f"ctl.ka.j{joint + 1}", None)
        sets.pop("ctl.ka.j1", None)
        tr = sil.run(scenario.make_scenario("two_link", "feedback", move, duration_s, sets))
        err = _tip_angle_deg(tr, joint) - (20.0 if joint == 0 else 0.0)
        outside = np.nonzero(np.abs(err) > SETTLE_BAND_DEG)[0]
        t = tr["t"] - tr.meta["move_tick"] * tr.meta["dt"]
        settle = None if len(outside) and outside[-1] == len(err) - 1 else float(t[outside[-1] + 1]) if len(outside) else 0.0
        out.append((float(mult), float(mult * mapped), settle))
    return out


def fastest_kp_multiple(rows):
    """Multiple of the mapped Kp with the shortest settling time."""
    settled = [r for r in rows if r[2] is not None]
    return min(settled, key=lambda r: r[2])[0] if settled else None


def best_multiple(rows):
    """Multiple of the mapped Ka with the least vibration."""
    return min(rows, key=lambda r: r[3])[0]


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m flexarm.experiments.hy_gain_study", description=__doc__.splitlines()[0])
    ap.add_argument("--joint", type=int, choices=(1, 2), action="append", help="1 (upper arm) or 2 (forearm); default both")
    ap.add_argument("--kp", action="store_true", help="sweep Kp (Ka = 0) instead of Ka")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    result = {}
    if a.kp:
        for j in [n - 1 for n in a.joint or (2, 1)]:
            rows = kp_sweep(j)
            result[f"j{j + 1}"] = {"fastest_multiple": fastest_kp_multiple(rows),
                               "rows": [dict(zip(("multiple", "kp_per_s", "settling_time_s"), r)) for r in rows]}
        if a.json:
            print(json.dumps(result, sort_keys=True))
            return 0
        for key, res in result.items():
            print(f"== {key}: fastest settling at {res['fastest_multiple']}x of the mapped Kp")
            for r in res["rows"]:
                st = "not settled" if r["settling_time_s"] is None else f"{r['settling_time_s']:.3f} s"
                print(f"  {r['multiple']:5g}x  kp {r['kp_per_s']:7.3f} 1/s  settling {st}")
        return 0
    for j in [n - 1 for n in a.joint or (2, 1)]:
        rows = sweep(j)
        result[f"j{j + 1}"] = {"paper_ka_v_per_v": PAPER_KA_V_PER_V[j], "best_multiple": best_multiple(rows),
                           "rows": [dict(zip(("multiple", "ka_v_per_v", "ka_s_per_m", "rms_deflection_m"), r))
                                    for r in rows]}
    if a.json:
        print(json.dumps(result, sort_keys=True))
        return 0
    for key, res in result.items():
        print(f"== {key}: paper Ka = {res['paper_ka_v_per_v']} V/V; least vibration at {res['best_multiple']:g}x")
        for r in res["rows"]:
            print(f"  {r['multiple']:5g}x  Ka {r['ka_v_per_v']:+.3f} V/V  ka {r['ka_s_per_m']:.4f} s/m  "
                  f"rms tip deflection {1000 * r['rms_deflection_m']:.2f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
