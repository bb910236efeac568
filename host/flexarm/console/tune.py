"""flexarm.console.tune: identify and shaper (design, apply, verify, tune over elbow angles) console commands."""
import math

from flexarm.binding import core
from flexarm.design.shaper_input import SHAPER_TYPES, parse_mode
from flexarm.experiments.scenario import parse_move
from flexarm.tuning import live as tuning
from flexarm.console.capture import capture_record, run_for_plot
from flexarm.console.commands import joint_label, parse_joint
from flexarm.console.session import ConsoleError, command
from flexarm_protocol import params as prm
from flexarm_protocol.generated import TICK_HZ

# the fixed shaper and the mode table's size (its entries: `get shaper.schedule`)
SHAPER_PARAMS = [p.name for p in prm.PARAMS if p.name.startswith("shaper.") and ".schedule." not in p.name] + [
    "shaper.schedule.points", "shaper.schedule.parts"]
# verify / tune move from the default pose (both joints at 0: extended): 20 deg shoulder and
# 40 deg elbow keep the forearm on the table's range (elbow 140..180 deg) and within the
# default position limits
DEFAULT_MOVE = "20,40"
DEFAULT_ELBOWS = (45.0, 90.0, 135.0, 180.0)
REST_ACC = 0.05


def _identify_setup(p):
    p.add_argument("--joint", default="1", help="joint to excite, 1 (shoulder) or 2 (elbow); default 1")
    p.add_argument("--amplitude", type=float, default=None,
                   help="pulse amplitude (rad; default 0.02 for joint 1, 0.1 otherwise)")
    p.add_argument("--duration", type=float, default=None,
                   help="pulse duration (s, <= 5; default 0.15 for joint 1, 0.25 otherwise)")
    p.add_argument("--png", default="flexarm-identify.png", help="spectrum with the peaks (PNG)")
    p.add_argument("--stay", action="store_true", help="do not move the joint back afterwards")


def mode_rows(modes):
    return [{k: m.get(k) for k in ("frequency_hz", "frequency_hz_std", "damping_ratio",
                                    "damping_ratio_std", "damped_frequency_hz", "amplitude",
                                    "coherence", "log_decrement_damping", "fits")} for m in modes]


def run_identify(s, c, joint, amplitude, duration, png, stay=False):
    from flexarm.experiments import plots
    res = tuning.identify_node(c, joint, amplitude, duration, return_to_start=not stay)
    s.identification = res
    f, mag = res["spectrum"]
    names = [f"tip_acc.j{j + 1}" for j in range(mag.shape[1])]
    path = plots.spectrum(f, mag, res["modes"], png, names,
                          title=f"identification: joint {joint_label(joint)} pulse "
                                f"{res['amplitude_rad']:.3f} rad / {res['duration_s']:.2f} s")
    return {"joint": joint_label(joint), "modes": mode_rows(res["modes"]), "png": path,
            "pose_deg": [math.degrees(v) for v in res["pose_rad"]],
            "excitation": {"amplitude_rad": res["amplitude_rad"], "duration_s": res["duration_s"],
                           "record_s": tuning.TRACE_LEN / tuning.FS, "sample_rate_hz": tuning.FS},
            "joint_state": "servo", "fit_r2": res["fit_r2"], "fits": res["fits"]}


@command("identify", "excite a joint (<= 5 s pulse), identify the modes from the tip accelerations",
         _identify_setup)
def cmd_identify(s, a):
    c = s.node()
    joint = parse_joint(a.joint, c.get("node.joints"), allow_all=False)
    out = run_identify(s, c, joint, a.amplitude, a.duration, a.png, a.stay)
    from flexarm.tuning import ident
    s.out(ident.format_table(s.identification["modes"]))
    s.out(f"pose during the ring-down: " + ", ".join(f"{v:.2f}" for v in out["pose_deg"]) +
          f" deg; spectrum in {out['png']}")
    return out


