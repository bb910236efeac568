"""Console command layer without a node: script splitting, registry, completion,
argument validation (nothing is sent when the input is bad)."""
import math

import pytest
from prompt_toolkit.document import Document

from flexarm.console import capture as console_capture, commands as console_commands, tune as console_tune, view as console_view  # noqa: F401
from flexarm.console.complete import ConsoleCompleter, candidates
from flexarm.console.session import COMMANDS, ConsoleError, Session, split_script

REQUIRED = {"get", "set", "save", "load", "defaults", "diff", "dump", "restore", "mode", "move",
            "wait", "stop", "clear", "capture", "plot", "record", "identify", "shaper", "help",
            "monitor", "status"}


def test_every_command_registered_with_help():
    assert REQUIRED <= set(COMMANDS)
    for name, cmd in COMMANDS.items():
        assert cmd.help and name in cmd.usage()


def test_split_script():
    assert split_script("set a 1; move 45 90; wait; capture") == [
        ["set", "a", "1"], ["move", "45", "90"], ["wait"], ["capture"]]
    assert split_script("get x # comment\n\n  plot 'a b.png';") == [["get", "x"], ["plot", "a b.png"]]
    assert split_script(";;") == []


class Tripwire:
    """A client that fails the test if anything is sent."""
    node_id = 1

    def __getattr__(self, name):
        raise AssertionError(f"client.{name} called for bad input")


def run_bad(line):
    s = Session(Tripwire(), out=lambda *_: None)
    with pytest.raises(ConsoleError) as exc:
        s.execute(line)
    msg = str(exc.value)
    assert "\n" not in msg and msg
    return msg


@pytest.mark.parametrize("line, needle", [
    ("frobnicate", "unknown command"),
    ("get no.such.param", "unknown parameter"),
    ("set ctl.kp.j1 -5", "outside"),
    ("set ctl.kp.j1 abc", "could not convert"),
    ("set ctl.kp.j1", "missing value"),
    ("set node.schema_crc 5", "read-only"),
    ("set ctl.kp.j1 1 ctl.kp.j2 99999999", "outside"),
    ("set ctl.mode.j1 turbo", "not one of"),
    ("mode 1 turbo", "not one of"),
    ("move 45 --time -1", "--time"),
    ("move 45 abc", "move: target of joint 2 must be a number, got 'abc'"),
    ("move nan", "move: target of joint 1 must be finite, got 'nan'"),
    ("move - inf --rad", "move: target of joint 2 must be finite, got 'inf'"),
    ("move 1 2 3 4", "targets for"),
    ("move 45 --record-s 0", "--record-s"),
    ("move 45 --record-s 5000", "--record-s"),
    ("capture --length 3", "--length"),
    ("shaper design --mode 2.5", "F:ZETA"),
    ("shaper design --mode 2.5:1.5", "out of range"),
    ("shaper design --impulses 9 --mode 1:0.1", "impulses"),
    ("shaper frob", "invalid choice"),
    ("monitor --rate 100", "rate"),
    ("record x.txt --seconds 0", "--seconds"),
    ("plot", "no runs"),
    ("help nothing", "unknown command"),
    ("get --bogus-option x", "unrecognized"),
])
def test_bad_input_is_one_line_and_sends_nothing(line, needle):
    msg = run_bad(line)
    if needle != "error":
        assert needle in msg


def test_move_targets_parse_as_numbers_per_joint():
    from flexarm.console.commands import parse_targets
    assert parse_targets(["45", "-", "-1.5e1"], False, 3) == [math.radians(45), None, math.radians(-15)]
    assert parse_targets(["_", " 0.25"], True, 2) == [None, 0.25]


def test_script_stops_at_first_error():
    s = Session(Tripwire(), out=lambda *_: None)
    with pytest.raises(ConsoleError, match="unknown command"):
        s.execute("help; nope; set ctl.kp.j1 1")
    assert [r["command"] for r in s.results] == ["help"]


def test_shaper_design_offline_matches_the_c_core():
    lines = []
    s = Session(None, out=lines.append)
    (r,) = s.execute("shaper design --mode 1.07:0.11 --mode 2.33:0.065 --impulses 2 --png /dev/null")
    assert len(r["times_s"]) == 4 and abs(sum(r["amplitudes"]) - 1) < 1e-9
    assert max(v for _, v in r["predicted"]) < 0.01     # designed modes: no residual


def test_not_connected_is_one_line():
    s = Session(None, out=lambda *_: None)
    with pytest.raises(ConsoleError, match="not connected"):
        s.execute("get ctl.kp.j1")


@pytest.mark.parametrize("text, expect, absent", [
    ("", ["get", "shaper", "identify"], []),
    ("sh", ["shaper"], ["get"]),
    ("get ctl.k", ["ctl.kp.j1", "ctl.kp", "ctl.ka.j2"], ["shaper.f1_hz"]),
    ("set shaper.f", ["shaper.f1_hz", "shaper.f2_hz"], []),
    ("set node.", ["node.joints"], ["node.schema_crc"]),
    ("set ctl.kp.j1 ", [], ["ctl.kp.j1"]),
    ("shaper ", ["design", "apply", "verify"], []),
    ("mode 1 comp", ["composite"], []),
    ("move 1 2 --t", ["--time"], []),
    ("set a 1; ge", ["get"], []),
    ("help mon", ["monitor"], []),
])
def test_completion(text, expect, absent):
    c = candidates(text)
    for e in expect:
        assert e in c, (text, c)
    for a in absent:
        assert a not in c


def test_prompt_toolkit_completer_replaces_the_word():
    comp = list(ConsoleCompleter().get_completions(Document("get shaper.z"), None))
    from flexarm_protocol import params as prm
    assert {c.text for c in comp} == {p.name for p in prm.PARAMS if p.name.startswith("shaper.z")}
    assert {"shaper.z1", "shaper.z2"} <= {c.text for c in comp}
    assert all(c.start_position == -len("shaper.z") for c in comp)
