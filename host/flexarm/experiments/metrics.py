"""flexarm.experiments.metrics: how a run did, from its trace (flexarm.experiments.tracefile.Trace; SIL or HIL).

run_metrics(trace) -> dict, by plant (trace.meta["plant"]):

two_link (Hillsley-Yurkovich section 5.2; the forearm endpoint angle is the angle of the
forearm tip seen from the shoulder axis, atan2(tip_y, tip_x), what the paper's camera
reads; the target is that angle of the rigid arm at the target joint angles):
  settling_time_s   time from the move start after which the endpoint angle stays within
                    +-1 deg of the target (null when it is still outside at the end)
  undershoot_deg    the deepest swing back short of the target after the endpoint first
                    arrived within 1 deg of it (the dip after the first passage of Fig. 10;
                    measured against the direction of the move), >= 0: at each sample the
                    retreat below min(closest approach so far, target), so a monotone
                    approach from short of the target reads 0, not the 1 deg band
  overshoot_deg     the largest excursion beyond the target in the direction of the move
  residual_pp_deg   peak-to-peak endpoint angle over the last second of the run
  final_error_deg   endpoint angle minus target at the end

one_link (De Luca-Siciliano section 5; yd(t) is the desired output trajectory of the move,
recomputed here from the scenario in double precision: cycloid profile by default):
  max_joint_error_deg   max |theta - yd|
  max_output_error_deg  max |y(eta) - yd|, y(eta) = theta + w(eta)/eta (= theta for eta 0)
  max_tip_error_m       max distance of the tip from the rigid arm on yd: |p_tip - L (cos yd, sin yd)|
  final_joint_error_deg, final_tip_error_m

nbs_link (Lee et al., coarse/fine control; the tip angles are eqs. 94-95, theta_tip =
atan2(y*_n, x*_n), phi_tip = acos(z*_n / |x*_n|), in the trace as theta1_tip, theta2_tip):
  settling_time_s   the time from which both tip angles stay within +-NBS_SETTLE_BAND_DEG
                    (0.5 deg, about 1 % of the 45-48 deg moves) of their final values (the
                    means over the last NBS_FINAL_WINDOW_S = 1 s) to the end of the run;
                    null when a tip angle still leaves that band within the last window
                    (not settled in the run)
  converged         true when, over the last 1 s of the run, both tip angles are within
                    +-NBS_CONVERGED_BAND_DEG (0.5 deg) of the target's (theta^t, phi^t) and
                    both joint angles within 0.5 deg of the static pose (theta^f, phi^f):
                    a finite window (without damping nothing is strictly stable: the plant
                    modes the observer does not model stay on the imaginary axis)
  switch_time_s     the first tick of fine control (eq. 70), null if it never switched
  final_tip_error_m distance of the end point from the target at the end
  theta_f_deg, phi_f_deg, theta_tip_f_deg, phi_tip_f_deg   final values (last-1 s means)
  static_phi_f_deg  phi^f of the static pose (eqs. 24-29) for comparison
  residual_pp_deg   largest peak-to-peak of the tip angles over the last 1 s
  growth_rate_1_s   slope of log(max |delta| per 0.25 s) over the last half of the fine phase
                    (> 0: the residual vibration grows; the evidence for a diverging run)
  max_rate_cmd_rad_s, max_u_rad_s2   the largest rate command and acceleration law
  diverged_at_s     when the run was stopped because the tip deflection passed 2 beam
                    lengths (null: ran to the end)
"""
import math

import numpy as np

SETTLE_BAND_DEG = 1.0
RESIDUAL_WINDOW_S = 1.0


def _profile_s(profile, s):
    """Normalised position of a rest-to-rest profile, s in [0, 1] (ctl.h CTL_PROFILE_*)."""
    s = np.clip(s, 0.0, 1.0)
    if profile == "cycloid":
        return s - np.sin(2 * np.pi * s) / (2 * np.pi)
    if profile == "quintic":
        return s ** 3 * (10 - 15 * s + 6 * s * s)
    if profile == "pulse":
        return s
    return np.ones_like(s)  # step


