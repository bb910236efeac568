"""flexarm.hil.plan: the scenario layer as `flexarm hil` uses it (contract of flexarm.hil.scenario).

hil_plan(plant, controller, move_deg, duration_s, sets) -> HilPlan with
  plant_config    ["KEY=VALUE", ...] for `flexarm-plant run --config` (the scenario's plant)
  configure(c)    the node's configuration over CAN, Scenario.node_configuration as SIL's node
                  engine writes it (joints idle, a design block's words by id with
                  Client.set_word, the parameters by name with Client.set), the controller
                  mode of every joint, and the node's trace recorder armed as a stream
                  (trace.stream) of the tick and the reference of every joint
  start(c)        synchronised start of every joint's move at a future tick T (MOVE_AT_REQ,
                  then the staged MOVE_REQs), retried further ahead when answered late;
                  returns T. Row 0 of the scenario trace is node tick T - move_tick, as in
                  SIL (flexarm.sil.runner.NodeRun, which starts the moves the same way).
                  A scenario without moves (nbs_link / coarse_fine) starts with its mode
                  switch instead: configure leaves the joints idle and records the law's
                  phase (trace signal cf_phase) as a fourth channel; start triggers the
                  record, sets every joint's mode with one MODE_REQ (joint all) and reads the
                  tick F of the law's first step from the phase: T = F + 1 (SIL's first
                  step in the mode is row move_tick - 1). The trace's meta switch_tick (eq. 70)
                  comes from the same phase, so the metrics are SIL's. The start tick is not
                  chosen, so the law's update schedule (tick mod ctl.period_ticks) equals
                  SIL's only at Delta t = 1 ms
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
import time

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

    @property
    def mode_start(self):
        """A scenario without moves (coarse_fine) starts with its mode switch: the law runs
        from the first step in the mode (SIL: the step of tick move_tick - 1)."""
        return not self.sc.moves

    def configure(self, client):
        for kind, key, value in self.sc.node_configuration():   # as SIL's node engine
            if kind == "mode":
                client.mode(key, value)
            elif kind == "word":
                client.set_word(key, value)
            else:
                client.set(key, value)
        signals = [protocol.SIG_TICK] + [("reference", j) for j in range(self.joints)]
        if self.mode_start:   # the coarse/fine phase tells the tick the law started
            signals.append(("cf_phase", 0))
        else:
            for j, mode in enumerate(self.sc.modes):
                client.mode(j, mode)
        client.set("trace.stream", True)
        client.set("trace.upload_per_tick", TRACE_UPLOAD_PER_TICK)
        client.trace_arm(["move"], signals=signals, length=TRACE_DEPTH, pretrigger=self.sc.move_tick, decimation=1)
        self._reference, self._phase, self._next = {}, {}, 0

    def start(self, client):
        if self.mode_start:
            return self._start_mode(client)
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

    def _start_mode(self, client, timeout_s=120.0):
        """Start the record (trigger request), switch every joint to its mode with one
        MODE_REQ (joint all: the same step for both, as SIL), and find the first step of the
        law in the recorded coarse/fine phase: tick F. Returns F + 1, the tick of row
        move_tick (row 0 = F - (move_tick - 1), the IDLE step SIL runs first)."""
        from flexarm.hil.errors import HilSetupError
        modes = set(self.sc.modes)
        if len(modes) != 1:
            raise HilSetupError(f"a start by mode switch needs one mode for every joint, not {self.sc.modes}")
        client.trace_trigger()
        deadline = time.monotonic() + timeout_s
        # the record must hold row 0 (the step before the law's first): let move_tick steps
        # pass in it first (a node that answers several requests per tick, as the SIL rig,
        # could otherwise take the mode with the trigger's step)
        while client.trace_status()["samples"] < self.sc.move_tick:
            if time.monotonic() > deadline:
                raise HilSetupError(f"the trace record did not start within {timeout_s:.0f} s of its trigger")
            time.sleep(0.01)
        client.mode("all", modes.pop())
        while True:
            self.drain(client, least=1)
            started = [k for k, ph in self._phase.items() if ph != 0]
            if started:
                return min(started) + 1
            if time.monotonic() > deadline:
                raise HilSetupError(f"the coarse/fine law did not start within {timeout_s:.0f} s of the mode switch")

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
            if self.mode_start:
                self._phase[k & 0xFFFFFFFF] = up["data"][1 + self.joints][i]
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
        first = start_tick - self.sc.move_tick
        tr = trace_from_plant_log(plant_log_csv, self.sc, first, reference)
        if self.mode_start:   # the coarse->fine switch (eq. 70), row numbered as SIL's meta switch_tick
            fine = sorted(k for k, ph in self._phase.items() if ph == CF_PHASE_FINE and first <= k < first + self.ticks)
            tr.meta["switch_tick"] = fine[0] - first if fine else None
        return tr

    def metrics(self, trace):
        return metrics_mod.run_metrics(trace)


CF_PHASE_FINE = 2          # firmware/core/cfine.h CF_PHASE_FINE (trace signal cf_phase)


def hil_plan(plant, controller, move_deg, duration_s, sets):
    """The plan of a scenario; UsageError (one line) for bad input or a configuration the
    firmware refuses. Every scenario runs on the node engine, so every one can run over CAN.
    move_deg: degrees per joint, or the --move text (flexarm.experiments.scenario.parse_move)."""
    if isinstance(sets, (list, tuple)):
        sets = scenario_mod.parse_sets(sets)
    move = move_deg if move_deg is None or isinstance(move_deg, str) else tuple(move_deg)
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
