"""Software in the loop: the C controller (flexarm.binding.ctl) or its double twin
(flexarm.twins.ctl) stepped against the plant emulator (sim_plant) in-process.

The device <-> SI conversions are the ones the firmware app performs at its
edge (DESIGN.md, Numbers), flexarm.design.edge.DeviceScales: encoder counts ->
rad, accelerometer ADC counts -> m/s^2, tachometer ADC counts -> rad/s; SI
command -> DAC code through the amplifier gain.

A scenario is a schedule of commands {tick: [("mode", joint, name),
("move", joint, target_rad, duration_ticks, profile), ("stop", joint)]}.
`run()` records, per tick, the SI inputs the controller saw and its outputs,
so the same inputs can be replayed into another controller (`replay()`),
which is how the C controller is compared with its twin.
"""
from flexarm.design.edge import DeviceScales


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
