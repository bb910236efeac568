"""The interactive console in a pseudo-terminal (prompt_toolkit prompt, tab completion,
history, one-line errors) against the C firmware node and the plant (--sil)."""
from console_pty import PtySession


def test_interactive_session_completion_history_errors(tmp_path):
    s = PtySession(["console", "--sil", "two_link"],
                   env={"FLEXARM_CONSOLE_HISTORY": str(tmp_path / "hist")}, cwd=tmp_path)
    try:
        s.expect(r"state operational", timeout=60)
        s.expect(r"flexarm>")
        s.send("get shaper.f1\t")              # Tab completes the parameter name
        s.expect(r"shaper\.f1_hz")
        s.send("\r")
        s.expect(r"shaper\.f1_hz = [0-9.]+ Hz")
        s.send("set ctl.kp.j1 -3\r")
        s.expect(r"error: set: ctl\.kp\.j1: -3 outside \[0, 30000\]")
        s.send("bogus\r")
        s.expect(r"error: unknown command 'bogus'")
        s.send("set ctl.kp.j1 21; get ctl.kp\r")
        s.expect(r"ctl\.kp\.j2 = 20")
        s.send("\x1b[A")                      # history: the previous line comes back
        s.expect(r"set.?ctl\.kp\.j1.?21;.?get.?ctl\.kp")
        s.send("\x15help mode\r")             # Ctrl-U clears the recalled line
        s.expect(r"usage: mode")
        s.expect(r"flexarm>")
        s.send("\x04")                        # Ctrl-D ends the session
        assert s.close() == 0
    finally:
        if s.proc.poll() is None:
            s.proc.terminate()
    assert "get ctl.kp" in (tmp_path / "hist").read_text()
