"""flexarm, the host side: everything that runs on the engineer's computer.

Subpackages by role (each one's docstring says what it may import):
  cli          the `flexarm` command line, one module per sub-command
  client       the node client on CAN (python-can), connection options
  console      the interactive tuning console
  binding      ctypes bindings of the C core and node;  twins  their double twins
  design       host-side design math (controller configuration, observer design)
  sil          in-process runs: flexarm.sil.run(scenario)
  hil          the vcan environment (native or VM), the live node, bus capture
  experiments  scenarios, the papers' experiments, metrics, traces, plots, the demo
  tuning       identification and shaper tuning
The protocol (codec, E2E, parameter table) is the package flexarm_protocol, shared with
the plant emulator sim_plant; sim_plant never imports flexarm.
"""

from pathlib import Path

__version__ = "0.1.0"

# The source checkout this package runs from (an editable install: `make setup`): where
# build/ holds the C libraries and the firmware binary the bindings and HIL runs use.
REPO_ROOT = Path(__file__).resolve().parents[2]
