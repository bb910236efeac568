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


class LiveNode:
    def __init__(self, channel, plant_config=()):
        if not FW.exists():
            pytest.fail(f"{FW} missing: run `make fw`")
        self.channel = channel
        cfg = []
        for kv in plant_config:
            cfg += ["--config", kv]
        self.plant = subprocess.Popen([str(PLANT), "run", "--model", "two_link", "--channel", channel,
                                       "--lockstep", *cfg], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.PIPE, text=True)
        time.sleep(1.0)              # the plant listens before the first SYNC
        self.fw = subprocess.Popen([str(FW), "--can", channel, "--lockstep",
                                    "--lockstep-timeout-ms", "5000"],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.wait_ready()

    def wait_ready(self, timeout=60.0):
        end = time.monotonic() + timeout
        last = None
        while time.monotonic() < end:
            for p, name in ((self.plant, "plant"), (self.fw, "firmware")):
                if p.poll() is not None:
                    pytest.fail(f"{name} exited ({p.returncode}): {p.stderr.read()[-2000:]}")
            r = flexarm("param", "get", "node.joints", "--channel", self.channel, "--json",
                        "--timeout", "2")
            if r.returncode == 0:
                return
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


def flexarm(*args, timeout=600):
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
