"""flexarm.tuning.schedule: auto-tune of the shaper scheduled on the elbow angle, on a live node
(flexarm.client): identify the modes at a list of elbow angles, fit the mode table, write and
save it, verify with a shaped move before and after.

tune(client, elbows_deg, ...) does, in order:
  1. remember the pose, the joints' modes and the shaper parameters (shaper.*);
  2. at each elbow angle e (the angle between the links, 180 = extended): move the elbow
     joint to theta_2 = +-(180 - e) deg (on the side it is on) and wait until the arm is at
     rest, then excite and identify as `identify` does (flexarm.tuning.live.identify_node:
     the joint's pulse, the ring-down with both joints in their velocity loops), keep the
     `modes` most significant modes (by fitted amplitude) in ascending frequency. A failed
     identification at one angle (no ring-down, fewer modes than asked, a mode the table
     cannot hold) raises TuneError naming that angle; nothing has been written: the node
     keeps its table;
  3. the table: one breakpoint per angle, at the elbow angle measured during the ring-down;
     checked as the firmware checks it (flexarm.design.schedule.check_table, the shaper's
     design at every breakpoint, at most 32 impulses per part);
  4. verify "before": a shaped move (`verify_move`, relative, deg per joint) with the node's
     shaper as it was; write the table (entries, then shaper.schedule.points), save; verify
     "after": the same move with the table; both from the same pose, each from rest;
  5. the joints' modes restored, the arm back at the pose it started from.
progress(text) is called at each step. Returns {"rows", "identified", "params", "before",
"after", "saved"}; the runs are traces in SI (flexarm.tuning.live.record_to_si) with their
residual figures.
"""
import math

from flexarm.design import schedule
from flexarm.tuning import live

DEFAULT_ELBOWS_DEG = schedule.AUTO_ELBOWS_DEG
REST_ACC = 0.05            # m/s^2: tip acceleration (standard deviation over REST_WINDOW) "at rest"
REST_WINDOW = 256          # samples (1 kHz)
REST_TIMEOUT_S = 20.0


class TuneError(ValueError):
    """The auto-tune stopped (one line); the node's table is as it was."""


def elbow_of(theta2_rad):
    return 180.0 - abs(math.degrees(theta2_rad))


def elbow_joint_target(theta2_now_rad, elbow_deg):
    """theta_2 (rad) for an elbow angle, on the side the elbow is on now (0 counts as +)."""
    sign = -1.0 if theta2_now_rad < 0 else 1.0
    return sign * math.radians(180.0 - elbow_deg)


def tip_vibration(client, joints=2, samples=REST_WINDOW):
    """Standard deviation of each tip acceleration over `samples` ticks now (m/s^2)."""
    import numpy as np
    n = min(joints, 2)
    saved = [(nm, client.get(nm)) for nm in live._trace_names()]
    try:
        client.trace_arm(["request"], signals=[("tip_acc", j) for j in range(n)], length=samples,
                         pretrigger=0, decimation=1)
        client.trace_trigger()
        client.trace_wait_done(timeout=10.0)
        rec = client.trace_upload()
    finally:
        live._restore(client, saved)
    return [float(np.std(np.asarray(rec["data"][c], dtype=float) / (1 << live.Q["tip_acc"]))) for c in range(n)]


def wait_still(client, threshold=REST_ACC, timeout_s=REST_TIMEOUT_S, what="the arm"):
    """Wait until every tip acceleration's standard deviation is below threshold (m/s^2);
    TuneError saying by how much it is not after timeout_s seconds of the node's time (its
    ticks: a node slower than real time, SIL under load or HIL under TCG, gets the same
    arm time). Returns the last figures."""
    import time
    joints = live.joints_served(client)
    t0 = client.status(fresh=True)["tick"]
    wall_end = time.monotonic() + max(600.0, 30.0 * timeout_s)
    while True:
        v = tip_vibration(client, joints)
        if max(v) < threshold:
            return v
        waited = ((client.status(fresh=True)["tick"] - t0) % (1 << 32)) / live.FS
        if waited >= timeout_s or time.monotonic() > wall_end:
            raise TuneError(f"{what} is not at rest: tip vibration {max(v):.3g} m/s^2 (std over "
                            f"{REST_WINDOW} ms), above {threshold:g} m/s^2 after {waited:.0f} s")
        time.sleep(0.2)


