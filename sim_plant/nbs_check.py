"""`python -m sim_plant.nbs_check [--json] [--part NAME ...]`: the figures of docs/plant-nbs.md.

Parts:
  static  the static pose of Figs. 6-10 (sim_plant.nbs_cases) next to the paper's phi^f
          and R and an independent hand check (small-deflection cantilever: tip payload
          P L^3 / 3EI plus own weight q L^4 / 8EI, normal gravity at phi^f,
          phi^f = phi^t - asin(deflection / r^t); no FEM)
  modes   the first modes of each arm, plant (n = 12) and the paper's observer (n-hat = 4)
  drive   how close the emulated drives are to the paper's ideal joint motion: the paper's
          coarse control law (eqs. 68-69, c = d = 40) from theta = 0, phi = 90 deg to the
          Fig. 7 final pose, (a) ideal: theta_dd = u exactly, in continuous time
          (set_joint_motion with the law's closed-form solution), (b) as the firmware will
          run it: every 1 ms tick u from the encoder counts and the rate command,
          w_ref += u dt, DAC code, the velocity-loop drive at 50, 200 (the default), 1000
          and 5000 Hz (the last isolates the 1 kHz sampling of the law); deviations of (b)
          from (a)
  steps   the integrator's step error: the Fig. 7 arm under a ramping command for 0.4 s
          with 1..24 ETDRK4 substeps per tick against 96 (max nodal displacement error)
  energy  conservation without damping and drive input: (a) joints held, beam released
          straight at phi = 45 deg, 2 s: energy drift; (b) a steady spin about z at
          0.98 rad/s, phi = 60 deg, 1.5 s: drift of the Jacobi integral
  cost    host CPU per advance() (median of 5 x 1000 ticks), default config
"""
import argparse
import json
import math
import sys
import time

import numpy as np

import sim_plant
from sim_plant import nbs_cases


def hand_check_phi_f(cfg):
    ro, ri, L = cfg["r_outer_m"], cfg["r_inner_m"], cfg["length_m"]
    ei = cfg["youngs_pa"] * math.pi / 4.0 * (ro ** 4 - ri ** 4)
    q = cfg["density_kg_m3"] * math.pi * (ro ** 2 - ri ** 2) * 9.81
    tip = cfg["payload_n"] * L ** 3 / (3.0 * ei) + q * L ** 4 / (8.0 * ei)
    phit = math.radians(cfg["target_phi_deg"])
    phi = phit
    for _ in range(200):
        phi = phit - math.asin(tip * math.sin(phi) / cfg["target_r_m"])
    return math.degrees(phi)


def static_table():
    rows = []
    for name, case in nbs_cases.CASES.items():
        cfg = nbs_cases.case_config(name)
        sp = sim_plant.make_plant("nbs_link", noise=False, **cfg).static_pose()
        rows.append({"case": name, "l_in": case["inches"]["length"], "r_t_in": case["inches"]["target_r"],
                     "d_m": sp["d_m"], "phi_f_deg": sp["phi_f_deg"],
                     "phi_f_paper_deg": case["paper"]["phi_f_deg"],
                     "phi_f_hand_deg": hand_check_phi_f(cfg), "payload_ratio": sp["payload_ratio"],
                     "payload_ratio_paper": case["paper"]["payload_ratio"],
                     "tip_deflection_m": sp["tip_deflection_m"]})
    return rows


def modes_table():
    rows = []
    for name in nbs_cases.CASES:
        full = sim_plant.make_plant("nbs_link", noise=False, **nbs_cases.case_config(name))
        obs = sim_plant.make_plant("nbs_link", noise=False, **nbs_cases.case_config(name, elements=4))
        rows.append({"case": name, "plant_hz": [float(v) for v in full.beam.frequencies_hz[:3]],
                     "plant_top_hz": float(full.beam.frequencies_hz[-1]),
                     "observer_hz": [float(v) for v in obs.beam.frequencies_hz[:3]]})
    return rows


def _coarse_ideal(theta0, thetaf, c, d):
    """Closed-form solution of theta_dd = c (theta^f - theta) - d theta_d, theta_d(0) = 0."""
    disc = math.sqrt(d * d - 4.0 * c)
    s1, s2 = (-d + disc) / 2.0, (-d - disc) / 2.0
    e0 = theta0 - thetaf
    a, b = e0 * s2 / (s2 - s1), -e0 * s1 / (s2 - s1)

    def f(t):
        e1, e2 = np.exp(s1 * t), np.exp(s2 * t)
        return (thetaf + a * e1 + b * e2, a * s1 * e1 + b * s2 * e2, a * s1 * s1 * e1 + b * s2 * s2 * e2)
    return f


