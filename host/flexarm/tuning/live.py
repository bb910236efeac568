"""flexarm.tuning.live: identification and shaper tuning on a live node, over flexarm.client.

identify_node(client, joint, ...)   the excitation experiment of flexarm.tuning.ident on the node:
    1. remember the controller parameters it touches (ctl.mode, ctl.kp, ctl.ka of every
       served joint, the trace configuration);
    2. every joint: mode pd_ff with kp = ka = 0, so a move is a pure velocity feed-forward
       and, once it ends, each velocity-loop amplifier is commanded zero velocity (the
       `joints=servo` configuration of `flexarm-plant modes`);
    3. arm the trace (tip acceleration of the joints, command and angle of the excited
       joint; 1 kHz, TRACE_LEN samples, PRE before the move) and start a smoothstep move
       of `amplitude_rad` over `duration_s` (peak velocity 1.5 A / T, checked against
       `max_velocity`), upload the record;
    4. restore every parameter it changed (also on error or Ctrl-C), then optionally move
       the joint back to where it started;
    5. flexarm.tuning.ident.identify on the ring-down.
shaper_params(modes, impulses)      shaper.* parameter values for the identified modes
apply_shaper(client, params)        validate all, then write them
verify_shaper(client, ...)          an unshaped and a shaped run of the same move,
                                    residual vibration of each, against the prediction V(f)
read_angles(client)                 joint angles now (a short request-triggered trace)
"""
import math

from flexarm.errors import NodeTimeout
from flexarm_protocol import params as prm
from flexarm_protocol import codec as protocol
from flexarm_protocol.generated import TICK_HZ

# numpy and flexarm.twins.signal are imported by the functions that need them: the console
# and `flexarm param|move` start without them (CLI start-up time, ~13 s per start under TCG)

TRACE_LEN = 2048
EXCITATION_MAX_S = 5.0      # = flexarm.tuning.ident.EXCITATION_MAX_S
PRE = 100
FS = float(TICK_HZ)
Q = {"angle": 27, "reference": 27, "tip_acc": 24}


def joints_served(client):
    return int(client.get("node.joints"))


def signal_scale(kind, amp_type="velocity"):
    """SI per raw count of a trace signal kind (None: device units, no scaling)."""
    if kind in Q:
        return 1.0 / (1 << Q[kind])
    if kind == "command":
        return 1.0 / (1 << (24 if amp_type == "velocity" else 20))
    return 1.0


def signal_name(sig_id):
    if sig_id == protocol.SIG_TICK:
        return "tick"
    kinds = {v: k for k, v in protocol.SIG_KINDS.items()}
    kind = kinds.get(sig_id & 0xF)
    return f"{kind}.j{(sig_id >> 4) + 1}" if kind else f"sig{sig_id}"


def record_to_si(client, record, decimation=1, pre=0):
    """Trace upload -> {"t": s (0 at the trigger), "signals": {name: SI array}, "units"}."""
    import numpy as np
    n = record["samples"]
    t = (np.arange(n) - pre) * decimation / FS
    out, units = {}, {}
    for c, sid in enumerate(record["signals"]):
        if not sid or c not in record["data"]:
            continue
        name = signal_name(sid)
        kind = name.split(".")[0]
        j = sid >> 4
        amp = client.get(f"amp.type.j{j + 1}") if kind == "command" and j < 3 else "velocity"
        raw = np.asarray(record["data"][c], dtype=float)
        out[name] = raw * signal_scale(kind, amp)
        units[name] = {"angle": "rad", "reference": "rad", "tip_acc": "m/s^2",
                       "command": "rad/s" if amp == "velocity" else "N m"}.get(kind, "count")
    return {"t": t, "signals": out, "units": units}


def read_angles(client, joints=None):
    """Mean joint angles (rad) over 16 ms, from a request-triggered trace."""
    joints = joints if joints is not None else joints_served(client)
    sigs = [("angle", j) for j in range(min(joints, 4))]
    saved = _snapshot(client, _trace_names())
    try:
        client.trace_arm(["request"], signals=sigs, length=16, pretrigger=0, decimation=1)
        client.trace_trigger()
        client.trace_wait_done(timeout=5.0)
        rec = client.trace_upload()
    finally:
        _restore(client, saved)
    return [sum(rec["data"][c]) / len(rec["data"][c]) / (1 << 27) for c in range(len(sigs))]


