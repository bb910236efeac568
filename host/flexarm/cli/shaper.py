"""`flexarm shaper`: the impulse sequence the firmware core designs (C core via flexarm.binding.core),
its robustness to frequency error, and a V(f) plot of it (or of every type at the same modes).

Types are the parameter table's shaper.type choices (protocol/params.toml): the published
zv, zvd, mzv, ei (damped EI, 5 % tolerance), 2hump_ei, 3hump_ei, and the papers' nimpulse
(which alone takes --impulses).
"""
from flexarm.binding import core
from flexarm.design.shaper_input import parse_mode
from flexarm_protocol.cli import number, print_json
from flexarm_protocol.cli import UsageError
from flexarm_protocol.generated import TICK_S

HELP = "design an input shaper in the firmware core and print its impulses and robustness"
# frequency errors of the robustness figures: the plant's mode at f (1 + e) for a shaper designed at f
FREQ_ERRORS = (-0.2, -0.1, 0.1, 0.2)


def add_arguments(p):
    types = list(core.SHAPER_TYPES)
    p.add_argument("--mode", action="append", required=True, metavar="F:ZETA",
                   help="undamped natural frequency in Hz and damping ratio; repeat for several modes (convolved)")
    p.add_argument("--type", default="nimpulse", choices=types,
                   help="shaper type (default nimpulse, the paper's; the others are the published "
                        "definitions, as Klipper users know them)")
    p.add_argument("--impulses", metavar="N",
                   help="impulses per mode of the nimpulse type: 2 (ZV), 3 (ZVD), ... 16; the other "
                        "types have their own count and refuse it")
    p.add_argument("--dt", default=repr(TICK_S), metavar="S", help=f"sample period in seconds (default {TICK_S:g}, the tick)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw the residual vibration V(f) against frequency at each mode's damping, "
                        "with the shaper's duration")
    p.add_argument("--compare", action="store_true",
                   help="with --plot: V(f) of each published type at the same modes beside the designed "
                        "one; with --json: their robustness figures and durations too")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def parse_dt(text):
    dt = number(text, "--dt")
    if dt <= 0:
        raise UsageError(f"--dt must be positive, got {text!r}")
    fs = round(1.0 / dt)
    if fs < 1 or abs(fs * dt - 1.0) > 1e-9:
        raise UsageError(f"--dt must be 1/n s for an integer rate n in Hz, got {text!r}")
    return fs


def impulses_for(shaper_type, text):
    """The n the core's design takes: --impulses for nimpulse (required), 0 for the others
    (which refuse the option: they have their own count)."""
    fixed, _ = core.shaper_type_info(shaper_type)
    if fixed is not None:
        if text is not None:
            raise UsageError(f"--impulses applies to --type nimpulse only ({shaper_type} has {fixed} "
                             f"impulses per mode)")
        return 0
    if text is None:
        raise UsageError("--type nimpulse needs --impulses N (2 = ZV, 3 = ZVD, ...)")
    try:
        return int(text)
    except ValueError:
        raise UsageError(f"--impulses must be an integer, got {text!r}") from None


def check_modes(modes, shaper_type, fs):
    """One-line refusals of modes outside what the type takes (before the core refuses them)."""
    _, zlim = core.shaper_type_info(shaper_type)
    closed_form = zlim > 0.9      # the closed forms take [0, 0.99); the fits hold to 0.4, 0.3, 0.2
    for f, z in modes:
        if f <= 0 or f > fs / 4:
            raise UsageError(f"mode frequency {f:g} Hz out of range (0, fs/4 = {fs / 4:g}]")
        if closed_form and not 0 <= z < 0.99:
            raise UsageError(f"damping ratio {z:g} out of range [0, 0.99)")
        if not closed_form and not 0 <= round(z * 2**30) / 2**30 < zlim:
            raise UsageError(f"damping ratio {z:g} out of range for {shaper_type}: its published fit "
                             f"holds for [0, {round(zlim, 4):g}]")


