"""`flexarm hil`: the firmware binary and the plant node on a real SocketCAN vcan0.

Three forms (DESIGN.md, command-line contract):
  flexarm hil --plant NAME --controller NAME --move DEG[,DEG] [--duration S] [--set K=V]
              [--trace CSV] [--json]           a scenario, as `flexarm sim`, over vcan
  flexarm hil --plant NAME --exec 'CMD'        CMD beside the live node; exits with its status
  flexarm hil --plant NAME --shell             an interactive shell beside the live node

vcan0 comes from flexarm.hil.env (native when this kernel has vcan, else a QEMU VM with
Debian's stock kernel). Exit 125: the environment or the node could not be set up
(reason on stderr); 124: boot or command timeout.
"""
import json
import os
import sys
import tempfile
from pathlib import Path

from flexarm.experiments import scenario as scenario_mod
from flexarm.hil import env as hil, kernel as hil_kernel, node as hil_node, scenario as hil_scenario
from flexarm_protocol.cli import print_json
from flexarm_protocol.cli import UsageError
from flexarm.hil.errors import EXIT_SETUP_FAILED, EXIT_TIMEOUT, HilSetupError, HilTimeout

HELP = "run a scenario, a command or a shell against the firmware and plant on vcan0 (HIL)"


def add_arguments(p):
    hil_scenario.add_scenario_arguments(p)
    form = p.add_mutually_exclusive_group()
    form.add_argument("--exec", dest="exec_command", metavar="CMD",
                      help="run CMD (sh -c) beside the live node on vcan0; exit with its status")
    form.add_argument("--shell", action="store_true", help="interactive shell beside the live node")
    p.add_argument("--json", action="store_true", help="scenario: one JSON object on stdout; no progress")
    p.add_argument("--hil-mode", choices=hil.MODES, default=None,
                   help="vcan environment: auto (default), native or vm")
    p.add_argument("--timeout", type=float, default=1800.0, metavar="S",
                   help="give up after S seconds inside the environment (default 1800)")
    p.add_argument("--accel", choices=("tcg", "kvm"), default=None, help="VM accelerator (default tcg)")


def _progress(args):
    if args.json or not sys.stderr.isatty() and os.environ.get("FLEXARM_HIL_PROGRESS") != "1":
        return None
    return lambda m: (sys.stderr.write(m + "\n"), sys.stderr.flush())


def _fail(message, status=EXIT_SETUP_FAILED):
    sys.stderr.write(f"flexarm hil: error: {message}\n")
    return status


def run(args):
    scenario = args.exec_command is None and not args.shell
    if scenario:
        needed = ("plant", "controller") if args.plant == "nbs_link" else ("plant", "controller", "move")
        missing = [o for o in needed if getattr(args, o) is None]
        if missing:
            raise UsageError("scenario mode needs " + ", ".join(f"--{m}" for m in missing)
                             + " (or use --exec CMD / --shell)")
        scenario_mod.split_sets(args.set)
        if args.duration is not None and args.duration <= 0:
            raise UsageError("--duration must be > 0")
        # the scenario as `flexarm sim` builds it, checked here (one line, exit 2) before any boot:
        # bad values, or a configuration the firmware refuses (eta beyond the stability bound)
        from flexarm.hil import plan as scenarios
        scenarios.hil_plan(args.plant, args.controller, args.move, args.duration, args.set)
    elif args.json:
        raise UsageError("--json applies to the scenario mode only")
    plant = args.plant or "two_link"
    missing = hil_node.check_pieces()
    if missing:
        return _fail("the live node cannot start: " + "; ".join(missing))
    python = sys.executable
    progress = _progress(args)
    quiet = [] if progress else ["-q"]
    result_file = None
    if scenario:
        hil_kernel.cache_root().mkdir(parents=True, exist_ok=True)
        result_file = Path(tempfile.mkstemp(prefix="hil-result-", suffix=".json", dir=hil_kernel.cache_root())[1])
        inner = hil_scenario.command(python, args.plant, args.controller, args.move, result_file,
                                     duration=args.duration, sets=args.set,
                                     trace=Path(args.trace).resolve() if args.trace else None,
                                     capture=Path(args.capture).resolve() if args.capture else None,
                                     quiet=not progress)
    else:
        inner = [python, "-m", "flexarm.hil.node", *quiet, "--plant", plant]
        for item in scenario_mod.split_sets(args.set)[0]:
            inner += ["--config", item]
        inner += ["--shell"] if args.shell else ["--exec", args.exec_command]
    try:
        with hil.teardown_on_signals():
            outcome = hil.run(inner, mode=args.hil_mode, timeout_s=args.timeout, accel=args.accel,
                              shell_mode=args.shell, progress=progress)
    except HilSetupError as exc:
        return _fail(f"no vcan environment: {exc}")
    except HilTimeout as exc:
        return _fail(f"timeout: {exc}", EXIT_TIMEOUT)
    finally:
        result = None
        if result_file is not None:
            try:
                text = result_file.read_text()
                result = json.loads(text) if text.strip() else None
            except (OSError, ValueError):
                result = None
            result_file.unlink(missing_ok=True)
    if not scenario:
        return outcome.status
    if result is None:
        return _fail(f"scenario produced no result (exit {outcome.status})", outcome.status or 1)
    if "error" in result:            # an internal error's traceback came on stderr already
        return _fail(result["error"].splitlines()[0], outcome.status or 1)
    result["hil_path"] = outcome.path
    if outcome.path == "vm":
        result["vm_boot_s"] = round(outcome.boot_s, 2)
    if args.json:
        print_json(result)
    else:
        print(f"flexarm hil: {result['plant']} / {result['controller']} move {result['move_deg']} deg "
              f"over vcan0 ({outcome.path}), {result['sim_s_per_wall_s']} simulated s per wall s")
        for key, value in result["metrics"].items():
            print(f"  {key}: {value}")
        if result.get("trace"):
            print(f"  trace: {result['trace']}")
        if result.get("capture"):
            print(f"  bus capture: {result['capture']} ({result['capture_frames']} frames, candump -L)")
    return outcome.status