def desired(trace, joint=0):
    """Desired joint/output angle (rad) per row of the trace, from its meta."""
    m = trace.meta
    t = trace["t"]
    t0 = m["move_tick"] * m["dt"]
    dur = m["move_ticks"][joint] * m["dt"]
    a, b = m["start_rad"][joint], m["target_rad"][joint]
    prof = m["profile"][joint]
    s = np.where(t < t0, 0.0, (t - t0) / dur)
    shape = _profile_s(prof, s)
    if prof == "step":
        shape = np.where(t < t0, 0.0, 1.0)
    return a + (b - a) * shape


def endpoint_target_deg(meta):
    a, b = meta["target_rad"]
    l1, l2 = meta["lengths"]
    # the plant's sin/cos/atan2 (sim_plant.fixedmath), not libm's: the same bits on every CPU
    from sim_plant import fixedmath
    (sa, ca), (sab, cab) = fixedmath.sincos(a), fixedmath.sincos(a + b)
    return math.degrees(fixedmath.atan2(l1 * sa + l2 * sab, l1 * ca + l2 * cab))


def two_link_metrics(trace):
    m = trace.meta
    t = trace["t"] - m["move_tick"] * m["dt"]
    e = trace["endpoint"]
    target = endpoint_target_deg(m)
    direction = 1.0 if target >= e[0] else -1.0
    err = (e - target) * direction          # > 0: beyond the target, < 0: short of it
    outside = np.nonzero(np.abs(err) > SETTLE_BAND_DEG)[0]
    if len(outside) == 0:
        settle = 0.0
    elif outside[-1] == len(e) - 1:
        settle = None
    else:
        settle = float(max(0.0, t[outside[-1] + 1]))
    arrived = np.nonzero(err >= -SETTLE_BAND_DEG)[0]
    undershoot = None
    if len(arrived):
        after = err[arrived[0]:]
        reached = np.minimum(np.maximum.accumulate(after), 0.0)   # closest approach, capped at the target
        undershoot = float(max(0.0, (reached - after).max()))
    last = e[trace["t"] >= trace["t"][-1] - RESIDUAL_WINDOW_S + 1e-9]
    return {"settling_time_s": settle, "undershoot_deg": undershoot,
            "overshoot_deg": float(max(0.0, err.max())), "residual_pp_deg": float(last.max() - last.min()),
            "final_error_deg": float(e[-1] - target), "target_deg": target}


def one_link_metrics(trace):
    m = trace.meta
    yd = desired(trace, 0)
    th = np.radians(trace["theta"])
    y = np.radians(trace["y_eta"])
    L = m["length"]
    tip_err = np.hypot(trace["tip_x"] - L * np.cos(yd), trace["tip_y"] - L * np.sin(yd))
    jerr = np.degrees(np.abs(th - yd))
    return {"max_joint_error_deg": float(jerr.max()), "max_output_error_deg": float(np.degrees(np.abs(y - yd)).max()),
            "max_tip_error_m": float(tip_err.max()), "final_joint_error_deg": float(jerr[-1]),
            "final_tip_error_m": float(tip_err[-1]), "eta_m": float(m.get("eta_m", 0.0))}


NBS_SETTLE_BAND_DEG = 0.5
NBS_CONVERGED_BAND_DEG = 0.5
NBS_FINAL_WINDOW_S = 1.0


def _settle_from(t, x, final, band, window):
    outside = np.nonzero(np.abs(x - final) > band)[0]
    if len(outside) == 0:
        return 0.0
    if t[outside[-1]] > t[-1] - window:
        return None
    return float(t[outside[-1] + 1])


def _growth_rate(t, d, t0, window=0.25):
    """Slope of log(max |d| per window) over the last half of [t0, end] (1/s), or None."""
    sel = t >= t0
    if sel.sum() < 4 * window / (t[1] - t[0]):
        return None
    tt, dd = t[sel], np.abs(d[sel])
    edges = np.arange(tt[0], tt[-1] + 1e-9, window)
    peaks, mids = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        w = dd[(tt >= a) & (tt < b)]
        if len(w) and w.max() > 0:
            peaks.append(w.max())
            mids.append(0.5 * (a + b))
    h = len(peaks) // 2
    if len(peaks) - h < 2:
        return None
    return float(np.polyfit(mids[h:], np.log(peaks[h:]), 1)[0])


