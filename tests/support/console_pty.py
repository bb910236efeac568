"""A pseudo-terminal session (pexpect-like, stdlib pty) for driving `flexarm console`:
shared by the python tier (--sil) and the HIL tier (live node on vcan), on sys.path through
pyproject.toml [tool.pytest.ini_options] pythonpath."""
import os
import pty
import re
import select
import subprocess
import sys
import time

ANSI = re.compile(r"\x1b\[[0-9;?]*[ -/]*[@-~]|\x1b[()][0-9A-Za-z]|\x1b[=>]|\r")


class PtySession:
    def __init__(self, args, env=None, cwd=None, cols=160, rows=40):
        master, slave = pty.openpty()
        import fcntl
        import struct
        import termios
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        e = dict(os.environ)
        e.update({"TERM": "xterm", "PROMPT_TOOLKIT_NO_CPR": "1", "COLUMNS": str(cols),
                  "LINES": str(rows)})
        e.update(env or {})
        self.proc = subprocess.Popen([sys.executable, "-m", "flexarm.cli", *args], stdin=slave,
                                     stdout=slave, stderr=slave, env=e, cwd=cwd,
                                     start_new_session=True, close_fds=True)
        os.close(slave)
        self.fd = master
        self.buffer = ""

    def read_some(self, timeout):
        r, _, _ = select.select([self.fd], [], [], timeout)
        if not r:
            return ""
        try:
            data = os.read(self.fd, 65536).decode("utf-8", "replace")
        except OSError:
            return ""
        self.buffer += data
        return data

    def text(self):
        return ANSI.sub("", self.buffer)

    def expect(self, pattern, timeout=30.0):
        """Wait until `pattern` (regex) appears in the ANSI-stripped output after the
        last match; returns the match. Raises AssertionError with the output on timeout."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        while True:
            text = self.text()
            m = rx.search(text)
            if m:
                self.buffer = text[m.end():]   # the next expect looks at what follows
                return m
            if time.monotonic() > end or self.proc.poll() is not None and not self.read_some(0.1):
                raise AssertionError(f"{pattern!r} not seen; output:\n{self.text()[-3000:]}")
            self.read_some(0.2)

    def send(self, text):
        os.write(self.fd, text.encode())

    def close(self, timeout=20.0):
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.terminate()
            self.proc.wait(timeout=5)
        os.close(self.fd)
        return self.proc.returncode
