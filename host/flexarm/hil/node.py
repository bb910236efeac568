"""A live flexarm node on the HIL bus: the firmware binary and the plant node in lockstep.

Runs INSIDE the vcan environment (flexarm.hil.env starts it there):

    python -m flexarm.hil.node --plant two_link --exec 'CMD'   # CMD beside the live node
    python -m flexarm.hil.node --plant two_link --shell        # interactive shell there

`LiveNode` is the flexarm.sil.wiring configuration with both ends as processes
(`FirmwareProcess`, `PlantProcess`, both usable in other wirings: the HIL fault rig runs
FirmwareProcess against the plant node in its own process). Bring-up order matters in
lockstep: the plant process (``flexarm-plant run --model M --channel vcan0 --lockstep``)
first, until it has its CAN socket open; then the firmware (``build/host/flexarm-fw --can
vcan0 --lockstep``), the SYNC producer; the node is live when it answers ``identify``
(flexarm.client). Teardown (always, also on failure or interrupt): SIGTERM to the firmware,
then the plant, SIGKILL after a grace period. Their output goes to log files whose tails
are shown when something fails.
"""
import argparse
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

from flexarm.hil import kernel as hil_kernel
from flexarm.hil.errors import EXIT_SETUP_FAILED, HilSetupError
from flexarm.sil.wiring import FirmwareEnd, PlantEnd, Wiring

FW_BINARY = hil_kernel.repo_root() / "build" / "host" / "flexarm-fw"
STOP_GRACE_S = 10.0
# a plant node with --trace writes its whole true-state trace on SIGTERM: thousands of rows of
# floats, which under TCG on a loaded host took longer than STOP_GRACE_S (a 3 s run's log was
# cut at tick 2213 by the SIGKILL)
TRACE_STOP_GRACE_S = 600.0
# Joints each plant model serves; the node is told (node.joints) before it is declared live.
PLANT_JOINTS = {"one_link": 1, "two_link": 2, "nbs_link": 2}


def firmware_path():
    return Path(os.environ.get("FLEXARM_FW", str(FW_BINARY)))


def firmware_missing():
    """Why the firmware binary cannot run here, or None."""
    fw = firmware_path()
    if not (fw.is_file() and os.access(fw, os.X_OK)):
        return f"firmware binary {fw} missing (build it: make fw)"
    return None


def check_pieces(need_plant=True):
    """Reasons why a live node cannot be started here (empty list: all present)."""
    missing = [m for m in (firmware_missing(),) if m]
    if need_plant:
        import importlib.util
        if importlib.util.find_spec("sim_plant.cmd_run") is None:
            missing.append("plant node `flexarm-plant run` (sim_plant.cmd_run) not installed")
    return missing


PLANT_STALL_S = 60.0      # no CPU time for this long: the starting plant node is hung
PLANT_START_SLACK = 3.0   # a slow but running plant node gets this many ready_timeouts more


