"""The interactive console in a pseudo-terminal against the real firmware and plant."""
import pytest

from console_pty import PtySession
from console_support import ROOT, ready


@pytest.fixture(scope="module")
def node(live_node):
    return ready(live_node)


def test_interactive_console(node, tmp_path):
    s = PtySession(["console", "--channel", node.channel, "--timeout", "5"],
                   env={"FLEXARM_CONSOLE_HISTORY": str(tmp_path / "hist")}, cwd=ROOT)
    try:
        s.expect(r"state operational", timeout=120)
        s.expect(r"flexarm>")
        s.send("get ctl.mode.j\t")
        s.send("0\r")
        s.expect(r"ctl\.mode\.j0 = \w+", timeout=60)
        s.send("set ctl.kp.j0 -1\r")
        s.expect(r"error: set: ctl\.kp\.j0: -1 outside", timeout=60)
        s.send("move 3 --time 0.3; wait\r")
        s.expect(r"idle \(state operational\)", timeout=120)
        s.send("status\r")
        s.expect(r"bus ticks \d+", timeout=60)
        s.expect(r"flexarm>")
        s.send("\x04")
        assert s.close(timeout=60) == 0
    finally:
        if s.proc.poll() is None:
            s.proc.terminate()