def drive_fidelity(case="fig7", c=40.0, d=40.0, duration=4.0,
                   bandwidths=(50.0, 200.0, 1000.0, 5000.0)):
    cfg = nbs_cases.case_config(case, noise=False)
    ticks = int(round(duration / 0.001))
    ref = sim_plant.make_plant("nbs_link", substeps=4, **cfg)
    thf, phf = ref.pose["theta_f"], ref.pose["phi_f"]
    ft = _coarse_ideal(math.radians(cfg["theta0_deg"]), thf, c, d)
    fp = _coarse_ideal(math.radians(cfg["phi0_deg"]), phf, c, d)
    ref.set_joint_motion(lambda t: ft(t) + fp(t))
    for _ in range(ticks):
        ref.advance([0, 0])
    a = ref.trace.as_arrays()
    out = {"case": case, "c": c, "d": d, "duration_s": duration, "runs": []}
    tip_ideal = np.stack((a["tip_x"], a["tip_y"], a["tip_z"]), axis=1)
    last = a["t"] >= duration - 1.0
    out["ideal_residual_pp_mm"] = 1e3 * float(np.ptp(a["delta_z"][last]))
    for bw in bandwidths:
        p = sim_plant.make_plant("nbs_link", drive_bandwidth_hz=bw, **cfg)
        cpr = p.config["encoder_cpr"]
        k_code = 32767.0 / 10.0 / p.config["velocity_per_volt"]
        w = [0.0, 0.0]
        for _ in range(ticks):
            r = p.sample()
            codes = []
            for j, target in enumerate((thf, phf)):
                ang = r.encoder[j] * 2.0 * math.pi / cpr
                u = c * (target - ang) - d * w[j]          # eqs. 68-69 with the rate command
                w[j] += u * p.dt
                codes.append(max(-32767, min(32767, int(round(w[j] * k_code)))))
            p.advance(codes)
        b = p.trace.as_arrays()
        tip = np.stack((b["tip_x"], b["tip_y"], b["tip_z"]), axis=1)
        out["runs"].append({
            "drive_bandwidth_hz": bw, "substeps": p.substeps,
            "max_theta_dev_deg": math.degrees(float(np.max(np.abs(b["theta1"] - a["theta1"])))),
            "max_phi_dev_deg": math.degrees(float(np.max(np.abs(b["theta2"] - a["theta2"])))),
            "max_tip_dev_mm": 1e3 * float(np.max(np.linalg.norm(tip - tip_ideal, axis=1))),
            "residual_pp_mm": 1e3 * float(np.ptp(b["delta_z"][last])),
            "max_torque_phi_nm": float(np.max(np.abs(b["tau2"]))),
        })
    out["ideal_max_torque_phi_nm"] = float(np.max(np.abs(a["tau2"])))
    return out


def step_error(substeps=(1, 2, 3, 6, 12, 24), reference=96, ticks=400):
    def run(sub):
        p = sim_plant.make_plant("nbs_link", noise=False, substeps=sub)
        for k in range(ticks):
            p.advance([min(40 * k, 8000), -min(30 * k, 6000)])
        return np.array(p.state_vector()), p.n
    ref, n = run(reference)
    rows = []
    for sub in substeps:
        v, _ = run(sub)
        rows.append({"substeps": sub, "max_displacement_error_m": float(np.max(np.abs(v[2:2 + 2 * n]
                                                                                      - ref[2:2 + 2 * n])))})
    return {"reference_substeps": reference, "default_substeps": sim_plant.make_plant("nbs_link").substeps,
            "rows": rows}


def energy_drift():
    from sim_plant import devices
    p = sim_plant.make_plant("nbs_link", noise=False, initial_deflection="none", phi0_deg=45.0)
    e0 = p.energy()
    for _ in range(2000):
        p.advance([0, 0])
    e = p.trace.as_arrays()["energy"]
    out = {"free_energy_j": e0, "free_max_drift_j": float(np.max(np.abs(e - e0))),
           "free_tip_swing_m": float(np.ptp(p.trace.as_arrays()["tip_uz"]))}
    p = sim_plant.make_plant("nbs_link", noise=False, initial_deflection="none", phi0_deg=60.0)
    code = 16000
    w = p.config["velocity_per_volt"] * devices.dac_volts(code)
    sv = p.state_vector()
    sv[2 + 2 * p.n] = w
    p.set_state(sv)

    def jacobi():
        s = p.nodal_state()
        sp, cp = math.sin(s["phi"]), math.cos(s["phi"])
        w1, w3 = cp * s["theta_dot"], sp * s["theta_dot"]
        uy, uz = np.r_[0, s["uy"]], np.r_[0, s["uz"]]
        uyd, uzd = np.r_[0, s["uy_dot"]], np.r_[0, s["uz_dot"]]
        xd, m = p.xd_all, p.mass_all
        t0 = 0.5 * np.sum(m * ((w3 * uy) ** 2 + (w3 * xd - w1 * uz) ** 2 + (w1 * uy) ** 2))
        t2 = 0.5 * np.sum(m * (uyd ** 2 + uzd ** 2))
        el = 0.5 * (s["uy"] @ p.beam.K @ s["uy"] + s["uz"] @ p.beam.K @ s["uz"])
        return float(t2 - t0 + el + p.g * np.sum(m * (cp * xd + sp * uz)))

    j0 = jacobi()
    js = []
    for _ in range(1500):
        p.advance([code, 0])
        js.append(jacobi())
    out.update({"spin_rad_s": w, "spin_jacobi_j": j0,
                "spin_max_drift_j": float(np.max(np.abs(np.array(js) - j0))),
                "spin_energy_range_j": float(np.ptp(p.trace.as_arrays()["energy"]))})
    return out


