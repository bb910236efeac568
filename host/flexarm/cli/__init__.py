"""`flexarm` command line: one module per sub-command (see DESIGN.md, command-line contract)."""
import importlib.util
import sys

from flexarm_protocol.cli import run_subcommands

# name -> module; a module that does not exist yet is simply not offered.
COMMANDS = {
    "shaper": "flexarm.cli.shaper",
    "filter": "flexarm.cli.filter",
    "sim": "flexarm.cli.sim",
    "hil": "flexarm.cli.hil",
    "console": "flexarm.cli.console",
    "param": "flexarm.cli.param",
    "move": "flexarm.cli.move",
    "capture": "flexarm.cli.capture",
    "identify": "flexarm.cli.identify",
    "autotune": "flexarm.cli.autotune",
}


def main(argv=None):
    available = {n: m for n, m in COMMANDS.items() if importlib.util.find_spec(m) is not None}
    return run_subcommands("flexarm", "flexarm host tools", available, argv)

