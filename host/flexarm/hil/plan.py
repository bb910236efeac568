"""flexarm.hil.plan: the scenario layer as `flexarm hil` uses it (contract of flexarm.hil.scenario).

hil_plan(plant, controller, move_deg, duration_s, sets) -> HilPlan with
  plant_config    ["KEY=VALUE", ...] for `flexarm-plant run --config` (the scenario's plant)
  configure(c)    the node's parameters by name over CAN (flexarm.client.Client.set), the
                  controller mode of every joint (the same values SIL applies), and the
                  node's trace recorder armed as a stream (trace.stream) of the tick and
                  the reference of every joint
  start(c)        synchronised start of every joint's move at a future tick T (MOVE_AT_REQ,
                  then the staged MOVE_REQs), retried further ahead when answered late;
                  returns T. Row 0 of the scenario trace is node tick T - move_tick, as in
                  SIL (flexarm.sil.runner.NodeRun, which starts the moves the same way)
  ticks           run length
  drain(c)        during the run: upload the reference samples recorded since the last
                  call once there are REF_CHUNK of them (the node's ring holds TRACE_DEPTH)
  reference(c)    stop the record, upload the rest -> {tick: [rad per joint]}, every tick
  trace(log, T, ref)  flexarm.experiments.tracefile.Trace from the plant node's log (sim_plant.node
                  PlantNode.write_trace) and the reference: the columns, units and values
                  of the SIL trace (flexarm.experiments.tracefile.TraceRecorder)
  metrics(trace)  flexarm.experiments.metrics.run_metrics
The scenario itself is flexarm.experiments.scenario.make_scenario, exactly as `flexarm sim` builds it.
The reference columns come from the node's trace recorder (flexarm_protocol.codec SIG reference),
streamed: its ring holds TRACE_DEPTH samples, read in chunks while the run goes on, so a run
of any length has every reference. A chunk whose start the ring no longer holds is an error
(HilSetupError), never a silent gap.
"""
import math

import numpy as np

from flexarm.experiments import metrics as metrics_mod
from flexarm_protocol import codec as protocol
from flexarm_protocol.generated import TICK_HZ
from flexarm.experiments import scenario as scenario_mod
from flexarm.experiments.tracefile import TraceRecorder, read_trace_csv

DEG = 180.0 / math.pi
TRACE_DEPTH = 2048          # firmware/app/trace.h TRC_DEPTH
REF_CHUNK = TRACE_DEPTH // 2   # drain once this many samples wait: half the ring is the margin
TRACE_UPLOAD_PER_TICK = 4   # frames per tick: >= the channels, so an upload outruns the record
START_LEAD_TICKS = 100      # first try: start the moves this many ticks after the heartbeat's tick
START_TRIES = 4             # each late answer multiplies the lead by 4


class HilPlan:
    def __init__(self, sc):
        self.sc = sc
        self._reference, self._next = {}, 0
        self.plant_config = [f"{k}={v}" for k, v in sc.plant_config.items()]
        self.ticks = sc.ticks
        self.joints = len(sc.modes)

    def configure(self, client):
        for j in range(len(self.sc.modes)):   # idle-only parameters need the joint off
            client.mode(j, "idle")
        for name, value in self.sc.node_params.items():
            if name.startswith("ctl.mode."):
                continue
            client.set(name, value)
        for j, mode in enumerate(self.sc.modes):
            client.mode(j, mode)
        signals = [protocol.SIG_TICK] + [("reference", j) for j in range(self.joints)]
        client.set("trace.stream", True)
        client.set("trace.upload_per_tick", TRACE_UPLOAD_PER_TICK)
        client.trace_arm(["move"], signals=signals, length=TRACE_DEPTH, pretrigger=self.sc.move_tick, decimation=1)
        self._reference, self._next = {}, 0

    def start(self, client):
        from flexarm.client.node import MoveTooLate
        from flexarm.hil.errors import HilSetupError
        lead = START_LEAD_TICKS
        for _ in range(START_TRIES):
            tick = client.status(fresh=True)["tick"] + lead
            try:
                client.move_at([mv.joint for mv in self.sc.moves], tick)
                for mv in self.sc.moves:
                    client.move(mv.joint, mv.target_rad, duration_s=mv.duration_ticks / TICK_HZ)
                return tick
            except MoveTooLate:
                lead *= 4
        raise HilSetupError(f"the node answered every synchronised start late (last lead {lead // 4} ticks)")

    def drain(self, client, timeout=600.0, least=REF_CHUNK):
        """Upload the reference samples recorded since the last drain, if at least `least`."""
        from flexarm.hil.errors import HilSetupError
        count = client.trace_status()["samples"]
        if count - self._next < max(1, least):
            return
        if count - self._next > TRACE_DEPTH:
            raise HilSetupError(f"reference trace: samples {self._next}..{count - TRACE_DEPTH - 1} were "
                                f"overwritten before they were read (drain at least every {REF_CHUNK} ticks)")
        up = client.trace_upload(timeout=timeout, start=self._next)
        for i, k in enumerate(up["data"][0]):
            self._reference[k & 0xFFFFFFFF] = [up["data"][1 + j][i] / (1 << 27) for j in range(self.joints)]
        self._next += up["samples"]

    def reference(self, client, timeout=600.0):
        """Stop the streaming record and upload what was not drained yet."""
        from flexarm.hil.errors import HilSetupError
        st = client.trace_abort()
        if st["state"] != "done":
            raise HilSetupError(f"reference trace: the move never triggered it (state {st['state']})")
        self.drain(client, timeout=timeout, least=1)
        return dict(self._reference)

    def trace(self, plant_log_csv, start_tick, reference=None):
        return trace_from_plant_log(plant_log_csv, self.sc, start_tick - self.sc.move_tick, reference)

    def metrics(self, trace):
        return metrics_mod.run_metrics(trace)


