"""A live node on the HIL interface for the console tests: the real firmware binary
(build/host/flexarm-fw, lockstep) and the plant CAN node (`flexarm-plant run`)."""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FW = ROOT / "build" / "host" / "flexarm-fw"
PLANT = ROOT / ".venv" / "bin" / "flexarm-plant"
FLEXARM = [sys.executable, "-m", "flexarm.cli"]
LOG_DIR = ROOT / "build" / "hil"
LOG_DIR.mkdir(parents=True, exist_ok=True)


class LiveNode:
    def __init__(self, channel, plant_config=()):
        if not FW.exists():
            pytest.fail(f"{FW} missing: run `make fw`")
        self.channel = channel
        cfg = []
        for kv in plant_config:
            cfg += ["--config", kv]
        # logs go to files: a full pipe would stall a process and starve the lockstep
        self.logs = {n: open(LOG_DIR / f"{n}-{channel}.log", "w+") for n in ("plant", "firmware")}
        self.plant = subprocess.Popen([str(PLANT), "run", "--model", "two_link", "--channel", channel,
                                       "--lockstep", *cfg], stdout=self.logs["plant"],
                                      stderr=subprocess.STDOUT, text=True)
        self.wait_plant_ready()      # the plant listens before the first SYNC
        self.fw = subprocess.Popen([str(FW), "--can", channel, "--lockstep",
                                    "--lockstep-timeout-ms", "5000"],
                                   stdout=self.logs["firmware"], stderr=subprocess.STDOUT, text=True)
        self.wait_ready()

    def wait_plant_ready(self, timeout=900.0):
        """Under TCG on a loaded host the plant's start-up (numpy, scipy) takes minutes."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.plant.poll() is not None:
                break
            self.logs["plant"].seek(0)
            if "ready" in self.logs["plant"].read():
                return
            time.sleep(0.5)
        self.logs["plant"].seek(0)
        pytest.fail(f"plant node not ready: {self.logs['plant'].read()[-2000:]}")

    def wait_ready(self, timeout=600.0):
        end = time.monotonic() + timeout
        last = None
        while time.monotonic() < end:
            for p, name in ((self.plant, "plant"), (self.fw, "firmware")):
                if p.poll() is not None:
                    self.logs[name].seek(0)
                    pytest.fail(f"{name} exited ({p.returncode}): {self.logs[name].read()[-2000:]}")
            # the firmware may have counted SYNCs the plant was still starting up for
            # (sensor-loss fault): clear them once both answer, then require a clean state
            r = flexarm("console", "--channel", self.channel, "--json", "--timeout", "2",
                        "-c", "clear; status")
            if r.returncode == 0:
                st = json.loads(r.stdout)["results"][-1]
                if st["state"] == "operational" and not st["faults"]:
                    return
                last = f"state {st['state']}, faults {st['faults']}"
            else:
                last = r.stderr
            time.sleep(0.5)
        pytest.fail(f"node not answering on {self.channel}: {last}")

    def close(self):
        for p in (self.fw, self.plant):       # firmware first: the plant then idles
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


_SHARED = {}


def shared_node(channel):
    """One live node for every console test module of the session (start-up is slow)."""
    if channel not in _SHARED:
        import atexit
        _SHARED[channel] = LiveNode(channel, ["seed=21"])
        atexit.register(_SHARED[channel].close)
    node = _SHARED[channel]
    r = flexarm("console", "--channel", channel, "-c", "stop; clear; defaults")
    if r.returncode != 0:
        pytest.fail(f"live node unusable: {r.stderr}")
    return node


def flexarm(*args, timeout=900):
    # under TCG a lockstep tick takes ~10 ms and heartbeats come ~1 s apart: answer timeout 5 s
    if "--channel" in args and "--timeout" not in args:
        args = (*args, "--timeout", "5")
    return subprocess.run([*FLEXARM, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT)


def plant_modes(*config):
    cfg = []
    for kv in config:
        cfg += ["--config", kv]
    r = subprocess.run([str(PLANT), "modes", "--model", "two_link", *cfg, "--json"],
                       capture_output=True, text=True, check=True)
    return json.loads(r.stdout)


def env_channel():
    return os.environ.get("FLEXARM_HIL_CAN")
