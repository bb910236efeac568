"""The plant as CAN nodes: the sensor nodes and the amplifier (drive) nodes of the bench.

Per tick (DESIGN.md, "The tick"): SYNC(k) from the firmware -> the plant first applies
the command it holds (COMMAND(k-1), zero-order hold) over [t_{k-1}, t_k), then answers
with SENSOR_J<j> frames sampled at t_k (counter = the SYNC's counter), optionally
SENSOR_AUX_J<j> (tachometer, strain), with the plant's modal_sensor the link's modal
state as SENSOR_MODAL_M<i> (devices.ModalSensor), and on the ticks the NBS link's tracker
measures, its end-point position as SENSOR_TRACKER (devices.Tracker3D). COMMAND(k)
frames are checked (length, CRC, counter = the counter of the SYNC last answered, DAC
range) before they reach the amplifiers; a bad one is counted and not applied (the
previous command stays). The drives zero their output after DRIVE_WATCHDOG_TICKS ticks
without a good COMMAND, and for a tick that got two good COMMANDs (a second node uses the
firmware's id).

Fault injection (the fault table of docs/faults.md): sim_plant.faults; `faults=` SPEC strings, add_fault(SPEC) and
clear_faults() while running. The hooks: sensor values before framing, sensor frames
before sending (drop/delay/duplicate/reorder/corrupt, silent node), COMMAND as received,
DAC codes as applied, impostor frames after the answer.

Lockstep: exactly one physics tick per SYNC, every SYNC answered. Real time: the same
stepping, but when SYNCs queued up (the plant fell behind) only the newest is answered.
python-can only: works on 'virtual' (unit tests) and 'socketcan' (vcan0, can0).
"""
import time

import can

from flexarm_protocol import e2e, codec as protocol

from .devices import ModalSensor
from .faults import FaultSet

SENSOR_STATUS_ACCEL_OVER = 0x1
MODAL_FRAMES = 4          # SENSOR_MODAL_M1..M3 (the firmware's CTL_MAX_MODES)