def nbs_link_metrics(trace):
    m = trace.meta
    t = trace["t"]
    last = t >= t[-1] - NBS_FINAL_WINDOW_S + 1e-9
    tips = [trace["theta1_tip"], trace["theta2_tip"]]
    joints = [trace["theta1"], trace["theta2"]]
    finite = all(np.all(np.isfinite(x)) for x in tips + joints)
    fin_tip = [float(np.mean(x[last])) for x in tips]
    fin_j = [float(np.mean(x[last])) for x in joints]
    settle = None
    if finite:
        s = [_settle_from(t, x, f, NBS_SETTLE_BAND_DEG, NBS_FINAL_WINDOW_S) for x, f in zip(tips, fin_tip)]
        settle = None if None in s else max(s)
    tgt_tip = m["target_tip_deg"]
    tgt_j = [m["theta_f_deg"], m["phi_f_deg"]]
    converged = bool(finite and m.get("diverged_at_s") is None and all(np.max(np.abs(x[last] - g)) <= NBS_CONVERGED_BAND_DEG
                                    for x, g in zip(tips + joints, list(tgt_tip) + tgt_j)))
    sw = m.get("switch_tick")
    xyz = m["target_xyz_m"]
    err = float(np.linalg.norm([float(trace[c][-1]) - v for c, v in zip(("tip_x", "tip_y", "tip_z"), xyz)]))
    growth = None
    if sw is not None and "delta_z" in trace:
        dmax = np.maximum(np.abs(trace["delta_y"]), np.abs(trace["delta_z"]))
        growth = _growth_rate(t, dmax, sw * m["dt"])
    out = {"settling_time_s": settle, "converged": converged,
           "switch_time_s": None if sw is None else float(sw * m["dt"]),
           "final_tip_error_m": err if math.isfinite(err) else None,
           "theta_f_deg": fin_j[0], "phi_f_deg": fin_j[1], "theta_tip_f_deg": fin_tip[0],
           "phi_tip_f_deg": fin_tip[1], "static_phi_f_deg": m["phi_f_deg"],
           "residual_pp_deg": float(max(np.ptp(x[last]) for x in tips)), "growth_rate_1_s": growth,
           "diverged_at_s": m.get("diverged_at_s")}
    if "cmd1" in trace:
        out["max_rate_cmd_rad_s"] = float(max(np.max(np.abs(trace["cmd1"])), np.max(np.abs(trace["cmd2"]))))
        out["max_u_rad_s2"] = float(max(np.max(np.abs(trace["u1"])), np.max(np.abs(trace["u2"]))))
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}


# The metrics of each plant, in the order run_metrics gives them (a study's table columns).
METRIC_NAMES = {
    "two_link": ("settling_time_s", "undershoot_deg", "overshoot_deg", "residual_pp_deg", "final_error_deg",
                 "target_deg"),
    "one_link": ("max_joint_error_deg", "max_output_error_deg", "max_tip_error_m", "final_joint_error_deg",
                 "final_tip_error_m", "eta_m"),
    "nbs_link": ("settling_time_s", "converged", "switch_time_s", "final_tip_error_m", "theta_f_deg",
                 "phi_f_deg", "residual_pp_deg"),
}


def metric_names(plant):
    """Names of run_metrics' values for a plant, in order."""
    try:
        return METRIC_NAMES[plant]
    except KeyError:
        raise ValueError(f"no metrics for plant {plant!r}") from None


def run_metrics(trace):
    """Metrics dict of a run (see module doc); floats, None where undefined."""
    plant = trace.meta.get("plant")
    if plant == "two_link":
        return two_link_metrics(trace)
    if plant == "one_link":
        return one_link_metrics(trace)
    if plant == "nbs_link":
        return nbs_link_metrics(trace)
    raise ValueError(f"no metrics for plant {plant!r}")