def hil_plan(plant, controller, move_deg, duration_s, sets):
    """The plan of a scenario; UsageError (one line) for bad input or a configuration the
    firmware refuses. Every scenario runs on the node engine, so every one can run over CAN.
    move_deg: degrees per joint, or the --move text (flexarm.experiments.scenario.parse_move)."""
    if isinstance(sets, (list, tuple)):
        sets = scenario_mod.parse_sets(sets)
    move = move_deg if isinstance(move_deg, str) else tuple(move_deg)
    return HilPlan(scenario_mod.make_scenario(plant, controller, move, duration_s, sets))


def scenario_meta(sc, engine="hil"):
    """The trace meta of a scenario, as flexarm.sil.runner records it."""
    from flexarm.sil.runner import _meta
    return _meta(sc, sc.make_plant(), engine)


def trace_from_plant_log(path, sc, first_tick, reference=None):
    """Plant node log (PlantNode.write_trace) -> the scenario Trace: rows of node ticks
    first_tick .. first_tick + sc.ticks - 1, renumbered from 0 (row move_tick = the start
    tick), built by the recorder SIL uses. reference: {node tick: [rad per joint]}."""
    from flexarm.hil.errors import HilSetupError
    log = read_trace_csv(path)
    ticks = log["tick"].astype(np.int64)
    rows = {int(k): i for i, k in enumerate(ticks)}
    missing = [k for k in (first_tick, first_tick + sc.ticks - 1) if k not in rows]
    if missing:
        raise HilSetupError(f"plant log {path}: ticks {first_tick}..{first_tick + sc.ticks - 1} "
                            f"not all recorded (it has {int(ticks[0])}..{int(ticks[-1])})")
    plant = sc.make_plant()
    n = plant.joint_count
    counter = log["sync_counter"].astype(np.int64)
    rec = TraceRecorder(plant, scenario_meta(sc))
    for i in range(sc.ticks):
        k = first_tick + i
        r = rows[k]
        if counter[r] != k % 15:   # plant tick == node tick (SYNC counter = tick mod 15)
            raise HilSetupError(f"plant log {path}: tick {k} answered SYNC counter {counter[r]}, "
                                f"not {k % 15}: the plant's ticks are not the node's")
        state = [log[c][r] for c in plant.TRACE_COLUMNS]
        rec.record_row(i, state, [log[f"encoder_j{j}"][r] for j in range(1, n + 1)],
                       [log[f"accel_j{j}"][r] for j in range(1, n + 1)], [log[f"dac_j{j}"][r] for j in range(1, n + 1)],
                       (reference or {}).get(k))
    tr = rec.trace()
    tr.meta["engine"] = "hil"
    tr.meta["hil_first_tick"] = int(first_tick)
    return tr


def read_scenario_trace(path, sc):
    """A trace CSV written by `flexarm sim/hil --trace` with the scenario's meta (for metrics)."""
    tr = read_trace_csv(path)
    tr.meta.update(scenario_meta(sc))
    return tr
