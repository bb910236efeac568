"""flexarm.sil.run(scenario): software in the loop, the C firmware stepped against sim_plant.

Each tick k (DESIGN.md "The tick", lockstep):
  plant.sample()            raw readings at t_k (encoder counts, accelerometer ADC)
  edge: raw -> SI           the node's conversions (firmware/app/node.c node_angle_q27,
                            node_tip_acc_q24), in integers with the node's parameters
  ctl_step(k)               firmware/core/ctl.h through ctypes (flexarm.binding.ctl)
  edge: SI -> DAC           node.c node_dac (dac_per_unit Q16, round, clamp dac_limit)
  plant.advance(dac)        physics over [t_k, t_k+1)

Two engines, one result:
  node   (default) the firmware node itself, build/host/libflexarm_node.so through
         flexarm.binding.node: node_step(k) does the edge and ctl_step, with the scenario's
         parameters set by name through the parameter service -- the code path of the
         CAN node, so a lockstep HIL run of the scenario can equal SIL bit for bit.
  core   ctl_step directly with the edge functions below (integer transcriptions of
         node.c, tested equal to node_step): the reference the node engine is checked
         against.
With the plant's modal_sensor (inversion_cl), both take joint 0's modal state as the
plant node's SENSOR_MODAL frames carry it (sim_plant.devices.ModalSensor); with the
scenario's tachometer (use_tacho: SENSOR_AUX, node.aux_enable) the joint rate from its
ADC counts, converted as node.c does (conv.tach_per_count).
tests/python/sil/test_silrun.py checks that both engines give the same DAC codes.
"""
from sim_plant.devices import ModalSensor

from flexarm.binding import ctl as core_ctl
from flexarm_protocol import params as prm
from flexarm.design.ctl_config import MODE_ID
from flexarm.experiments.tracefile import TraceRecorder


def _rshift_round(x, s):
    """fx_rshift_round64: floor(x / 2^s + 1/2) (ties toward +inf)."""
    return (x >> s) + ((x >> (s - 1)) & 1) if s else x


def _sat32(x):
    return max(-(1 << 31), min((1 << 31) - 1, x))


def _wrap32(x):
    x &= 0xFFFFFFFF
    return x - (1 << 32) if x >= 1 << 31 else x


class EdgeConverter:
    """The node's device edge for joint j with the node's raw parameter values."""

    def __init__(self, node_params, joint):
        raw = {}
        for name in ("conv.enc_rad_per_count", "conv.enc_offset", "conv.acc_per_count", "conv.acc_offset",
                     "amp.dac_per_unit", "amp.dac_limit", "amp.type"):
            full = f"{name}.j{joint + 1}"
            p = prm.lookup(full)
            v = node_params.get(full, p.default)
            raw[name] = p.to_raw(v)
        self.rad_per_count = raw["conv.enc_rad_per_count"]     # Q32
        self.enc_offset = raw["conv.enc_offset"]
        self.acc_per_count = raw["conv.acc_per_count"]         # Q24
        self.acc_offset = raw["conv.acc_offset"]
        self.dac_per_unit = raw["amp.dac_per_unit"]            # Q16
        self.dac_limit = raw["amp.dac_limit"]
        self.cmd_q = 24 if raw["amp.type"] == 0 else 20

    def angle_q27(self, enc):
        d = _wrap32(enc - self.enc_offset)
        return _sat32(_rshift_round(d * self.rad_per_count, 32 - 27))

    def tip_acc_q24(self, adc):
        return _sat32((adc - self.acc_offset) * self.acc_per_count)

    def dac(self, cmd):
        d = _sat32(_rshift_round(cmd * self.dac_per_unit, self.cmd_q + 16))
        return max(-self.dac_limit, min(self.dac_limit, d))