class PlantNode:
    """Serve `plant` (sim_plant.Plant) on `bus` (a python-can Bus)."""

    # the drives zero their output after this many ticks without a good COMMAND
    DRIVE_WATCHDOG_TICKS = 3

    def __init__(self, plant, bus, lockstep=True, aux=False, faults=(), second_bus=None):
        self.plant = plant
        self.bus = bus
        # fault injection (sim_plant.faults); second_bus: where the impostor sends from
        self.faults = FaultSet()
        self.second_bus = second_bus
        self.cmd_missing_run = 0                # ticks in a row without a good COMMAND
        self.cmd_conflict = False               # two commands for one tick (a second node)
        self.lockstep = lockstep
        self.aux = aux or bool(plant.config.get("aux_frames"))
        self.joints = plant.joint_count
        self.command = [0] * self.joints       # DAC codes held by the amplifiers
        self.flags = 0
        self.started = False
        self.sync_rx = e2e.E2EReceiver(max_delta=14)
        self.cmd_rx = e2e.E2EReceiver(max_delta=2)
        self.last_sync_counter = None
        self.cmd_for_tick = False               # a good COMMAND arrived for the last SYNC
        self.stats = {"syncs": 0, "syncs_bad": 0, "syncs_skipped": 0, "commands_applied": 0,
                      "commands_bad": 0, "commands_missing": 0, "commands_late": 0,
                      "safe_ticks": 0, "frames_sent": 0, "commands_conflict": 0,
                      "drive_watchdog_ticks": 0}
        self.command_log = []                   # (tick, dac codes applied, flags)
        self.readings_log = {}                  # tick -> (SYNC counter, SensorReadings answered)
        self._ids = {protocol.can_id("SYNC"): "SYNC", protocol.can_id("COMMAND"): "COMMAND"}
        self._sync_len = protocol.database().get_message_by_name("SYNC").length
        self._cmd_len = protocol.database().get_message_by_name("COMMAND").length
        for spec in faults:
            self.add_fault(spec)

    # ---- faults (sim_plant.faults SPEC strings) ----
    def add_fault(self, spec, start=None):
        """Inject a fault from the next tick on (or from plant tick `start`)."""
        f = self.faults.add(spec, now=self.plant.tick)
        if start is not None:
            f.start = start
        return f

    def clear_faults(self):
        self.faults.clear()

    def drop_logs(self):
        """Forget the instrumentation of the ticks before the current one: the plant trace,
        command_log, readings_log and the fault log (a long run, the soak, stays flat in
        memory; write_trace then covers the ticks from here on)."""
        now = self.plant.tick
        self.plant.trace.drop_before(now)
        self.command_log = [e for e in self.command_log if e[0] >= now]
        self.readings_log = {k: v for k, v in self.readings_log.items() if k >= now}
        del self.faults.log[:]

    # ---- frames ----
    def _send(self, name, signals, counter, joint=None):
        fid, data = protocol.encode(name, signals, counter=counter)
        frames = [(fid, data)]
        if joint is not None and self.faults:
            frames = self.faults.sensor_frame(self.plant.tick, joint, fid, data)
        for fid, data in frames:
            self._send_raw(fid, data)

    def _send_raw(self, fid, data, bus=None):
        (bus or self.bus).send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        self.stats["frames_sent"] += 1

    def _answer(self, counter):
        r = self.plant.sample()
        self.readings_log[r.tick] = (counter, r)
        limit = 32767
        tick = self.plant.tick
        if self.faults:
            self.faults.now = tick
            if self.faults.silent(tick):
                return
            for fid, data in self.faults.released(tick, after=False):
                self._send_raw(fid, data)
        for j in range(self.joints):
            enc, acc = r.encoder[j], r.accel[j]
            if self.faults:
                enc, acc = self.faults.sensor_values(tick, j, enc, acc)
            status = SENSOR_STATUS_ACCEL_OVER if abs(acc) >= limit else 0
            enc = ((enc + (1 << 31)) % (1 << 32)) - (1 << 31)
            self._send(f"SENSOR_J{j + 1}", {"Status": status, "Encoder": enc, "Accel": acc}, counter, joint=j)
        if self.faults:
            for fid, data in self.faults.released(tick, after=True):
                self._send_raw(fid, data)
        if self.aux:
            for j in range(self.joints):
                self._send(f"SENSOR_AUX_J{j + 1}", {"Tach": r.tacho[j], "Strain": r.strain[j]}, counter)
        tracker = getattr(r, "tracker", None)
        if tracker is not None:   # the NBS link's end-point tracker (its own period)
            self._send("SENSOR_TRACKER", {"Status": r.tracker_status, "X": tracker[0],
                                          "Y": tracker[1], "Z": tracker[2]}, counter)
        if self.plant.config.get("modal_sensor"):
            for i, (dq, rq, sat) in enumerate(ModalSensor.counts(*self.plant.modal_state())[:MODAL_FRAMES]):
                self._send(f"SENSOR_MODAL_M{i + 1}", {"Status": 1 if sat else 0, "Delta": dq, "DeltaDot": rq}, counter)

    def on_sync(self, data, newest=True):
        cls = self.sync_rx.check(protocol.can_id("SYNC"), data, self._sync_len)
        if cls in (e2e.E2EClass.WRONG, e2e.E2EClass.REPEATED):
            self.stats["syncs_bad"] += 1
            return
        self.stats["syncs"] += 1
        if self.started:
            if not self.cmd_for_tick:
                self.stats["commands_missing"] += 1
                self.cmd_missing_run += 1
            else:
                self.cmd_missing_run = 0
            if self.cmd_conflict or self.cmd_missing_run >= self.DRIVE_WATCHDOG_TICKS:
                # two sources of COMMAND, or the firmware silent: the drives go to 0 V
                self.command = [0] * self.joints
                self.stats["drive_watchdog_ticks"] += 1
            self.cmd_conflict = False
            self.command_log.append((self.plant.tick, tuple(self.command), self.flags))
            if self.flags & protocol.CMD_SAFE:
                self.stats["safe_ticks"] += 1
            self.plant.advance(list(self.command))
        self.started = True
        self.last_sync_counter = e2e.counter_of(data)
        self.cmd_for_tick = False
        if newest or self.lockstep:
            self._answer(self.last_sync_counter)
        else:
            self.stats["syncs_skipped"] += 1
        if self.faults:
            for fid, data in self.faults.extra_frames(self.plant.tick, self.last_sync_counter):
                self._send_raw(fid, data, bus=self.second_bus)

    def on_command(self, data):
        fid = protocol.can_id("COMMAND")
        if self.faults:
            data = self.faults.command_in(self.plant.tick, data)
        cls = self.cmd_rx.check(fid, data, self._cmd_len)
        if (self.cmd_for_tick and cls != e2e.E2EClass.WRONG
                and e2e.counter_of(data) == self.last_sync_counter):
            # a second well-formed COMMAND for this tick: two senders, trust neither
            self.cmd_conflict = True
            self.stats["commands_conflict"] += 1
        ok = cls in (e2e.E2EClass.OK, e2e.E2EClass.LOST_SOME) and self.started
        if ok and e2e.counter_of(data) != self.last_sync_counter:
            ok = False
            self.stats["commands_late"] += 1
        if ok and self.cmd_for_tick:
            ok = False  # a second command for the same tick (counted above)
        values = protocol.decode("COMMAND", data) if ok else None
        if ok:
            dacs = [values[f"Dac{j + 1}"] for j in range(self.joints)]
            if any(not -32767 <= d <= 32767 for d in dacs):
                ok = False
        if not ok:
            self.stats["commands_bad"] += 1
            return
        flags = values["Flags"]
        # amplifier disabled (zero torque) or zero command: the drive gets 0 V
        if self.faults:
            dacs = self.faults.amplifier(self.plant.tick, dacs)
        self.command = [0 if flags >> (j + 1) & 1 else dacs[j] for j in range(self.joints)]
        self.flags = flags
        self.cmd_for_tick = True
        self.stats["commands_applied"] += 1

    def handle(self, msg, newest=True):
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
            return
        kind = self._ids.get(msg.arbitration_id)
        if kind == "SYNC":
            self.on_sync(bytes(msg.data), newest)
        elif kind == "COMMAND":
            self.on_command(bytes(msg.data))

    # ---- loop ----
    def run(self, max_ticks=0, idle_timeout=0.0, stop=lambda: False, poll=0.05):
        """Serve until `max_ticks` SYNCs were answered, no SYNC came for `idle_timeout`
        seconds after the first one (0 = wait forever), or stop() is true."""
        last = time.monotonic()
        while not stop():
            msg = self.bus.recv(timeout=poll)
            if msg is None:
                if idle_timeout and self.started and time.monotonic() - last > idle_timeout:
                    break
                continue
            newest = True
            if not self.lockstep and msg.arbitration_id == protocol.can_id("SYNC"):
                # real time: look ahead for newer SYNCs queued behind this one
                pending = []
                nxt = self.bus.recv(timeout=0)
                while nxt is not None:
                    pending.append(nxt)
                    nxt = self.bus.recv(timeout=0)
                if any(p.arbitration_id == msg.arbitration_id for p in pending):
                    newest = False
                self.handle(msg, newest)
                for i, p in enumerate(pending):
                    later = any(q.arbitration_id == p.arbitration_id for q in pending[i + 1:])
                    self.handle(p, not later)
            else:
                self.handle(msg, newest)
            if msg.arbitration_id == protocol.can_id("SYNC"):
                last = time.monotonic()
            if max_ticks and self.stats["syncs"] >= max_ticks:
                break
        return self.stats

    def write_trace(self, path):
        """Plant-side log of the run, one row per tick k: tick, the SYNC counter answered,
        the true state at t_k (plant.TRACE_COLUMNS), the raw readings sent (encoder and
        accelerometer counts) and the DAC codes and COMMAND flags the amplifiers held over
        [t_k, t_k+1) (the last row: the codes held at exit). Header "name [unit]" (the
        format of the host's trace files, which turn it into the scenario trace)."""
        import csv

        from .plant import column_unit
        held = {tick: (dacs, flags) for tick, dacs, flags in self.command_log}
        cols = list(self.plant.trace.columns)
        n = self.joints
        header = (["tick [tick]", "sync_counter [1]"] + [f"{c} [{column_unit(c)}]" for c in cols]
                  + [f"encoder_j{j} [count]" for j in range(1, n + 1)] + [f"accel_j{j} [count]" for j in range(1, n + 1)]
                  + [f"dac_j{j} [count]" for j in range(1, n + 1)] + ["cmd_flags [1]"])
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for k, row in enumerate(self.plant.trace.rows, start=self.plant.trace.first_tick):
                dacs, flags = held.get(k, (tuple(self.command), self.flags))
                counter, r = self.readings_log.get(k, (-1, None))
                enc = list(r.encoder) if r is not None else [0] * n
                acc = list(r.accel) if r is not None else [0] * n
                w.writerow([k, counter] + [repr(float(v)) for v in row] + enc + acc + list(dacs) + [flags])