def _shaper_setup(p):
    p.add_argument("action", choices=["design", "apply", "verify", "show", "tune"],
                   help="design (print), apply (write to the node), verify (shaped vs unshaped move), show, "
                        "tune (identify at --elbows, write the mode table, verify before/after)")
    p.add_argument("--mode", action="append", default=[], metavar="F:ZETA",
                   help="mode (default: the last identification)")
    p.add_argument("--impulses", type=int, default=2,
                   help="impulses per mode of the nimpulse type (default 2, as the paper); the other types "
                        "have their own count")
    p.add_argument("--type", default="nimpulse", choices=SHAPER_TYPES,
                   help="shaper type (the parameter table's shaper.type choices; default nimpulse)")
    p.add_argument("--move", default=None,
                   help=f"verify / tune: joint displacements (deg, relative; default {DEFAULT_MOVE}, "
                        f"valid from the default pose)")
    p.add_argument("--time", type=float, default=1.0, help="verify / tune: move duration (s)")
    p.add_argument("--png", default="flexarm-shaper.png", help="V(f) / verify / tune plot (PNG)")
    p.add_argument("--elbows", default=",".join(f"{e:g}" for e in DEFAULT_ELBOWS),
                   help="tune: elbow angles (deg, between the links, 180 = extended), ascending")
    p.add_argument("--joint", default="1", help="tune: joint to excite, 1|2 (default 1)")
    p.add_argument("--modes", type=int, default=2, help="tune: modes per breakpoint (1..3, default 2)")
    p.add_argument("--parts", type=int, default=3, help="tune: shaper.schedule.parts (default 3)")
    p.add_argument("--no-save", action="store_true", help="tune: write the table without saving it")
    p.add_argument("--rest-acc", type=float, default=REST_ACC,
                   help=f"verify / tune: the arm is at rest when each tip acceleration's standard deviation "
                        f"over 256 ms is below this (m/s^2, default {REST_ACC})")


def _modes_from(s, a):
    if a.mode:
        return [parse_mode(m) for m in a.mode][:3]
    if s.identification and s.identification["modes"]:
        v = tuning.shaper_params(s.identification["modes"], a.impulses, a.type)
        return tuning.shaper_modes(v)
    raise ConsoleError("shaper: no modes (give --mode F:ZETA or run identify first)")


@command("shaper", "input shaper: design | apply | verify | show", _shaper_setup, needs_node=False)
def cmd_shaper(s, a):
    if not 2 <= a.impulses <= 8:
        raise ConsoleError("shaper: --impulses must be 2..8")
    if a.action == "design":
        return _design(s, a, _modes_from(s, a))
    c = s.node()
    if a.action == "tune":
        return _tune(s, a, c)
    if a.action == "show":
        vals = {n: c.get(n) for n in SHAPER_PARAMS}
        for n, v in vals.items():
            s.out(f"{n} = {v}")
        return {"values": vals}
    if a.action == "apply":
        modes = _modes_from(s, a)
        values = tuning.shaper_params([{"frequency_hz": f, "damping_ratio": z} for f, z in modes],
                                      a.impulses, a.type)
        try:
            core.shaper_design(modes, a.impulses, a.type)     # the firmware's own design check
        except core.ShaperError as exc:
            raise ConsoleError(f"shaper apply: the firmware would refuse: {exc}") from None
        if any(c.status()["moving"]):
            raise ConsoleError("shaper apply: a joint is moving")
        held = tuning.apply_shaper(c, values)
        for n, v in held.items():
            s.out(f"{n} = {v}")
        return {"values": held}
    return _verify(s, a, c)


