"""The command-line contract both nodes' tools obey (flexarm and flexarm-plant).

Contract (DESIGN.md): every command has --help, exits non-zero with a one-line
reason on bad input, and with --json prints exactly one JSON object on stdout.
It lives with the protocol because the plant emulator's command line obeys it
too and shares nothing else with the host side.
"""
import argparse
import json
import math
import sys
import traceback



class UsageError(Exception):
    """Bad input from the user: the CLI prints it as one line and exits 2."""


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error as a single line on stderr, exit 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def number(text, what):
    """float(text), finite; a UsageError naming `what` otherwise (a numeric option or field)."""
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise UsageError(f"{what} must be finite, got {text!r}")
    return value


def print_json(obj):
    """Print one JSON object on stdout (the --json contract)."""
    sys.stdout.write(json.dumps(obj, sort_keys=True) + "\n")


def run_subcommands(prog, description, commands, argv=None):
    """Build a parser with one sub-command per module and dispatch.

    commands maps a name to a module that defines HELP (one line),
    add_arguments(parser) and run(args) -> int. A UsageError raised by run() (bad
    input, raised where the input is read) becomes a one-line message and exit
    status 2; any other exception is an internal error: its traceback, exit 1.
    """
    import importlib

    parser = OneLineParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    modules = {}
    words = sys.argv[1:] if argv is None else list(argv)
    if words and words[0] in commands:
        # only the chosen command's module is imported (start-up time: each one pulls in
        # its own heavy dependencies); the top-level help and errors still list them all
        commands = {words[0]: commands[words[0]]}
    for name, modname in commands.items():
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        modules[name] = mod
    args = parser.parse_args(argv)
    try:
        return int(modules[args.command].run(args) or 0)
    except UsageError as exc:
        sys.stderr.write(f"{prog} {args.command}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog} {args.command}: interrupted\n")
        return 130
    except Exception:  # noqa: BLE001 - not the user's input: show where it broke
        traceback.print_exc()
        sys.stderr.write(f"{prog} {args.command}: internal error (traceback above)\n")
        return 1
