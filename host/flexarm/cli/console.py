"""`flexarm console`: the interactive and scriptable tuning console (see `help` inside).

    flexarm console --channel vcan0                  interactive (history, tab completion)
    flexarm console --channel vcan0 -c "set ctl.kp.j1 25; move 45 90; wait; capture; plot"
    flexarm console --channel vcan0 session.txt      one command per line (or ;-separated)
A script stops at the first error: one line on stderr, exit status 2.
The console watches the node's heartbeat (flexarm.console.link): a lost node is said in one
line and commands are refused until its heartbeat returns; its return (and whether it
restarted) is said in one line too, and the console goes on with it.
"""
import os
import sys
from pathlib import Path

from flexarm.console import capture as console_capture, commands as console_commands, tune as console_tune, view as console_view  # noqa: F401 - register
from flexarm.errors import AdapterError, NodeAbsent, NodeError, NodeTimeout
from flexarm_protocol.cli import UsageError, print_json
from flexarm.console.link import Link
from flexarm.console.session import ConsoleError, Session
from flexarm.client.connect import add_connection_arguments, connect

HELP = "interactive tuning console (parameters, moves, captures, plots, identify, shaper)"
HISTORY = Path(os.environ.get("FLEXARM_CONSOLE_HISTORY", Path.home() / ".flexarm_console_history"))


def add_arguments(parser):
    add_connection_arguments(parser)
    parser.add_argument("-c", dest="commands", help="run these ;-separated commands and exit")
    parser.add_argument("script", nargs="?", help="run the commands of this file and exit")
    parser.add_argument("--json", action="store_true",
                        help="with -c/FILE: print one JSON object with every command's result")


def _jsonable(obj):
    import numpy as np
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj


def banner(session):
    try:
        session.run_tokens(["status"])
    except ConsoleError as exc:
        session.out(str(exc))


def interactive(session):
    from prompt_toolkit import PromptSession
    from prompt_toolkit.history import FileHistory

    from prompt_toolkit.patch_stdout import patch_stdout

    from flexarm.console.complete import ConsoleCompleter
    prompt = PromptSession(history=FileHistory(str(HISTORY)), completer=ConsoleCompleter(),
                           complete_while_typing=False)
    adapter = session.connect_info.get("adapter")
    session.out(f"flexarm console{' on ' + adapter if adapter else ''}: "
                "`help` lists the commands, Tab completes, Ctrl-D quits")
    banner(session)
    while True:
        try:
            with patch_stdout():      # the heartbeat watch's lines appear above the prompt
                line = prompt.prompt("flexarm> ")
        except KeyboardInterrupt:
            continue
        except EOFError:
            return 0
        if line.strip() in ("quit", "exit"):
            return 0
        try:
            session.execute(line)
        except ConsoleError as exc:
            session.out(f"error: {exc}")
        except KeyboardInterrupt:
            session.out("interrupted")


def run(args):
    text = None
    if args.commands is not None and args.script:
        raise UsageError("give -c COMMANDS or a script FILE, not both")
    if args.script:
        try:
            text = Path(args.script).read_text()
        except OSError as exc:
            raise UsageError(f"cannot read {args.script}: {exc.strerror}") from None
    elif args.commands is not None:
        text = args.commands
    try:
        conn = connect(args)
    except AdapterError as exc:
        raise UsageError(str(exc)) from None
    except (NodeAbsent, NodeTimeout, NodeError) as exc:
        raise UsageError(f"node absent: {exc}") from None
    with conn:
        quiet = args.json and text is not None
        session = Session(conn.client, out=(lambda *_: None) if quiet else print,
                          bus_factory=conn.bus_factory, connect_info={"adapter": conn.adapter})
        session.link = Link(session).start()
        try:
            return _run_session(args, session, text)
        finally:
            session.link.stop()


def _run_session(args, session, text):
    if text is None:
        return interactive(session)
    try:
        session.execute(text)
    except ConsoleError as exc:
        if args.json:
            print_json({"ok": False, "error": str(exc), "results": _jsonable(session.results)})
        sys.stderr.write(f"flexarm console: error: {exc}\n")
        return 2
    if args.json:
        print_json({"ok": True, "results": _jsonable(session.results)})
    return 0


