"""`flexarm` command line: one module per sub-command (see DESIGN.md, command-line contract)."""
import importlib.util
import sys

from .cliutil import run_subcommands

# name -> module; a module that does not exist yet is simply not offered.
COMMANDS = {
    "shaper": "flexarm.cmd_shaper",
    "filter": "flexarm.cmd_filter",
    "sim": "flexarm.cmd_sim",
    "hil": "flexarm.cmd_hil",
    "console": "flexarm.cmd_console",
    "param": "flexarm.cmd_param",
    "move": "flexarm.cmd_move",
    "capture": "flexarm.cmd_capture",
    "identify": "flexarm.cmd_identify",
}


def main(argv=None):
    available = {n: m for n, m in COMMANDS.items() if importlib.util.find_spec(m) is not None}
    return run_subcommands("flexarm", "flexarm host tools", available, argv)


if __name__ == "__main__":
    sys.exit(main())