def _design(s, a, modes):
    from flexarm.experiments import plots
    try:
        seq = core.shaper_design(modes, a.impulses, a.type)
    except core.ShaperError as exc:
        raise ConsoleError(f"shaper design: {exc}") from None
    for t, amp in zip(seq["times_s"], seq["amplitudes"]):
        s.out(f"  t = {t:7.3f} s  A = {amp:.6f}")
    plant = [(m["frequency_hz"], m["damping_ratio"]) for m in s.identification["modes"]] \
        if s.identification else modes
    from flexarm.twins import signal as ref_signal
    pred = [(f, ref_signal.residual_vibration(seq["times_s"], seq["amplitudes"], f, z)) for f, z in plant]
    for f, v in pred:
        s.out(f"  predicted residual vibration at {f:.3f} Hz: {100 * v:.2f} %")
    path = plots.sensitivity(seq["times_s"], seq["amplitudes"], plant, a.png)
    s.out(f"duration {seq['duration_s']:.3f} s; V(f) in {path}")
    return {"modes": modes, "times_s": seq["times_s"], "amplitudes": seq["amplitudes"],
            "duration_s": seq["duration_s"], "predicted": pred, "png": path}


def _disp(a, what):
    text = a.move or DEFAULT_MOVE
    try:
        return [math.radians(float(v)) for v in text.split(",")]
    except ValueError:
        raise ConsoleError(f"shaper {what}: bad --move {text!r} (deg,deg)") from None


def _at_rest(s, c, a, label):
    """Wait for the arm at rest before a run (tip vibration below --rest-acc), or say it is not."""
    from flexarm.tuning import schedule as tune_schedule
    try:
        v = tune_schedule.wait_still(c, a.rest_acc, what=f"shaper verify: before the {label} run, the arm")
    except tune_schedule.TuneError as exc:
        raise ConsoleError(str(exc)) from None
    s.out(f"  {label}: at rest (tip vibration {max(v):.3g} m/s^2 < {a.rest_acc:g})")


def _tune(s, a, c):
    from flexarm.experiments import plots
    from flexarm.tuning import schedule as tune_schedule
    try:
        elbows = [float(v) for v in a.elbows.split(",")]
    except ValueError:
        raise ConsoleError(f"shaper tune: bad --elbows {a.elbows!r} (deg,deg,...)") from None
    if not 1 <= a.modes <= 3:
        raise ConsoleError("shaper tune: --modes must be 1..3")
    disp = [math.degrees(d) for d in _disp(a, "tune")]
    try:
        res = tune_schedule.tune(c, elbows, joint=parse_joint(a.joint, c.get("node.joints"), allow_all=False), modes=a.modes, shaper_type=a.type,
                                 impulses=a.impulses, parts=a.parts, verify_move_deg=disp, verify_time_s=a.time,
                                 save=not a.no_save, progress=s.out)
    except tune_schedule.TuneError as exc:
        raise ConsoleError(str(exc)) from None
    s.out(f"{'elbow (deg)':>12} " + " ".join(f"{'f%d (Hz)' % (i + 1):>10} {'zeta%d' % (i + 1):>8}"
                                             for i in range(a.modes)))
    for e, ms in res["rows"]:
        s.out(f"{e:>12.2f} " + " ".join(f"{f:>10.4f} {z:>8.4f}" for f, z in ms))
    lines, side = [], {}
    for name in res["before"]["residual"]:
        b, f = res["before"]["residual"][name], res["after"]["residual"][name]
        ratio = f["std"] / b["std"] if b["std"] > 0 else math.nan
        side[name] = {"before": b, "after": f, "after_over_before": ratio}
        lines.append(f"{name}: before {b['std']:.4g}, after {f['std']:.4g} m/s^2 ({100 * ratio:.0f} %)")
    s.out("residual tip acceleration (std over the last second): " + "; ".join(lines))
    title = "shaper tune: before (fixed shaper) and after (scheduled), " + "; ".join(lines)
    path = plots.runs([run_for_plot(res["before"]), run_for_plot(res["after"])], a.png, title)
    s.out(f"table {'saved' if res['saved'] is not None else 'written (not saved)'}; runs in {path}")
    return {"rows": res["rows"], "identified": res["identified"], "residual": side, "png": path,
            "saved": res["saved"] is not None}


