"""Software in the loop: the C controller (flexarm.binding.ctl) or its double twin
(flexarm.twins.ctl) stepped against the plant emulator (sim_plant) in-process.

The device <-> SI conversions here are the ones the firmware app performs at
its edge (DESIGN.md, numeric policy): encoder counts -> rad, accelerometer ADC
counts (+-32767 = +-5 V, 1 V/g) -> m/s^2, tachometer ADC counts -> rad/s;
SI command -> volts through the amplifier gain (rad/s per V or N m per V) ->
DAC code (+-32767 = +-10 V).

A scenario is a schedule of commands {tick: [("mode", joint, name),
("move", joint, target_rad, duration_ticks, profile), ("stop", joint)]}.
`run()` records, per tick, the SI inputs the controller saw and its outputs,
so the same inputs can be replayed into another controller (`replay()`),
which is how the C controller is compared with its twin.
"""
import math

G0 = 9.80665
DAC_FS = 32767
DAC_V = 10.0
ACC_FS_V = 5.0
TACHO_FS_V = 10.0


def _per_joint(cfg, key, j, n):
    if n > 1 and f"{key}_{j + 1}" in cfg:
        return cfg[f"{key}_{j + 1}"]
    return cfg[key]


class DeviceScales:
    """SI <-> device conversions for a sim_plant.Plant, per joint."""

    def __init__(self, plant):
        cfg = plant.config
        n = plant.joint_count
        self.n = n
        self.amp = list(plant.amplifier_modes)
        cpr = []
        for j in range(n):
            c = cfg.get("encoder_cpr", 0)
            if n > 1 and not c:
                c = cfg[f"encoder_cpr_{j + 1}"]
            cpr.append(c)
        self.rad_per_count = [2 * math.pi / c for c in cpr]
        sens = cfg["accel_sensitivity"]
        self.mps2_per_count = ACC_FS_V / DAC_FS / sens * G0
        self.rad_s_per_count = TACHO_FS_V / DAC_FS / cfg["tacho_v_per_rad_s"]
        self.nm_per_strain_count = cfg["strain_full_scale"] / DAC_FS
        self.si_per_volt = []
        for j in range(n):
            key = "velocity_per_volt" if self.amp[j] == "velocity" else "torque_per_volt"
            self.si_per_volt.append(_per_joint(cfg, key, j, n))

    def inputs(self, r):
        return {"theta": [r.encoder[j] * self.rad_per_count[j] for j in range(self.n)],
                "omega": [r.tacho[j] * self.rad_s_per_count for j in range(self.n)],
                "tip_acc": [r.accel[j] * self.mps2_per_count for j in range(self.n)],
                "strain": [r.strain[j] * self.nm_per_strain_count for j in range(len(r.strain))]}

    def codes(self, cmds):
        out = []
        for j, c in enumerate(cmds):
            v = c / self.si_per_volt[j]
            out.append(int(max(-DAC_FS, min(DAC_FS, round(v / DAC_V * DAC_FS)))))
        return out


def apply(ctl, actions, tick):
    for a in actions:
        if a[0] == "mode":
            ctl.set_mode(a[1], a[2], tick)
        elif a[0] == "move":
            ctl.move(a[1], a[2], a[3], a[4], tick)
        elif a[0] == "stop":
            ctl.stop(a[1], tick)
        elif a[0] == "reconfigure":
            ctl.reconfigure(a[1], tick)
        else:
            raise ValueError(f"unknown action {a[0]}")


def run(plant, ctl, schedule, ticks, use_tacho=False, use_acc=True, modal=False, use_strain=False,
        hold_every=0):
    """Closed loop for `ticks` ticks. Returns a list of (inputs, outputs, true_state).
    hold_every = N > 0: every N-th tick the sensors of joint 0 are lost and the previous
    sample is held (inputs of the last tick, CTL_IN_HELD), as the node does."""
    sc = DeviceScales(plant)
    r = plant.sample()
    log = []
    last = None
    for k in range(ticks):
        apply(ctl, schedule.get(k, []), k)
        if hold_every and k % hold_every == hold_every - 1 and last is not None:
            inp = {key: (list(v) if isinstance(v, (list, tuple)) else v) for key, v in last.items()}
            fresh = sc.inputs(r)
            for key in ("theta", "omega", "tip_acc", "strain"):   # other joints stay fresh
                if key in inp:
                    inp[key][1:] = list(fresh[key])[1:]
            inp["held"] = (0,)
            out = ctl.step(k, **inp)
            log.append((inp, out, plant.true_state()))
            r = plant.advance(sc.codes([o["cmd"] for o in out]))
            continue
        si = sc.inputs(r)
        inp = {"theta": si["theta"]}
        if use_tacho:
            inp["omega"] = si["omega"]
        if use_acc:
            inp["tip_acc"] = si["tip_acc"]
        if use_strain:
            inp["strain"] = si["strain"]
        st = plant.true_state()
        if modal:
            d = list(st["delta"])
            dd = list(st["delta_dot"])
            inp["delta"], inp["delta_dot"] = d, dd
        out = ctl.step(k, **inp)
        log.append((inp, out, st))
        last = inp
        r = plant.advance(sc.codes([o["cmd"] for o in out]))
    return log


def replay(ctl, schedule, log):
    """Feed recorded inputs into another controller; returns its outputs per tick."""
    outs = []
    for k, (inp, _, _) in enumerate(log):
        apply(ctl, schedule.get(k, []), k)
        outs.append(ctl.step(k, **inp))
    return outs
