"""flexarm.console.session: the console's session, command registry and script runner.

A command is a function f(session, args) -> dict registered with @command(name, help,
arguments). `args` comes from an argparse parser whose errors raise ConsoleError, so bad
input is one line and nothing is sent. Session.execute(line) runs `a; b; c`, stopping at
the first error. Every node access goes through flexarm.client (python-can only).
"""
import argparse
import io
import shlex
import threading
from contextlib import redirect_stdout

from flexarm.errors import FlexarmError, NodeAbsent, NodeError, NodeTimeout
from flexarm_protocol.cli import UsageError


class ConsoleError(FlexarmError):
    """A one-line error of a console command (nothing was changed on the node)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ConsoleError(f"{self.prog}: {message}")

    def print_help(self, file=None):
        if file is None:          # -h inside the console: the session prints the usage
            raise _HelpShown()
        super().print_help(file)

    def exit(self, status=0, message=None):
        if message:
            raise ConsoleError(message.strip())
        raise _HelpShown()


class _HelpShown(Exception):
    pass


COMMANDS = {}


class Command:
    def __init__(self, name, help_text, fn, setup, needs_node):
        self.name, self.help, self.fn, self.needs_node = name, help_text, fn, needs_node
        self.parser = _Parser(prog=name, description=help_text, add_help=True)
        if setup:
            setup(self.parser)

    def usage(self):
        buf = io.StringIO()
        self.parser.print_help(buf)
        return buf.getvalue().rstrip()


def command(name, help_text, setup=None, needs_node=True):
    def deco(fn):
        COMMANDS[name] = Command(name, help_text, fn, setup, needs_node)
        return fn
    return deco


def split_script(text):
    """'a; b # c\\n d' -> ['a', 'b', 'd'] (quotes respected, # starts a comment)."""
    out = []
    for raw in text.splitlines():
        lex = shlex.shlex(raw, posix=True, punctuation_chars=";")
        lex.whitespace_split = True
        lex.commenters = "#"
        cur = []
        for tok in lex:
            if tok == ";" or set(tok) == {";"}:
                if cur:
                    out.append(cur)
                cur = []
            else:
                cur.append(tok)
        if cur:
            out.append(cur)
    return out


class Session:
    """Console state: the client, captured runs, the last identification, output."""

    def __init__(self, client=None, out=print, bus_factory=None, connect_info=None, plot_dir="."):
        self.client = client
        self.out = out
        self.bus_factory = bus_factory      # () -> a new python-can Bus on the node's channel
        self.connect_info = connect_info or {}
        self.runs = []                      # captured runs (console_capture)
        self.identification = None          # last identify result
        self.armed_move_trace = False
        self.plot_dir = plot_dir
        self.results = []                   # (command, result dict) of this session
        self.link = None                    # flexarm.console.link.Link watching the heartbeat
        self.lock = threading.RLock()       # one user of the client at a time (commands, the link)

    def node(self):
        if self.client is None:
            raise ConsoleError("not connected to a node (start with --channel IFACE or --sil MODEL)")
        return self.client

    def run_tokens(self, tokens):
        if not tokens:
            return None
        name, argv = tokens[0], tokens[1:]
        cmd = COMMANDS.get(name)
        if cmd is None:
            raise ConsoleError(f"unknown command {name!r} (help lists the commands)")
        try:
            args = cmd.parser.parse_args(argv)
        except _HelpShown:
            self.out(cmd.usage())
            return {"help": name}
        if cmd.needs_node:
            self.node()
            refusal = self.link.refusal() if self.link is not None else None
            if refusal:
                raise ConsoleError(f"{name}: {refusal}")
        try:
            with self.lock:
                result = cmd.fn(self, args) or {}
        except NodeTimeout as exc:       # the message says what did not come in time
            raise ConsoleError(f"{name}: {exc}") from None
        except (NodeAbsent, TimeoutError) as exc:
            raise ConsoleError(f"{name}: node absent or not answering: {exc}") from None
        except NodeError as exc:
            raise ConsoleError(f"{name}: node refused: {exc}") from None
        except (UsageError, ValueError, OSError, KeyError) as exc:
            raise ConsoleError(f"{name}: {exc}") from None
        self.results.append({"command": name, **result})
        return result

    def execute(self, text):
        """Run every command of `text`; the first error raises ConsoleError."""
        results = []
        for tokens in split_script(text):
            results.append(self.run_tokens(tokens))
        return results


def capture_output(fn, *a, **kw):
    """Run fn with print() captured: (result, text)."""
    buf = io.StringIO()
    with redirect_stdout(buf):
        r = fn(*a, **kw)
    return r, buf.getvalue()