class SilRun:
    """One scenario run in process. `run()` -> flexarm.experiments.tracefile.Trace."""

    def __init__(self, scenario):
        self.sc = scenario
        self.plant = scenario.make_plant()
        self.ctl = core_ctl.Controller(scenario.ctl_config)
        self.edges = [EdgeConverter(scenario.node_params, j) for j in range(self.plant.joint_count)]
        self.recorder = TraceRecorder(self.plant, _meta(scenario, self.plant, "core"))
        self.tach_per_count = [prm.lookup(f"conv.tach_per_count.j{j + 1}").to_raw(
            scenario.node_params.get(f"conv.tach_per_count.j{j + 1}", prm.lookup(f"conv.tach_per_count.j{j + 1}").default))
            for j in range(self.plant.joint_count)]

    def _modal(self, inp):
        for i, (d, r, _sat) in enumerate(ModalSensor.counts(*self.plant.modal_state())):
            inp.delta[i], inp.delta_dot[i] = d, r
        return core_ctl.IN_MODAL

    def run(self, progress=None):
        sc, plant, ctl = self.sc, self.plant, self.ctl
        n = plant.joint_count
        inp, out = ctl.inputs, ctl.outputs
        cf = sc.ctl_config.cf is not None
        cf_log = []
        diverge = sc.meta.get("diverge_m")   # stop a run whose tip deflection passes this (m)
        step = ctl.step_raw
        valid_base = 0
        for j in range(n):
            valid_base |= core_ctl.in_theta(j) | core_ctl.in_acc(j)
        for k in range(sc.ticks):
            if k == sc.move_tick - 1:   # step 0 ran IDLE (references = measured angles)
                for j, mode in enumerate(sc.modes):
                    ctl.set_mode(j, MODE_ID[mode], k)
            if k == sc.move_tick:
                for mv in sc.moves:
                    ctl.move(mv.joint, mv.target_rad, mv.duration_ticks, mv.profile, k)
            r = plant.sample()
            for j in range(n):
                e = self.edges[j]
                inp.theta[j] = e.angle_q27(r.encoder[j])
                inp.tip_acc[j] = e.tip_acc_q24(r.accel[j])
            valid = valid_base
            if sc.use_modal_state:
                valid |= self._modal(inp)
            trk = getattr(r, "tracker", None)
            if trk is not None:   # the node's edge: counts of 2^-11 m -> m Q24 (exact)
                for i in range(3):
                    inp.tracker[i] = int(trk[i]) << (core_ctl.TRACKER_Q - TRACKER_LSB_BITS)
                valid |= core_ctl.IN_TRACKER
            if sc.use_tacho:   # node.c: rate = sat32(tach * conv.tach_per_count), Q24
                for j in range(n):
                    inp.omega[j] = _sat32(r.tacho[j] * self.tach_per_count[j])
                    if self.tach_per_count[j] != 0:
                        valid |= core_ctl.in_omega(j)
            inp.valid = valid
            rc = step(k)
            if rc != 0:
                raise core_ctl.CtlError("ctl_step", rc)
            dac = [self.edges[j].dac(out.j[j].cmd) for j in range(n)]
            ref = [out.j[j].theta_ref / (1 << 27) for j in range(n)]
            self.recorder.record(r, dac, ref)
            if diverge is not None and k % 100 == 0 and _diverged(plant, diverge):
                self.recorder.meta["diverged_at_s"] = k * plant.dt
                if cf:
                    o = out.cf
                    cf_log.append((o.phase, o.update, o.u[0], o.u[1], out.j[0].est_theta, out.j[1].est_theta,
                                   out.j[0].cmd, out.j[1].cmd))
                break
            if cf:
                o = out.cf
                cf_log.append((o.phase, o.update, o.u[0], o.u[1], out.j[0].est_theta, out.j[1].est_theta,
                               out.j[0].cmd, out.j[1].cmd))
            plant.advance(dac)
            if progress is not None and k % 500 == 0:
                progress(k, sc.ticks)
        trace = self.recorder.trace()
        if cf:
            add_cf_columns(trace, cf_log)
        return trace


def _diverged(plant, limit):
    row = plant.trace.rows[-1]
    cols = plant.TRACE_COLUMNS
    vals = [row[cols.index(c)] for c in ("tip_uy", "tip_uz") if c in cols]
    return any(not (abs(v) < limit) for v in vals)


TRACKER_LSB_BITS = 11   # SENSOR_TRACKER: counts of 2^-11 m (protocol/flexarm.dbc)
CF_COLUMNS = (("cf_phase", "1", 1.0), ("cf_update", "1", 1.0), ("u1", "rad/s^2", 2.0 ** -20),
              ("u2", "rad/s^2", 2.0 ** -20), ("est_theta1", "deg", 2.0 ** -27 * 180 / 3.141592653589793),
              ("est_theta2", "deg", 2.0 ** -27 * 180 / 3.141592653589793), ("cmd1", "rad/s", 2.0 ** -24),
              ("cmd2", "rad/s", 2.0 ** -24))