def _move(client, joint, target, time_s, timeout=60.0):
    lo, hi = client.get(f"ctl.pos_min.j{joint + 1}"), client.get(f"ctl.pos_max.j{joint + 1}")
    if not lo <= target <= hi:
        raise TuneError(f"joint {joint + 1} target {math.degrees(target):.1f} deg outside "
                        f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg (ctl.pos_min/max)")
    client.move(joint, target, time_s)
    client.wait_idle(timeout)


def pick_modes(identified, count):
    """The `count` most significant identified modes (fitted amplitude), ascending frequency."""
    best = sorted(identified, key=lambda m: -m.get("amplitude", 1.0))[:count]
    return sorted(((m["frequency_hz"], m["damping_ratio"]) for m in best), key=lambda fz: fz[0])


def check_designs(rows, shaper_type, impulses):
    """What the firmware will refuse when the table is written: raises ValueError (one line)."""
    from flexarm.binding import core
    schedule.check_table(rows)
    fixed, _ = core.shaper_type_info(shaper_type)
    per = fixed if fixed is not None else impulses
    if per ** len(rows[0][1]) > 32:
        raise ValueError(f"shaper table: {per ** len(rows[0][1])} impulses per design, the firmware takes 32")
    for e, modes in rows:
        try:
            core.shaper_design(modes, impulses, shaper_type)
        except core.ShaperError as exc:
            raise ValueError(f"shaper table: at {e:.1f} deg the firmware's shaper refuses the modes: {exc}") from None


def residual(run, t_from, window_s=1.0):
    """Residual vibration of a run: per tip, the standard deviation and the peak to peak of the
    acceleration over [t_from, t_from + window_s] s after the move's start (m/s^2)."""
    import numpy as np
    t = np.asarray(run["t"])
    sel = (t >= t_from) & (t < t_from + window_s)
    out = {}
    for name, y in run["signals"].items():
        if name.startswith("tip_acc"):
            y = np.asarray(y)[sel]
            out[name] = {"std": float(np.std(y)), "pp": float(y.max() - y.min())}
    return out


def shaped_move_run(client, disp_rad, time_s, record_s, label, residual_from_s):
    """A shaped move of every joint by disp (relative), recorded (angles, tip accelerations),
    then back to the start; each from rest. Returns the run (t, signals, units, residual over
    the second from residual_from_s after the move's start)."""
    n = live.joints_served(client)
    start = live.read_angles(client, n)
    wait_still(client, what=f"before the {label} move, the arm")
    for j in range(len(disp_rad)):
        client.set_mode(j, "shaped")
    dec = max(1, math.ceil(record_s * live.FS / (live.TRACE_LEN - live.PRE)))
    sigs = [("angle", j) for j in range(min(n, 2))] + [("tip_acc", j) for j in range(min(n, 2))]
    saved = [(nm, client.get(nm)) for nm in live._trace_names()]
    try:
        client.trace_arm(["move"], signals=sigs, length=live.TRACE_LEN, pretrigger=live.PRE // dec, decimation=dec)
        for j, d in enumerate(disp_rad):
            client.move(j, start[j] + d, time_s)
        client.wait_idle(60.0)
        client.trace_wait_done(timeout=record_s * 20 + 30)
        rec = client.trace_upload(timeout=120.0)
    finally:
        live._restore(client, saved)
    si = live.record_to_si(client, rec, dec, live.PRE // dec)
    run = {"label": label, "t": si["t"], "signals": si["signals"], "units": si["units"], "decimation": dec}
    run["residual"] = residual(run, residual_from_s)
    run["residual_window_s"] = [residual_from_s, residual_from_s + 1.0]
    for j in range(len(disp_rad)):
        _move(client, j, start[j], time_s)
    return run


def _duration_rows(rows, shaper_type, impulses):
    from flexarm.binding import core
    return max(core.shaper_design(ms, impulses, shaper_type)["duration_s"] for _, ms in rows)


def _duration_now(values):
    """duration of the node's shaper as its parameters say (the fixed one, or the table's)"""
    from flexarm.binding import core
    rows = schedule.table_from_params(values)
    if rows:
        return _duration_rows(rows, values["shaper.type"], values["shaper.impulses"])
    modes = live.shaper_modes(values)
    return core.shaper_design(modes, values["shaper.impulses"], values["shaper.type"])["duration_s"] if modes else 0.0


def tune(client, elbows_deg=DEFAULT_ELBOWS_DEG, joint=0, modes=2, shaper_type="nimpulse", impulses=2, parts=3,
         verify_move_deg=(20.0, 40.0), verify_time_s=1.0, record_s=3.0, save=True, progress=print,
         amplitude=None, duration=None):
    elbows = [float(e) for e in elbows_deg]
    if not 2 <= len(elbows) <= schedule.MAX_POINTS:
        raise TuneError(f"shaper tune: {len(elbows)} elbow angle(s); the table takes 2 to {schedule.MAX_POINTS}")
    if any(b <= a for a, b in zip(elbows, elbows[1:])) or not all(0 < e <= 180 for e in elbows):
        raise TuneError("shaper tune: elbow angles must be ascending within (0, 180] deg")
    n = live.joints_served(client)
    if n < 2:
        raise TuneError("shaper tune: the table is over the elbow angle (joint 2): the node serves one joint")
    st = client.status()
    if st["state"] != "operational" or any(st["moving"]):
        raise TuneError(f"shaper tune: node is {st['state']}{', moving' if any(st['moving']) else ''}")
    names = [p for p in schedule.param_names()] + ["shaper.type", "shaper.impulses"] + [
        f"shaper.{k}{i}" for i in (1, 2, 3) for k in ("z",)] + [f"shaper.f{i}_hz" for i in (1, 2, 3)]
    old = {nm: client.get(nm) for nm in names}
    modes_before = [client.get(f"ctl.mode.j{j + 1}") for j in range(n)]
    pose = live.read_angles(client, n)
    rows, identified = [], []
    written = False
    try:
        # positioning moves shaped: each joint then held by its velocity loop alone, so the arm
        # rings down to rest (a position loop can keep it ringing)
        for j in range(n):
            client.set_mode(j, "shaped")
        for i, e in enumerate(elbows):
            progress(f"[{i + 1}/{len(elbows)}] elbow {e:g} deg: moving the elbow there")
            _move(client, 1, elbow_joint_target(pose[1], e), max(1.0, verify_time_s))
            try:
                live.wait_at_rest(client, n)
                wait_still(client, what=f"at elbow {e:g} deg the arm")
                progress(f"[{i + 1}/{len(elbows)}] elbow {e:g} deg: exciting joint {joint + 1} and identifying")
                here = live.read_angles(client, n)
                res = live.identify_node(client, joint, amplitude, duration, return_to_start=False)
                _move(client, joint, here[joint], max(1.0, verify_time_s))   # the excitation undone
            except (ValueError, RuntimeError, TimeoutError) as exc:
                raise TuneError(f"shaper tune: identification failed at elbow {e:g} deg: {exc}; "
                                f"the table is unchanged") from None
            if len(res["modes"]) < modes:
                raise TuneError(f"shaper tune: identification failed at elbow {e:g} deg: {len(res['modes'])} "
                                f"mode(s) found, {modes} needed; the table is unchanged")
            measured = elbow_of(res["pose_rad"][1])
            picked = pick_modes(res["modes"], modes)
            rows.append((round(measured, 3), picked))
            identified.append({"elbow_deg": measured, "modes": picked, "fit_r2": res.get("fit_r2")})
            progress(f"[{i + 1}/{len(elbows)}] elbow {measured:.2f} deg: " +
                     ", ".join(f"{f:.4f} Hz zeta {z:.4f}" for f, z in picked))
        try:
            check_designs(rows, shaper_type, impulses)
        except ValueError as exc:
            raise TuneError(f"shaper tune: {exc}; the table is unchanged") from None
        progress("moving back to the start pose")
        _move(client, 1, pose[1], max(1.0, verify_time_s))
        disp = [math.radians(d) for d in verify_move_deg][:n]
        progress(f"verify before: shaped move {', '.join(f'{d:g}' for d in verify_move_deg)} deg "
                 f"with the shaper as it was")
        # the residual is taken over the second after the shaped motion ends: the move, the
        # longest of the shapers (the node's as it was, the table's designs), the design lead
        t_res = verify_time_s + max(_duration_now(old), _duration_rows(rows, shaper_type, impulses)) + 0.1
        before = shaped_move_run(client, disp, verify_time_s, record_s, "before", t_res)
        values = schedule.table_params(rows, parts)
        values.update({"shaper.type": shaper_type, "shaper.impulses": impulses})
        values["shaper.schedule.points"] = values.pop("shaper.schedule.points")   # last
        progress("writing the table" + (" and saving it" if save else ""))
        written = True
        for nm, v in values.items():
            client.set(nm, v)
        saved = client.save() if save else None
        progress("verify after: the same move with the scheduled shaper")
        after = shaped_move_run(client, disp, verify_time_s, record_s, "after", t_res)
    except BaseException:
        _put_back(client, old if written else None, modes_before, pose, verify_time_s, progress)
        raise
    _put_back(client, None, modes_before, pose, verify_time_s, progress)
    return {"rows": rows, "identified": identified, "params": values, "before": before, "after": after,
            "saved": saved}


def _put_back(client, old, modes_before, pose, time_s, progress):
    """The arm back at its pose, the joints' modes restored; `old` shaper parameters rewritten
    when the tune stopped after it had started writing them (points 0 first, points last:
    the old table is checked as a whole)."""
    try:
        if old is not None:
            client.set("shaper.schedule.points", 0)
            for nm, v in old.items():
                if nm != "shaper.schedule.points":
                    client.set(nm, v)
            client.set("shaper.schedule.points", old["shaper.schedule.points"])
        n = len(modes_before)
        now = live.read_angles(client, n)
        if any(abs(now[j] - pose[j]) > 1e-3 for j in range(n)):
            for j in range(n):
                if client.get(f"ctl.mode.j{j + 1}") != "shaped":
                    client.set_mode(j, "shaped")
            for j in range(n):
                _move(client, j, pose[j], max(1.0, time_s))
        for j, m in enumerate(modes_before):
            if client.get(f"ctl.mode.j{j + 1}") != m:
                client.set_mode(j, m)
    except Exception as exc:  # noqa: BLE001 - report, keep the first error
        progress(f"could not put everything back: {exc}")