def _verify(s, a, c):
    """Unshaped then shaped run of the same relative move; residual at each mode."""
    import numpy as np

    from flexarm.experiments import plots
    n = c.get("node.joints")
    disp = [math.radians(v) for v in parse_move(a.move or DEFAULT_MOVE, n)]
    vals = {k: c.get(k) for k in SHAPER_PARAMS}
    modes = tuning.shaper_modes(vals)
    seq = core.shaper_design(modes, vals["shaper.impulses"], vals["shaper.type"])
    plant = [(m["frequency_hz"], m["damping_ratio"]) for m in s.identification["modes"]] \
        if s.identification else modes
    start = tuning.read_angles(c, n)
    saved_modes = [c.get(f"ctl.mode.j{j + 1}") for j in range(n)]
    from flexarm.console.commands import arm_move_trace
    runs = {}
    try:
        # each run from rest: the joints shaped first (each then held by its velocity loop
        # alone, so the arm rings down; a position loop can keep it ringing)
        for j in range(len(disp)):
            c.set_mode(j, "shaped")
        for label, mode in (("unshaped", "pd_ff"), ("shaped", "shaped")):
            _at_rest(s, c, a, label)
            for j in range(len(disp)):
                c.set_mode(j, mode)
            arm_move_trace(s, c, a.time + seq["duration_s"] + 2.5)
            for j, d in enumerate(disp):
                c.move(j, start[j] + d, a.time)
            c.wait_idle(60.0)
            runs[label] = capture_record(s, c, f"verify {label}")
            # back shaped: open-loop shaped velocity, then each joint held by its velocity loop
            # alone, so that the arm rings down to rest (a position loop can keep it ringing)
            for j in range(len(disp)):
                c.set_mode(j, "shaped")
            for j in range(len(disp)):
                c.move(j, start[j], a.time)
            c.wait_idle(60.0)
    finally:
        for j in range(n):
            if c.get(f"ctl.mode.j{j + 1}") != saved_modes[j]:
                c.set_mode(j, saved_modes[j])
    t_end = {"unshaped": a.time, "shaped": a.time + seq["duration_s"]}
    measured, rms = [], {}
    for label, run in runs.items():
        acc = [v for k, v in run["signals"].items() if k.startswith("tip_acc")]
        rms[label] = tuning.residual_rms(run["t"], np.column_stack(acc), t_end[label])
    fs = TICK_HZ / runs["shaped"]["decimation"]
    for f, _z in plant:
        amp = {}
        for label, run in runs.items():
            acc = [v for k, v in run["signals"].items() if k.startswith("tip_acc")]
            amp[label] = sum(tuning.band_amplitude(run["t"], y, fs, f * math.sqrt(1 - _z * _z),
                                                   t_end[label]) for y in acc)
        measured.append((f, amp["shaped"] / amp["unshaped"] if amp["unshaped"] > 0 else math.nan))
    from flexarm.twins import signal as ref_signal
    predicted = [(f, ref_signal.residual_vibration(seq["times_s"], seq["amplitudes"], f, z)) for f, z in plant]
    path = plots.verify(seq["times_s"], seq["amplitudes"], plant, measured, predicted, a.png)
    runs_png = str(a.png).replace(".png", "-runs.png")
    plots.runs([run_for_plot(r) for r in runs.values()], runs_png, "shaper verify runs")
    for (f, m), (_, p) in zip(measured, predicted):
        s.out(f"  {f:.3f} Hz: measured {100 * m:.1f} % of unshaped, predicted {100 * p:.1f} %")
    s.out(f"residual RMS tip acceleration: unshaped {rms['unshaped']}, shaped {rms['shaped']} m/s^2; "
          f"plots {path}, {runs_png}")
    return {"measured": measured, "predicted": predicted, "residual_rms": rms, "png": path,
            "runs_png": runs_png, "shaper": vals}