def robustness(seq, modes):
    """V (Singhose's percentage residual vibration, as a fraction of an unshaped impulse's) of
    the sequence as applied (ticks, Q30 amplitudes) at each mode and at the mode's frequency
    off by each FREQ_ERRORS, damping as designed; also at the mode before rounding to ticks."""
    from flexarm.twins import signal as ref_signal
    out = []
    for f, z in modes:
        v = [ref_signal.residual_vibration(seq["times_s"], seq["amplitudes"], f * (1 + e), z) for e in FREQ_ERRORS]
        out.append({"frequency_hz": f, "damping_ratio": z, "frequency_error": list(FREQ_ERRORS),
                    "residual_vibration": v,
                    "residual_at_design": ref_signal.residual_vibration(seq["times_s"], seq["amplitudes"], f, z),
                    "residual_at_design_unrounded": ref_signal.residual_vibration(
                        seq["design_times_s"], seq["amplitudes"], f, z)})
    return out


def design(modes, n, shaper_type, fs):
    try:
        return core.shaper_design(modes, n, shaper_type, fs)
    except core.ShaperError as exc:
        raise UsageError(f"shaper refused (code {exc.code}): {exc}") from None


def compare_set(modes, shaper_type, fs):
    """{label: (type, n, sequence or None, reason)} of every fixed-count type at the same modes
    except shaper_type (nimpulse N is zv, zvd, ... for N = 2, 3)."""
    out = {}
    for t in core.SHAPER_TYPES:
        fixed, _ = core.shaper_type_info(t)
        if fixed is None or t == shaper_type:
            continue
        n, label = 0, t
        try:
            check_modes(modes, t, fs)
            out[label] = (t, n, core.shaper_design(modes, n, t, fs), None)
        except (UsageError, core.ShaperError) as exc:
            out[label] = (t, n, None, str(exc))
    return out


def run(args):
    fs = parse_dt(args.dt)
    modes = [parse_mode(m, fs) for m in args.mode]
    n = impulses_for(args.type, args.impulses)
    check_modes(modes, args.type, fs)
    if args.compare and not (args.plot or args.json):
        raise UsageError("--compare goes with --plot FILE.png or --json")
    seq = design(modes, n, args.type, fs)
    fixed, _ = core.shaper_type_info(args.type)
    out = {
        "type": args.type, "impulses_per_mode": fixed if fixed is not None else n, "dt_s": 1.0 / fs,
        "modes": [{"frequency_hz": f, "damping_ratio": z} for f, z in modes],
        **seq,
        "robustness": robustness(seq, modes),
    }
    others = compare_set(modes, args.type, fs) if args.compare else None
    if others is not None and args.json:
        out["compare"] = {label: ({"type": t, "duration_s": s["duration_s"], "robustness": robustness(s, modes)}
                                  if s else {"type": t, "refused": why})
                          for label, (t, _n, s, why) in others.items()}
    if args.plot:
        from flexarm.experiments import plots
        label = args.type if fixed is not None else f"nimpulse N={n}"
        curves = {label: seq}
        if others:
            same = lambda s: s["ticks"] == seq["ticks"] and s["amplitudes_q30"] == seq["amplitudes_q30"]  # noqa: E731
        curves.update({k: s for k, (_t, _n, s, _w) in others.items() if s is not None and not same(s)})
        out["plot"] = plots.robustness(curves, modes, args.plot, label)
    if args.json:
        print_json(out)
        return 0
    print(f"{args.type} shaper, {out['impulses_per_mode']} impulses per mode, dt = {1.0 / fs:g} s, "
          f"{len(seq['ticks'])} impulses, duration {seq['duration_s']:.3f} s, centroid lag {seq['centroid_s']:.4f} s")
    print(f"{'tick':>6} {'time_s':>9} {'design_s':>11} {'amplitude':>12} {'amplitude_q30':>14}")
    for t, ts, td, a, aq in zip(seq["ticks"], seq["times_s"], seq["design_times_s"], seq["amplitudes"],
                                seq["amplitudes_q30"]):
        print(f"{t:>6} {ts:>9.3f} {td:>11.6f} {a:>12.9f} {aq:>14}")
    for r in out["robustness"]:
        vals = ", ".join(f"{100 * e:+.0f} % {100 * v:.1f} %" for e, v in zip(r["frequency_error"],
                                                                           r["residual_vibration"]))
        print(f"V at {r['frequency_hz']:g} Hz: {100 * r['residual_at_design']:.2f} %; frequency error {vals}")
    if args.plot:
        print(f"V(f) in {out['plot']}")
    return 0
