"""flexarm.sil.shaper_check: software-in-the-loop check of a shaper on the two-link emulator,
in-process (sim_plant stepped directly, the firmware's C shaper through flexarm.binding.core).

shaped_move(modes, ...)  the paper's large-angle move (section 4.3 / 5.2: upper arm 45 deg,
    forearm 90 deg, ending fully extended), each joint's smoothstep velocity profile
    convolved with the impulse sequence of `modes` (N impulses per mode, eq. 23) by the C
    shaper exactly as the firmware's shaped mode drives a velocity-loop amplifier
    (open-loop shaped velocity, DAC = velocity x amp.dac_per_unit); residual vibration
    after the shaped command ends: RMS tip acceleration of each link and RMS forearm
    tip deflection (true state).
ring_down(joint, ...)    the identification experiment of flexarm.tuning.ident on the emulator
    (joint pulse, zero velocity command after it): tip accelerations as the node's trace
    would hold them (ADC counts x conv.acc_per_count).
"""
import math

import numpy as np

import sim_plant
from sim_plant.devices import DAC_FULL_SCALE_CODE

from flexarm.binding import core
from flexarm.tuning import ident
from flexarm_protocol import params as prm
from flexarm_protocol.generated import TICK_HZ

# the node's default calibration (the two-link arm's devices): m/s^2 per count, count/(rad/s)
ACC_PER_COUNT = prm.lookup("conv.acc_per_count.j1").default
DAC_PER_RAD_S = prm.lookup("amp.dac_per_unit.j1").default
PAPER_SHAPER = [(1.07, 0.11), (2.33, 0.065)]   # section 5.2, two impulses per mode
START = {"theta1_deg": 0.0, "theta2_deg": -90.0}
MOVE_DEG = (45.0, 90.0)


def ring_down(joint=0, amplitude=0.02, duration=0.15, n=2048, pre=100, **plant_config):
    cfg = {"noise": True}
    cfg.update(plant_config)
    plant = sim_plant.make_plant("two_link", **cfg)
    t = (np.arange(n) - pre) / TICK_HZ
    v = ident.smoothstep_velocity(t, amplitude, duration)
    acc = np.empty((n, 2))
    r = plant.sample()
    for k in range(n):
        acc[k] = r.accel
        cmd = [0, 0]
        cmd[joint] = int(round(v[k] * DAC_PER_RAD_S))
        r = plant.advance(cmd)
    return {"acc": acc * ACC_PER_COUNT, "excitation": v, "ring_start_s": pre / TICK_HZ + duration + 0.05,
            "plant": plant}


def shaped_move(modes, impulses=2, shaper_type="nimpulse", move_s=1.0, after_s=4.0,
                noise=False, move_deg=MOVE_DEG, **plant_config):
    cfg = dict(START, noise=noise)
    cfg.update(plant_config)
    plant = sim_plant.make_plant("two_link", **cfg)
    shapers = []
    for _ in range(2):
        s = core.Shaper(0)
        if modes:
            s.configure(modes, impulses, shaper_type)
        shapers.append(s)
    dur = shapers[0].duration_ticks if modes else 0
    n_move = int(round(move_s * TICK_HZ))
    n = n_move + dur + int(round(after_s * TICK_HZ))
    t = np.arange(n) / TICK_HZ
    vel = [ident.smoothstep_velocity(t, math.radians(d), move_s) for d in move_deg]
    acc = np.empty((n, 2))
    r = plant.sample()
    for k in range(n):
        acc[k] = r.accel
        cmd = []
        for j in range(2):
            vs = shapers[j].step(int(round(vel[j][k] * (1 << 24)))) / (1 << 24)   # Q24 rad/s
            cmd.append(int(max(-DAC_FULL_SCALE_CODE, min(DAC_FULL_SCALE_CODE, round(vs * DAC_PER_RAD_S)))))
        r = plant.advance(cmd)
    tr = plant.trace.as_arrays()
    k0 = n_move + dur
    res = acc[k0:] * ACC_PER_COUNT
    return {"residual_tip_acc_rms": [float(x) for x in np.sqrt(np.mean(res ** 2, axis=0))],
            "residual_deflection_rms_m": float(np.sqrt(np.mean(tr["delta2_1"][k0:] ** 2))),
            "shaper_duration_s": dur / TICK_HZ, "end_s": k0 / TICK_HZ,
            "final_deg": [math.degrees(tr["theta1"][-1]), math.degrees(tr["theta2"][-1])],
            "elbow_deg": plant.true_state()["elbow_deg"], "t": t,
            "tip_acc": acc * ACC_PER_COUNT,
            "theta_deg": np.degrees(np.column_stack([tr["theta1"][:n], tr["theta2"][:n]]))}