def _trace_names():
    return ["trace.sig0", "trace.sig1", "trace.sig2", "trace.sig3", "trace.length",
            "trace.pretrigger", "trace.decimation"]


def _snapshot(client, names):
    return [(n, client.get(n)) for n in names]


def _restore(client, saved):
    # trace.pretrigger must stay below trace.length: write length first when growing
    errors = []
    for name, value in sorted(saved, key=lambda nv: nv[0] != "trace.length"):
        try:
            if client.get(name) != value:
                if prm.lookup(name).idle:
                    client.wait_idle(30.0)
                client.set(name, value)
        except Exception as exc:  # noqa: BLE001 - keep restoring the rest
            errors.append(f"{name}: {exc}")
    if errors:
        raise RuntimeError("restore failed: " + "; ".join(errors))


def identify_node(client, joint, amplitude_rad=None, duration_s=None, max_velocity=1.0,
                  return_to_start=True, settle_s=0.05):
    """Run the excitation on `joint` and identify the modes. Returns the ident result plus
    "record" (SI trace), "excitation" and "pose_rad" (angles during the ring-down)."""
    n = joints_served(client)
    if not 0 <= joint < n:
        raise ValueError(f"identify: joint {joint} not served (node.joints = {n})")
    if amplitude_rad is None:
        amplitude_rad = 0.02 if joint == 0 else 0.1
    if duration_s is None:
        duration_s = 0.15 if joint == 0 else 0.25
    if not 0 < duration_s <= EXCITATION_MAX_S:
        raise ValueError(f"identify: pulse duration must be in (0, {EXCITATION_MAX_S}] s")
    if not 0 < abs(amplitude_rad) <= 0.5:
        raise ValueError("identify: amplitude must be in (0, 0.5] rad")
    if 1.5 * abs(amplitude_rad) / duration_s > max_velocity:
        raise ValueError(f"identify: peak velocity {1.5 * abs(amplitude_rad) / duration_s:.3g} rad/s "
                         f"above the limit {max_velocity} rad/s")
    st = client.status()
    if st["state"] != "operational":
        raise ValueError(f"identify: node is {st['state']} (faults: {', '.join(st['faults']) or 'none'})")
    if any(st["moving"]):
        raise ValueError("identify: a joint is moving")
    start = wait_at_rest(client, n)
    touched = [f"ctl.{k}.j{j + 1}" for j in range(n) for k in ("mode", "kp", "ka")]
    saved = _snapshot(client, touched + _trace_names())
    try:
        # the node holds every joint where it is through these writes (ctl_reconfigure, ctl.h)
        for j in range(n):
            client.set(f"ctl.kp.j{j + 1}", 0.0)
            client.set(f"ctl.ka.j{j + 1}", 0.0)
            client.set(f"ctl.mode.j{j + 1}", "pd_ff")
        sigs = [("tip_acc", j) for j in range(min(n, 2))] + [("command", joint), ("angle", joint)]
        client.trace_arm(["move"], signals=sigs, length=TRACE_LEN, pretrigger=PRE, decimation=1)
        client.move(joint, start[joint] + amplitude_rad, duration_s)
        client.trace_wait_done(timeout=60.0)
        rec = client.trace_upload(timeout=120.0)
        pose = read_angles(client, n)      # the pose of the ring-down, before anything changes
    finally:
        _restore(client, saved)
    import numpy as np
    si = record_to_si(client, rec, 1, PRE)
    acc = np.column_stack([si["signals"][f"tip_acc.j{j + 1}"] for j in range(min(n, 2))])
    t0 = PRE / FS          # the move starts at sample PRE
    excitation = si["signals"].get(f"command.j{joint + 1}")
    from flexarm.tuning import ident  # scipy: imported when needed (CLI start-up time)
    res = ident.identify(acc, FS, t0 + duration_s + settle_s, excitation_v=excitation)
    if return_to_start:
        client.move(joint, start[joint], max(0.5, duration_s))
        client.wait_idle(10.0)
    res.update({"record": si, "joint": joint, "amplitude_rad": amplitude_rad,
                "duration_s": duration_s, "pose_rad": pose, "start_rad": start,
                "excitation_s": duration_s})
    return res