def cost(ticks=1000, repeats=5):
    p = sim_plant.make_plant("nbs_link")
    cmds = [[int(8000 * math.sin(0.01 * k)), int(-6000 * math.sin(0.013 * k))] for k in range(ticks)]
    per = []
    for _ in range(repeats):
        p.reset()
        t0 = time.process_time()
        for cmd in cmds:
            p.advance(cmd)
        per.append((time.process_time() - t0) / ticks * 1e6)
    per.sort()
    return {"us_per_step": per[len(per) // 2], "substeps": p.substeps}


PARTS = {"static": static_table, "modes": modes_table, "drive": drive_fidelity, "steps": step_error,
         "energy": energy_drift, "cost": cost}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", action="append", choices=list(PARTS), help="default: all")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    out = {name: PARTS[name]() for name in (args.part or list(PARTS))}
    if args.json:
        print(json.dumps(out, sort_keys=True))
        return 0
    if "static" in out:
        print("case   l/in  r^t/in   d/m     phi^f model/paper/hand (deg)   R model/paper   tip defl/m")
        for r in out["static"]:
            print(f"{r['case']:6s} {r['l_in']:5.0f} {r['r_t_in']:6.0f} {r['d_m']:7.4f}   "
                  f"{r['phi_f_deg']:6.2f} / {r['phi_f_paper_deg']:5.2f} / {r['phi_f_hand_deg']:6.2f}"
                  f"        {r['payload_ratio']:6.3f} / {r['payload_ratio_paper']:5.3f}   "
                  f"{r['tip_deflection_m']:.4f}")
    if "modes" in out:
        for r in out["modes"]:
            print(f"{r['case']:6s} plant n=12: " + ", ".join(f"{v:.3f}" for v in r["plant_hz"])
                  + f" ... {r['plant_top_hz']:.0f} Hz; observer n=4: "
                  + ", ".join(f"{v:.3f}" for v in r["observer_hz"]) + " Hz")
    if "drive" in out:
        dr = out["drive"]
        print(f"drive ({dr['case']}, coarse law c = {dr['c']}, d = {dr['d']}, {dr['duration_s']} s): "
              f"ideal residual (last 1 s) {dr['ideal_residual_pp_mm']:.2f} mm p-p")
        for r in dr["runs"]:
            print(f"  {r['drive_bandwidth_hz']:6.0f} Hz drive: max dev theta "
                  f"{r['max_theta_dev_deg']:.4f} deg,"
                  f" phi {r['max_phi_dev_deg']:.4f} deg, tip {r['max_tip_dev_mm']:.2f} mm;"
                  f" residual {r['residual_pp_mm']:.2f} mm p-p")
    if "steps" in out:
        st = out["steps"]
        print(f"steps (against {st['reference_substeps']}; default {st['default_substeps']}): "
              + ", ".join(f"{r['substeps']}: {r['max_displacement_error_m']:.2e} m" for r in st["rows"]))
    if "energy" in out:
        en = out["energy"]
        print(f"energy: joints held, free swing {en['free_tip_swing_m']:.3f} m: drift "
              f"{en['free_max_drift_j']:.1e} J of {en['free_energy_j']:.1f} J over 2 s; steady spin "
              f"{en['spin_rad_s']:.3f} rad/s: Jacobi integral drift {en['spin_max_drift_j']:.1e} J of "
              f"{en['spin_jacobi_j']:.1f} J over 1.5 s (energy itself varies by "
              f"{en['spin_energy_range_j']:.1f} J)")
    if "cost" in out:
        print(f"cost: {out['cost']['us_per_step']:.0f} us per advance() "
              f"({out['cost']['substeps']} ETDRK4 substeps)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
