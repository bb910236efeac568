"""Shared runner of the non-interactive node commands (param, move, capture, identify):
connect, run console commands, print their text or one JSON object, one-line errors."""
import sys

from flexarm.console import capture as console_capture, commands as console_commands, tune as console_tune, view as console_view  # noqa: F401 - register
from flexarm.errors import AdapterError, NodeAbsent, NodeError, NodeTimeout
from flexarm_protocol.cli import print_json
from flexarm.console.session import ConsoleError, Session
from flexarm_protocol.cli import UsageError
from flexarm.client.connect import connect


def run_commands(args, token_lists, result_key=None, combine=None):
    """Run console commands [tokens...] on the node of args; returns the exit status."""
    try:
        conn = connect(args)
    except AdapterError as exc:
        raise UsageError(str(exc)) from None
    except (NodeAbsent, NodeTimeout, NodeError) as exc:
        raise UsageError(f"node absent: {exc}") from None
    with conn:
        session = Session(conn.client, out=(lambda *_: None) if args.json else print,
                          bus_factory=conn.bus_factory)
        try:
            results = [session.run_tokens(t) for t in token_lists]
        except ConsoleError as exc:
            raise UsageError(str(exc)) from None
    if args.json:
        from flexarm.cli.console import _jsonable
        if combine is not None:
            out = combine(results)
        else:
            out = results[-1] if result_key is None else {result_key: results}
        print_json(_jsonable(out))
    return 0


def fail_line(prog, exc):
    sys.stderr.write(f"{prog}: error: {exc}\n")
    return 2