def wait_at_rest(client, n, tol_rad=1e-3, window_ticks=200, timeout_s=60.0):
    """Angles (rad) once no joint angle changed by more than tol_rad over window_ticks
    node ticks (the modes depend on the pose: identify only a resting arm)."""
    import time
    from flexarm.client.node import NodeDeadline
    deadline = NodeDeadline(client, timeout_s)       # the node's time: a lockstep node may be slow
    prev, prev_tick = read_angles(client, n), client.status(fresh=True)["tick"]
    while not deadline.expired():
        time.sleep(0.05)
        tick = client.status(fresh=True)["tick"]
        if (tick - prev_tick) % (1 << 32) < window_ticks:
            continue
        now = read_angles(client, n)
        if max(abs(a - b) for a, b in zip(now, prev)) <= tol_rad:
            return now
        prev, prev_tick = now, tick
    raise NodeTimeout(f"identify: the arm is not at rest after {timeout_s} s (angles still change "
                      f"by more than {tol_rad} rad per {window_ticks} ticks)")


def shaper_params(modes, impulses=2, shaper_type="nimpulse"):
    """shaper.* parameter values for the identified modes: the most significant ones (by
    fitted amplitude) up to the node's shaper.fN_hz slots, in ascending frequency; unused
    slots get frequency 0 (the node skips them)."""
    if not modes:
        raise ValueError("shaper: no identified modes")
    slots = [n for n in ("1", "2", "3") if f"shaper.f{n}_hz" in prm.BY_NAME]
    best = sorted(modes, key=lambda m: -m.get("amplitude", 1.0))[:len(slots)]
    best = sorted(best, key=lambda m: m["frequency_hz"])
    out = {"shaper.type": shaper_type, "shaper.impulses": int(impulses)}
    for i, n in enumerate(slots):
        if i < len(best):
            out[f"shaper.f{n}_hz"] = round(best[i]["frequency_hz"], 4)
            out[f"shaper.z{n}"] = round(best[i]["damping_ratio"], 4)
        else:
            out[f"shaper.f{n}_hz"] = 0.0
    for name, value in out.items():
        prm.lookup(name).to_raw(value)        # range check before anything is written
    return out


def shaper_modes(values):
    """[(f, zeta)] of shaper.* values (a slot with frequency 0 is unused)."""
    out = []
    for n in ("1", "2", "3"):
        f = float(values.get(f"shaper.f{n}_hz", 0.0) or 0.0)
        if f > 0:
            out.append((f, float(values[f"shaper.z{n}"])))
    return out


def apply_shaper(client, values):
    """Write shaper.* values (all validated first); returns what the node holds now."""
    for name, value in values.items():
        prm.lookup(name).to_raw(value)
    for name, value in values.items():
        client.set(name, value)
    return {name: client.get(name) for name in values}


def predicted_residuals(modes_shaper, modes_plant, impulses=2, shaper_type="nimpulse"):
    """Residual vibration V of the shaper designed for modes_shaper at each plant mode."""
    from flexarm.twins import signal as ref_signal
    times, amps = ref_signal.shaper(modes_shaper, impulses, shaper_type)
    return times, amps, [(f, ref_signal.residual_vibration(times, amps, f, z)) for f, z in modes_plant]


def residual_rms(t, acc, t_end):
    """RMS tip acceleration per channel after t_end (the end of the shaped command)."""
    import numpy as np
    sel = np.asarray(t) >= t_end
    a = np.atleast_2d(np.asarray(acc).T).T[sel]
    return [float(v) for v in np.sqrt(np.mean(a ** 2, axis=0))]


def band_amplitude(t, y, fs, f_hz, t_end):
    """Amplitude of the residual at f_hz (least squares sine/cosine fit after t_end)."""
    import numpy as np
    sel = np.asarray(t) >= t_end
    tt, yy = np.asarray(t)[sel], np.asarray(y)[sel]
    if len(tt) < 10:
        return 0.0
    w = 2 * math.pi * f_hz
    A = np.column_stack([np.cos(w * tt), np.sin(w * tt), np.ones_like(tt)])
    c, *_ = np.linalg.lstsq(A, yy, rcond=None)
    return float(math.hypot(c[0], c[1]))
