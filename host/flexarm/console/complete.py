"""flexarm.console.complete: tab completion for the console prompt (prompt_toolkit).

Completes command names, parameter names (get, set, diff and `help` topics),
sub-actions (shaper), control modes (mode), and option names of the command.
"""
from prompt_toolkit.completion import Completer, Completion

from flexarm_protocol import params as prm
from flexarm.console.session import COMMANDS, split_script

PARAM_COMMANDS = ("get", "set", "diff")


def candidates(text):
    """Words that may complete the last token of `text` (the console's current line)."""
    # only the command being typed after the last ';' matters
    tail = text.rsplit(";", 1)[-1]
    ends_with_space = tail.endswith(" ")
    try:
        toks = split_script(tail)
        words = toks[0] if toks else []
    except ValueError:            # an open quote
        return []
    if ends_with_space:
        words = words + [""]
    if not words:
        return sorted(COMMANDS)
    if len(words) == 1:
        return [c for c in sorted(COMMANDS) if c.startswith(words[0])]
    cmd, prefix = words[0], words[-1]
    pos = len(words) - 1
    options = []
    if cmd in COMMANDS:
        options = [o for act in COMMANDS[cmd].parser._actions for o in act.option_strings]
    if prefix.startswith("-"):
        return sorted(o for o in options if o.startswith(prefix))
    if cmd == "help":
        pool = sorted(COMMANDS)
    elif cmd in PARAM_COMMANDS:
        if cmd == "set" and pos % 2 == 0 and "=" not in words[pos - 1]:
            return []            # a value goes here
        pool = [p.name for p in prm.PARAMS if cmd != "set" or not (p.ro or p.live)]
        # group prefixes too: ctl.kp stands for every joint
        pool += sorted({p.name.rsplit(".", 1)[0] for p in prm.PARAMS if p.joint is not None})
    elif cmd == "shaper" and pos == 1:
        pool = ["design", "apply", "verify", "show"]
    elif cmd == "mode" and pos == 1:
        pool = ["0", "1", "2", "all"]
    elif cmd == "mode" and pos == 2:
        pool = list(prm.lookup("ctl.mode.j1").choices)
    elif cmd == "record" and pos == 1:
        pool = ["stop", "flexarm.log", "flexarm.blf"]
    else:
        pool = []
    return sorted({w for w in pool if w.startswith(prefix)})


class ConsoleCompleter(Completer):
    def get_completions(self, document, complete_event):
        text = document.text_before_cursor
        word = "" if text.endswith(" ") else text.rsplit(None, 1)[-1] if text.strip() else ""
        word = word.rsplit(";", 1)[-1]
        for c in candidates(text):
            yield Completion(c, start_position=-len(word))
