"""A live flexarm node on the HIL bus: the firmware binary and the plant node in lockstep.

Runs INSIDE the vcan environment (flexarm.hil.env starts it there):

    python -m flexarm.hil.node --plant two_link --exec 'CMD'   # CMD beside the live node
    python -m flexarm.hil.node --plant two_link --shell        # interactive shell there

Bring-up order matters in lockstep: the plant process (``flexarm-plant run --model M
--channel vcan0 --lockstep``) first, until it has its CAN socket open; then the
firmware (``build/host/flexarm-fw --can vcan0 --lockstep``), the SYNC producer; the
node is live when it answers ``identify`` (flexarm.client). Teardown (always, also on
failure or interrupt): SIGTERM to both, SIGKILL after a grace period. Their output
goes to log files whose tails are shown when something fails.
"""
import argparse
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from flexarm.hil import kernel as hil_kernel
from flexarm.hil.errors import EXIT_SETUP_FAILED, HilSetupError

FW_BINARY = hil_kernel.repo_root() / "build" / "host" / "flexarm-fw"
STOP_GRACE_S = 10.0
# Joints each plant model serves; the node is told (node.joints) before it is declared live.
PLANT_JOINTS = {"one_link": 1, "two_link": 2, "nbs_link": 2}


def firmware_path():
    return Path(os.environ.get("FLEXARM_FW", str(FW_BINARY)))


def check_pieces(need_plant=True):
    """Reasons why a live node cannot be started here (empty list: all present)."""
    missing = []
    fw = firmware_path()
    if not (fw.is_file() and os.access(fw, os.X_OK)):
        missing.append(f"firmware binary {fw} missing (build it: make fw)")
    if need_plant:
        import importlib.util
        if importlib.util.find_spec("sim_plant.cmd_run") is None:
            missing.append("plant node `flexarm-plant run` (sim_plant.cmd_run) not installed")
    return missing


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


class LiveNode:
    """Context manager: plant node + firmware on `channel`, in lockstep, torn down on exit."""

    def __init__(self, plant, channel="vcan0", plant_config=(), plant_trace=None, fw_args=(),
                 log_dir=None, ready_timeout_s=180.0, lockstep_timeout_ms=3000, progress=None):
        self.plant = plant
        self.channel = channel
        self.plant_config = list(plant_config)
        self.plant_trace = plant_trace
        # Under TCG a python plant tick can take tens of ms (the first ones far more): a
        # generous lockstep wait keeps a slow plant from being taken for a lost one.
        self.fw_args = ["--lockstep-timeout-ms", str(lockstep_timeout_ms), *fw_args]
        self.ready_timeout_s = ready_timeout_s
        self.say = progress or (lambda _m: None)
        self._own_log_dir = log_dir is None
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix="hil-node-"))
        self.procs = {}
        self.bringup_s = {}

    def _spawn(self, name, argv):
        log = open(self.log_dir / f"{name}.log", "wb")
        try:
            proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                    start_new_session=True)
        finally:
            log.close()
        self.procs[name] = proc
        return proc

    def _fail(self, reason):
        logs = "\n".join(f"--- {n}.log\n{_tail(self.log_dir / f'{n}.log')}" for n in self.procs)
        raise HilSetupError(f"live node: {reason}\n{logs}")

    def start(self):
        missing = check_pieces()
        if missing:
            raise HilSetupError("live node cannot start: " + "; ".join(missing))
        t0 = time.monotonic()
        plant_argv = [sys.executable, "-m", "sim_plant.cli", "run", "--model", self.plant,
                      "--channel", self.channel, "--lockstep"]
        for item in self.plant_config:
            plant_argv += ["--config", item]
        if self.plant_trace:
            plant_argv += ["--trace", str(self.plant_trace)]
        self.say(f"hil: starting plant node ({self.plant}) on {self.channel}")
        plant = self._spawn("plant", plant_argv)
        deadline = t0 + self.ready_timeout_s
        while _socket_fds(plant.pid) == 0:
            if plant.poll() is not None:
                self._fail(f"plant node exited with {plant.returncode} before opening {self.channel}")
            if time.monotonic() > deadline:
                self._fail(f"plant node did not open {self.channel} within {self.ready_timeout_s:.0f} s")
            time.sleep(0.05)
        self.bringup_s["plant"] = round(time.monotonic() - t0, 3)
        self.say(f"hil: plant node up in {self.bringup_s['plant']:.1f} s; starting {firmware_path().name}")
        fw = self._spawn("fw", [str(firmware_path()), "--can", self.channel, "--lockstep", *self.fw_args])
        from flexarm.client.node import Client
        from flexarm.errors import NodeAbsent, NodeError, NodeTimeout
        t1 = time.monotonic()
        with Client(channel=self.channel, timeout=2.0) as client:
            while True:
                if fw.poll() is not None:
                    self._fail(f"flexarm-fw exited with {fw.returncode}")
                if plant.poll() is not None:
                    self._fail(f"plant node exited with {plant.returncode}")
                try:
                    self.info = client.discover()
                    break
                except (NodeAbsent, NodeTimeout):
                    if time.monotonic() > deadline:
                        self._fail(f"firmware did not answer identify within {self.ready_timeout_s:.0f} s")
                except NodeError as exc:
                    self._fail(f"firmware refused identify: {exc}")
            joints = PLANT_JOINTS.get(self.plant)
            client.timeout = 60.0      # a tick may last up to the lockstep timeout from here on
            try:
                if joints is not None and client.get("node.joints") != joints:
                    # until now the node waited (lockstep timeout) for a joint the plant lacks
                    client.set("node.joints", joints)
                    if client.status(fresh=True)["faults"]:
                        client.clear()
                    self.info = client.discover()
            except (NodeAbsent, NodeTimeout, NodeError) as exc:
                self._fail(f"configuring node.joints={joints} for {self.plant} failed: {exc}")
            if self.info.faults:
                self._fail(f"node reports faults after bring-up: {self.info.faults}")
        self.bringup_s["fw"] = round(time.monotonic() - t1, 3)
        self.say(f"hil: node live (state {self.info.state}) after {time.monotonic() - t0:.1f} s")
        return self

    def stop(self):
        """SIGTERM both (firmware first: it is the SYNC producer), SIGKILL after the grace."""
        status = {}
        for name in ("fw", "plant"):
            proc = self.procs.get(name)
            if proc is not None and proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + STOP_GRACE_S
        for name, proc in self.procs.items():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait()
            status[name] = proc.returncode
        return status

    def __enter__(self):
        try:
            return self.start()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc):
        self.stop_status = self.stop()
        return False

    def env(self):
        """Environment for a command run beside the node."""
        env = dict(os.environ)
        env.update({"FLEXARM_CAN": self.channel, "FLEXARM_HIL_PLANT": self.plant,
                    "FLEXARM_HIL_FW_PID": str(self.procs["fw"].pid),
                    "FLEXARM_HIL_PLANT_PID": str(self.procs["plant"].pid),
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
                      f"(firmware pid {node.procs['fw'].pid}, plant {args.plant}); exit to tear down",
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
