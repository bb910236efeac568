"""A user's first commands in the HIL environment, as typed, with the tools' defaults (no
--timeout): against a lockstep node that runs a few dozen ticks per wall second under
TCG, the heartbeat (every node.hb_period_ms ticks) comes seconds apart, and the tools wait
for it in the node's time (flexarm.client.node.NodeDeadline, Client._wait_sent), not 1 s
of wall time.

`flexarm hil` brings up its own live node (firmware binary + plant node); inside the
environment it uses the environment's bus (FLEXARM_HIL_CAN: vcan0 for the first test
worker, the worker's own bus for the others, which the command then names)."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def test_first_command_identify_then_param_get_with_defaults(can_channel, tmp_path):
    # the command, with the CLI's 1-based joint (joint 0 is refused: tests/python/cli)
    command = (f"flexarm identify --channel {can_channel} --joint 1 && "
               f"flexarm param get ctl.kp.j1 --channel {can_channel}")
    env = dict(os.environ, FLEXARM_HIL_CAN=can_channel, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = subprocess.run([str(BIN / "flexarm"), "hil", "--plant", "two_link", "--exec", command],
                          capture_output=True, text=True, timeout=1800, cwd=tmp_path, env=env, check=False)
    assert proc.returncode == 0, (proc.stdout[-2000:], proc.stderr[-2000:])
    assert "no heartbeat" not in proc.stderr and "node absent" not in proc.stderr
    out = proc.stdout
    assert "pose during the ring-down" in out and "Hz" in out, out     # identify's table
    assert (tmp_path / "flexarm-identify.png").read_bytes()[:4] == b"\x89PNG"   # its default --png
    assert "ctl.kp.j1" in out.splitlines()[-1], out                        # param get's answer, last
