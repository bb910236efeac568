"""The HIL environment: run a command beside a live SocketCAN ``vcan0``.

Two ways to get vcan0, chosen automatically (``mode="auto"``):

- native: this kernel has CAN; ``modprobe vcan`` + ``ip link add dev vcan0 type vcan``
  (flexarm.hil.native). The command runs here.
- vm: this kernel has no CAN (the CI machines); a QEMU micro-VM boots Debian's stock
  kernel, loads vcan and runs the command in a chroot of this machine's root file
  system (flexarm.hil.vm). Same paths, same .venv, same build outputs.

Never skipped silently: when neither works, HilSetupError says why (both reasons).
Inside the environment the command sees FLEXARM_HIL_PATH (native|vm) and
FLEXARM_HIL_CAN (the channel, vcan0).

From other code::

    from flexarm.hil import env as hil
    result = hil.run(["pytest", "tests/hil"], timeout_s=600)   # or a shell string
    sys.exit(result.status)

From a Makefile or shell: ``tools/with-vcan CMD [ARG...]`` or ``tools/with-vcan -c 'SHELL'``.
"""
import argparse
import os
import signal
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field

from flexarm.hil import native as hil_native, vm as hil_vm
from flexarm.hil.errors import EXIT_SETUP_FAILED, EXIT_TIMEOUT, HilSetupError, HilTimeout

MODES = ("auto", "native", "vm")
CAN_CHANNEL = "vcan0"


@dataclass
class HilRun:
    status: int               # exit status of the command
    path: str                 # "native" or "vm"
    boot_s: float = 0.0       # VM: host wall time until vcan0 was up; native: 0
    details: dict = field(default_factory=dict)


def default_mode():
    mode = os.environ.get("FLEXARM_HIL_MODE", "auto")
    if mode not in MODES:
        raise HilSetupError(f"FLEXARM_HIL_MODE={mode!r}: expected one of {', '.join(MODES)}")
    return mode


def run(command, mode=None, cwd=None, env=None, timeout_s=None, boot_timeout_s=90.0,
        accel=None, shell_mode=False, progress=None, out_fds=(1, 2), vm_options=None):
    """Bring up vcan0, run command (argv list or shell string), tear down.

    Returns HilRun. Raises HilSetupError when no path can provide vcan0 and
    HilTimeout when the VM does not boot in time or the command overruns timeout_s.
    out_fds: where the command's stdout/stderr go (native path: inherited fds 1/2 only).
    """
    mode = mode or default_mode()
    if mode not in MODES:
        raise HilSetupError(f"unknown HIL mode {mode!r}: expected one of {', '.join(MODES)}")
    say = progress or (lambda _m: None)
    native_reason = None
    if mode in ("auto", "native"):
        # inside an environment already (a HIL test worker's own bus): that bus, else vcan0
        channel = os.environ.get("FLEXARM_HIL_CAN") or CAN_CHANNEL
        vcan, native_reason = hil_native.bring_up(channel)
        if vcan is not None:
            say(f"hil: native vcan ({channel}{', created' if vcan.created else ', existing'})")
            try:
                status = hil_native.run_native(command, cwd=cwd, env=env, timeout_s=timeout_s,
                                               vcan=vcan, shell_mode=shell_mode)
            finally:
                hil_native.tear_down(vcan)
            return HilRun(status, "native")
        if mode == "native":
            raise HilSetupError(f"native vcan unavailable: {native_reason}")
        say(f"hil: no native vcan ({native_reason}); using the VM path")
    opts = vm_options or hil_vm.VmOptions()
    opts.boot_timeout_s = boot_timeout_s
    opts.accel = accel or os.environ.get("FLEXARM_HIL_ACCEL", opts.accel)
    try:
        result = hil_vm.run_in_vm(command, cwd=cwd, env=env, timeout_s=timeout_s, opts=opts,
                                  shell_mode=shell_mode, progress=progress, out_fds=out_fds)
    except HilSetupError as exc:
        if native_reason:
            raise HilSetupError(f"native vcan unavailable ({native_reason}); VM path failed: {exc}") from exc
        raise
    return HilRun(result.status, "vm", result.boot_s,
                  {"accel": result.accel, "kernel": result.kernel,
                   "guest_uptime_at_vcan_s": result.guest_uptime_s, **result.timings})


