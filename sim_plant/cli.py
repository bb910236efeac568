"""`flexarm-plant` command line: one module per sub-command."""
import sys

from flexarm_protocol.cli import run_subcommands

COMMANDS = {
    "modes": "sim_plant.cmd_modes",
    "gamma": "sim_plant.cmd_gamma",
    "run": "sim_plant.cmd_run",
    "static": "sim_plant.cmd_static",
}


def main(argv=None):
    return run_subcommands("flexarm-plant", "flexible-arm plant emulator", COMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