def _cpu_seconds(pid):
    """User + system CPU time of process pid (s), from /proc; 0.0 once it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return 0.0


def _socket_fds(pid):
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return 0
    count = 0
    for fd in fds:
        try:
            if os.readlink(f"/proc/{pid}/fd/{fd}").startswith("socket:"):
                count += 1
        except OSError:
            pass
    return count


def _tail(path, lines=12):
    try:
        text = Path(path).read_text(errors="replace").splitlines()
    except OSError:
        return "(no log)"
    return "\n".join(text[-lines:]) or "(empty log)"


class _ProcessEnd:
    """A wiring end run as a child process: its own session, output to the wiring's log
    file for its role, SIGTERM on stop, SIGKILL after STOP_GRACE_S."""
    what = "process"
    proc = None
    log = None
    grace_s = STOP_GRACE_S

    def _spawn(self, wiring, argv):
        self.log = wiring.log_path(self.role)
        with open(self.log, "wb") as log:
            self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                         start_new_session=True)
        return self.proc

    @property
    def pid(self):
        return self.proc.pid if self.proc else None

    def failure(self):
        if self.proc is not None and self.proc.poll() is not None:
            return f"{self.what} exited with {self.proc.returncode}"
        return None

    def log_tail(self):
        return _tail(self.log) if self.log else None

    def stop(self):
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        try:
            self.proc.wait(timeout=self.grace_s)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()
        return self.proc.returncode


class FirmwareProcess(_ProcessEnd, FirmwareEnd):
    """build/host/flexarm-fw (or $FLEXARM_FW) --can CHANNEL --lockstep as a process;
    lockstep_timeout in s (--lockstep-timeout-ms), `args` appended."""
    what = "flexarm-fw"

    def __init__(self, lockstep_timeout=3.0, args=()):
        self.argv_tail = ["--lockstep", "--lockstep-timeout-ms", str(int(round(lockstep_timeout * 1000))), *args]

    def start(self, wiring, deadline):
        missing = firmware_missing()
        if missing:
            wiring.fail(missing)
        self._spawn(wiring, [str(firmware_path()), "--can", wiring.channel, *self.argv_tail])


class PlantProcess(_ProcessEnd, PlantEnd):
    """`flexarm-plant run --model MODEL --channel CHANNEL --lockstep` (sim_plant.cli) as a
    process; config: KEY=VALUE items (--config), trace: its --trace CSV. Up once it has its
    CAN socket open."""
    what = "plant node"

    def __init__(self, model, config=(), trace=None):
        self.model = model
        self.config = list(config)
        self.trace = trace
        if trace:
            self.grace_s = TRACE_STOP_GRACE_S

    def start(self, wiring, deadline):
        argv = [sys.executable, "-m", "sim_plant.cli", "run", "--model", self.model,
                "--channel", wiring.channel, "--lockstep"]
        for item in self.config:
            argv += ["--config", item]
        if self.trace:
            argv += ["--trace", str(self.trace)]
        plant = self._spawn(wiring, argv)
        t0 = time.monotonic()
        cpu, moved = _cpu_seconds(plant.pid), t0
        while _socket_fds(plant.pid) == 0:
            if plant.poll() is not None:
                wiring.fail(f"plant node exited with {plant.returncode} before opening {wiring.channel}")
            now = time.monotonic()
            if _cpu_seconds(plant.pid) != cpu:
                cpu, moved = _cpu_seconds(plant.pid), now
            # Past the deadline a plant that still runs is slow (a loaded machine, imports under
            # TCG), not hung: it gets PLANT_START_SLACK times more, unless its CPU time stalls.
            stalled = now - moved > PLANT_STALL_S
            if now > deadline and (stalled or now > deadline + PLANT_START_SLACK * wiring.ready_timeout):
                wiring.fail(f"plant node did not open {wiring.channel} within {now - t0:.0f} s "
                            f"({cpu:.1f} s of CPU time; "
                            + (f"none for the last {now - moved:.0f} s: hung)" if stalled else "still starting)"))
            time.sleep(0.05)


class LiveNode(Wiring):
    """Context manager: plant process + firmware process on `channel` (SocketCAN), in
    lockstep, torn down on exit; `close()` returns {"fw": status, "plant": status}."""
    label = "live node"
    error = HilSetupError

    def __init__(self, plant, channel="vcan0", plant_config=(), plant_trace=None, fw_args=(),
                 log_dir=None, ready_timeout_s=180.0, lockstep_timeout_ms=3000, progress=None):
        # Under TCG a python plant tick can take tens of ms (the first ones far more): a
        # generous lockstep wait keeps a slow plant from being taken for a lost one.
        super().__init__(FirmwareProcess(lockstep_timeout_ms / 1000, fw_args),
                         PlantProcess(plant, plant_config, plant_trace), interface="socketcan",
                         channel=channel, ready_timeout=ready_timeout_s, log_dir=log_dir, progress=progress)

    def start(self):
        missing = check_pieces()
        if missing:
            raise HilSetupError("live node cannot start: " + "; ".join(missing))
        return super().start()

    def configure(self, client):
        """node.joints as the plant model serves them; no faults left after bring-up."""
        from flexarm.errors import NodeAbsent, NodeError, NodeTimeout
        joints = PLANT_JOINTS.get(self.plant.model)
        client.timeout = 60.0      # a tick may last up to the lockstep timeout from here on
        try:
            if joints is not None and client.get("node.joints") != joints:
                # until now the node waited (lockstep timeout) for a joint the plant lacks
                client.set("node.joints", joints)
                if client.status(fresh=True)["faults"]:
                    client.clear()
                self.info = client.discover()
        except (NodeAbsent, NodeTimeout, NodeError) as exc:
            self.fail(f"configuring node.joints={joints} for {self.plant.model} failed: {exc}")
        if self.info.faults:
            self.fail(f"node reports faults after bring-up: {self.info.faults}")

    def env(self):
        """Environment for a command run beside the node."""
        env = dict(os.environ)
        env.update({"FLEXARM_CAN": self.channel, "FLEXARM_HIL_PLANT": self.plant.model,
                    "FLEXARM_HIL_FW_PID": str(self.firmware.pid),
                    "FLEXARM_HIL_PLANT_PID": str(self.plant.pid),
                    "FLEXARM_HIL_NODE_LOGS": str(self.log_dir)})
        return env


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m flexarm.hil.node", description=__doc__.splitlines()[0])
    p.add_argument("--plant", default="two_link", help="plant model (default two_link)")
    p.add_argument("--channel", default=os.environ.get("FLEXARM_HIL_CAN", "vcan0"))
    p.add_argument("--config", action="append", default=[], metavar="KEY=VALUE",
                   help="plant configuration, passed to flexarm-plant run --config")
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument("--exec", dest="command", metavar="CMD", help="shell command run beside the node")
    group.add_argument("--shell", action="store_true", help="interactive shell beside the node")
    p.add_argument("-q", "--quiet", action="store_true")
    args = p.parse_args(argv)
    say = None if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    command = args.command
    if args.shell:
        command = os.environ.get("SHELL", "/bin/bash") if os.path.exists(
            os.environ.get("SHELL", "/bin/bash")) else "/bin/sh"
    try:
        with LiveNode(args.plant, args.channel, plant_config=args.config, progress=say) as node:
            if args.shell:
                print(f"flexarm hil: shell beside the live node on {node.channel} "
                      f"(firmware pid {node.firmware.pid}, plant {args.plant}); exit to tear down",
                      file=sys.stderr, flush=True)
                proc = subprocess.run([command, "-i"] if not shlex.split(command)[1:] else shlex.split(command),
                                      env=node.env(), check=False)
            else:
                proc = subprocess.run(["/bin/sh", "-c", command], env=node.env(), check=False)
            return proc.returncode
    except HilSetupError as exc:
        print(f"flexarm hil: error: {exc}", file=sys.stderr)
        return EXIT_SETUP_FAILED


if __name__ == "__main__":
    sys.exit(main())
