"""`flexarm` command line: one module per sub-command (see DESIGN.md, command-line contract)."""
from flexarm_protocol.cli import run_subcommands

# name -> module defining HELP, add_arguments(parser) and run(args); a missing module is an error.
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
    "sweep": "flexarm.cli.sweep",
    "autotune": "flexarm.cli.autotune",
}


def main(argv=None):
    return run_subcommands("flexarm", "flexarm host tools", COMMANDS, argv)