class _Terminated(KeyboardInterrupt):
    """SIGTERM/SIGHUP turned into an exception so that teardown (finally) runs."""


@contextmanager
def teardown_on_signals():
    """Make SIGTERM and SIGHUP unwind like ^C (main thread only), restoring handlers after."""
    def handler(signum, _frame):
        raise _Terminated(f"signal {signum}")
    saved = {}
    for sig in (signal.SIGTERM, signal.SIGHUP):
        try:
            saved[sig] = signal.signal(sig, handler)
        except ValueError:      # not the main thread
            pass
    try:
        yield
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)


def _progress_printer(enabled):
    if not enabled:
        return None
    def say(message):
        sys.stderr.write(message + "\n")
        sys.stderr.flush()
    return say


def build_parser(prog="with-vcan"):
    p = argparse.ArgumentParser(
        prog=prog,
        description="Run a command beside a live SocketCAN vcan0 (native, or in a QEMU VM "
                    "when this kernel has no CAN) and exit with its status.")
    p.add_argument("--mode", choices=MODES, default=None,
                   help="auto (default, $FLEXARM_HIL_MODE): native when vcan works here, else the VM")
    p.add_argument("--timeout", type=float, default=1800.0, metavar="S",
                   help="kill the command after S seconds (exit 124); default 1800")
    p.add_argument("--boot-timeout", type=float, default=90.0, metavar="S",
                   help="VM boot timeout in seconds (exit 124); default 90")
    p.add_argument("--accel", choices=("tcg", "kvm"), default=None,
                   help="VM accelerator: tcg (default); kvm is tried behind a boot timeout, then tcg")
    p.add_argument("--memory", type=int, default=1024, metavar="MB", help="VM memory (default 1024)")
    p.add_argument("--cpus", type=int, default=None, metavar="N",
                   help=f"VM vCPUs (default: the host's cores, at most 2; here {hil_vm.default_cpus()})")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("-c", dest="shell_command", metavar="SHELL",
                   help="run this shell command line (sh -c) instead of CMD")
    p.add_argument("command", nargs=argparse.REMAINDER, metavar="CMD [ARG...]",
                   help="command and arguments, run as given")
    return p


def main(argv=None, prog="with-vcan"):
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    command = args.command
    if command and command[0] == "--":
        command = command[1:]
    if args.shell_command is not None and command:
        parser.error("give either -c 'SHELL' or CMD [ARG...], not both")
    if args.shell_command is None and not command:
        parser.error("no command given")
    target = args.shell_command if args.shell_command is not None else command
    if args.cpus is not None and not 1 <= args.cpus <= 64:
        parser.error(f"--cpus {args.cpus}: expected 1..64")
    opts = hil_vm.VmOptions(memory_mb=args.memory)
    if args.cpus is not None:
        opts.cpus = args.cpus
    try:
        with teardown_on_signals():
            result = run(target, mode=args.mode, timeout_s=args.timeout,
                         boot_timeout_s=args.boot_timeout, accel=args.accel,
                         progress=_progress_printer(not args.quiet), vm_options=opts)
    except HilSetupError as exc:
        sys.stderr.write(f"{prog}: error: no vcan environment: {exc}\n")
        return EXIT_SETUP_FAILED
    except HilTimeout as exc:
        sys.stderr.write(f"{prog}: error: timeout: {exc}\n")
        return EXIT_TIMEOUT
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog}: interrupted; environment torn down\n")
        return 130
    return result.status


if __name__ == "__main__":
    sys.exit(main())
