"""flexarm.scenarios: the scenario layer as `flexarm hil` uses it (contract of flexarm.hil_scenario).

hil_plan(plant, controller, move_deg, duration_s, sets) -> HilPlan with
  plant_config    ["KEY=VALUE", ...] for `flexarm-plant run --config` (the scenario's plant)
  configure(c)    the node's parameters by name over CAN (flexarm.client.Client.set), then
                  the controller mode of every joint (the same values SIL applies)
  start(c)        one move per joint to the scenario's target over its move time
  ticks           run length
  metrics(path)   flexarm.metrics.run_metrics of the plant's true-state trace CSV
The scenario itself is flexarm.scenario.make_scenario, exactly as `flexarm sim` builds it.
"""
import math

import numpy as np

from . import metrics as metrics_mod
from . import scenario as scenario_mod
from .tracefile import Trace

DEG = 180.0 / math.pi


class HilPlan:
    def __init__(self, sc):
        self.sc = sc
        self.plant_config = [f"{k}={v}" for k, v in sc.plant_config.items()]
        self.ticks = sc.ticks

    def configure(self, client):
        for j in range(len(self.sc.modes)):   # idle-only parameters need the joint off
            client.mode(j, "idle")
        for name, value in self.sc.node_params.items():
            if name.startswith("ctl.mode."):
                continue
            client.set(name, value)
        for j, mode in enumerate(self.sc.modes):
            client.mode(j, mode)

    def start(self, client):
        for mv in self.sc.moves:
            client.move(mv.joint, mv.target_rad, duration_s=mv.duration_ticks / 1000.0)

    def trace(self, plant_trace_csv):
        return trace_from_plant_csv(plant_trace_csv, self.sc)

    def metrics(self, plant_trace_csv):
        return metrics_mod.run_metrics(self.trace(plant_trace_csv))


def hil_plan(plant, controller, move_deg, duration_s, sets):
    if isinstance(sets, (list, tuple)):
        sets = scenario_mod.parse_sets(sets)
    return HilPlan(scenario_mod.make_scenario(plant, controller, tuple(move_deg), duration_s, sets))


def trace_from_plant_csv(path, sc):
    """sim_plant Trace.to_csv output (SI, header without units) -> flexarm Trace for metrics.

    Over CAN the moves start whenever the requests arrive, so the run is aligned on the
    data: the move starts at the first row where a joint leaves its initial angle (the arm
    rests until then), and the trace is cut to the scenario's length with the move at the
    same row as in SIL (scenario.move_tick)."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    joints = ["theta"] if sc.plant == "one_link" else ["theta1", "theta2"]
    n = len(np.atleast_1d(data["t"]))
    moved = np.zeros(n, dtype=bool)
    for jn in joints:
        th = np.asarray(data[jn], dtype=float)
        moved |= np.abs(th - th[0]) > 1e-9
    first = int(np.argmax(moved)) if moved.any() else 0
    lo = max(0, first - sc.move_tick)     # row `first` is the first state after command(move tick)
    lo = max(0, lo - 1) if first > 0 else 0
    hi = min(n, lo + sc.ticks)
    col = lambda name: np.asarray(data[name], dtype=float)[lo:hi]  # noqa: E731
    dt = float(data["t"][1] - data["t"][0]) if n > 1 else 0.001
    cols, out = [("t", "s")], {"t": np.arange(hi - lo) * dt}
    for jn in joints:
        cols.append((jn, "deg"))
        out[jn] = col(jn) * DEG
    for c in ("tip_x", "tip_y"):
        cols.append((c, "m"))
        out[c] = col(c)
    if sc.plant == "two_link":
        cols.append(("endpoint", "deg"))
        out["endpoint"] = np.degrees(np.arctan2(out["tip_y"], out["tip_x"]))
    else:
        cols.append(("y_eta", "deg"))
        out["y_eta"] = out["theta"]
        if sc.eta_m > 0:
            import sim_plant
            p = sim_plant.make_plant("one_link", **sc.plant_config)
            phi = np.ravel(p.mode_set.phi(np.array([sc.eta_m / p.length])))
            w = sum(col(f"delta{i + 1}") * phi[i] for i in range(len(phi)))
            out["y_eta"] = (np.radians(out["theta"]) + w / sc.eta_m) * DEG
    meta = sc.describe()
    meta.update(sc.meta)
    meta.update({"move_tick": sc.move_tick, "dt": dt, "move_ticks": [m.duration_ticks for m in sc.moves],
                 "profile": [m.profile for m in sc.moves], "eta_m": sc.eta_m, "engine": "hil",
                 "hil_first_motion_row": first})
    return Trace(cols, out, meta)
