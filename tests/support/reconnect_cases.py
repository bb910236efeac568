"""The console's heartbeat watch (flexarm.console.link) when its node goes away and comes
back, as one test body shared by the python tier (tests/python/console/test_console_reconnect.py:
the C node in-process on a python-can virtual bus, stopped and started again) and the HIL
tier (tests/hil/test_process_faults.py: the flexarm-fw process SIGKILLed and started again
on vcan).

console_reconnect(rig, kill, restart): a console session on its own client of the started
rig (a flexarm.sil.wiring configuration); kill() makes the node silent at once, restart()
brings a new one up. Checks: one "lost" line, commands refused with one line meanwhile and
nothing sent, one "back ... (restarted: ...)" line, commands work again, the watch never
stopped. Returns the link's "back" event (away_s, tick, restarted, state, faults).
"""
import time

from flexarm.console import commands as console_commands  # noqa: F401 - registers the commands
from flexarm.console.link import Link
from flexarm.console.session import ConsoleError, Session


def wait_line(lines, prefix, timeout, check=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if check is not None:
            check()
        hits = [ln for ln in list(lines) if ln.startswith(prefix)]
        if hits:
            return hits
        time.sleep(0.02)
    raise AssertionError(f"no line starting {prefix!r} within {timeout} s; lines: {lines[-8:]}")


def console_reconnect(rig, kill, restart, timeout=120.0):
    c = rig.client(timeout=5.0)
    c.discover()
    lines = []
    s = Session(c, out=lines.append)
    s.link = Link(s).start()
    try:
        s.execute("status")
        assert s.results[-1]["state"] == "operational"
        kill()
        lost = wait_line(lines, "node 1 lost", timeout)
        assert len(lost) == 1 and "no heartbeat for" in lost[0], lost
        sent_before = c._seq
        try:
            s.execute("get ctl.kp.j1")
        except ConsoleError as exc:
            refused = str(exc)
        else:
            raise AssertionError("a command went to a lost node")
        assert refused.startswith("get: node 1 lost") and "\n" not in refused, refused
        assert c._seq == sent_before, "the refused command sent a request"
        restart()
        back = wait_line(lines, "node 1 back", timeout, check=rig.check)
        assert len(back) == 1 and "(restarted: tick counter began again at" in back[0], back
        s.execute("status; get ctl.kp.j1")
        assert s.results[-2]["command"] == "status" and "ctl.kp.j1" in s.results[-1]["values"]
        kinds = [k for k, _ in s.link.events]
        assert kinds == ["lost", "back"], s.link.events
        assert s.link._thread.is_alive(), "the heartbeat watch ended"
        assert not [ln for ln in lines if "watch error" in ln], lines
        return s.link.events[-1][1], lines
    finally:
        s.link.stop()
