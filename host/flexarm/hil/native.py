"""Native path of the HIL environment: this kernel has SocketCAN, so vcan0 is made here.

Works where ``ip link add dev vcan0 type vcan`` succeeds (after ``modprobe vcan``,
with CAP_NET_ADMIN). An existing vcan0 is used as is and left in place; one created
here is removed again on teardown, also on failure or interrupt.
"""
import os
import shutil
import subprocess
from dataclasses import dataclass

from flexarm.hil.errors import HilTimeout

CAN_CHANNEL = "vcan0"


@dataclass
class NativeVcan:
    channel: str
    created: bool        # True: made by us, removed on teardown


def _ip(*args):
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=False)


def _is_vcan(channel):
    proc = _ip("-d", "link", "show", "dev", channel)
    return proc.returncode == 0 and "vcan" in proc.stdout


def bring_up(channel=CAN_CHANNEL):
    """Make channel a live vcan interface. Returns (NativeVcan, None) or (None, reason)."""
    if shutil.which("ip") is None:
        return None, "ip (iproute2) not found"
    if _is_vcan(channel):
        up = _ip("link", "set", "up", "dev", channel)
        if up.returncode != 0:
            return None, f"{channel} exists but cannot be set up: {up.stderr.strip()}"
        return NativeVcan(channel, created=False), None
    if shutil.which("modprobe"):
        subprocess.run(["modprobe", "vcan"], capture_output=True, check=False)
    add = _ip("link", "add", "dev", channel, "type", "vcan")
    if add.returncode != 0:
        return None, f"`ip link add dev {channel} type vcan` failed: {add.stderr.strip() or add.returncode}"
    up = _ip("link", "set", "up", "dev", channel)
    if up.returncode != 0:
        _ip("link", "delete", "dev", channel)
        return None, f"`ip link set up dev {channel}` failed: {up.stderr.strip()}"
    return NativeVcan(channel, created=True), None


def extra_channel(channel, k):
    """Name of the k-th (k >= 1) additional vcan bus beside channel: runs that go on in
    parallel (HIL test workers, demo runs) each get one, so their nodes never share a bus."""
    return f"{channel}w{k}"


def tear_down(vcan):
    if vcan is not None and vcan.created:
        _ip("link", "delete", "dev", vcan.channel)


def run_native(command, cwd=None, env=None, timeout_s=None, vcan=None, shell_mode=False):
    """Run command (shell string or argv) beside the live vcan; return its exit status."""
    env = dict(os.environ if env is None else env)
    env["FLEXARM_HIL_PATH"] = "native"
    env["FLEXARM_HIL_CAN"] = vcan.channel if vcan else CAN_CHANNEL
    argv = list(command) if isinstance(command, (list, tuple)) else ["/bin/sh", "-c", command]
    # Batch: own process group, so a timeout or interrupt can end the whole tree.
    proc = subprocess.Popen(argv, cwd=cwd, env=env, start_new_session=not shell_mode)
    try:
        return proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired as exc:
        raise HilTimeout(f"command did not finish within {timeout_s:.0f} s (killed)") from exc
    finally:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, 15) if not shell_mode else proc.terminate()
                proc.wait(timeout=5)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
            if proc.poll() is None:
                proc.kill()
                proc.wait()
