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
    return math.degrees(math.atan2(l1 * math.sin(a) + l2 * math.sin(a + b), l1 * math.cos(a) + l2 * math.cos(a + b)))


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


# The metrics of each plant, in the order run_metrics gives them (a study's table columns).
METRIC_NAMES = {
    "two_link": ("settling_time_s", "undershoot_deg", "overshoot_deg", "residual_pp_deg", "final_error_deg",
                 "target_deg"),
    "one_link": ("max_joint_error_deg", "max_output_error_deg", "max_tip_error_m", "final_joint_error_deg",
                 "final_tip_error_m", "eta_m"),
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
    raise ValueError(f"no metrics for plant {plant!r}")