def add_cf_columns(trace, rows):
    """The coarse/fine block's per-tick outputs as trace columns: phase (0 off, 1 coarse, 2
    fine), update ticks, the held accelerations u, the estimated joint angles, the rate commands."""
    import numpy as np
    arr = np.array(rows, dtype=float).reshape(len(rows), len(CF_COLUMNS))
    for i, (name, unit, scale) in enumerate(CF_COLUMNS):
        trace.columns.append((name, unit))
        trace.data[name] = arr[:, i] * scale
    fine = np.nonzero(arr[:, 0] == 2)[0]
    trace.meta["switch_tick"] = int(trace["tick"][fine[0]]) if len(fine) else None


class NodeRun:
    """The scenario through the firmware node library (node_step), lockstep."""

    SIG_REFERENCE = 8

    def __init__(self, scenario):
        from flexarm.binding.node import SilNode
        self.sc = scenario
        self.plant = scenario.make_plant()
        self.node = node = SilNode()
        for kind, key, value in scenario.node_configuration():
            if kind == "mode":
                st = node.set_mode(key, value)
            elif kind == "word":
                st, _ = node.param_op("set", key, value)
            else:
                st = node.set(key, value)
            if st != 0:
                raise RuntimeError(f"node refused {kind} {key}={value} (status {st})")
        self.recorder = TraceRecorder(self.plant, _meta(scenario, self.plant, "node"))

    def _set(self, name, value):
        st = self.node.set(name, value)
        if st != 0:
            raise RuntimeError(f"node refused {name}={value} (status {st})")

    def run(self, progress=None):
        sc, plant, node = self.sc, self.plant, self.node
        n = plant.joint_count
        valid = (1 << n) - 1
        for k in range(sc.ticks):
            r = plant.sample()
            modal = None
            if sc.use_modal_state:   # what the plant node's SENSOR_MODAL frames carry
                modal = [(d, v) for d, v, _sat in ModalSensor.counts(*plant.modal_state())]
            tach = (list(r.tacho) + [0] * (3 - n)) if sc.use_tacho else (0, 0, 0)
            dac, flags = node.step(k, list(r.encoder) + [0] * (3 - n), list(r.accel) + [0] * (3 - n), valid,
                                   tach=tach, modal=modal, tracker=getattr(r, "tracker", None))
            codes = [0 if (flags >> (j + 1)) & 1 else dac[j] for j in range(n)]
            ref = [node.signal(16 * j + self.SIG_REFERENCE) / (1 << 27) for j in range(n)]
            self.recorder.record(r, codes, ref)
            if k == sc.move_tick - 2:   # after the IDLE step 0: references = measured angles
                for j, mode in enumerate(sc.modes):
                    st = node.set_mode(j, mode)
                    if st != 0:
                        raise RuntimeError(f"node refused mode {mode} for joint {j} (status {st})")
                # synchronised start at move_tick (MOVE_AT_REQ + staged moves), as `flexarm hil` does
                st = 0
                if sc.moves:
                    st, _ = node.move_at(sum(1 << mv.joint for mv in sc.moves), sc.move_tick)
                if st != 0:
                    raise RuntimeError(f"node refused the start at tick {sc.move_tick} (status {st})")
                for mv in sc.moves:
                    st = node.move(mv.joint, mv.target_rad, mv.duration_ticks)
                    if st != 0:
                        raise RuntimeError(f"node refused the move of joint {mv.joint} (status {st})")
            plant.advance(codes)
            if progress is not None and k % 500 == 0:
                progress(k, sc.ticks)
        return self.recorder.trace()


def _meta(scenario, plant, engine):
    meta = scenario.describe()
    meta.update(scenario.meta)
    meta.update({"move_tick": scenario.move_tick, "dt": plant.dt, "engine": engine,
                 "move_ticks": [m.duration_ticks for m in scenario.moves],
                 "profile": [m.profile for m in scenario.moves], "eta_m": scenario.eta_m})
    return meta


def runner(scenario, engine=None):
    engine = engine or scenario.engine
    if engine == "node":
        return NodeRun(scenario)
    if engine == "core":
        return SilRun(scenario)
    raise ValueError(f"unknown SIL engine {engine!r}")


def run(scenario, progress=None, engine=None):
    """Run the scenario (engine: scenario.engine by default) -> Trace."""
    return runner(scenario, engine).run(progress)

